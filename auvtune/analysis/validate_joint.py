"""Compare a joint run's gain sets on the nonlinear 6-DOF model with the linear joint loop,
both loops closed together (:mod:`auvtune.sim.nonlinear_joint`), as :mod:`auvtune.analysis.
validate` compares a single loop: each loop of each gain set on its own scenarios, measured
alike and its disagreements named the same way (``auvtune validate`` on a joint run's folder,
and the joint verdict's replay).
"""

from __future__ import annotations

import time as clock
from pathlib import Path

import numpy as np
import pandas as pd

from auvtune.analysis.validate import RESPONSE_COLUMNS, VALIDATE_COLUMNS, Validation, replay_row
from auvtune.errors import UsageError
from auvtune.loop.pid import PIDGains
from auvtune.model.caudal import inner_feedback
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.vehicle import Vehicle
from auvtune.sim.nonlinear_joint import joint_nonlinear_scenarios, simulate_nonlinear_joint

__all__ = ["JOINT_RESPONSE_COLUMNS", "compare_joint", "validate_joint_run"]

JOINT_RESPONSE_COLUMNS = ["loop", *RESPONSE_COLUMNS]


def compare_joint(problem, vehicle: Vehicle, gains: dict[str, np.ndarray], linear=None, *,
                  histories: bool = False) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """Every joint gain set (``gains``: source -> its six gains) of a joint problem
    (:class:`auvtune.tuning.joint_search.JointProblem`) on the nonlinear model and on the
    linear joint loop, both loops closed.

    ``linear`` is the problem's ``evaluate(gains, record=True)[0]`` if already computed.
    Returns the table, :data:`auvtune.analysis.validate.VALIDATE_COLUMNS`, one row per gain
    set, loop and scenario of that loop (``loop`` names it, ``scenario`` the joint scenario,
    and the gains are the loop's own three), and with ``histories`` the responses
    (:data:`JOINT_RESPONSE_COLUMNS`, each loop's output and command on its own scenarios;
    ``None`` without). Outputs are deviations from each scenario's start, as the linear
    loop's.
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
    low, high = model.fin_limits[:2]
    rows, frames = [], []
    for k, source in enumerate(sources):
        for s, name in enumerate(joint.names):
            i = int(joint.owner[s])
            output = outputs[k, s, i] - scenarios.operating[s, i]
            row = replay_row(
                loops[i], source, name, PIDGains(*matrix[k, 3 * i:3 * i + 3]), joint.time,
                float(joint.reference[s, i, 0]),
                (linear.outputs[k, s, i], linear.controls[k, s, i],
                 bool(linear.diverged[k, s, i])),
                (output, controls[k, s, i], bool(diverged[k, s])),
                (demand[k, s], moment[k, s], roll[k, s], pitch[k, s]), model,
                current_time if scenarios.step_index[s] >= 0 else None, settings.seed)
            left = [loop.name for j, loop in enumerate(loops) if replay.diverged[k, s, j]]
            if left and row["disagreement"].startswith("disagree: the nonlinear run"):
                row["disagreement"] += (f" — the {' and '.join(left)} loop's error left its "
                                        "bound, both loops closed")
            rows.append(row)
            if histories:
                frames.append(pd.DataFrame({
                    "loop": loops[i].name, "time_s": joint.time, "source": source,
                    "scenario": name, "reference": joint.reference[s, i], "output": output,
                    "control": controls[k, s, i], "output_linear": linear.outputs[k, s, i],
                    "control_linear": linear.controls[k, s, i],
                    "thrust": np.clip(demand[k, s], low, high), "phi": roll[k, s],
                    "theta": pitch[k, s]}))
    response = (pd.concat(frames, ignore_index=True)[JOINT_RESPONSE_COLUMNS] if histories
                else None)
    return pd.DataFrame(rows, columns=VALIDATE_COLUMNS), response


def validate_joint_run(run_dir: Path, overrides: dict | None = None,
                       on_progress=None) -> Validation:
    """Replay every gain set of a finished joint run (``auvtune joint``) with both loops
    closed on the linear and the nonlinear loop, on the run's own scenarios.

    ``overrides`` of the scenarios are refused: a joint run's scenarios are each loop's
    (current steps for velocity, waves for roll), rebuilt as the run built them.

    Raises
    ------
    UsageError
        For scenario overrides.
    ResultsError, ConfigError
        For a folder without a finished joint run, or a record that does not match.
    """
    from auvtune.model.run_vehicle import load_vehicle_for
    from auvtune.runs.finished import read_finished_run
    from auvtune.tuning.joint_search import JointSettings, joint_problem

    started = clock.perf_counter()
    if any(value is not None for value in (overrides or {}).get("scenario", {}).values()):
        raise UsageError("validate of a joint run replays its own scenarios: --current, "
                         "--wave and --reference apply to single-loop runs")
    run = read_finished_run(run_dir)
    settings = JointSettings(velocity=run.settings["velocity"], roll=run.settings["roll"])
    vehicle = load_vehicle_for(settings.velocity)
    if on_progress is not None:
        on_progress(0, 1, "building both loops")
    problem = joint_problem(vehicle, settings)
    gains = {source: np.concatenate([per_loop["velocity"].as_array(),
                                     per_loop["roll"].as_array()])
             for source, per_loop in run.gains.items()}
    if on_progress is not None:
        on_progress(0, 1, f"replaying {len(gains)} gain sets")
    table, response = compare_joint(problem, vehicle, gains, histories=True)
    if on_progress is not None:
        on_progress(1, 1, f"{len(gains)} gain sets")
    units = {single.loop.name: single.loop.units[single.loop.output] for single in problem.singles}
    return Validation(table=table, response=response, loop="joint",
                      output_unit=", ".join(units.values()), output_units=units,
                      elapsed_s=clock.perf_counter() - started)
