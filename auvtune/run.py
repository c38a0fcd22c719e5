"""A tuning run end to end: loop, scenarios, baseline, GA, evaluation of every gain set, and
the tables written to the run folder. Pure: returns data, prints nothing."""

from __future__ import annotations

import math
import platform
import time as clock
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import scipy.signal

from auvtune.baseline import imc_baseline
from auvtune.cost import COMBINE, COSTS, combine_costs, penalised
from auvtune.errors import ConfigError
from auvtune.loops import LoopPlant, build_loop
from auvtune.metrics import step_metrics
from auvtune.pid import PIDGains
from auvtune.results import write_csv, write_json
from auvtune.sampled import sampled_margins
from auvtune.scenario import ScenarioSpec, build_scenarios
from auvtune.simulate import DiscreteLoop, Scenarios, discretise, simulate_batch
from auvtune.tuning import GASettings, run_ga
from auvtune.vehicle import Vehicle

__all__ = ["RunSettings", "RunResult", "GAINS_COLUMNS", "RESPONSE_COLUMNS", "GA_LOG_COLUMNS",
           "default_bounds", "make_evaluator", "parse_bounds", "tune", "write_run",
           "MARGIN_COLUMNS"]

# the sampled loop's figures (fields of auvtune.sampled.SampledMargins)
MARGIN_COLUMNS = ["closed_loop_stable", "spectral_radius", "ms", "mt", "gain_margin_db",
                  "phase_margin_deg", "delay_margin_s", "crossover_rad_s"]
GAINS_COLUMNS = [
    "loop", "source", "kp", "ki", "kd", "cost", "cost_name", "itae", "iae", "ise", "itse",
    "control_tv", "overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error",
    "peak_control", "saturation_time_s", *MARGIN_COLUMNS, "diverged",
    "seed",
]
RESPONSE_COLUMNS = ["time_s", "source", "scenario", "reference", "output", "control",
                    "disturbance"]
GA_LOG_COLUMNS = ["generation", "evaluations", "best", "mean", "std", "worst"]


@dataclass(frozen=True)
class RunSettings:
    """Everything a tuning run depends on, besides the vehicle."""

    loop: str
    scenario: ScenarioSpec = field(default_factory=ScenarioSpec)
    ga: GASettings = field(default_factory=GASettings)
    cost: str = "itae"
    combine: str = "mean"
    filter_bandwidth: float = 20.0
    saturate: bool = True
    seed: int = 0
    bounds: tuple[tuple[float, float], ...] | None = None
    effort_weight: float = 0.0

    def __post_init__(self) -> None:
        if self.cost not in COSTS:
            raise ConfigError(f"--cost {self.cost!r}: expected one of {', '.join(COSTS)}")
        if self.combine not in COMBINE:
            raise ConfigError(f"--combine {self.combine!r}: expected one of {', '.join(COMBINE)}")
        if not (math.isfinite(self.effort_weight) and self.effort_weight >= 0):
            raise ConfigError(f"--effort-weight must be >= 0, got {self.effort_weight:g}")
        if not (math.isfinite(self.filter_bandwidth) and self.filter_bandwidth > 0):
            raise ConfigError(f"--filter must be > 0 rad/s, got {self.filter_bandwidth:g}")


@dataclass
class RunResult:
    """What a run produced."""

    settings: RunSettings
    loop: LoopPlant
    scenarios: Scenarios
    gain_sets: dict[str, PIDGains]
    gains: pd.DataFrame
    response: pd.DataFrame
    ga_log: pd.DataFrame
    bounds: np.ndarray
    elapsed_s: float
    evaluations: int


def parse_bounds(text: str) -> tuple[tuple[float, float], ...]:
    """``"0:100,0:20,0:50"`` -> ((0, 100), (0, 20), (0, 50)) for kp, ki, kd."""
    expected = "expected LOW:HIGH for kp,ki,kd such as 0:100,0:20,0:50"
    try:
        pairs = [tuple(float(v) for v in part.split(":")) for part in text.split(",")]
    except ValueError:
        raise ConfigError(f"--bounds {text!r}: {expected}") from None
    if len(pairs) != 3 or any(len(p) != 2 for p in pairs):
        raise ConfigError(f"--bounds {text!r}: {expected}")
    for low, high in pairs:
        if not (math.isfinite(low) and math.isfinite(high) and 0 <= low < high):
            raise ConfigError(f"--bounds {text!r}: need 0 <= LOW < HIGH, finite")
    return tuple(pairs)  # type: ignore[return-value]


