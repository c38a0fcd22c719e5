"""Joint velocity-roll tuning: both PIDs of the caudal fin at once, six genes, one GA.

The problem (:func:`joint_problem`):

* plant: :func:`auvtune.loop.mimo.build_joint_plant`, both loops closed, each command
  saturated at its single loop's range (about the cruise trim on the wave scenarios);
* scenarios: each loop's own, built exactly as its single-loop run builds them (current
  steps for velocity, wave records for roll, the same seed), every one simulated with both
  loops closed (:mod:`auvtune.sim.mimo_simulate`);
* cost: each loop's integral cost (``--cost``) of its own error combined over its own
  scenarios (the loop's ``combine``), diverged runs penalised as in a single loop; the two
  loop costs are then added (``combine = "sum"``) or the larger taken (``"max"``);
* constraints: the joint sampled loop stable (spectral radius < 1); each loop with the other
  closed within its single run's limits on Ms, Mt (roll's Ms also ``max_ms_roll`` as flown;
  :func:`auvtune.loop.mimo.loop_at_a_time`), and as flown its delay margin broken at its
  command (:func:`auvtune.loop.mimo_margins.loop_delay_margins`) and its command's RMS from
  both sensors' noise (:func:`auvtune.loop.mimo.joint_noise_rms`); ranked by the single-loop
  GA's feasibility rules (:mod:`auvtune.tuning.constraints`).
* the loops as the single runs fly them: each loop's sensor noise (the single run's own
  record on its scenarios), the run's anti-windup, discretised PID and surge drag.

Genes: the single loops' log genes (:mod:`auvtune.tuning.genes`) side by side, velocity's
three then roll's, with each loop's own bounds. :func:`tune_joint` first tunes each loop
alone (as ``auvtune velocity`` and ``auvtune roll`` with the same options and seed), then
the joint GA with the same population, generations and seed, seeded with the sequential
pair bit for bit, so that its hall of fame can only return a result at least as good.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from auvtune.errors import ConfigError
from auvtune.loop.mimo import (
    DiscreteJoint,
    JointOnGrid,
    JointPlant,
    build_joint_plant,
    discretise_joint,
    joint_noise_rms,
    joint_on_grid,
    joint_spectral_radius,
    loop_at_a_time,
    scenario_ranges,
)
from auvtune.loop.mimo_margins import loop_delay_margins
from auvtune.loop.sampled_pid import run_pid
from auvtune.model.vehicle import Vehicle
from auvtune.settings import RunSettings
from auvtune.sim.cost import combine_costs, penalised
from auvtune.sim.mimo_simulate import JointScenarios, joint_scenarios, simulate_joint
from auvtune.tuning.constraints import Constraints, violation
from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.generations import Stages
from auvtune.tuning.genes import GeneMap
from auvtune.tuning.problem import GENE_BOUNDS, TuningProblem, constraints_of, tuning_problem

__all__ = ["LOOP_COMBINE", "JointSettings", "JointProblem", "JointTuning", "joint_model",
           "joint_problem",
           "parse_joint_loops", "tune_joint"]

LOOP_COMBINE = ("sum", "max")
_SHARED = ("cost", "combine", "filter_bandwidth", "saturate", "seed", "inner", "constraints",
           "vehicle", "vehicle_overrides", "ga", "antiwindup", "tracking_time", "idealised")
# the stream of the other output's sensor noise on each loop's scenarios ("joi")
_NOISE_STREAM = 0x6A6F69


def parse_joint_loops(text: str) -> tuple[str, str]:
    """``"velocity,roll"`` (either order) -> ``("velocity", "roll")``.

    Raises
    ------
    ConfigError
        For any other pair: only velocity and roll share an actuator (the caudal fin).
    """
    names = [part.strip() for part in text.split(",")]
    expected = "expected velocity,roll (the two loops the caudal fin drives)"
    known = {"velocity", "roll", "pitch"}
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ConfigError(f"joint {text!r}: unknown loop {unknown[0]!r}; {expected}")
    if "pitch" in names:
        raise ConfigError(f"joint {text!r}: pitch is driven by the pectoral fins, not the "
                          f"caudal fin; {expected}")
    if sorted(names) != ["roll", "velocity"]:
        raise ConfigError(f"joint {text!r}: {expected}")
    return ("velocity", "roll")


@dataclass(frozen=True)
class JointSettings:
    """A joint run: each loop's own run settings and how their costs are combined.

    ``velocity`` and ``roll`` differ only in their scenarios (and bounds); the GA, seed,
    cost, filter, saturation, inner loop and constraints are shared.
    """

    velocity: RunSettings
    roll: RunSettings
    combine: str = "sum"

    def __post_init__(self) -> None:
        if self.combine not in LOOP_COMBINE:
            raise ConfigError(f"--combine {self.combine!r}: expected one of "
                              f"{', '.join(LOOP_COMBINE)}")
        if (self.velocity.loop, self.roll.loop) != ("velocity", "roll"):
            raise ConfigError("joint settings need a velocity and a roll loop")
        for name in _SHARED:
            if getattr(self.velocity, name) != getattr(self.roll, name):
                raise ConfigError(f"joint settings: {name} must be the same for both loops")
        c = self.velocity.constraints
        if c.min_gm is not None or c.min_pm is not None or c.max_recovery is not None:
            raise ConfigError("joint tuning constrains MIMO stability and each loop's Ms, Mt, "
                              "delay margin and noise RMS (the other loop closed) only")
        if "nonlinear" in (self.velocity.plant, self.roll.plant):
            raise ConfigError("joint tuning runs on the linear loop: plant = \"nonlinear\" "
                              "is for velocity, roll and pitch runs")
        for settings in (self.velocity, self.roll):
            if (settings.effort_weight, settings.scenario.sensor_noise or 0.0) != (0.0, 0.0) or \
                    (settings.derivative, settings.setpoint_weight) != ("error", 1.0):
                raise ConfigError("joint tuning uses the plain PID on the error: no effort "
                                  "weight, sensor noise, setpoint weight or derivative on the "
                                  "measurement")
        if (self.velocity.scenario.horizon, self.velocity.scenario.dt) != (
                self.roll.scenario.horizon, self.roll.scenario.dt):
            raise ConfigError("joint settings: both loops need the same --horizon and --dt")

    @property
    def seed(self) -> int:
        return self.velocity.seed

    @property
    def ga(self) -> GASettings:
        """The size of every GA of the run (each loop alone and the joint one)."""
        return GASettings(population=self.velocity.ga.population,
                          generations=self.velocity.ga.generations)

    @property
    def constraints(self) -> Constraints:
        """The constraints both loops share (whether any apply, Ms, Mt)."""
        return constraints_of(self.velocity.constraints)


@dataclass(frozen=True)
class JointProblem:
    """The joint run's plant, scenarios, genes and evaluators.

    ``evaluate(gains (P, 6), record=False) -> (JointBatchResult, loop costs (P, 2))``;
    ``fitness(gains) -> (P, 2)`` rows ``[violation, cost]``; ``metrics(gains)`` the MIMO
    spectral radius and each loop's peaks with the other closed. ``singles`` are the two
    loops' own problems (the other loop open), for the sequential tuning and the figures
    with one loop alone; ``constraints`` each loop's, as the joint GA holds them;
    ``command_ranges`` each scenario's range of both commands as the linear joint loop
    saturates them (:func:`auvtune.loop.mimo.scenario_ranges`).
    """

    settings: JointSettings
    joint: JointPlant
    model: DiscreteJoint
    grid: JointOnGrid
    scenarios: JointScenarios
    singles: tuple[TuningProblem, TuningProblem]
    gene_map: GeneMap
    evaluate: Callable
    fitness: Callable[[np.ndarray], np.ndarray]
    metrics: Callable[[np.ndarray], dict[str, np.ndarray]]
    constraints: tuple[Constraints, Constraints]
    command_ranges: np.ndarray

    def gene_fitness(self, genes: np.ndarray) -> np.ndarray:
        return self.fitness(self.gene_map.gains(genes))


def _loop_costs(settings: JointSettings, scenarios: JointScenarios, result) -> np.ndarray:
    """Each loop's cost ``(P, 2)`` over its own scenarios, diverged runs penalised."""
    horizon = scenarios.time[-1] + (scenarios.time[1] - scenarios.time[0])
    cost = settings.velocity.cost
    # once either loop diverges the shared state does too: both loops' runs count as diverged
    diverged = result.diverged.any(axis=-1)
    when = result.divergence_time.min(axis=-1)
    out = []
    for loop in range(2):
        own = scenarios.owner == loop
        value = penalised(result.costs[cost][:, own, loop], diverged[:, own], when[:, own],
                          cost, float(scenarios.error_bound[loop]), horizon)
        out.append(combine_costs(value, settings.velocity.combine))
    return np.column_stack(out)


