"""``auvtune batch``, ``robust``, ``validate`` and ``reproduce``: many runs, and what is
learnt from finished ones."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from auvtune import limits
from auvtune.cli import options as o
from auvtune.cli.show import (
    check_threads,
    console_for,
    fmt,
    progress_bar,
    set_threads,
    vehicle_from,
)
from auvtune.errors import AuvtuneError, Interrupted
from auvtune.settings.options import ReproduceSettings, RobustSettings, ValidateSettings

__all__ = ["batch", "reproduce", "robust", "validate"]

_ROBUST = RobustSettings.model_fields
_VALIDATE = ValidateSettings.model_fields


def batch(
    file: Annotated[Path, typer.Argument(
        help=f"Batch TOML file (see README; at most {limits.MAX_BATCH_RUNS:,} runs and "
             f"{limits.MAX_TEXT_FILE_BYTES >> 20} MiB).")],
    out: Annotated[Path | None, typer.Option(
        help="Batch folder (default: results/batch-NAME).")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Local worker processes (default: the number of cores).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786.")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Skip finished runs and continue interrupted ones; refused if the "
                         "batch or vehicle file changed (with --force: run the changed runs "
                         "again).")] = False,
    force: o.Force = False,
) -> None:
    """Run every entry of a batch file, each in its own run folder, and write summary.csv.

    Entries are validated before any starts; a failing run is recorded and the others go
    on. The exit code is 1 if any run failed."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from auvtune.analysis.verdict import run_verdict
    from auvtune.runs.batch import BatchStopped, default_workers, run_batch
    from auvtune.runs.config import load_batch
    from auvtune.runs.folders import default_batch_folder

    runs = load_batch(file)
    folder = out or default_batch_folder(file)
    console = console_for()
    count = workers if workers is not None else default_workers()
    where = f"Dask scheduler {scheduler}" if scheduler else f"{count} local worker(s)"
    console.print(f"{len(runs)} runs from {file} on {where} into {folder}")
    with Progress(TextColumn("[bold]batch"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TextColumn("{task.fields[info]}", markup=False),
                  TimeElapsedColumn(), console=console) as progress:
        task = progress.add_task("batch", total=len(runs), info="")

        def on_done(row: dict) -> None:
            progress.update(task, advance=1, info=f"{row['run']}: {row['status']}")

        def on_total(total: int) -> None:  # a resume may keep runs the file no longer has
            progress.update(task, total=total)

        try:
            summary = run_batch(runs, folder, workers=count, scheduler=scheduler,
                                resume=resume, force=force, on_done=on_done,
                                batch_file=file, verdict=run_verdict, on_total=on_total)
        except BatchStopped as exc:
            stopped = exc
        else:
            stopped = None
    if stopped is not None:  # Ctrl-C or a lost scheduler: what finished, and how to go on
        _print_summary(stopped.summary, file, folder, console)
        hint = f"continue with 'auvtune batch {file} --out {folder} --resume'"
        raise (Interrupted if stopped.interrupted else AuvtuneError)(f"{stopped}; {hint}")
    _print_summary(summary, file, folder, console)
    failed = int((summary["status"] == "failed").sum())
    if failed:
        raise AuvtuneError(f"{failed} of {len(runs)} runs failed (see {folder / 'summary.csv'})")


def _print_summary(summary, file: Path, folder: Path, console: Console) -> None:
    table = Table(title=f"batch {file.name}: {folder / 'summary.csv'}")
    for column in ("run", "status", "kp", "ki", "kd", "cost", "verdict", "elapsed [s]",
                   "error"):
        table.add_column(column)
    for row in summary.to_dict("records"):
        table.add_row(row["run"], row["status"],
                      *(fmt(row[k]) if row["status"] in ("ok", "done") else "—"
                        for k in ("kp", "ki", "kd", "cost")), _verdict_cell(row),
                      f"{row['elapsed_s']:.1f}", row["error"] or "")
    console.print(table)


def _verdict_cell(row: dict) -> str:
    """The GA gains' verdict, with the scenarios no gain set can hold."""
    verdict = row.get("verdict")
    if not isinstance(verdict, str) or not verdict:
        return "—"
    limits = row.get("physical_limits")
    return verdict + (f", {int(limits)} physical limit(s)"
                      if isinstance(limits, int | float) and limits == limits and limits else "")


def robust(
    run_dir: o.RunDir,
    samples: o.schema_option(_ROBUST["samples"]) = None,
    spread: o.schema_option(_ROBUST["spread"]) = None,
    seed: o.schema_option(_ROBUST["seed"]) = None,
    source: o.schema_option(_ROBUST["source"], kind=list[str]) = None,
    out: Annotated[Path | None, typer.Option(
        help="New folder for the results (default: RUNDIR/robust).")] = None,
    force: o.Force = False,
    threads: o.Threads = None,
) -> None:
    """Evaluate a run's gains on vehicles with perturbed hydrodynamic and fin coefficients.

    For each gain set side by side (GA, baseline, paper, user): the fraction of vehicles
    whose sampled loop stays stable, the distribution of its Ms, the cost's median, 95th
    percentile and worst case, and the coefficients that hurt most; writes robust.csv,
    sensitivity.csv, summary.json and robust.png."""
    check_threads(threads)
    chosen = o.chosen(RobustSettings, samples=samples, spread=spread, seed=seed,
                      source=source or None)
    from auvtune.analysis.robust import assess_robustness, write_robustness
    from auvtune.runs.execute import run_inputs
    from auvtune.runs.folders import refuse_existing

    set_threads(threads)
    folder = out or run_dir / "robust"
    inputs = run_inputs(run_dir)
    refuse_existing(folder, force=force, inputs=inputs, kind="robust")  # before the Monte Carlo
    with progress_bar("robust") as on_progress:
        report = assess_robustness(run_dir, samples=chosen.samples, spread=chosen.spread,
                                   seed=chosen.seed, sources=chosen.source,
                                   on_progress=on_progress)
    write_robustness(report, folder, samples=chosen.samples, spread=chosen.spread, force=force,
                     inputs=inputs)
    _print_robustness(report, chosen)
    console_for().print(f"results in {folder}")


def _print_robustness(report, chosen: RobustSettings) -> None:
    summary = report.summary
    console = console_for()
    cost = summary["cost_name"].upper()
    table = Table(title=f"{chosen.samples} vehicles, coefficients within ±{chosen.spread:.0%}",
                  caption="stable and Ms: the linear sampled loop of each perturbed vehicle; "
                          "Ms over the stable ones")
    for column in ("source", "tuned on", "Kp", "Ki", "Kd", "nominal", "stable", "Ms median",
                   "Ms p95", "Ms worst", f"{cost} nominal", "median", "p95", "worst"):
        table.add_column(column, justify="right")
    for name, entry in summary["sources"].items():
        nominal = f"Ms {entry['nominal_ms']:.3g}" if entry["nominal_stable"] else "unstable"
        table.add_row(name, entry["tuned_on"] or "—", *(f"{g:.4g}" for g in entry["gains"]),
                      nominal,
                      f"{entry['stable_fraction']:.0%}",
                      *(fmt(entry[k]) for k in ("ms_median", "ms_p95", "ms_worst",
                                                  "nominal_cost", "cost_median", "cost_p95",
                                                  "cost_worst")))
    console.print(table)
    if not summary["fresh"]:
        console.print(f"note: --seed {chosen.seed} is the seed the run tuned on: these are its "
                      "own vehicles, not fresh ones; give another --seed")
    first = next(iter(summary["sources"]))
    table = Table(title=f"coefficients that hurt most ({first}'s ranking)")
    table.add_column("coefficient")
    ranks = report.sensitivity.pivot(index="coefficient", columns="source",
                                     values="spearman_rho")
    for name in summary["sources"]:
        table.add_column(f"Spearman rho, {name}", justify="right")
    for row in report.sensitivity[report.sensitivity["source"] == first].head(8).to_dict(
            "records"):
        table.add_row(row["coefficient"], *(f"{ranks.loc[row['coefficient'], name]:+.3f}"
                                            for name in summary["sources"]))
    console.print(table)


def validate(
    run_dir: o.RunDir,
    current: o.schema_option(_VALIDATE["current"], kind=str) = None,
    wave: o.schema_option(_VALIDATE["wave"], flag="--wave") = None,
    reference: o.schema_option(_VALIDATE["reference"]) = None,
    out: Annotated[Path | None, typer.Option(
        help="New folder for the results (default: RUNDIR/validate).")] = None,
    force: o.Force = False,
) -> None:
    """Replay every gain set of a run on the nonlinear 6-DOF model and compare.

    Same sampled PID, saturation, inner loop and scenarios as the linear evaluation; writes
    validate.csv (linear and nonlinear metrics, their differences and where they disagree),
    response_nonlinear.csv and validate.png. A joint run's gain sets are replayed with both
    loops closed, on its own scenarios (validate_velocity.png, validate_roll.png)."""
    replaced = o.chosen(ValidateSettings, current=current, wave=wave, reference=reference)
    from auvtune.analysis.validate import (
        ITAE_THRESHOLD,
        OUTPUT_THRESHOLD,
        validate_run,
        write_validation,
    )
    from auvtune.runs.execute import run_inputs
    from auvtune.runs.folders import refuse_existing

    folder = out or run_dir / "validate"
    inputs = run_inputs(run_dir)
    refuse_existing(folder, force=force, inputs=inputs, kind="validate")  # before simulating
    with progress_bar("validate") as on_progress:
        result = validate_run(run_dir, {"scenario": replaced.scenario()},
                              on_progress=on_progress)
    write_validation(result, folder, force=force, inputs=inputs)
    console = console_for()
    joint = result.loop == "joint"
    what = "velocity and roll loops closed together" if joint else f"{result.loop} loop"
    table = Table(title=f"{what}: linear vs nonlinear 6-DOF "
                        f"(disagree: ITAE beyond {ITAE_THRESHOLD:.0%} or outputs beyond "
                        f"{OUTPUT_THRESHOLD:.0%} of scale)")
    for column in ("source", "scenario", "ITAE linear", "ITAE nonlinear", "overshoot lin/nl [%]",
                   "verdict"):
        table.add_column(column)
    for row in result.table.to_dict("records"):
        table.add_row(f"{row['source']} {row['loop']}" if joint else row["source"],
                      row["scenario"], fmt(row["linear_itae"]),
                      fmt(row["nonlinear_itae"]),
                      f"{fmt(row['linear_overshoot_pct'], 3)} / "
                      f"{fmt(row['nonlinear_overshoot_pct'], 3)}",
                      row["disagreement"])
    console.print(table)
    console.print(f"{result.elapsed_s:.1f} s; results in {folder}")


def reproduce(
    out: o.schema_option(ReproduceSettings.model_fields["out"], kind=Path) = None,
    vehicle: o.Vehicle = None,
    force: o.Force = False,
) -> None:
    """Check every verifiable claim of the paper on auvtune's model.

    For each claim: the paper's value, auvtune's value under each inner-loop reading, a
    verdict and the explanation; writes report.md, report.json and the analogues of the
    paper's Figs. 9 and 12-16 (short GA runs included; well under two minutes)."""
    out = Path(o.chosen(ReproduceSettings, out=None if out is None else str(out)).out)
    from auvtune.analysis.reproduce import reproduce as run_reproduce
    from auvtune.analysis.reproduce import write_report
    from auvtune.runs.folders import refuse_existing

    inputs = [("vehicle file", vehicle)]
    refuse_existing(out, force=force, inputs=inputs, kind="reproduce")  # before the work
    with progress_bar("reproduce") as on_progress:
        report = run_reproduce(vehicle_from(vehicle), on_progress=on_progress)
    write_report(report, out, force=force, inputs=inputs)
    counts = report.to_dict()["verdicts"]
    console_for().print(f"{len(report.claims)} claims in {report.elapsed_s:.0f} s: "
                     + ", ".join(f"{n} {v}" for v, n in counts.items() if n)
                     + f"; report in {out / 'report.md'}")