def default_bounds(baseline: PIDGains, paper: PIDGains | None) -> np.ndarray:
    """[0, 4 x the larger of the baseline's and the paper's gain] for each gain."""
    reference = baseline.as_array()
    if paper is not None:
        reference = np.maximum(reference, paper.as_array())
    return np.column_stack([np.zeros(3), 4.0 * np.maximum(reference, 1e-3)])


def make_evaluator(model: DiscreteLoop, scenarios: Scenarios, settings: RunSettings):
    """``evaluate(gains, record=False) -> (BatchResult, costs by name)``.

    Each integral cost ``J`` becomes ``J + effort_weight * TV(u)`` (the actuator command's
    total variation, a penalty on chatter), then diverged runs get the finite penalty of
    :func:`auvtune.cost.penalised`. With saturation, ``TV <= 2 limit steps``, which is
    added to the penalty's bound so that it stays worse than every bounded run.
    """
    horizon = scenarios.time[-1] + model.dt
    weight = settings.effort_weight
    tv_bound = 2 * model.limit * scenarios.time.size if settings.saturate else 0.0

    def evaluate(gains: np.ndarray, record: bool = False):
        result = simulate_batch(model, gains, scenarios, filter_bandwidth=settings.filter_bandwidth,
                                saturate=settings.saturate, record=record)
        tv = result.costs["control_tv"]
        costs = {name: penalised(result.costs[name] + weight * tv, result.diverged,
                                 result.divergence_time, name, scenarios.error_bound, horizon,
                                 extra_bound=weight * tv_bound)
                 for name in COSTS}
        costs["control_tv"] = tv
        return result, costs

    return evaluate


def tune(
    vehicle: Vehicle,
    settings: RunSettings,
    *,
    user_gains: list[PIDGains] = (),
    optimise: bool = True,
    on_generation: Callable[[dict], None] | None = None,
    checkpoint: Callable[[dict], None] | None = None,
    resume: dict | None = None,
) -> RunResult:
    """Tune (or only evaluate) one loop.

    Parameters
    ----------
    vehicle : Vehicle
    settings : RunSettings
    user_gains : list of PIDGains
        Gain sets to evaluate beside the GA's and the baseline (source ``user``).
    optimise : bool
        Run the GA; without it only the baseline, the paper's and the user's gains are
        evaluated (``auvtune simulate``).
    on_generation : callable, optional
        Progress callback with each generation's log record.
    checkpoint, resume :
        Passed to :func:`auvtune.tuning.run_ga`: the GA's state after every generation, and
        a state to continue from.
    """
    started = clock.perf_counter()
    loop = build_loop(vehicle, settings.loop)
    rng = np.random.default_rng(settings.seed)
    scenarios = build_scenarios(loop, settings.scenario, vehicle.environment.cruise_speed, rng)
    model = discretise(loop, settings.scenario.dt)
    evaluate = make_evaluator(model, scenarios, settings)
    disturbed = bool(settings.scenario.currents) or settings.scenario.wave is not None
    baseline = imc_baseline(loop)
    paper = loop.paper_gains(disturbed)
    bounds = (np.array(settings.bounds, dtype=float) if settings.bounds is not None
              else default_bounds(baseline, paper))

    gain_sets: dict[str, PIDGains] = {}
    log: list[dict] = []
    evaluations = 0
    if optimise:
        def fitness(candidates: np.ndarray) -> np.ndarray:
            return combine_costs(evaluate(candidates)[1][settings.cost], settings.combine)

        ga = run_ga(fitness, bounds, settings.ga, settings.seed, initial=[baseline.as_array()],
                    on_generation=on_generation, checkpoint=checkpoint, resume=resume)
        gain_sets["ga"] = PIDGains(*ga.best)
        log, evaluations = ga.log, ga.evaluations
    gain_sets["baseline"] = baseline
    if paper is not None:
        gain_sets["paper"] = paper
    for index, gains in enumerate(user_gains):
        gain_sets["user" if len(user_gains) == 1 else f"user{index + 1}"] = gains

    sources = list(gain_sets)
    matrix = np.array([gain_sets[s].as_array() for s in sources])
    result, costs = evaluate(matrix, record=True)
    reference = float(scenarios.reference[0, 0])
    window = settings.scenario.current_time if settings.scenario.currents else None
    rows = []
    for i, source in enumerate(sources):
        gains = gain_sets[source]
        per_scenario = [step_metrics(scenarios.time, result.outputs[i, s], result.controls[i, s],
                                     reference, loop.limit, window)
                        for s in range(len(scenarios.names))]
        worst = {key: _worst(key, [m[key] for m in per_scenario]) for key in per_scenario[0]}
        margins = asdict(sampled_margins(model, gains, settings.filter_bandwidth))
        row = {"loop": loop.name, "source": source, "kp": gains.kp, "ki": gains.ki,
               "kd": gains.kd, "cost_name": settings.cost,
               "cost": float(combine_costs(costs[settings.cost][i:i + 1], settings.combine)[0]),
               **{name: float(result.costs[name][i].mean()) for name in (*COSTS, "control_tv")},
               **worst,
               **{name: margins[name] for name in MARGIN_COLUMNS},
               "diverged": bool(result.diverged[i].any()), "seed": settings.seed}
        rows.append(row)
    gains_frame = pd.DataFrame(rows, columns=GAINS_COLUMNS)
    response = _response_frame(loop, scenarios, sources, result, model)
    ga_log = pd.DataFrame(log, columns=GA_LOG_COLUMNS)
    return RunResult(settings=settings, loop=loop, scenarios=scenarios, gain_sets=gain_sets,
                     gains=gains_frame, response=response, ga_log=ga_log, bounds=bounds,
                     elapsed_s=clock.perf_counter() - started, evaluations=evaluations)