def combine_loops(loop_costs: np.ndarray, how: str) -> np.ndarray:
    """The joint cost ``(P,)`` of per-loop costs ``(P, 2)``: their sum or the larger."""
    return loop_costs.sum(axis=-1) if how == "sum" else loop_costs.max(axis=-1)


def joint_violation(constraints: Constraints | tuple[Constraints, Constraints],
                    radius: np.ndarray, ms: np.ndarray, mt: np.ndarray,
                    delay_margin: np.ndarray | None = None,
                    noise_gain: np.ndarray | None = None) -> np.ndarray:
    """Total normalised violation ``(P,)``: each loop's Ms/Mt terms (under its own
    constraints, or the same for both) added, with its delay-margin term (``delay_margin``
    (P, 2) [s], loop-at-a-time) and noise term (``noise_gain`` (P, 2): the command's RMS from
    both sensors' noise per unit of the loop's own sensor's std) where its constraints
    limit them (NaN, fully violated, when not given), or ``UNSTABLE * radius`` when the
    joint closed loop is not stable (:func:`auvtune.tuning.constraints.violation`'s rules)."""
    free = np.full(radius.shape, np.inf)
    missing = np.full(ms.shape, np.nan)
    delay_margin = missing if delay_margin is None else delay_margin
    noise_gain = missing if noise_gain is None else noise_gain
    each = constraints if isinstance(constraints, tuple) else (constraints, constraints)
    per_loop = [violation(each[i], {"spectral_radius": radius, "stable": radius < 1.0,
                                    "ms": ms[:, i], "mt": mt[:, i],
                                    "gain_margin_db": free, "phase_margin_deg": free,
                                    "delay_margin_s": delay_margin[:, i],
                                    "noise_gain": noise_gain[:, i]})
                for i in range(2)]
    return np.where(radius < 1.0, per_loop[0] + per_loop[1], per_loop[0])


