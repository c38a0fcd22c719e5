"""A plain reference evaluator: each candidate's closed loop built with python-control.

It builds the same sampled loop as :func:`auvtune.sim.simulate.simulate_batch` (ZOH plant,
sampled PID, no saturation) one candidate at a time, from the loop's continuous plant
with python-control alone (``c2d``, ``interconnect``, ``forced_response``), so that it
shares none of the batched evaluator's reduction, discretisation or stepping. Slow by
design; tests and ``bench/`` compare the batched evaluator against it.
"""

from __future__ import annotations

import control as ct
import numpy as np

from auvtune.loop.pid import PIDGains, discrete_pid_2dof
from auvtune.loop.plants import LoopPlant
from auvtune.sim.cost import integral_costs
from auvtune.sim.simulate import Scenarios

__all__ = ["reference_costs"]


def reference_costs(
    loop: LoopPlant, dt: float, gains: np.ndarray, scenarios: Scenarios, *,
    filter_bandwidth: float, setpoint_weight: float = 1.0, derivative: str = "error",
) -> dict[str, np.ndarray]:
    """Costs ``(P, S)`` of the linear (unsaturated) loops, candidate by candidate.

    The PID is :func:`auvtune.loop.pid.discrete_pid_2dof` (the error form by default).
    """
    gains = np.atleast_2d(gains)
    plant = ct.c2d(ct.ss(loop.plant.A, loop.plant.B, loop.plant.C, loop.plant.D), dt, "zoh")
    plant = ct.ss(plant.A, plant.B, plant.C, plant.D, dt, inputs=["u", "d"], outputs=["y"],
                  name="plant")
    junction = ct.summing_junction(inputs=["r", "-y"], output="e", dt=dt)
    out: dict[str, list] = {}
    for row in gains:
        pid = discrete_pid_2dof(PIDGains(*row), filter_bandwidth, dt,
                                setpoint_weight=setpoint_weight, derivative=derivative)
        closed = ct.interconnect(
            [plant, pid, junction], inplist=["r", "d"], outlist=["y", "e"], dt=dt
        )
        per_scenario: dict[str, list] = {}
        for s in range(scenarios.reference.shape[0]):
            signals = np.vstack([scenarios.reference[s], scenarios.disturbance[s]])
            response = ct.forced_response(closed, scenarios.time, signals)
            error = np.asarray(response.outputs)[1]
            for name, value in integral_costs(error, scenarios.time).items():
                per_scenario.setdefault(name, []).append(float(value))
        for name, values in per_scenario.items():
            out.setdefault(name, []).append(values)
    return {name: np.array(values) for name, values in out.items()}
