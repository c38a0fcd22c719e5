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
from auvtune.analysis.robust import perturbed_joint_models, perturbed_models
from auvtune.loop.frequency import noise_gain
from auvtune.loop.sampled import constraint_metrics
from auvtune.loop.sampled_pid import run_pid
from auvtune.model import inner_feedback
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.perturbation import draw_factors
from auvtune.model.vehicle import Vehicle
from auvtune.tuning.problem import run_model

__all__ = ["Verdict", "actuator_range", "joint_verdict", "latency_samples",
           "physical_limits", "run_verdict", "sensor_sigma", "verdict_seed"]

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
    low, high = actuator_range(result.loop)
    tolerance = 1e-9 * max(abs(low), abs(high))
    frame = result.response[result.response["scenario"].isin(holdable)]
    at_limit = (frame["control"] >= high - tolerance) | (frame["control"] <= low + tolerance)
    shares = at_limit.groupby([frame["source"], frame["scenario"]], sort=False).mean()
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
    table = table[table["scenario"].isin(holdable)]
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
        cause = str(row["disagreement"]).partition(" — ")[2]
        found[str(source)] = {
            "ratio": float(ratio.iloc[worst]), "scenario": str(row["scenario"]),
            "diverged": (str(diverged.iloc[0]["scenario"]) if len(diverged) else ""),
            "cause": cause, "linear_recovery": float(lin[r]), "nonlinear_recovery": float(nl[r]),
            "recovery_scenario": str(part.iloc[r]["scenario"])}
    return found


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
            nl = replay.get(source)
            found.append(c.nonlinear_check(source, nl["ratio"] if nl else math.nan,
                                           bool(nl and nl["diverged"]),
                                           (nl["diverged"] or nl["scenario"]) if nl else "",
                                           thresholds.nonlinear, nl["cause"] if nl else ""))
            found.append(c.recovery_check(
                source, nl["nonlinear_recovery"] if nl else math.nan,
                nl["linear_recovery"] if nl else math.nan, thresholds.recovery,
                nl["recovery_scenario"] if nl else ""))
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


def _joint_saturation(problem, result, limited: set[str]) -> np.ndarray:
    """``(P, 2)``: each loop's largest share of a holdable own scenario's horizon with its
    command at either end of its range, both loops closed (noise and all); NaN without one."""
    from auvtune.tuning.joint_report import at_limit

    shares = np.full((result.controls.shape[0], 2), np.nan)
    for i, single in enumerate(problem.singles):
        own = [s for s, name in enumerate(problem.scenarios.names)
               if problem.scenarios.owner[s] == i and name not in limited]
        if own:
            saturated = at_limit(result.controls[:, own, i], single.model.bounds)
            shares[:, i] = saturated.mean(axis=-1).max(axis=-1)
    return shares