def noise_stream(seed: int) -> np.random.Generator:
    """The generator of the other output's sensor noise on each loop's scenarios
    (:func:`auvtune.sim.mimo_simulate.joint_scenarios`): the run's seed, its own stream."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), _NOISE_STREAM]))


def with_latency(model: DiscreteJoint, samples: int) -> DiscreteJoint:
    """``model`` with both commands delayed by ``samples`` samples: a delay line of states
    ``[x, w_1, ..., w_n]`` (two each), ``w_1+ = u``, ``w_i+ = w_(i-1)``, ``x+ = ad x +
    bu w_n + bd d``, i.e. ``P(z) z^-n`` (as :func:`auvtune.loop.discrete.discretise`)."""
    if samples == 0:
        return model
    n = model.ad.shape[0]
    size = n + 2 * samples
    ad = np.zeros((size, size))
    ad[:n, :n] = model.ad
    ad[:n, size - 2:] = model.bu
    for i in range(1, samples):
        ad[n + 2 * i:n + 2 * i + 2, n + 2 * (i - 1):n + 2 * i] = np.eye(2)
    bu = np.zeros((size, 2))
    bu[n:n + 2] = np.eye(2)
    bd = np.vstack([model.bd, np.zeros((2 * samples, 2))])
    c = np.hstack([model.c, np.zeros((2, 2 * samples))])
    return replace(model, ad=ad, bu=bu, bd=np.ascontiguousarray(bd), c=np.ascontiguousarray(c))


def joint_model(vehicle: Vehicle, settings: RunSettings, placement=None, loops=None
                ) -> tuple[JointPlant, DiscreteJoint]:
    """The joint plant of ``vehicle`` (:func:`~auvtune.loop.mimo.build_joint_plant`'s options)
    and its ZOH model at the run's dt, the run's latency included."""
    joint = build_joint_plant(vehicle, settings.inner_loop, placement=placement, loops=loops)
    return joint, with_latency(discretise_joint(joint, settings.scenario.dt), settings.latency)


def joint_problem(vehicle: Vehicle, settings: JointSettings) -> JointProblem:
    """Build the joint plant, its ZOH model, both loops' scenarios, genes and evaluators."""
    # each loop's own problem, exactly as its single run (the joint kernel steps it alike)
    singles = tuple(tuning_problem(vehicle, s) for s in (settings.velocity, settings.roll))
    joint, model = joint_model(vehicle, settings.velocity)
    grid = joint_on_grid(model)
    scenarios = joint_scenarios(singles[0].scenarios, singles[1].scenarios,
                                noise_stream(settings.seed))
    bounds = scenario_ranges(model, [s.model.bounds for s in singles], scenarios.owner,
                             None if singles[0].loop.lower is None  # idealised: +-limit
                             else vehicle.environment.cruise_speed)
    base = settings.velocity
    gene_map = GeneMap(np.vstack([s.gene_map.bounds for s in singles]))

    pid = run_pid(base, model.dt)  # both loops' derivative filters, discretised as the run's

    def evaluate(gains: np.ndarray, record: bool = False):
        result = simulate_joint(model, gains, scenarios, filter_bandwidth=pid,
                                saturate=base.saturate, record=record, bounds=bounds,
                                antiwindup=base.antiwindup, tracking_time=base.tracking_time,
                                surge_drag=singles[0].model.surge_drag)  # the single run's
        return result, _loop_costs(settings, scenarios, result)

    def metrics(gains: np.ndarray) -> dict[str, np.ndarray]:
        gains = np.atleast_2d(gains)
        peaks = loop_at_a_time(grid, gains, pid)
        return {"spectral_radius": joint_spectral_radius(model, gains, pid), **peaks}

    # each loop's single-run constraints (delay margin, noise RMS as flown), not the verdict's
    # Mt/PM levels: the screening has no loop-at-a-time PM, the joint verdict judges both
    constraints = tuple(constraints_of(s.constraints, p.model, p.scenarios.noise_std,
                                       None if s.idealised else s.loop)
                        for s, p in zip((settings.velocity, settings.roll), singles, strict=True))
    sigma = np.asarray(scenarios.noise_std, dtype=float)

    def deployability(gains: np.ndarray, stable: np.ndarray) -> dict[str, np.ndarray]:
        """The loop-at-a-time delay margins and the noise gains of the stable candidates,
        where the constraints limit them (NaN elsewhere)."""
        found = {}
        if any(c.enabled and c.min_delay_margin_s is not None for c in constraints):
            found["delay_margin"] = loop_delay_margins(grid, gains, pid, rows=stable)
        if any(c.needs_noise for c in constraints):
            found["noise_gain"] = np.full((len(gains), 2), np.nan)
            with np.errstate(divide="ignore", invalid="ignore"):  # a loop without noise
                found["noise_gain"][stable] = joint_noise_rms(model, gains[stable], pid,
                                                              sigma) / sigma
        return found

    def fitness(gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(gains)
        if not settings.constraints.enabled:
            return np.column_stack([np.zeros(len(gains)),
                                    combine_loops(evaluate(gains)[1], settings.combine)])
        found = metrics(gains)
        stable = found["spectral_radius"] < 1.0
        excess = joint_violation(constraints, found["spectral_radius"], found["ms"],
                                 found["mt"], **deployability(gains, stable))
        cost = np.full(excess.size, np.inf)  # infeasible candidates are ranked by violation
        feasible = excess == 0.0
        if feasible.any():
            cost[feasible] = combine_loops(evaluate(gains[feasible])[1], settings.combine)
        return np.column_stack([excess, cost])

    return JointProblem(settings=settings, joint=joint, model=model, grid=grid,
                        scenarios=scenarios, singles=singles, gene_map=gene_map,
                        evaluate=evaluate, fitness=fitness, metrics=metrics,
                        constraints=constraints, command_ranges=bounds)


@dataclass
class JointTuning:
    """The GA runs of a joint tuning: each loop alone, then both together.

    ``gains`` maps a source (``joint``, ``sequential``, ``baseline``, ``paper``) to its six
    gains; ``logs`` each GA's log by stage (``velocity``, ``roll``, ``joint``); ``seconds``
    each stage's wall time.
    """

    problem: JointProblem
    gains: dict[str, np.ndarray]
    logs: dict[str, list[dict]]
    evaluations: dict[str, int]
    seconds: dict[str, float]
    notes: list[str] = field(default_factory=list)
    verdict: Any = None  # the verdict on the gains, set by the caller (auvtune.analysis.verdict)


STAGES = ("velocity", "roll", "joint")


def tune_joint(vehicle: Vehicle, settings: JointSettings,
               on_stage: Callable[[str], None] | None = None,
               on_generation: Callable[[dict], None] | None = None,
               checkpoint: Callable[[dict], None] | None = None,
               resume: dict | None = None) -> JointTuning:
    """Tune each loop alone, then both at once seeded with the sequential pair.

    ``on_stage`` is called with each stage's name as it starts, ``on_generation`` with each
    GA generation's log record (of every stage). ``checkpoint`` is called after every
    generation of every stage with the run's state, ``resume`` such a state continues the
    run to exactly the uninterrupted run's result
    (:class:`auvtune.tuning.generations.Stages`).
    """
    problem = joint_problem(vehicle, settings)
    velocity, roll = problem.singles
    stages = Stages(checkpoint, resume, on_stage)
    baseline = np.concatenate([s.baseline.as_array() for s in problem.singles])

    def single_stage(name, single, loop_settings):
        def run(saving, state):
            seeds, seed_notes = single.seeds()
            ga = run_ga(single.gene_fitness, GENE_BOUNDS, settings.ga, loop_settings.seed,
                        initial=seeds, on_generation=on_generation, checkpoint=saving,
                        resume=state, violation=single.gene_violation)  # the single run's GA
            return ga, [f"{name} alone: {note}" for note in seed_notes]
        return stages.run(name, run)

    singles = [single_stage(name, single, loop_settings) for name, single, loop_settings in
               (("velocity", velocity, settings.velocity), ("roll", roll, settings.roll))]
    sequential = np.concatenate([np.array(result["best"]) for result in singles])

    def joint_run(saving, state):
        ga = run_ga(problem.gene_fitness, np.array([[0.0, 1.0]] * 6), settings.ga,
                    settings.seed, initial=[sequential, problem.gene_map.genes(baseline)],
                    on_generation=on_generation, checkpoint=saving, resume=state)
        notes = [] if ga.best_violation <= 0 else [
            f"no jointly feasible gains found: the joint GA's best violates the constraints "
            f"by {ga.best_violation:.3g}"]
        return ga, notes

    joint = stages.run("joint", joint_run)
    done = stages.done
    logs = {name: done[name]["log"] for name in STAGES}
    evaluations = {name: done[name]["evaluations"] for name in STAGES}
    seconds = {name: done[name]["seconds"] for name in STAGES}
    notes = [note for name in STAGES for note in done[name]["notes"]]
    gains = {"joint": problem.gene_map.gains(np.array(joint["best"])),
             "sequential": problem.gene_map.gains(sequential), "baseline": baseline}
    papers = [s.paper for s in problem.singles]
    if all(p is not None for p in papers):
        gains["paper"] = np.concatenate([p.as_array() for p in papers])
    return JointTuning(problem=problem, gains=gains, logs=logs, evaluations=evaluations,
                       seconds=seconds, notes=notes)
