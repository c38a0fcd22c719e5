"""The velocity and roll loops closed together on the nonlinear 6-DOF model: the replay of a
joint run (``auvtune joint``), the nonlinear counterpart of
:func:`auvtune.sim.mimo_simulate.simulate_joint`.

Both PIDs run in the compiled kernel of the single nonlinear loop
(:func:`auvtune.sim.nonlinear.run_rows`, two loops per row): the velocity PID commands the
fin's thrust ``F_a_cmd`` from the speed ``u``, the roll PID its roll moment ``tau_a_cmd``
from ``phi``, each with its own sensor noise (the joint scenarios' records), its own command
range and the run's controller (sample time, derivative filter, anti-windup, latency), the
same for both loops as in the linear joint kernel. Each scenario starts as its loop's single
nonlinear replay does (:mod:`auvtune.sim.nonlinear`): a velocity scenario at rest, the
roll loop holding zero roll; a roll scenario at the cruise trim, the velocity PID holding
the cruise speed from the trim thrust. The current (velocity scenarios) and the waves (a
surge force on velocity scenarios with waves, a roll moment on roll scenarios) are the
single loops' own, split as :func:`auvtune.sim.nonlinear.nonlinear_scenarios` splits them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvtune.errors import ModelError
from auvtune.loop.plants import LoopPlant
from auvtune.model.nonlinear import INPUTS, STATES, NonlinearModel, trim
from auvtune.settings import RunSettings
from auvtune.sim.mimo_simulate import JointScenarios
from auvtune.sim.nonlinear import (
    LOOP_SIGNALS,
    KernelRows,
    controller_options,
    nonlinear_scenarios,
    run_rows,
)

__all__ = ["JointNonlinearScenarios", "joint_nonlinear_scenarios", "simulate_nonlinear_joint"]

_LOOPS = ("velocity", "roll")


@dataclass(frozen=True)
class JointNonlinearScenarios:
    """The joint scenarios with each one's start and its disturbance's physical parts.

    Attributes
    ----------
    joint : JointScenarios
        The linear joint loop's scenarios (references, noise records, names, owners).
    current : (S, T) ndarray
        Current speed along north [m/s].
    wave : (S, T) ndarray
        Wave force [N] (velocity scenarios) or moment [N*m] (roll scenarios).
    wave_index : (S,) ndarray of int
        The component of the body force the wave is (0 surge, 3 roll).
    state, inputs : (S, 19), (S, 6) ndarray
        Each scenario's initial state and held inputs.
    bias, operating : (S, 2) ndarray
        Each PID's zero command [N, N*m] and the output its deviations are taken from
        [m/s, rad], per scenario.
    step_index : (S,) ndarray of int
        The sample of each scenario's current step (-1: none).
    """

    joint: JointScenarios
    current: np.ndarray
    wave: np.ndarray
    wave_index: np.ndarray
    state: np.ndarray
    inputs: np.ndarray
    bias: np.ndarray
    operating: np.ndarray
    step_index: np.ndarray


def joint_nonlinear_scenarios(model: NonlinearModel, joint: JointScenarios,
                              loops: tuple[LoopPlant, LoopPlant],
                              settings: tuple[RunSettings, RunSettings],
                              force_per_disturbance: tuple[float, float],
                              ) -> JointNonlinearScenarios:
    """Split the joint scenarios (velocity's, then roll's) into current and waves and give
    each its start; ``loops``, ``settings`` and ``force_per_disturbance`` are each loop's,
    as :func:`auvtune.sim.nonlinear.nonlinear_scenarios` takes them.

    Raises
    ------
    ModelError
        If the single loops' scenarios, rebuilt, are not the joint ones.
    """
    parts = [nonlinear_scenarios(loop, s, model.cruise_speed, force,
                                 noise_std=float(joint.noise_std[i]))
             for i, (loop, s, force) in enumerate(zip(loops, settings, force_per_disturbance,
                                                     strict=True))]
    counts = [part.linear.reference.shape[0] for part in parts]
    for i, part in enumerate(parts):
        rows = joint.owner == i
        if rows.sum() != counts[i] or not (
                np.array_equal(joint.reference[rows, i], part.linear.reference)
                and np.array_equal(joint.disturbance[rows, i], part.linear.disturbance)):
            raise ModelError(f"the joint scenarios are not the {_LOOPS[i]} loop's own")
    rest = (np.zeros(len(STATES)), np.zeros(len(INPUTS)))
    cruise = trim(model)
    thrust = cruise[1][INPUTS.index("F_a_cmd")]
    starts = [(rest, (0.0, 0.0), (0.0, 0.0)),  # velocity: at rest, as its single replay
              (cruise, (thrust, cruise[1][INPUTS.index("tau_a_cmd")]),
               (cruise[0][STATES.index("u")], cruise[0][STATES.index("phi")]))]

    def stack(pick) -> np.ndarray:
        return np.concatenate([np.repeat(np.asarray(pick(i), dtype=float)[None], counts[i],
                                         axis=0) for i in range(2)])

    return JointNonlinearScenarios(
        joint=joint, current=np.vstack([part.current for part in parts]),
        wave=np.vstack([part.wave for part in parts]),
        wave_index=np.repeat([LOOP_SIGNALS[name][2] for name in _LOOPS], counts),
        state=stack(lambda i: starts[i][0][0]), inputs=stack(lambda i: starts[i][0][1]),
        bias=stack(lambda i: starts[i][1]), operating=stack(lambda i: starts[i][2]),
        step_index=np.repeat([part.linear.step_index for part in parts], counts))


def simulate_nonlinear_joint(model: NonlinearModel, gains: np.ndarray,
                             scenarios: JointNonlinearScenarios,
                             loops: tuple[LoopPlant, LoopPlant], settings: RunSettings, *,
                             record: bool = False, substeps: int | None = None) -> KernelRows:
    """Simulate ``P`` joint gain sets ``[kp_v, ki_v, kd_v, kp_r, ki_r, kd_r]`` on every
    joint scenario on the nonlinear model, both loops closed.

    ``loops`` give each command's range (as flown, or the symmetric limit); ``settings``
    the controller both PIDs share (:func:`auvtune.sim.nonlinear.controller_options`, with
    the plain PID on the error that joint tuning uses). Returns
    :class:`auvtune.sim.nonlinear.KernelRows` with ``C = 2`` (velocity, roll).
    """
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    if gains.ndim != 2 or gains.shape[1] != 6:
        raise ValueError(f"joint gains must have shape (P, 6), got {gains.shape}")
    options = [controller_options(settings, loop) for loop in loops]
    ranges = [(-o["limit"], o["limit"]) if np.ndim(o["limit"]) == 0 else o["limit"]
              for o in options]
    options = {key: value for key, value in options[0].items()
               if key not in ("limit", "setpoint_weight", "derivative")}
    joint = scenarios.joint
    signals = [LOOP_SIGNALS[name] for name in _LOOPS]
    return run_rows(
        model, gains.reshape(-1, 2, 3), dt=float(joint.time[1] - joint.time[0]),
        x0=scenarios.state, held=scenarios.inputs, commands=[s[0] for s in signals],
        outputs=[s[1] for s in signals], wave_index=scenarios.wave_index,
        bias=scenarios.bias, operating=scenarios.operating, ranges=ranges,
        reference=joint.reference + scenarios.operating[:, :, None], noise=joint.noise,
        current=scenarios.current, wave=scenarios.wave, error_bound=joint.error_bound,
        step_index=scenarios.step_index, record=record, substeps=substeps,
        setpoint_weight=1.0, derivative="error", **options)
