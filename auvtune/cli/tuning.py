"""``auvtune velocity|roll|pitch`` and ``auvtune simulate LOOP``: one command, registered
once per loop (the loop is the command's name); ``simulate`` runs it without the GA."""

from __future__ import annotations

import sys
import time as clock

import typer

from auvtune.cli import options as o
from auvtune.cli.show import check_threads, console_for, set_threads
from auvtune.cli.table import print_table, result_table

__all__ = ["SIMULATE_HELP", "TUNE_HELP", "tune_command"]

TUNE_HELP = {
    "velocity": "Tune the surge-velocity PID on the caudal force command (paper Sec. 6.1).",
    "roll": "Tune the roll-angle PID on the caudal torque command (paper Sec. 6.2).",
    "pitch": "Tune the pitch-angle PID on the pectoral pitch moment (paper Sec. 6.2).",
}
TUNE_DETAIL = ("\n\nRuns a DEAP genetic algorithm against ITAE (or --cost) on the scenarios, "
               "then writes gains.csv, response.csv, ga_log.csv, run.json and plots to a new "
               "run folder.")
SIMULATE_HELP = ("Evaluate given gains (--gains KP,KI,KD) on a loop's scenarios, without the "
                 "GA.\n\nThe baseline and the paper's gains are evaluated beside them; the "
                 "same files as a tuning run are written.")


@o.with_run_options()
def tune_command(
    ctx: typer.Context,
    config: o.Config = None,
    resume: o.Resume = None,
    set_: o.Set = None,
    from_run: o.FromRun = None,
    source: o.Source = None,
    out: o.RunOut = None,
    force: o.Force = False,
    no_plots: o.NoPlots = False,
    threads: o.Threads = None,
    wide: o.Wide = False,
    **options,
) -> None:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from auvtune.runs.config import plan_run

    loop = ctx.info_name
    optimise = ctx.parent is None or ctx.parent.info_name != "simulate"
    check_threads(threads)
    given = o.given_options(options)
    base, renamed = _from_run(loop, from_run, source, optimise, given)
    plan = plan_run(loop, given=given, config=config, resume=resume, out=out,
                    optimise=optimise, base=base, sets=set_ or ())  # settings first, then numpy
    set_threads(threads)
    from auvtune.analysis.verdict import run_verdict
    from auvtune.cli.verdict import print_verdict
    from auvtune.runs.execute import execute_run, near_bound_notes

    console = console_for()
    if plan.estimate is not None and plan.estimate.is_large:
        console.print(f"note: a large run, {plan.estimate.describe()} (estimate)")
    generations = plan.settings.ga.generations if plan.settings is not None else None
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total}"),
                  TextColumn("{task.fields[info]}", markup=False),
                  TimeElapsedColumn(), console=console, disable=not optimise) as progress:
        task = progress.add_task(f"tuning {loop if resume is None else 'resumed run'}",
                                 total=None if generations is None else generations + 1, info="")
        started = clock.perf_counter()
        evaluated = [0]

        def on_start(settings, done: int) -> None:  # a resumed run's total is its checkpoint's
            progress.update(task, total=settings.ga.generations + 1, completed=done)

        def on_generation(entry: dict) -> None:
            evaluated[0] += entry["evaluations"]
            rate = evaluated[0] / max(clock.perf_counter() - started, 1e-9)
            front = f"front {entry['front_size']}  " if "front_size" in entry else ""
            progress.update(task, completed=entry["generation"] + 1,
                            info=f"{front}best {entry['best']:.4g}  mean {entry['mean']:.3g}  "
                                 f"{rate:.0f} eval/s")

        def on_phase(name: str) -> None:  # the verdict and the files: seconds after the GA
            progress.update(task, info=name)

        # Ctrl-C surfaces as auvtune.errors.Interrupted, saying what was kept
        result = execute_run(plan.settings, plan.folder, force=force,
                             resume=resume is not None, optimise=optimise,
                             command_line=["auvtune", *sys.argv[1:]], plots=not no_plots,
                             on_generation=on_generation, loop=loop,
                             inputs=[("config file", config)], verdict=run_verdict,
                             on_start=on_start, on_phase=on_phase)
    _print_gains(result, console, wide)
    print_verdict(result.verdict, console)
    if result.pareto is not None:
        from auvtune.tuning.pareto import front_summary

        console.print(front_summary(result.pareto, result.settings))
    users = ["user"] if len(renamed) == 1 else [f"user{i + 1}" for i in range(len(renamed))]
    moved = [f"{user} is {name} of {from_run}" for user, name in zip(users, renamed,
                                                                       strict=True)]
    for note in [*moved, *result.notes, *near_bound_notes(result)]:
        console.print(f"note: {note}")
    console.print(f"{result.elapsed_s:.1f} s, {result.evaluations} evaluations; "
                  f"results in {plan.folder}")


def _from_run(loop: str, from_run, source, optimise: bool,
              given: dict) -> tuple[dict | None, list[str]]:
    """``simulate --from RUNDIR [--source S]``: the run's settings with its gain sets, and
    their names in the run."""
    from auvtune.errors import UsageError

    if from_run is None:
        if source is not None:
            raise UsageError("--source chooses a gain set of --from RUNDIR: give --from")
        return None, []
    from auvtune.runs.finished import rerun_settings  # numpy and pandas: only with --from

    if optimise:
        raise UsageError(f"--from re-simulates a finished run: use 'auvtune simulate {loop} "
                          "--from RUNDIR'")
    if "gains" in given:
        raise UsageError("--from evaluates the run's gain sets: give --gains or --from, "
                          "not both")
    return rerun_settings(from_run, loop, source)


def _print_gains(result, console, wide: bool) -> None:
    gains = result.gains
    verdict = getattr(result, "verdict", None)
    if verdict is not None and "verdict" not in gains:  # each gain set's overall verdict
        gains = gains.assign(verdict=gains["source"].map(verdict.summary["overall"]))
    table = result_table(gains, loop=result.loop, scenarios=result.scenarios.names,
                         cost=result.settings.cost, combine=result.settings.combine, wide=wide)
    print_table(console, table, wide=wide)
