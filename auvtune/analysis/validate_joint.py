"""Compare a joint run's gain sets on the nonlinear 6-DOF model with the linear joint loop,
both loops closed together (:mod:`auvtune.sim.nonlinear_joint`), as :mod:`auvtune.analysis.
validate` compares a single loop: each loop of each gain set on its own scenarios, measured
alike and its disagreements named the same way.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from auvtune.analysis.validate import VALIDATE_COLUMNS, replay_row
from auvtune.loop.pid import PIDGains
from auvtune.model.caudal import inner_feedback
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.vehicle import Vehicle
from auvtune.sim.nonlinear_joint import joint_nonlinear_scenarios, simulate_nonlinear_joint

__all__ = ["compare_joint"]


def compare_joint(problem, vehicle: Vehicle, gains: dict[str, np.ndarray],
                  linear=None) -> pd.DataFrame:
    """Every joint gain set (``gains``: source -> its six gains) of a joint problem
    (:class:`auvtune.tuning.joint_search.JointProblem`) on the nonlinear model and on the
    linear joint loop, both loops closed.

    ``linear`` is the problem's ``evaluate(gains, record=True)[0]`` if already computed.
    Returns :data:`auvtune.analysis.validate.VALIDATE_COLUMNS`, one row per gain set, loop
    and scenario of that loop (``loop`` names it, ``scenario`` the joint scenario, and the
    gains are the loop's own three); outputs are deviations from each scenario's start, as
    the linear loop's.
    """
    settings = problem.settings
    model = nonlinear_model(vehicle, inner_feedback(vehicle, settings.velocity.inner_loop))
    loops = tuple(single.loop for single in problem.singles)
    joint = problem.scenarios
    scenarios = joint_nonlinear_scenarios(model, joint, loops, (settings.velocity, settings.roll),
                                          (-vehicle.hull.X_u, 1.0))
    sources = list(gains)
    matrix = np.array([np.asarray(gains[s], dtype=float) for s in sources])
    if linear is None:
        linear = problem.evaluate(matrix, record=True)[0]
    replay = simulate_nonlinear_joint(model, matrix, scenarios, loops, settings.velocity,
                                      record=True)
    outputs, controls, demand, moment, roll, pitch = replay.histories
    diverged = replay.diverged.any(axis=-1)  # a row diverges when either loop does
    current_time = settings.velocity.scenario.current_time
    rows = []
    for k, source in enumerate(sources):
        for s, name in enumerate(joint.names):
            i = int(joint.owner[s])
            rows.append(replay_row(
                loops[i], source, name, PIDGains(*matrix[k, 3 * i:3 * i + 3]), joint.time,
                float(joint.reference[s, i, 0]),
                (linear.outputs[k, s, i], linear.controls[k, s, i],
                 bool(linear.diverged[k, s, i])),
                (outputs[k, s, i] - scenarios.operating[s, i], controls[k, s, i],
                 bool(diverged[k, s])),
                (demand[k, s], moment[k, s], roll[k, s], pitch[k, s]), model,
                current_time if scenarios.step_index[s] >= 0 else None, settings.seed))
    return pd.DataFrame(rows, columns=VALIDATE_COLUMNS)