def _joint_robustness(problem, vehicle: Vehicle, matrix: np.ndarray, samples: int,
                      spread: float, seed: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Joint stability ``(K, P)`` and each loop's Ms with the other closed ``(K, P, 2)`` of
    every gain set on ``samples`` perturbed vehicles (:func:`_robustness`'s vehicles and
    scheme), and on how many the joint plant itself (fin, inner loop, hull) is unstable."""
    from auvtune.loop.mimo import joint_on_grid, joint_spectral_radius, loop_at_a_time

    settings = problem.settings.velocity
    placement = inner_feedback(vehicle, settings.inner_loop)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = perturbed_joint_models(vehicle, settings, placement,
                                        draw_factors(samples, spread, seed),
                                        problem.joint.loops)
        pid = run_pid(settings, problem.model.dt)
        stable = np.array([joint_spectral_radius(m, matrix, pid) < 1.0 for m in models])
        ms = np.array([loop_at_a_time(joint_on_grid(m), matrix, pid)["ms"] for m in models])
    open_loop = sum(bool(np.max(np.abs(np.linalg.eigvals(m.ad))) >= 1) for m in models)
    return stable, ms, open_loop


def _loop_margin_checks(source: str, row: dict, margins: dict, thresholds,
                        latency_s: float) -> list[c.Check]:
    """GM, PM and delay margin of one loop broken at its command with the other loop closed,
    judged as the single loop's (:func:`auvtune.analysis.checks.sampled_checks`: the same
    names and thresholds, all FAIL when the joint loop is unstable)."""
    figures = {"spectral_radius": row["spectral_radius"], "ms": row["ms"], "mt": row["mt"],
               **margins}
    return [c.Check(**{**check.row(), "group": "both loops"})
            for check in c.sampled_checks(source, figures, thresholds, latency_s)
            if check.check in ("GM", "PM", "delay margin")]


def joint_verdict(tuning, report) -> Verdict | None:
    """The verdict on a joint velocity-roll run (:mod:`auvtune.runs.joint_run`): for each loop
    of each gain set, with both loops closed, the MIMO sampled loop's stability, the loop's
    Ms and Mt with the other loop closed (roll's Ms against ``max_ms_roll`` too as flown),
    the command's RMS from both sensors' noise against the actuator's half range and the
    time in saturation on the scenarios the actuator can hold (the kernel's noise included);
    the physical limits of each loop's scenarios as for its single run. ``None`` under
    ``--checks none`` (the velocity settings' level). Each loop's GM, PM and delay margin
    (against the latency) are its loop-at-a-time margins, broken at its command with the
    other loop closed (:func:`auvtune.loop.mimo_margins.loop_margins`); the stable fraction
    and each loop's worst Ms over the single verdict's perturbed vehicles (the same count,
    spread and seed), both loops closed.

    The nonlinear replay belongs to the single runs (``auvtune velocity``, ``auvtune
    roll``), whose settings the sequential stage repeats.
    """
    from types import SimpleNamespace

    from auvtune.loop.mimo import joint_noise_rms
    from auvtune.loop.mimo_margins import MARGINS, loop_margins
    from auvtune.model.run_vehicle import load_vehicle_for

    problem = tuning.problem
    settings = problem.settings.velocity
    if settings.checks == "none":
        return None
    started = clock.perf_counter()
    thresholds = settings.verdict
    vehicle = load_vehicle_for(settings)
    limits = []
    for single, loop_settings in zip(problem.singles, (settings, problem.settings.roll),
                                     strict=True):
        found = physical_limits(SimpleNamespace(loop=single.loop, scenarios=single.scenarios,
                                                settings=loop_settings),
                                vehicle, thresholds.physical)
        limits += [{**item, "scenario": f"{single.loop.name}: {item['scenario']}"}
                   for item in found]
    sources = list(tuning.gains)
    matrix = np.array([tuning.gains[s] for s in sources])
    sigma = np.asarray(problem.scenarios.noise_std, dtype=float)
    pid = run_pid(settings, problem.model.dt)
    rms = joint_noise_rms(problem.model, matrix, pid, sigma)
    margins = loop_margins(problem.model, matrix, pid)  # each loop broken, the other closed
    latency_s = max(latency_samples(settings), 1) * problem.model.dt
    samples = thresholds.samples if settings.checks == "fast" else thresholds.samples_full
    seed = verdict_seed(settings.seed)
    stable, robust_ms, unstable_plants = _joint_robustness(problem, vehicle, matrix, samples,
                                                           thresholds.spread, seed)
    shares = _joint_saturation(problem, problem.evaluate(matrix, record=True)[0],
                               {item["scenario"] for item in limits})
    # roll's Ms bound as flown (max_ms_roll, the joint stage's constraint) if the tighter
    roll_bound = problem.settings.roll.constraints.max_ms_roll
    ms_bounds = [thresholds.ms, thresholds.ms if settings.idealised or roll_bound is None
                 else min(thresholds.ms, roll_bound)]
    rows: list[c.Check] = [c.Check("all", "physical limit", item["scenario"], "LIMIT",
                                   item["needed"], detail=item["detail"]) for item in limits]
    overall = {}
    for row in report.gains.to_dict("records"):
        k, i = sources.index(row["source"]), ("velocity", "roll").index(row["loop"])
        source, loop = f"{row['source']} {row['loop']}", problem.singles[i].loop
        radius = float(row["spectral_radius"])
        low, high = problem.singles[i].model.bounds
        bound = (f"; the roll loop's bound as flown {ms_bounds[i]:g} (--max-ms-roll)"
                 if ms_bounds[i] != thresholds.ms else "")
        noise = c.noise_check(source, float(rms[k, i]), (high - low) / 2, float(sigma[i]) or
                              float(sigma.max()), thresholds.noise, loop.units[loop.output],
                              loop.units[loop.command])
        if noise.status != "SKIP":
            noise = c.Check(**{**noise.row(), "detail": (
                f"{rms[k, i]:.3g} {loop.units[loop.command]} from both sensors' noise "
                f"({sigma[0]:g} m/s, {sigma[1]:g} rad), both loops closed")})
        found = [
            c.Check(source, "both loops", "stable", "PASS" if radius < 1 else "FAIL", radius,
                   "spectral radius", fail=1.0, sense="below"),
            c.Check(source, "both loops", "Ms", c.above(row["ms"], ms_bounds[i]),
                    float(row["ms"]), warn=ms_bounds[i],
                    detail=f"{row['ms_alone']:.3g} with the other loop open{bound}"),
            c.Check(source, "both loops", "Mt", c.above(row["mt"], thresholds.mt),
                    float(row["mt"]), warn=thresholds.mt),
            *_loop_margin_checks(source, row, {name: float(margins[name][k, i])
                                               for name in MARGINS}, thresholds, latency_s),
            noise,
            c.saturation_check(source, float(shares[k, i]), "" if math.isnan(shares[k, i])
                               else "its own scenarios the actuator can hold",
                               thresholds.saturation),
            c.stable_fraction_check(source, float(stable[:, k].mean()), samples,
                                    thresholds.spread, thresholds.stable, unstable_plants),
            c.robust_ms_check(source, float(robust_ms[stable[:, k], k, i].max())
                              if stable[:, k].any() else None, thresholds.robust_ms)]
        overall[source] = c.overall([check.status for check in found])
        rows += found
    table = pd.DataFrame([row.row() for row in rows], columns=c.CHECK_COLUMNS)
    return Verdict(table=table, summary={
        "level": settings.checks, "overall": overall,
        "physical_limits": [{"scenario": item["scenario"], "detail": item["detail"]}
                            for item in limits],
        "thresholds": thresholds.model_dump(mode="json"),
        "latency_samples": latency_samples(settings), "sensor_noise": sigma.tolist(),
        "robust": {"samples": samples, "spread": thresholds.spread, "seed": seed,
                   "unstable_plants": unstable_plants},
        "elapsed_s": clock.perf_counter() - started})
