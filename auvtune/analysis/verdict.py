"""The verdict after a run: are its gains safe to fly? Every gain set's figures judged by
:mod:`auvtune.analysis.checks`, and the scenarios no gain set can hold named once.

``--checks fast`` (the default): the sampled loop's stability, Ms, Mt, GM, PM and delay
margin against the latency (the run's own figures, gains.csv); the control RMS that sensor
noise causes (the H2 norm of the noise-to-command channel of the sampled loop, exact, no
simulation) against the actuator's half range; the time in saturation (response.csv); and
stability and worst Ms on ``--check-samples`` perturbed vehicles (the scheme of ``auvtune
robust``, seeded from the run's seed). ``full`` adds the nonlinear replay of ``auvtune
validate`` on the run's scenarios and ``--check-samples-full`` vehicles.

A scenario is a *physical limit* when, for more than ``--check-physical`` of its horizon,
holding the reference quasi-statically against its disturbance needs an actuator output
outside the actuator's physical range: the thrust ``-(X_u v + X_|u|u |v| v)`` at the water
speed ``v = r - u_c`` (the nonlinear model's drag) outside ``[min_thrust, max_thrust]``, or a
wave moment beyond the fin's moment limit. It is reported once, for every gain set alike, and
left out of the checks that judge a gain set on scenarios.
"""

from __future__ import annotations

import math
import time as clock
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from auvtune.analysis import checks as c
from auvtune.analysis.robust import perturbed_models
from auvtune.loop.frequency import noise_gain
from auvtune.loop.sampled import constraint_metrics
from auvtune.loop.sampled_pid import run_pid
from auvtune.model import inner_feedback
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.perturbation import draw_factors
from auvtune.model.vehicle import Vehicle
from auvtune.sim.metrics import at_limit
from auvtune.tuning.problem import run_model

__all__ = ["Verdict", "actuator_range", "latency_samples", "physical_limits",
           "replay_checks", "run_verdict", "sensor_sigma", "verdict_seed",
           "worst_replays"]

_VERDICT_STREAM = 0x766572  # "ver": the verdict's vehicles are not robust tuning's


@dataclass(frozen=True)
class Verdict:
    """``table``: checks.csv (:data:`auvtune.analysis.checks.CHECK_COLUMNS`, one row per
    gain set and check, physical limits with source ``all``); ``summary``: run.json's
    ``verdict`` (the level, each gain set's overall status, the physical limits, the
    robustness sample and the cost)."""

    table: pd.DataFrame
    summary: dict


def verdict_seed(run_seed: int) -> int:
    """The seed of the verdict's perturbed vehicles: the run's seed and a fixed stream."""
    sequence = np.random.SeedSequence([int(run_seed), _VERDICT_STREAM])
    return int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))


def latency_samples(settings) -> int:
    """The loop's latency in samples as the run simulated it (0 under ``--idealised``)."""
    return int(settings.latency)


def actuator_range(loop) -> tuple[float, float]:
    """``(u_min, u_max)`` of the linear loop's command (symmetric ``+-limit`` unless the
    loop has its own range as flown)."""
    return float(loop.u_min), float(loop.u_max)


def sensor_sigma(settings, vehicle: Vehicle, output: str) -> float:
    """Standard deviation of the measured output's noise as the run simulated it:
    ``--sensor-noise`` when given, else the vehicle file's ``[sensors]`` for the loop's
    output, 0 under ``--idealised`` (:meth:`auvtune.settings.RunSettings.noise_std`)."""
    return float(settings.noise_std(vehicle.sensors.of_loop(settings.loop)))


