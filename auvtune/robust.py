"""Robustness of tuned gains to uncertain coefficients: Monte Carlo over perturbed vehicles.

Each sample multiplies every hydrodynamic and fin coefficient of :data:`PERTURBED` by an
independent factor drawn uniformly from ``[1 - spread, 1 + spread]`` (seeded). The gains
are evaluated on the run's own scenarios; the caudal fin keeps the nominal vehicle's
pole-placement gain, as a real controller would. A sample is stable when every pole of the
linear closed loop (PID and plant, no saturation) has a negative real part. The
coefficients that hurt most are those whose factor correlates most with the cost
(Spearman rank correlation).
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import scipy.stats

from auvtune.config import run_settings
from auvtune.cost import combine_costs
from auvtune.errors import ConfigError, ResultsError
from auvtune.loops import build_loop
from auvtune.model import place_caudal_poles
from auvtune.pid import PIDGains, pid_transfer_function
from auvtune.run import make_evaluator
from auvtune.runner import is_complete, load_vehicle_for
from auvtune.scenario import build_scenarios
from auvtune.simulate import discretise

__all__ = ["PERTURBED", "RobustnessReport", "assess_robustness", "parse_spread"]

PERTURBED = (
    "hull.mass", "hull.I_x", "hull.I_y", "hull.I_z", "hull.z_gb",
    "hull.X_udot", "hull.Y_vdot", "hull.Z_wdot", "hull.K_pdot", "hull.M_qdot", "hull.N_rdot",
    "hull.X_u", "hull.K_p", "hull.Y_v", "hull.N_r", "hull.Z_w", "hull.M_q",
    "caudal_fin.mass", "caudal_fin.inertia", "caudal_fin.pivot_offset",
    "caudal_fin.thrust_gain", "caudal_fin.roll_moment_gain",
)


def parse_spread(text: str) -> float:
    """``"20%"`` or ``"0.2"`` -> 0.2; must lie in (0, 1)."""
    raw = text.strip()
    try:
        value = float(raw[:-1]) / 100 if raw.endswith("%") else float(raw)
    except ValueError:
        raise ConfigError(f"--spread {text!r}: expected a fraction such as 20% or 0.2") from None
    if not (math.isfinite(value) and 0 < value < 1):
        raise ConfigError(f"--spread {text!r}: must lie between 0 and 100 %")
    return value


@dataclass(frozen=True)
class RobustnessReport:
    """Samples, sensitivity ranking and summary statistics."""

    samples: pd.DataFrame
    sensitivity: pd.DataFrame
    summary: dict


def assess_robustness(run_dir: Path, *, samples: int, spread: float, seed: int = 0,
                      source: str = "ga") -> RobustnessReport:
    """Evaluate a finished run's gains on ``samples`` perturbed vehicles.

    Raises
    ------
    ResultsError
        If ``run_dir`` holds no finished run or no gains of ``source``.
    ConfigError
        For ``samples < 1``.
    """
    run_dir = Path(run_dir)
    if samples < 1:
        raise ConfigError(f"--samples must be >= 1, got {samples}")
    if not is_complete(run_dir):
        raise ResultsError(f"{run_dir} holds no finished run (run.json is missing)")
    options = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))["options"]
    table = pd.read_csv(run_dir / "gains.csv")
    chosen = table[table["source"] == source]
    if chosen.empty:
        raise ResultsError(f"{run_dir}/gains.csv has no gains from source {source!r}")
    gains = PIDGains(*chosen.iloc[0][["kp", "ki", "kd"]].astype(float))
    settings = run_settings(options)
    nominal = load_vehicle_for(options)
    placement = place_caudal_poles(nominal)
    nominal_loop = build_loop(nominal, settings.loop, placement)
    scenarios = build_scenarios(nominal_loop, settings.scenario,
                                nominal.environment.cruise_speed,
                                np.random.default_rng(settings.seed))

    def is_stable(loop) -> bool:
        closed = ct.feedback(ct.series(ct.ss(pid_transfer_function(
            gains, settings.filter_bandwidth)), loop.plant[0, 0]), 1)
        return bool(np.all(np.linalg.eigvals(closed.A).real < 0))

    nominal_stable = is_stable(nominal_loop)
    rng = np.random.default_rng(seed)
    factors = rng.uniform(1 - spread, 1 + spread, size=(samples, len(PERTURBED)))
    loops = [nominal_loop]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for row in factors:
            overrides = {}
            for key, factor in zip(PERTURBED, row, strict=True):
                section, name = key.split(".")
                overrides[key] = getattr(getattr(nominal, section), name) * factor
            vehicle = nominal.with_overrides(overrides)
            loops.append(build_loop(vehicle, settings.loop, placement))
        stable = [is_stable(loop) for loop in loops[1:]]
        models = [discretise(loop, settings.scenario.dt) for loop in loops]
        # the nominal and every perturbed vehicle in one evaluator call: costs (1, K, S)
        costs = make_evaluator(models, scenarios, settings)(gains.as_array()[None, :])[1]
    combined = combine_costs(costs[settings.cost][0], settings.combine)
    nominal_cost = float(combined[0])
    rows = [{"sample": index, **dict(zip(PERTURBED, row, strict=True)),
             "cost": float(combined[index + 1]), "stable": stable[index]}
            for index, row in enumerate(factors)]
    frame = pd.DataFrame(rows)
    sensitivity = []
    for key in PERTURBED:
        rho = scipy.stats.spearmanr(frame[key], frame["cost"]).statistic if samples > 2 else 0.0
        sensitivity.append({"coefficient": key, "spearman_rho": float(np.nan_to_num(rho))})
    sens = pd.DataFrame(sensitivity)
    sens = sens.reindex(sens["spearman_rho"].abs().sort_values(ascending=False).index)
    costs = frame["cost"].to_numpy()
    summary = {
        "run": str(run_dir), "source": source, "gains": [gains.kp, gains.ki, gains.kd],
        "samples": samples, "spread": spread, "seed": seed, "cost_name": settings.cost,
        "nominal_cost": nominal_cost, "nominal_stable": nominal_stable,
        "stable_fraction": float(frame["stable"].mean()),
        "cost_median": float(np.median(costs)), "cost_p95": float(np.percentile(costs, 95)),
        "cost_worst": float(costs.max()),
        "hurts_most": sens["coefficient"].head(5).tolist(),
    }
    return RobustnessReport(samples=frame, sensitivity=sens.reset_index(drop=True),
                            summary=summary)
