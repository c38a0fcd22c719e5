"""Robustness of tuned gains to uncertain coefficients: Monte Carlo over perturbed vehicles.

Each sample multiplies every hydrodynamic and fin coefficient of :data:`PERTURBED` by an
independent factor drawn uniformly from ``[1 - spread, 1 + spread]`` (seeded; the scheme of
:mod:`auvtune.model.perturbation`, which robust tuning shares). Every gain
set of the run (GA, baseline, paper, user) is evaluated on the same perturbed vehicles and
the run's own scenarios; the caudal fin keeps the nominal vehicle's pole-placement gain,
as a real controller would. A sample is stable when the linear sampled closed loop (the
perturbed vehicle's zero-order-hold plant at the run's dt and the sampled PID,
:mod:`auvtune.loop.sampled`) has spectral radius < 1; its sensitivity peak Ms is that loop's
max |1/(1 + L)|. The coefficients that hurt most are those whose factor correlates most
with the cost (Spearman rank correlation).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.stats

from auvtune.errors import ConfigError, ResultsError
from auvtune.files import read_gains
from auvtune.limits import MAX_SAMPLES, check_count
from auvtune.loop.sampled import constraint_metrics
from auvtune.loop.sampled_pid import run_pid
from auvtune.model import inner_feedback
from auvtune.model.perturbation import PERTURBED, draw_factors, perturbed_vehicle
from auvtune.model.run_vehicle import load_vehicle_for
from auvtune.runs.execute import is_complete
from auvtune.settings.records import read_run_record
from auvtune.sim.cost import combine_costs
from auvtune.tuning.problem import make_evaluator, run_loop, run_model, run_scenarios

__all__ = ["PERTURBED", "RobustnessReport", "assess_robustness", "perturbed_joint_models",
           "perturbed_models", "write_robustness"]

@dataclass(frozen=True)
class RobustnessReport:
    """Samples (one row per vehicle and gain source), sensitivity ranking per source and
    summary statistics per source (``summary["sources"]``; the Ms statistics are over the
    stable samples, None if there is none; ``tuned_on`` says what a GA's gains were tuned
    on). ``summary["fresh"]`` is false when the vehicles are a robust run's own (drawn from
    its recorded perturbation seed)."""

    samples: pd.DataFrame
    sensitivity: pd.DataFrame
    summary: dict


def assess_robustness(run_dir: Path, *, samples: int, spread: float, seed: int = 0,
                      sources: list[str] | None = None,
                      on_progress: Callable[[int, int, str], None] | None = None,
                      ) -> RobustnessReport:
    """Evaluate a finished run's gain sets on ``samples`` perturbed vehicles.

    Parameters
    ----------
    run_dir : Path
        A finished run folder.
    samples : int
        Perturbed vehicles.
    spread : float
        Each factor uniform in ``[1 - spread, 1 + spread]``.
    seed : int
        Seed of the factors.
    sources : list of str, optional
        Gain sets of gains.csv to assess, side by side; all of them by default.
    on_progress : callable, optional
        ``on_progress(done, total, info)`` with ``total = samples + 2``: one step per
        vehicle (the nominal and each perturbed one: its loop and margins), one for the
        simulation of all of them at once.

    Raises
    ------
    ResultsError
        If ``run_dir`` holds no finished run or no gains of a requested source.
    ConfigError
        For ``samples`` outside 1 to :data:`auvtune.limits.MAX_SAMPLES`, a negative
        ``seed``, or a ``run.json``/``gains.csv`` that is unreadable or not what a run
        writes (:mod:`auvtune.files`).
    """
    run_dir = Path(run_dir)
    check_count("--samples", samples, MAX_SAMPLES)
    if seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {seed}")
    if not is_complete(run_dir):
        raise ResultsError(f"{run_dir} holds no finished run (run.json is missing)")
    record, settings = read_run_record(run_dir / "run.json")
    tuning = record.get("robust") if isinstance(record.get("robust"), dict) else None
    table = read_gains(run_dir / "gains.csv", settings.loop)
    available = list(dict.fromkeys(table["source"]))
    sources = available if not sources else list(dict.fromkeys(sources))
    missing = [s for s in sources if s not in available]
    if missing:
        raise ResultsError(f"{run_dir}/gains.csv has no gains from source {missing[0]!r} "
                           f"(it has {', '.join(available)})")
    gains = np.array([table[table["source"] == s].iloc[0][["kp", "ki", "kd"]].astype(float)
                      for s in sources])
    nominal = load_vehicle_for(settings)
    placement = inner_feedback(nominal, settings.inner_loop)
    nominal_loop = run_loop(nominal, settings, placement)
    scenarios = run_scenarios(nominal_loop, nominal, settings)

    def stability(model) -> dict[str, np.ndarray]:
        """Stability and Ms of every source on one vehicle, ``(sources,)`` each."""
        metrics = constraint_metrics(model, gains, run_pid(settings, model.dt))
        return {"stable": metrics["stable"], "spectral_radius": metrics["spectral_radius"],
                "ms": metrics["ms"]}

    factors = draw_factors(samples, spread, seed)
    total = samples + 2

    def report(done: int, info: str) -> None:
        if on_progress is not None:
            on_progress(done, total, info)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = perturbed_models(nominal, settings, placement, factors, nominal_loop,
                                  on_model=lambda k: report(k, "nominal vehicle" if k == 0
                                                            else f"vehicle {k} of {samples}"))
        margins = [stability(model) for model in models]
        report(total - 1, f"simulating {len(models)} vehicles")
        # the nominal and every perturbed vehicle in one evaluator call: (sources, K, S)
        run, costs = make_evaluator(models, scenarios, settings)(gains)
        cost = combine_costs(costs[settings.cost], settings.combine)
        diverged = run.diverged.any(axis=-1)  # (sources, vehicles): any scenario
        figures = [{"cost": cost[:, k], **margins[k], "diverged": diverged[:, k]}
                   for k in range(len(models))]
        report(total, f"{samples} vehicles")
    nominal_figures = figures[0]
    rows = [{"sample": index, "source": source, **dict(zip(PERTURBED, row, strict=True)),
             **{key: value[i].item() for key, value in figures[index + 1].items()}}
            for index, row in enumerate(factors) for i, source in enumerate(sources)]
    frame = pd.DataFrame(rows)
    sensitivity, summary = [], {}
    for i, source in enumerate(sources):
        part = frame[frame["source"] == source]
        ranking = []
        for key in PERTURBED:
            rho = (scipy.stats.spearmanr(part[key], part["cost"]).statistic if samples > 2
                   else 0.0)
            ranking.append({"source": source, "coefficient": key,
                            "spearman_rho": float(np.nan_to_num(rho))})
        ranking.sort(key=lambda r: -abs(r["spearman_rho"]))
        sensitivity += ranking
        costs = part["cost"].to_numpy()
        # an unstable loop has no sensitivity peak to speak of: Ms over the stable samples
        ms = part.loc[part["stable"], "ms"].to_numpy()
        spread_of_ms = ({"ms_median": float(np.median(ms)),
                         "ms_p95": float(np.percentile(ms, 95)), "ms_worst": float(ms.max())}
                        if ms.size else dict.fromkeys(("ms_median", "ms_p95", "ms_worst")))
        summary[source] = {
            "gains": gains[i].tolist(),
            "nominal_cost": float(nominal_figures["cost"][i]),
            "nominal_stable": bool(nominal_figures["stable"][i]),
            "nominal_ms": float(nominal_figures["ms"][i]),
            "stable_fraction": float(part["stable"].mean()),
            **spread_of_ms,
            "cost_median": float(np.median(costs)), "cost_p95": float(np.percentile(costs, 95)),
            "cost_worst": float(costs.max()),
            "hurts_most": [r["coefficient"] for r in ranking[:5]],
            "tuned_on": _tuned_on(source, tuning),
        }
    return RobustnessReport(
        samples=frame, sensitivity=pd.DataFrame(sensitivity),
        summary={"run": str(run_dir), "samples": samples, "spread": spread, "seed": seed,
                 "cost_name": settings.cost, "dt": settings.scenario.dt,
                 "filter_bandwidth": settings.filter_bandwidth, "sources": summary,
                 # a robust run's own vehicles came from its perturbation seed: these are
                 # fresh unless drawn from the same seed
                 "tuning_perturbation_seed": tuning.get("perturbation_seed") if tuning else None,
                 "fresh": not tuning or seed != tuning.get("perturbation_seed")})


def perturbed_models(nominal, settings, placement, factors: np.ndarray,
                     nominal_loop=None, on_model=None) -> list:
    """The sampled loop plants (:class:`auvtune.loop.discrete.DiscreteLoop`) of the nominal
    vehicle and of one perturbed vehicle per row of ``factors`` (:data:`PERTURBED` order),
    the caudal fin keeping the nominal ``placement``; the nominal first. ``on_model(k)`` is
    called before the k-th is built (0: the nominal)."""
    models = []
    for k, row in enumerate([None, *factors]):
        if on_model is not None:
            on_model(k)
        if row is None:
            loop = (run_loop(nominal, settings, placement) if nominal_loop is None
                    else nominal_loop)
        else:
            loop = run_loop(perturbed_vehicle(nominal, row), settings, placement)
        models.append(run_model(loop, settings))  # the run's latency and actuator range
    return models


def perturbed_joint_models(nominal, settings, placement, factors: np.ndarray,
                           loops) -> list:
    """The joint velocity-roll ZOH models (:class:`auvtune.loop.mimo.DiscreteJoint`, the run's
    latency included) of one perturbed vehicle per row of ``factors``, the caudal fin
    keeping the nominal ``placement`` and the nominal's actuators (``loops``, the nominal
    joint plant's), as :func:`perturbed_models` builds a single loop's."""
    from auvtune.tuning.joint_search import joint_model

    return [joint_model(perturbed_vehicle(nominal, row), settings, placement, loops)[1]
            for row in factors]


def _tuned_on(source: str, tuning: dict | None) -> str | None:
    """What a GA's gains were tuned on: ``ga`` of a robust run on the nominal and its
    perturbed vehicles, ``ga_nominal`` (and ``ga`` of other runs) on the nominal alone."""
    if source == "ga" and tuning:
        return (f"nominal + {tuning.get('samples')} at ±{100 * float(tuning.get('spread', 0)):g} %"
                f", {tuning.get('combine')}")
    return "nominal" if source in ("ga", "ga_nominal") else None


def write_robustness(report: RobustnessReport, folder: Path, *, samples: int, spread: float,
                     force: bool = False, inputs=()) -> None:
    """Write robust.csv, sensitivity.csv, summary.json and robust.png into the new folder
    ``folder`` (atomically: all of them or none); ``inputs``: what the command read (see
    :func:`auvtune.runs.folders.refuse_inputs`)."""
    from auvtune.plots import robustness_png
    from auvtune.runs.folders import run_folder, write_csv, write_json

    with run_folder(folder, force=force, kind="robust", inputs=inputs) as staging:
        write_csv(staging / "robust.csv", report.samples)
        write_csv(staging / "sensitivity.csv", report.sensitivity)
        write_json(staging / "summary.json", report.summary)
        robustness_png(report.samples, report.sensitivity, staging / "robust.png",
                       f"{samples} vehicles, spread ±{spread:.0%}",
                       report.summary["cost_name"].upper())
