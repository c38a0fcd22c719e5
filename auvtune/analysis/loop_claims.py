"""The paper's claims about its loops (Secs. 6 and 7.2): the velocity gain sets under each
inner-loop reading, roll and pitch against waves, and a short GA run. Each group function
returns its :class:`Claim` list and registers its figures (:mod:`auvtune.analysis.reproduce`).

Every run here is the paper's idealised loop (``--idealised``, :data:`IDEALISED`): the paper
states no latency, sensor noise, asymmetric actuator range or anti-windup, so adding
auvtune's loop as flown would test auvtune's deployment choices rather than the paper's
claims, and the simulated loop is then the one whose spectral radius `auvtune analyze`
reports."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from auvtune.analysis.claim import READINGS, Claim, by_reading, fmt
from auvtune.model.vehicle import Vehicle

__all__ = ["IDEALISED", "SAMPLE_TIMES", "attitude_claims", "ga_claims", "paper_loop_stability",
           "velocity_claims"]

# the runs reproduce the paper's loop, not the loop as flown (module docstring)
IDEALISED = True
# The paper gives no sample time: claims about its tuned loops are checked on the continuous
# loop and on the sampled loop at these sample times [s] (0.05 s is a run's default).
SAMPLE_TIMES = (0.002, 0.01, 0.05)


def paper_loop_stability(vehicle: Vehicle, loop: str, disturbed: bool,
                         inner: str | None) -> tuple[bool, dict]:
    """Whether the paper's gain set ``(loop, disturbed)`` closes the continuous loop stably
    (PID with the derivative filter, no saturation), and the sampled loop's margins
    (:class:`auvtune.loop.sampled.SampledMargins`: spectral radius, gain and phase margins)
    at each of :data:`SAMPLE_TIMES`, as `auvtune analyze` computes them
    (:func:`auvtune.analysis.stability.paper_loop_margins`) under the inner loop ``inner``
    (the vehicle file's for ``None``)."""
    from auvtune.loop.discrete import discretise
    from auvtune.loop.plants import PAPER_GAINS, build_loop, closed_loop_poles
    from auvtune.loop.sampled import sampled_margins
    from auvtune.model import inner_feedback
    from auvtune.settings import ControllerSettings

    bandwidth = ControllerSettings.model_fields["filter_bandwidth"].default
    plant = build_loop(vehicle, loop, inner_feedback(vehicle, inner))
    gains = PAPER_GAINS[(loop, disturbed)]
    continuous = bool(np.all(closed_loop_poles(plant, gains, bandwidth).real < 0))
    return continuous, {dt: sampled_margins(discretise(plant, dt), gains, bandwidth)
                        for dt in SAMPLE_TIMES}


def _sampled_text(dt: float, margins) -> str:
    """``dt``'s spectral radius, its stability and the loop's gain and phase margins."""
    radius = margins.spectral_radius
    return (f"dt {dt:g} s: max|z| {radius:.6g} ({'stable' if radius < 1.0 else 'unstable'}"
            f", GM {fmt(margins.gain_margin_db, 3, 'dB')}, PM "
            f"{fmt(margins.phase_margin_deg, 3, 'deg')})")


def _stability_text(continuous: bool, sampled: dict) -> str:
    return (f"continuous loop {'stable' if continuous else 'unstable'}; "
            + "; ".join(_sampled_text(dt, margins) for dt, margins in sampled.items()))


def velocity_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.analysis.readings import paper_velocity_runs

    readings = paper_velocity_runs(vehicle, idealised=IDEALISED)
    stability = {(inner, disturbed): paper_loop_stability(vehicle, "velocity", disturbed, inner)
                 for inner in READINGS for disturbed in (False, True)}
    # does the sample time change any reading's answer (stability, continuous or sampled)?
    steady = all(len({continuous, *(m.spectral_radius < 1.0 for m in sampled.values())}) == 1
                 for continuous, sampled in stability.values())
    dt_note = (" The sample time does not change the answer: under every reading each gain "
               "set is stable or unstable alike in continuous time and at "
               + ", ".join(f"{dt:g}" for dt in SAMPLE_TIMES) + " s (max|z|: the sampled "
               "loop's spectral radius, as `auvtune analyze` reports it), so the responses "
               "are simulated at a run's dt only." if steady else
               " The sample time changes the answer (see each reading's max|z|, the sampled "
               "loop's spectral radius as `auvtune analyze` reports it); the responses are "
               "simulated at a run's dt only.")

    def stable_at(inner: str, disturbed: bool) -> str:
        return _stability_text(*stability[(inner, disturbed)])

    def recovery(inner: str) -> str:
        values = readings[inner].eq61_recovery_s
        if any(math.isnan(v) for v in values):
            worst = readings[inner].eq61.response
            paper = worst[(worst["source"] == "paper")]
            end = paper.groupby("scenario", sort=False)["output"].last()
            return (f"not recovered by 300 s (u at 300 s: "
                    f"{', '.join(f'{v:.3g}' for v in end)} m/s)")
        return "recovered after " + ", ".join(f"{v:.0f}" for v in values) + " s"

    ok61 = {inner: all(v <= 80 for v in readings[inner].eq61_recovery_s) for inner in READINGS}
    ok60 = {inner: readings[inner].eq60_stable and not math.isnan(
        readings[inner].eq60_settling_s) for inner in READINGS}
    figures["fig13_14_velocity"] = lambda folder: _readings_figure(readings, folder)
    return [
        Claim("C26", "Sec. 6.1, Eq. 60, Fig. 13b", "Eq. 60 tracks the cruise speed without "
              "disturbance", "tracks (well tuned)",
              {inner: (f"settles in {readings[inner].eq60_settling_s:.1f} s" if ok60[inner]
                       else "linear loop unstable; saturated limit cycle")
                      + f" at dt {readings[inner].eq60.settings.scenario.dt:g} s; "
                      + stable_at(inner, False) for inner in READINGS},
              by_reading(ok60),
              "Cruise-speed step on the idealised loop, 2 % settling time. Eq. 60 works with "
              "an inner loop around the fin and not without one." + dt_note),
        Claim("C27", "Sec. 7.2, Eq. 61, Fig. 14", "Eq. 61 rejects 0.1-4 m/s current steps, "
              "steady state after 70 s", "steady after 70 s",
              {inner: recovery(inner) + f" at dt {readings[inner].eq61.settings.scenario.dt:g}"
                      " s; " + stable_at(inner, True) for inner in READINGS},
              by_reading(ok61),
              "Current steps at 150 s on the idealised loop; the claim holds for a reading "
              "under which the speed is back within 2 % of the cruise speed at most 80 s "
              "after every step (the paper's 70 s, with a margin). A stable loop can fail "
              "it: with an inner loop, Eq. 61's small integral gain leaves a slow "
              "closed-loop pole." + dt_note),
        Claim("C28", "Sec. 6.1 and 7.2", "One model explains both velocity gain sets",
              "yes (implied)",
              {inner: f"Eq. 60 {'ok' if ok60[inner] else 'fails'}, Eq. 61 "
                      f"{'ok' if ok61[inner] else 'fails'}" for inner in READINGS},
              "mismatch" if not any(ok60[i] and ok61[i] for i in READINGS) else "match",
              "C26 and C27 under each reading: the claim holds for a reading under which both "
              "gain sets do what the paper says. The two gain sets imply two different loop "
              "structures (docs/model.md, inner-loop readings)."),
    ]


def _readings_figure(readings, folder: Path) -> None:
    from auvtune.analysis.readings import paper_outputs
    from auvtune.plots import readings_png

    panels = {inner: [(run.scenarios, paper_outputs(run)) for run in (result.eq60, result.eq61)]
              for inner, result in readings.items()}
    readings_png(panels, folder / "fig13_14_velocity.png")


def attitude_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.settings import RunSettings, ScenarioSettings
    from auvtune.tuning.tune import tune

    claims = []
    for number, loop, eq, fig in (("C29", "roll", "62", "15"), ("C30", "pitch", "63", "16")):
        values, improved = {}, {}
        runs = {}
        inners = READINGS if loop == "roll" else ("model",)
        for inner in inners:
            continuous, sampled = paper_loop_stability(vehicle, loop, True,
                                                       None if inner == "model" else inner)
            parts = [f"continuous loop {'stable' if continuous else 'unstable'}"]
            for dt in SAMPLE_TIMES:
                settings = RunSettings(loop=loop, inner=None if inner == "model" else inner,
                                       idealised=IDEALISED,
                                       scenario=ScenarioSettings(horizon=200.0, wave=True,
                                                                 dt=dt))
                run = tune(vehicle, settings, optimise=False)
                if dt == SAMPLE_TIMES[-1]:
                    runs[inner] = run
                frame = run.response
                rms = {source: float(np.sqrt(np.mean(frame[frame["source"] == source]
                                                     ["output"] ** 2)))
                       for source in ("paper", "open_loop")}
                saturated = float(run.gains.set_index("source").loc["paper",
                                                                    "saturation_time_s"])
                improved[(inner, dt)] = (sampled[dt].spectral_radius < 1.0
                                         and rms["paper"] < rms["open_loop"])
                parts.append(f"{_sampled_text(dt, sampled[dt])}, RMS "
                             f"{fmt(math.degrees(rms['paper']), 3, 'deg')} against open loop "
                             f"{fmt(math.degrees(rms['open_loop']), 3, 'deg')}, saturated "
                             f"{saturated:.3g} of {settings.scenario.horizon:g} s")
            values[inner] = "; ".join(parts)
        claims.append(Claim(
            number, f"Sec. 6.2, Eq. {eq}, Fig. {fig}b",
            f"Eq. {eq} holds the {loop} angle against waves better than the open loop",
            "controlled response smaller than open loop", values, by_reading(improved),
            "Sea-state waves (PM, Hs 4.1 m, Tp 8.6 s) at 5 m depth, one seeded record, on "
            "the idealised loop with the actuator limit. The paper gives no sample time, so "
            "each reading is checked in continuous time and at "
            + ", ".join(f"{dt:g}" for dt in SAMPLE_TIMES) + " s (max|z|: the sampled "
            "loop's spectral radius, as `auvtune analyze` reports it at that dt); the "
            "claim holds for a (reading, sample time) where the sampled loop is stable and "
            "the RMS below the open loop's (n/a: the open loop diverges). The paper's "
            "wave-force model is not given; auvtune's is stated in docs/model.md."
            + (_roll_note() if loop == "roll" else "")))
        figures[f"fig{fig}_{loop}"] = _response_figure(runs[inners[0]], fig, loop)
    return claims


def _roll_note() -> str:
    from auvtune.loop.plants import PAPER_GAINS
    from auvtune.settings import ControllerSettings

    bandwidth = ControllerSettings.model_fields["filter_bandwidth"].default
    return (f" Eq. 62's derivative gain is large (Kd N = "
            f"{PAPER_GAINS[('roll', True)].kd * bandwidth:.4g} N*m/rad at N = {bandwidth:g} "
            "rad/s): where the sampled loop is unstable it is held in a limit cycle by the "
            "actuator's saturation, which the saturated time shows.")


def _response_figure(run, fig: str, loop: str) -> Callable[[Path], None]:
    def draw(folder: Path) -> None:
        from auvtune.plots import response_png

        frame = run.response[run.response["source"].isin(["paper", "open_loop"])]
        plant = run.loop
        response_png(frame, folder / f"fig{fig}_{loop}.png",
                     f"{loop} under waves, open loop and the paper's gains (analogue of "
                     f"Fig. {fig})", f"{plant.output} [rad]",
                     command_label=f"{plant.command} [{plant.units[plant.command]}]",
                     limits=(-plant.limit, plant.limit))

    return draw


def ga_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.settings import GAOptions, RunSettings, ScenarioSettings
    from auvtune.tuning.tune import tune

    ga = GAOptions(population=16, generations=6)
    settings = RunSettings(loop="velocity", ga=ga, idealised=IDEALISED,
                           scenario=ScenarioSettings(horizon=300.0, current="0.1-4",
                                                     current_levels=3))
    run = tune(vehicle, settings)
    table = run.gains.set_index("source")
    ga_cost, paper_cost = float(table.loc["ga", "cost"]), float(table.loc["paper", "cost"])
    return [Claim(
        "C31", "Sec. 6.1", "A genetic algorithm finds velocity gains against the current "
        "steps (Eq. 61 came from one)", "GA gains (Eq. 61)",
        {"placement": f"GA (16 x 6, seed 0) Kp {table.loc['ga', 'kp']:.3g}, Ki "
                      f"{table.loc['ga', 'ki']:.3g}, Kd {table.loc['ga', 'kd']:.3g}: ITAE "
                      f"{ga_cost:.4g} against Eq. 61's {paper_cost:.4g} and the IMC "
                      f"baseline's {float(table.loc['baseline', 'cost']):.4g}"},
        "not checkable",
        "The paper gives neither its GA's settings nor the model coefficients its gains were "
        "tuned on, so its gains cannot be reproduced: a short GA run on auvtune's model (3 "
        f"current levels) finds gains {table.loc['ga', 'kp'] / 1.0:.3g} / "
        f"{table.loc['ga', 'ki']:.3g} / {table.loc['ga', 'kd']:.3g}, orders of magnitude "
        "from Eq. 61's, with a far lower ITAE"
        f"{'' if ga_cost <= paper_cost else ' (here not lower)'}. That a GA can tune the loop "
        "is shown; that the paper's gains came from one is not checked.")]
