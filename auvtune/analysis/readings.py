"""The paper's velocity gains (Eqs. 60 and 61) under each reading of the caudal inner loop.

Eq. 60 is tuned without disturbance, Eq. 61 against ocean-current steps of 0.1-4 m/s at
150 s (paper Sec. 7.2: "steady state after 70 s"). Which inner loop the paper had is not
stated: Sec. 4.2.1 designs a pole placement, Sec. 6.1 has the PID drive the applied force.
:func:`paper_velocity_runs` evaluates both gain sets under every reading of
:data:`auvtune.model.INNER_LOOPS`, so the two can be compared side by side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvtune.loop.plants import closed_loop_poles
from auvtune.model import INNER_LOOPS
from auvtune.model.vehicle import Vehicle
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.settings.base import PAPER_CURRENT
from auvtune.settings.fields import parse_current
from auvtune.sim.metrics import recovery_time
from auvtune.tuning.tune import RunResult, tune

__all__ = ["PAPER_CURRENTS", "ReadingResult", "paper_outputs", "paper_velocity_runs"]

PAPER_CURRENTS = PAPER_CURRENT  # m/s, paper Sec. 7.2


@dataclass(frozen=True)
class ReadingResult:
    """Eq. 60 and Eq. 61 evaluated under one inner-loop reading.

    Attributes
    ----------
    inner : str
    eq60, eq61 : RunResult
        ``simulate`` runs (source ``paper`` holds the paper's gains).
    eq60_settling_s : float
        2 % settling time of the cruise-speed step with Eq. 60 [s] (NaN: never settles).
    eq61_recovery_s : list of float
        Per current level, time after the step until u stays within 2 % of the cruise speed
        [s] (NaN: not recovered by the end of the record).
    eq60_stable, eq61_stable : bool
        Linear closed loop (no saturation) asymptotically stable.
    """

    inner: str
    eq60: RunResult
    eq61: RunResult
    eq60_settling_s: float
    eq61_recovery_s: list[float]
    eq60_stable: bool
    eq61_stable: bool


def _closed_loop_stable(run: RunResult) -> bool:
    poles = closed_loop_poles(run.loop, run.gain_sets["paper"], run.settings.filter_bandwidth)
    return bool(np.all(poles.real < 0))


def paper_velocity_runs(
    vehicle: Vehicle, inners: tuple[str, ...] = INNER_LOOPS, *, levels: int = 5,
    horizon: float = ScenarioSettings.model_fields["horizon"].default,
    dt: float = ScenarioSettings.model_fields["dt"].default, idealised: bool = True,
) -> dict[str, ReadingResult]:
    """Evaluate Eqs. 60 and 61 on the velocity loop under each reading in ``inners``, on
    the paper's idealised loop (``--idealised``: no latency, no sensor noise, symmetric
    limits, clamping) unless ``idealised`` is false."""
    currents = parse_current(PAPER_CURRENTS, levels)
    out = {}
    for inner in inners:
        eq60 = tune(vehicle, RunSettings(loop="velocity", inner=inner, idealised=idealised,
                                         scenario=ScenarioSettings(horizon=horizon, dt=dt)),
                    optimise=False)
        eq61 = tune(vehicle, RunSettings(loop="velocity", inner=inner, idealised=idealised,
                                         scenario=ScenarioSettings(horizon=horizon, dt=dt,
                                                                   current=currents)),
                    optimise=False)
        cruise = vehicle.environment.cruise_speed
        recovery = [recovery_time(eq61.scenarios.time, output, cruise,
                                  eq61.settings.scenario.current_time)
                    for output in paper_outputs(eq61)]
        out[inner] = ReadingResult(
            inner=inner, eq60=eq60, eq61=eq61,
            eq60_settling_s=float(eq60.gains.set_index("source").loc["paper",
                                                                     "settling_time_s"]),
            eq61_recovery_s=recovery,
            eq60_stable=_closed_loop_stable(eq60), eq61_stable=_closed_loop_stable(eq61))
    return out


def paper_outputs(run: RunResult) -> list[np.ndarray]:
    """The output of the paper's gains in each scenario of a run, in scenario order."""
    frame = run.response[run.response["source"] == "paper"]
    return [group["output"].to_numpy() for _, group in frame.groupby("scenario", sort=False)]