def physical_limits(result, vehicle: Vehicle, share: float) -> list[dict]:
    """The run's scenarios the actuator cannot hold at all (module docstring)."""
    loop, scenarios = result.loop, result.scenarios
    if loop.name == "velocity":
        model = nonlinear_model(vehicle, inner_feedback(vehicle, result.settings.inner_loop))
        linear, quadratic = model.linear_damping[0, 0], model.quadratic_damping[0]
        speed = scenarios.reference - scenarios.disturbance  # water speed, (S, T)
        needed = -(linear * speed + quadratic * np.abs(speed) * speed)
        low, high = vehicle.caudal_fin.min_thrust, vehicle.caudal_fin.max_thrust
        what, unit = "thrust", "N"
    else:
        needed = -scenarios.disturbance  # the moment that cancels the wave's
        most = (vehicle.caudal_fin.max_roll_moment if loop.name == "roll"
                else vehicle.pectoral_fin.max_moment)
        low, high, what, unit = -most, most, "moment", "N*m"
    found = []
    for s, name in enumerate(scenarios.names):
        outside = (needed[s] < low) | (needed[s] > high)
        fraction = float(np.mean(outside))
        if fraction > share:
            extreme = float(needed[s][outside][np.argmax(np.abs(needed[s][outside]))])
            found.append({"scenario": name, "share": fraction, "needed": extreme,
                          "low": float(low), "high": float(high),
                          "detail": f"holding it needs {extreme:.3g} {unit} of {what} for "
                                    f"{100 * fraction:.3g} % of the horizon; the actuator "
                                    f"gives {low:g} to {high:g} {unit}"})
    return found


def _saturation(result, holdable: list[str]) -> dict[str, tuple[float, str]]:
    """Per source: the largest share of a holdable scenario's horizon with the command at
    the linear loop's limit, and that scenario."""
    frame = result.response[result.response["scenario"].isin(holdable)]
    saturated = pd.Series(at_limit(frame["control"].to_numpy(), actuator_range(result.loop)),
                          index=frame.index)
    shares = saturated.groupby([frame["source"], frame["scenario"]], sort=False).mean()
    worst = {}
    for (source, scenario), value in shares.items():
        if source not in worst or value > worst[source][0]:
            worst[source] = (float(value), str(scenario))
    return worst


