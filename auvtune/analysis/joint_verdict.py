"""The verdict after a joint velocity-roll run (:mod:`auvtune.runs.joint_run`): each loop
of each gain set judged with both loops closed, by the checks and thresholds of the single
verdict (:mod:`auvtune.analysis.verdict`).
"""

from __future__ import annotations

import math
import time as clock
import warnings

import numpy as np
import pandas as pd

from auvtune.analysis import checks as c
from auvtune.analysis.robust import perturbed_joint_models
from auvtune.analysis.verdict import (
    Verdict,
    latency_samples,
    physical_limits,
    replay_checks,
    verdict_seed,
    worst_replays,
)
from auvtune.loop.sampled_pid import run_pid
from auvtune.model import inner_feedback
from auvtune.model.perturbation import draw_factors
from auvtune.model.vehicle import Vehicle
from auvtune.sim.metrics import at_limit

__all__ = ["joint_verdict"]


def _joint_saturation(problem, result, limited: set[str]) -> np.ndarray:
    """``(P, 2)``: each loop's largest share of a holdable own scenario's horizon with its
    command at either end of its range, both loops closed (noise and all); NaN without one."""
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
    spread and seed), both loops closed. ``--checks full`` adds the nonlinear replay with
    both loops closed (:func:`auvtune.analysis.validate_joint.compare_joint`): each loop's
    worst nonlinear / linear ITAE ratio and recovery time on its own scenarios the actuator
    can hold, judged as the single verdict's.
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
    linear = problem.evaluate(matrix, record=True)[0]
    limited = {item["scenario"] for item in limits}
    shares = _joint_saturation(problem, linear, limited)
    replay = {}
    if settings.checks == "full":  # both loops closed on the nonlinear model
        from auvtune.analysis.validate_joint import compare_joint

        table, _ = compare_joint(problem, vehicle, dict(zip(sources, matrix, strict=True)),
                                 linear)
        table = table[~table["scenario"].isin(limited)]
        replay = worst_replays(table.assign(source=table["source"] + " " + table["loop"]))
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
        if settings.checks == "full":
            found += [c.Check(**{**check.row(), "group": "nonlinear, both loops"})
                      for check in replay_checks(source, replay.get(source), thresholds)]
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
