"""Multi-objective tuning of one loop: the Pareto front (:mod:`auvtune.tuning.nsga`), its
table and the point chosen from it, which becomes the run's ``ga`` gains.

The chosen point (``--pick``), among the feasible non-dominated candidates:

- ``knee`` (default): normalise each objective over the front to [0, 1]
  (``(f - min) / (max - min)``), take the front's extreme points (the one best in each
  objective; ties go to the smaller sum of the others) and the hyperplane through them
  (for two objectives: the line through the two ends of the front, ``f_1 + f_2 = 1``);
  the knee is the point farthest from that hyperplane on the side of the ideal point,
  the one whose improvement in one objective costs most in the others. On a front that
  bulges away from the ideal point (concave) no point lies on that side and the knee is
  an extreme. If the extremes span no hyperplane, the plane ``sum f_i = 1`` is used.
  Ties go to the first row of the table.
- ``"ms<=1.6"``, ``"ms<=1.6,effort<=50"``: the points meeting every bound (``<=``,
  ``<``, ``>=``, ``>`` on objectives of the run), then the best first objective. If no
  point meets them, the knee is chosen and the run's notes say so.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from auvtune.errors import ConfigError
from auvtune.loop.pid import PIDGains
from auvtune.settings.objectives import parse_pick as settings_pick
from auvtune.tuning.ga import GASettings
from auvtune.tuning.nsga import ALGORITHMS, front_ranks, run_nsga
from auvtune.tuning.objectives import make_objectives

__all__ = ["FRONT_EXTRA_COLUMNS", "FrontOutcome", "Pick", "choose", "front_columns",
           "front_summary", "knee_index", "parse_pick", "tune_front"]

FRONT_EXTRA_COLUMNS = ["feasible", "violation", "rank", "crowding_distance", "chosen"]
_COMPARE: dict[str, Callable[[np.ndarray, float], np.ndarray]] = {
    "<=": np.less_equal, "<": np.less, ">=": np.greater_equal, ">": np.greater}


def front_columns(objectives: tuple[str, ...]) -> list[str]:
    """Columns of ``pareto.csv``."""
    return ["kp", "ki", "kd", *objectives, *FRONT_EXTRA_COLUMNS]


@dataclass(frozen=True)
class Pick:
    """How the run's gains are chosen from the front: the knee, or bounds on objectives
    ``(name, operator, value)`` then the best first objective."""

    bounds: tuple[tuple[str, str, float], ...] = ()

    @property
    def text(self) -> str:
        return ",".join(f"{n}{op}{v:g}" for n, op, v in self.bounds) or "knee"


def front_summary(pareto: pd.DataFrame, settings) -> str:
    """One line on a run's Pareto front: its objectives, its feasible non-dominated gain
    sets and how the ``ga`` gains were chosen from it."""
    front = pareto[(pareto["rank"] == 1) & pareto["feasible"]]
    names, pick = settings.objectives, settings.pick
    chosen = "the front's knee" if pick.strip() == "knee" else f"the best {names[0]} with {pick}"
    return (f"Pareto front ({', '.join(names)}): {len(front)} feasible non-dominated gain sets "
            f"in pareto.csv; ga: {chosen}")


def parse_pick(text: str, objectives: tuple[str, ...]) -> Pick:
    """``"knee"`` or ``"ms<=1.6,effort<=50"`` (bounds on names among ``objectives``)."""
    try:
        return Pick(settings_pick(text, objectives))
    except ValueError as exc:
        raise ConfigError(f"--pick {exc}") from None


def knee_index(values: np.ndarray) -> int:
    """Row of ``values`` (N, M) (a front, every objective minimised) that is the knee
    defined in the module docstring."""
    values = np.asarray(values, dtype=float)
    low, high = values.min(axis=0), values.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    normal = (values - low) / span
    others = normal.sum(axis=1)
    extremes = np.array([normal[np.lexsort((others, normal[:, j]))[0]]
                         for j in range(values.shape[1])])
    try:
        plane = np.linalg.solve(extremes, np.ones(values.shape[1]))
    except np.linalg.LinAlgError:
        plane = np.ones(values.shape[1])
    if not np.all(np.isfinite(plane)):
        plane = np.ones(values.shape[1])
    distance = (1.0 - normal @ plane) / np.linalg.norm(plane)
    return int(np.argmax(distance))


def choose(values: np.ndarray, objectives: tuple[str, ...], pick: Pick
           ) -> tuple[int, str | None]:
    """Row of the front ``values`` (N, M) chosen by ``pick``, and a note when its bounds
    excluded every row (the knee is chosen then)."""
    if not pick.bounds:
        return knee_index(values), None
    keep = np.ones(len(values), dtype=bool)
    for name, operator, value in pick.bounds:
        keep &= _COMPARE[operator](values[:, objectives.index(name)], value)
    if not keep.any():
        return knee_index(values), (f"no point of the front meets --pick {pick.text}: "
                                    "the knee was chosen")
    rows = np.flatnonzero(keep)
    return int(rows[np.argmin(values[rows, 0])]), None


@dataclass
class FrontOutcome:
    """What multi-objective tuning gives the run: the chosen gains, the GA log, the
    number of evaluations, ``pareto.csv``'s table and the objectives of the gains marked
    on the front (``{"chosen": ..., "baseline": ..., "paper": ...}``)."""

    chosen: PIDGains
    log: list[dict]
    evaluations: int
    table: pd.DataFrame
    marks: dict[str, dict[str, float]]
    notes: list[str] = field(default_factory=list)
    violation: float = 0.0


def tune_front(problem, settings, seeds: list[np.ndarray], constraints, *,
               on_generation=None, checkpoint=None, resume=None) -> FrontOutcome:
    """Run NSGA-II/III on ``problem`` (:class:`auvtune.tuning.problem.TuningProblem`) for
    ``settings.objectives`` under ``constraints`` (:class:`auvtune.tuning.constraints.Constraints`)
    and choose a point by ``settings.pick``.

    The table holds the distinct individuals of the final population, ranked again
    among themselves (rank 1: non-dominated), sorted by rank and then by the objectives.
    """
    names = tuple(settings.objectives)
    pick = parse_pick(settings.pick, names)
    objectives = make_objectives(problem.model, settings, problem.evaluate, problem.scenarios,
                                 constraints)
    gene_map = problem.gene_map
    genes = np.array([[0.0, 1.0]] * 3)
    result = run_nsga(lambda g: objectives(gene_map.gains(g)), genes, len(names),
                      GASettings(population=settings.ga.population,
                                 generations=settings.ga.generations),
                      settings.seed, initial=seeds, on_generation=on_generation,
                      checkpoint=checkpoint, resume=resume)
    _, first = np.unique(result.genes, axis=0, return_index=True)
    unique = np.sort(first)  # population order, duplicates dropped
    values = result.values[unique]
    rank, crowding = front_ranks(values)
    gains = gene_map.gains(result.genes[unique])
    order = np.lexsort((*values[:, :0:-1].T, values[:, 0], rank))
    gains, values, rank, crowding = gains[order], values[order], rank[order], crowding[order]
    front = np.flatnonzero(rank == 1)
    notes: list[str] = []
    if values[front[0], 0] > 0:  # no feasible candidate: the least violating one
        index = int(front[0])
        notes.append(f"no feasible gains found: the {ALGORITHMS[len(names)]} front's best "
                     f"violates the constraints by {values[index, 0]:.3g}")
    else:
        position, note = choose(values[front, 1:], names, pick)
        index = int(front[position])
        notes += [note] if note else []
    table = pd.DataFrame(gains, columns=["kp", "ki", "kd"])
    for j, name in enumerate(names):
        table[name] = values[:, 1 + j]
    table["feasible"] = values[:, 0] == 0.0
    table["violation"] = values[:, 0]
    table["rank"] = rank
    table["crowding_distance"] = crowding
    table["chosen"] = np.arange(len(table)) == index
    marked = {"chosen": gains[index], "baseline": problem.baseline.as_array()}
    if problem.paper is not None:
        marked["paper"] = problem.paper.as_array()
    scores = objectives(np.array(list(marked.values())), every=True)
    marks = {source: {"feasible": bool(row[0] == 0.0),
                      **{name: float(value) for name, value in zip(names, row[1:],
                                                                   strict=True)}}
             for source, row in zip(marked, scores, strict=True)}
    return FrontOutcome(chosen=PIDGains(*gains[index]), log=result.log,
                        evaluations=result.evaluations, table=table[front_columns(names)],
                        marks=marks, notes=notes, violation=float(values[index, 0]))
