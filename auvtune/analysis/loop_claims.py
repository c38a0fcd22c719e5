"""The paper's claims about its loops (Secs. 6 and 7.2): the velocity gain sets under each
inner-loop reading, roll and pitch against waves, and a short GA run. Each group function
returns its :class:`Claim` list and registers its figures (:mod:`auvtune.analysis.reproduce`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from auvtune.analysis.claim import READINGS, Claim, fmt
from auvtune.model.vehicle import Vehicle

__all__ = ["SAMPLE_TIMES", "attitude_claims", "ga_claims", "velocity_claims"]


def velocity_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.analysis.readings import paper_velocity_runs

    readings = paper_velocity_runs(vehicle)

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
               for inner in READINGS},
              "depends on reading",
              "Eq. 60 works with an inner loop around the fin and not without one."),
        Claim("C27", "Sec. 7.2, Eq. 61, Fig. 14", "Eq. 61 rejects 0.1-4 m/s current steps, "
              "steady state after 70 s", "steady after 70 s",
              {inner: recovery(inner) for inner in READINGS},
              "depends on reading",
              "Eq. 61 recovers as the paper says only read literally (no inner loop); with the "
              "pole placement or LQR inside, its small integral gain leaves a pole near "
              "-0.009 1/s. No reading makes both Eq. 60 and Eq. 61 work."),
        Claim("C28", "Sec. 6.1 and 7.2", "One model explains both velocity gain sets",
              "yes (implied)",
              {inner: f"Eq. 60 {'ok' if ok60[inner] else 'fails'}, Eq. 61 "
                      f"{'ok' if ok61[inner] else 'fails'}" for inner in READINGS},
              "mismatch" if not any(ok60[i] and ok61[i] for i in READINGS) else "match",
              "The two gain sets imply two different loop structures (docs/model.md, "
              "inner-loop readings)."),
    ]


def _readings_figure(readings, folder: Path) -> None:
    from auvtune.analysis.readings import paper_outputs
    from auvtune.plots import readings_png

    panels = {inner: [(run.scenarios, paper_outputs(run)) for run in (result.eq60, result.eq61)]
              for inner, result in readings.items()}
    readings_png(panels, folder / "fig13_14_velocity.png")


# The paper gives no sample time: claims about its tuned loops are checked on the continuous
# loop and on the sampled loop at these sample times [s] (0.05 s is a run's default).
SAMPLE_TIMES = (0.002, 0.01, 0.05)


def attitude_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.loop.discrete import discretise
    from auvtune.loop.plants import PAPER_GAINS, closed_loop_poles
    from auvtune.loop.sampled import sampled_margins
    from auvtune.settings import RunSettings, ScenarioSettings
    from auvtune.tuning.tune import tune

    claims = []
    for number, loop, eq, fig in (("C29", "roll", "62", "15"), ("C30", "pitch", "63", "16")):
        values, improved = {}, {}
        runs = {}
        inners = READINGS if loop == "roll" else ("model",)
        gains = PAPER_GAINS[(loop, True)]
        for inner in inners:
            parts = []
            for dt in SAMPLE_TIMES:
                settings = RunSettings(loop=loop, inner=None if inner == "model" else inner,
                                       scenario=ScenarioSettings(horizon=200.0, wave=True,
                                                                 dt=dt))
                run = tune(vehicle, settings, optimise=False)
                if dt == SAMPLE_TIMES[-1]:
                    runs[inner] = run
                if dt == SAMPLE_TIMES[0]:
                    poles = closed_loop_poles(run.loop, gains, settings.filter_bandwidth)
                    parts.append(f"continuous loop "
                                 f"{'stable' if np.all(poles.real < 0) else 'unstable'}")
                frame = run.response
                rms = {source: float(np.sqrt(np.mean(frame[frame["source"] == source]
                                                     ["output"] ** 2)))
                       for source in ("paper", "open_loop")}
                radius = sampled_margins(discretise(run.loop, dt), gains,
                                         settings.filter_bandwidth).spectral_radius
                saturated = float(run.gains.set_index("source").loc["paper",
                                                                    "saturation_time_s"])
                improved[(inner, dt)] = radius < 1.0 and rms["paper"] < rms["open_loop"]
                parts.append(f"dt {dt:g} s: max|z| {radius:.6g} "
                             f"({'stable' if radius < 1.0 else 'unstable'}), RMS "
                             f"{fmt(math.degrees(rms['paper']), 3, 'deg')} against open loop "
                             f"{fmt(math.degrees(rms['open_loop']), 3, 'deg')}, saturated "
                             f"{saturated:.3g} of {settings.scenario.horizon:g} s")
            values[inner] = "; ".join(parts)
        verdict = ("match" if all(improved.values()) else
                   "depends on reading" if any(improved.values()) else "mismatch")
        claims.append(Claim(
            number, f"Sec. 6.2, Eq. {eq}, Fig. {fig}b",
            f"Eq. {eq} holds the {loop} angle against waves better than the open loop",
            "controlled response smaller than open loop", values, verdict,
            "Sea-state waves (PM, Hs 4.1 m, Tp 8.6 s) at 5 m depth, one seeded record, with "
            "the actuator limit. The paper gives no sample time, so each reading is checked "
            "at " + ", ".join(f"{dt:g}" for dt in SAMPLE_TIMES) + " s (max|z|: the sampled "
            "loop's spectral radius, as `auvtune analyze` reports it at a run's dt); the "
            "claim holds for a (reading, sample time) where the sampled loop is stable and "
            "the RMS below the open loop's. The paper's wave-force model is not given; "
            "auvtune's is stated in docs/model.md." + (_ROLL_NOTE if loop == "roll" else "")))
        figures[f"fig{fig}_{loop}"] = _response_figure(runs[inners[0]], fig, loop)
    return claims


_ROLL_NOTE = (" At a short sample time Eq. 62's large derivative gain (Kd N = 2631 N*m/rad) "
              "is affordable; at 0.05 s the same gains make the sampled loop unstable, held "
              "in a limit cycle by the actuator's saturation.")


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
    settings = RunSettings(loop="velocity", ga=ga,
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