def _worst(key: str, values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    if not finite:
        return float("nan")
    if key == "steady_state_error":
        return max(finite, key=abs)
    return max(finite)


def _open_loop(loop: LoopPlant, model: DiscreteLoop, scenarios: Scenarios):
    """Command held at the value that gives the reference in steady state (clipped)."""
    dc = float(ct.dcgain(loop.plant[0, 0]))
    command = float(np.clip(scenarios.reference[0, 0] / dc, -loop.limit, loop.limit))
    system = (model.ad, np.column_stack([model.bu, model.bd]), model.c[None, :],
              np.zeros((1, 2)), model.dt)
    outputs = np.empty(scenarios.reference.shape)
    for s, disturbance in enumerate(scenarios.disturbance):
        inputs = np.column_stack([np.full(disturbance.size, command), disturbance])
        outputs[s] = scipy.signal.dlsim(system, inputs)[1][:, 0]
    return outputs, np.full(scenarios.reference.shape, command)


def _response_frame(loop, scenarios, sources, result, model) -> pd.DataFrame:
    frames = []
    open_y, open_u = _open_loop(loop, model, scenarios)
    traces = [(s, result.outputs[i], result.controls[i]) for i, s in enumerate(sources)]
    traces.append(("open_loop", open_y, open_u))
    for source, outputs, controls in traces:
        for s, name in enumerate(scenarios.names):
            frames.append(pd.DataFrame({
                "time_s": scenarios.time, "source": source, "scenario": name,
                "reference": scenarios.reference[s], "output": outputs[s],
                "control": controls[s], "disturbance": scenarios.disturbance[s]}))
    return pd.concat(frames, ignore_index=True)[RESPONSE_COLUMNS]


def _versions() -> dict[str, str]:
    names = ["auvtune", "numpy", "scipy", "control", "deap", "pandas", "typer", "rich",
             "matplotlib", "pydantic"]
    versions = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_run(result: RunResult, folder: Path, *, command_line: list[str], vehicle_path: str,
              options: dict | None = None, plots: bool = True) -> Path:
    """Write gains.csv, response.csv, ga_log.csv, plots, then run.json, each atomically.

    ``run.json`` comes last: a folder that has it holds a complete run.
    """
    settings = result.settings
    folder.mkdir(parents=True, exist_ok=True)
    write_csv(folder / "gains.csv", result.gains)
    write_csv(folder / "response.csv", result.response)
    write_csv(folder / "ga_log.csv", result.ga_log)
    if plots:
        from auvtune.plots import convergence_png, response_png

        unit = result.loop.units[result.loop.output]
        response_png(result.response, folder / "response.png",
                     f"{result.loop.name} loop: {result.loop.output} response",
                     f"{result.loop.output} [{unit}]")
        if not result.ga_log.empty:
            convergence_png(result.ga_log, folder / "convergence.png",
                            f"GA convergence ({result.loop.name})", settings.cost.upper())
    resolved = asdict(settings)
    resolved["bounds"] = result.bounds.tolist()
    resolved["scenario"]["names"] = result.scenarios.names
    write_json(folder / "run.json", {
        "settings": resolved, "options": options, "seed": settings.seed,
        "vehicle": vehicle_path, "versions": _versions(), "elapsed_s": result.elapsed_s,
        "evaluations": result.evaluations, "command_line": command_line,
        "units": result.loop.units,
    })
    return folder