def _robustness(result, vehicle: Vehicle, matrix: np.ndarray, samples: int, spread: float,
                seed: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Stable ``(K, P)`` and Ms ``(K, P)`` of every gain set on ``samples`` vehicles, and
    on how many of them the loop plant itself (the fin with its inner loop) is unstable."""
    settings = result.settings
    placement = inner_feedback(vehicle, settings.inner_loop)  # the run's inner loop
    factors = draw_factors(samples, spread, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = perturbed_models(vehicle, settings, placement, factors, result.loop)[1:]
        figures = [constraint_metrics(model, matrix, run_pid(settings, model.dt))
                   for model in models]
    open_loop = sum(bool(np.max(np.abs(np.linalg.eigvals(m.ad))) >= 1) for m in models)
    return (np.array([f["stable"] for f in figures]), np.array([f["ms"] for f in figures]),
            open_loop)


def _nonlinear(result, vehicle: Vehicle, holdable: list[str]) -> dict[str, dict]:
    """Per source: the worst ITAE ratio and recovery times of the nonlinear replay."""
    from auvtune.analysis.validate import compare_loops

    table = compare_loops(result.settings, dict(result.gain_sets), vehicle=vehicle).table
    return worst_replays(table[table["scenario"].isin(holdable)])


def worst_replays(table: pd.DataFrame) -> dict[str, dict]:
    """Per source of a validate table (:data:`auvtune.analysis.validate.VALIDATE_COLUMNS`):
    its worst nonlinear / linear ITAE ratio, the first scenario it diverged on, the named
    cause, and the scenario where the nonlinear recovery lags the linear one most."""
    found = {}
    for source, part in table.groupby("source", sort=False):
        ratio = part["nonlinear_itae"] / part["linear_itae"].clip(lower=1e-12)
        worst = int(np.nanargmax(ratio.to_numpy())) if ratio.notna().any() else 0
        row = part.iloc[worst]
        diverged = part[part["nonlinear_diverged"]]
        lin = part["linear_recovery_time_s"].to_numpy()
        nl = part["nonlinear_recovery_time_s"].to_numpy()
        gap = np.where(np.isnan(nl) & ~np.isnan(lin), np.inf, nl - lin)
        r = int(np.nanargmax(gap)) if np.isfinite(lin).any() else 0
        # the cause named for the first divergence, else for the worst ratio
        cause = str((diverged.iloc[0] if len(diverged) else row)["disagreement"]).partition(
            " — ")[2]
        found[str(source)] = {
            "ratio": float(ratio.iloc[worst]), "scenario": str(row["scenario"]),
            "diverged": (str(diverged.iloc[0]["scenario"]) if len(diverged) else ""),
            "cause": cause, "linear_recovery": float(lin[r]), "nonlinear_recovery": float(nl[r]),
            "recovery_scenario": str(part.iloc[r]["scenario"])}
    return found


def replay_checks(source: str, nl: dict | None, thresholds) -> list[c.Check]:
    """The nonlinear replay's two checks of one gain set (``nl``: its
    :func:`worst_replays` entry, ``None`` without a scenario the actuator can hold)."""
    return [
        c.nonlinear_check(source, nl["ratio"] if nl else math.nan, bool(nl and nl["diverged"]),
                          (nl["diverged"] or nl["scenario"]) if nl else "",
                          thresholds.nonlinear, nl["cause"] if nl else ""),
        c.recovery_check(source, nl["nonlinear_recovery"] if nl else math.nan,
                         nl["linear_recovery"] if nl else math.nan, thresholds.recovery,
                         nl["recovery_scenario"] if nl else "")]


def run_verdict(result, vehicle: Vehicle) -> Verdict | None:
    """The verdict on every gain set of a run (:class:`auvtune.tuning.tune.RunResult`) at its
    settings' ``checks`` level; ``None`` under ``--checks none``."""
    settings = result.settings
    level = settings.checks
    if level == "none":
        return None
    started = clock.perf_counter()
    thresholds, loop = settings.verdict, result.loop
    dt = settings.scenario.dt
    latency = latency_samples(settings)
    latency_s = max(latency, 1) * dt  # a digital controller takes at least one sample
    sources = [str(s) for s in result.gains["source"]]
    matrix = np.array([result.gain_sets[s].as_array() for s in sources])
    limits = physical_limits(result, vehicle, thresholds.physical)
    limited = {item["scenario"] for item in limits}
    holdable = [name for name in result.scenarios.names if name not in limited]
    low, high = actuator_range(loop)
    sigma = sensor_sigma(settings, vehicle, loop.output)
    samples = thresholds.samples if level == "fast" else thresholds.samples_full
    seed = verdict_seed(settings.seed)
    stable, ms, unstable_plants = _robustness(result, vehicle, matrix, samples,
                                              thresholds.spread, seed)
    saturation = _saturation(result, holdable)
    replay = _nonlinear(result, vehicle, holdable) if level == "full" else {}
    # the command's RMS per unit of sensor noise of every gain set, on the sampled loop with
    # the run's latency (the constraints' own figure)
    model = run_model(loop, settings)
    noise_gains = noise_gain(model, matrix, run_pid(settings, model.dt))
    rows: list[c.Check] = [c.Check("all", "physical limit", item["scenario"], "LIMIT",
                                   item["needed"], detail=item["detail"]) for item in limits]
    overall = {}
    for i, source in enumerate(sources):
        figures = result.gains.iloc[i].to_dict()
        found = c.sampled_checks(source, figures, thresholds, latency_s)
        rms = sigma * noise_gains[i]
        found.append(c.noise_check(source, rms, (high - low) / 2, sigma, thresholds.noise,
                                   loop.units[loop.output], loop.units[loop.command]))
        share, scenario = saturation.get(source, (math.nan, ""))
        found.append(c.saturation_check(source, share, scenario, thresholds.saturation))
        ms_stable = ms[:, i][stable[:, i]]
        found.append(c.stable_fraction_check(source, float(stable[:, i].mean()), samples,
                                             thresholds.spread, thresholds.stable,
                                             unstable_plants))
        found.append(c.robust_ms_check(source, float(ms_stable.max()) if ms_stable.size
                                       else None, thresholds.robust_ms))
        if level == "full":
            found += replay_checks(source, replay.get(source), thresholds)
        overall[source] = c.overall([check.status for check in found])
        rows += found
    table = pd.DataFrame([row.row() for row in rows], columns=c.CHECK_COLUMNS)
    summary = {
        "level": level, "overall": overall,
        "physical_limits": [{"scenario": item["scenario"], "detail": item["detail"]}
                            for item in limits],
        "thresholds": thresholds.model_dump(mode="json"),
        "latency_samples": latency, "sensor_noise": sigma,
        "robust": {"samples": samples, "spread": thresholds.spread, "seed": seed,
                   "unstable_plants": unstable_plants},
        "elapsed_s": clock.perf_counter() - started,
    }
    return Verdict(table=table, summary=summary)
