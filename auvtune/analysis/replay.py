"""The nonlinear 6-DOF loop: a run's scenarios and sampled PID on the nonlinear model.

The nonlinear loop is the linear evaluation's in every respect but the plant: the same
sample time ``dt``, the same sampled PID (forward-rectangle integrator, exactly discretised
derivative filter on the error or the measurement, the setpoint weight of the proportional
term, saturation at the loop's limit with clamping anti-windup on the measured error), the
same sensor-noise record on the measured output, the command held over each sample,
the caudal fin closed by the same pole-placement loop, and the same
scenarios (reference, current steps, seeded waves). Between samples the plant is integrated
by fixed-step RK4 with ``substeps`` steps per sample, chosen so that ``h |lambda| <= 0.5``
for the fastest fin pole; every gain set and scenario runs in one compiled (numba) kernel.

Loops on the nonlinear model
----------------------------
velocity : PID -> ``F_a_cmd``, output ``u``; starts at rest as the linear loop does.
roll : PID -> ``tau_a_cmd``, output ``phi``; pitch : PID -> ``tau_M``, output ``theta``.
    Both start at the cruise trim with ``F_a_cmd`` held at its trim value.

Disturbances: the current is a NED velocity along north (the vehicle's initial heading),
entering through ``nu_r = nu - R^T v_c``; waves are a body force (surge, velocity loop) or
moment (roll, pitch) of ``wave gain * filter output``, the linear loop's signals.
:mod:`auvtune.analysis.validate` compares these runs with the linear ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from auvtune.errors import ConfigError, ModelError
from auvtune.loop.plants import LoopPlant
from auvtune.model.motion import rhs
from auvtune.model.nonlinear import INPUTS, STATES, NonlinearModel, trim
from auvtune.settings import RunSettings
from auvtune.sim.disturbances import current_step, wave_realisation
from auvtune.sim.scenarios import build_scenarios, wave_disturbance_gain
from auvtune.sim.simulate import Scenarios

__all__ = ["NonlinearScenarios", "NonlinearResult", "nonlinear_scenarios", "simulate_nonlinear",
           "substeps_for"]

# loop -> (index of the commanded input, index of the output state, wave force component)
_LOOP_SIGNALS = {
    "velocity": (INPUTS.index("F_a_cmd"), STATES.index("u"), 0),
    "roll": (INPUTS.index("tau_a_cmd"), STATES.index("phi"), 3),
    "pitch": (INPUTS.index("tau_M"), STATES.index("theta"), 4),
}


@dataclass(frozen=True)
class NonlinearScenarios:
    """The linear scenarios with their disturbance split into its physical parts.

    Attributes
    ----------
    linear : Scenarios
    current : (S, T) ndarray
        Current speed along north [m/s].
    wave : (S, T) ndarray
        Wave force [N] (velocity loop) or moment [N*m] (roll, pitch).
    current_time : float or None
        Time of the current step [s], if there is one.
    """

    linear: Scenarios
    current: np.ndarray
    wave: np.ndarray
    current_time: float | None


@dataclass(frozen=True)
class NonlinearResult:
    """Histories ``(P, S, T)`` of the nonlinear loop: output, command, the fin's thrust [N]
    and roll-moment [N*m] demands (before clipping), roll and pitch [rad]; ``diverged``
    ``(P, S)``."""

    outputs: np.ndarray
    controls: np.ndarray
    thrust_demand: np.ndarray
    roll_moment_demand: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    diverged: np.ndarray


def nonlinear_scenarios(loop: LoopPlant, settings: RunSettings, cruise_speed: float,
                        force_per_disturbance: float) -> NonlinearScenarios:
    """The run's scenarios (same seed, same order) with current and waves kept apart.

    ``force_per_disturbance`` turns the linear loop's wave disturbance into the nonlinear
    model's force or moment: ``-X_u`` [N*s/m] for the velocity loop, whose waves enter as an
    equivalent current, 1 for roll and pitch, whose disturbance is a moment.

    Raises
    ------
    ConfigError
        As :func:`auvtune.sim.scenarios.build_scenarios`.
    ModelError
        If current and waves do not add up to the linear scenarios' disturbance.
    """
    spec = settings.scenario
    linear = build_scenarios(loop, spec, cruise_speed, np.random.default_rng(settings.seed))
    time = linear.time
    rng = np.random.default_rng(settings.seed)  # build_scenarios draws only the waves
    currents = [current_step(time, speed, spec.current_time) for speed in spec.currents]
    waves = ([wave_realisation(spec.wave, time, rng) for _ in range(spec.wave_realisations)]
             if spec.wave is not None else [])
    zero = np.zeros(time.size)
    if currents and waves:
        pairs = [(c, w) for c in currents for w in waves]
    else:
        pairs = [(c, zero) for c in currents] or [(zero, w) for w in waves] or [(zero, zero)]
    current = np.vstack([c for c, _ in pairs])
    wave = np.vstack([w for _, w in pairs])
    gain = wave_disturbance_gain(loop, spec.wave) if spec.wave is not None else 0.0
    rebuilt = current + gain * wave
    if not np.allclose(rebuilt, linear.disturbance, rtol=0, atol=1e-12):
        raise ModelError("cannot split the run's disturbance into current and waves: "
                         "the scenarios module builds them differently from this one")
    return NonlinearScenarios(linear=linear, current=current,
                              wave=force_per_disturbance * gain * wave,
                              current_time=spec.current_time if spec.currents else None)


@njit(cache=True)
def _closed_loop(x0, held, command_index, output_index, wave_index, bias, operating, kp, ki,
                 kdn, decay, dt, substeps, limit, saturate, setpoint_weight, on_measurement,
                 noise, noisy, reference, current, wave, n_scen, bound, minv,
                 m_rb, m_a, munk, entries, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                 fin_a, fin_b, fin_c, limits, outputs, controls, thrust, moment, roll, pitch,
                 diverged):  # pragma: no cover - compiled by numba
    """Sampled PID on the nonlinear plant, RK4 between samples; row = cand * n_scen + s.

    The controller is the linear kernel's (:func:`auvtune.sim.kernel._step_block`), step for
    step, on deviations from ``operating``: it sees y_m = y + noise, proportional on
    b r - y_m, integral on r - y_m (clamped when saturated with r - y_m pushing further
    out), derivative on r - y_m or -y_m; divergence is judged on the true error r - y.
    """
    rows = kp.size
    n = x0.size
    steps = reference.shape[1]
    h = dt / substeps
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    stage = np.empty(n)
    inputs = np.empty(held.size)
    vc = np.zeros(3)
    ext = np.zeros(6)
    for row in range(rows):
        s = row % n_scen
        x = x0.copy()
        integral = 0.0
        filt = 0.0
        for k in range(steps):
            y = x[output_index]
            e = reference[s, k] - y
            if not (abs(e) <= bound):  # also catches NaN and inf
                diverged[row] = True
                for j in range(k, steps):
                    outputs[row, j] = np.nan
                    controls[row, j] = np.nan
                    thrust[row, j] = np.nan
                    moment[row, j] = np.nan
                    roll[row, j] = np.nan
                    pitch[row, j] = np.nan
                break
            r = reference[s, k] - operating
            y_m = y - operating + noise[s, k] if noisy else y - operating
            e_m = r - y_m  # the error the controller sees (e itself without noise)
            e_d = -y_m if on_measurement else e_m
            u = bias + (kp[row] * (setpoint_weight * r - y_m) + ki[row] * integral
                        + kdn[row] * (e_d - filt))
            if saturate:
                u_sat = min(max(u, -limit), limit)
                if u_sat == u or e_m * u < 0.0:
                    integral += e_m * dt
                u = u_sat
            else:
                integral += e_m * dt
            filt = decay * filt + (1.0 - decay) * e_d
            for i in range(held.size):
                inputs[i] = held[i]
            inputs[command_index] = u
            vc[0] = current[s, k]
            ext[wave_index] = wave[s, k]
            demand = 0.0
            roll_demand = 0.0
            for j in range(7):
                demand += fin_c[0, j] * x[12 + j]
                roll_demand += fin_c[1, j] * x[12 + j]
            outputs[row, k] = y
            controls[row, k] = u
            thrust[row, k] = demand
            moment[row, k] = roll_demand
            roll[row, k] = x[9]
            pitch[row, k] = x[10]
            for _ in range(substeps):
                rhs(x, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad, r_g,
                    r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k1)
                for i in range(n):
                    stage[i] = x[i] + 0.5 * h * k1[i]
                rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                    r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k2)
                for i in range(n):
                    stage[i] = x[i] + 0.5 * h * k2[i]
                rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                    r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k3)
                for i in range(n):
                    stage[i] = x[i] + h * k3[i]
                rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                    r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k4)
                for i in range(n):
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def substeps_for(model: NonlinearModel, dt: float) -> int:
    """RK4 steps per sample so that ``h |lambda| <= 0.5`` for the fin's fastest pole."""
    fastest = float(np.max(np.abs(np.linalg.eigvals(model.fin_a))))
    return max(1, math.ceil(dt * fastest / 0.5))


def simulate_nonlinear(
    model: NonlinearModel,
    loop: str,
    gains: np.ndarray,
    scenarios: NonlinearScenarios,
    *,
    filter_bandwidth: float,
    limit: float,
    saturate: bool = True,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
    bias: float = 0.0,
    operating: float = 0.0,
    substeps: int | None = None,
    setpoint_weight: float = 1.0,
    derivative: str = "error",
) -> NonlinearResult:
    """Simulate ``P`` gain sets on ``S`` scenarios on the nonlinear model.

    Parameters
    ----------
    model : NonlinearModel
    loop : str
        velocity, roll or pitch.
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    scenarios : NonlinearScenarios
    filter_bandwidth : float
        Derivative filter N [rad/s].
    limit : float
        Actuator limit of the loop's command (+-) [N or N*m].
    saturate : bool
        Clip the command with clamping anti-windup, as the linear evaluation.
    initial : (state, inputs), optional
        Initial state (19,) and the inputs held on the other channels (6,); by default
        rest for the velocity loop and the cruise trim for roll and pitch.
    bias : float
        Command added to the PID's output [N or N*m] (the trim command when starting at
        trim with a PID at rest).
    operating : float
        Output at the linear loop's operating point [m/s or rad]: the PID acts on the
        deviations of reference and measured output from it, as the linear loop does.
    substeps : int, optional
        RK4 steps per sample (:func:`substeps_for` by default).
    setpoint_weight : float
        b of the proportional term Kp (b r - y_m), as :func:`auvtune.sim.simulate.simulate_batch`.
    derivative : {"error", "measurement"}
        What the derivative term differentiates, as :func:`auvtune.sim.simulate.simulate_batch`.
        The sensor noise is ``scenarios.linear.noise`` (none if ``None``), the linear
        evaluation's record.

    Raises
    ------
    ConfigError
        For an unknown loop.
    """
    if loop not in _LOOP_SIGNALS:
        raise ConfigError(f"unknown loop {loop!r}: expected one of {', '.join(_LOOP_SIGNALS)}")
    command, output, wave_index = _LOOP_SIGNALS[loop]
    if initial is None:
        initial = ((np.zeros(len(STATES)), np.zeros(len(INPUTS))) if loop == "velocity"
                   else trim(model))
    x0, held = (np.array(v, dtype=float) for v in initial)
    linear = scenarios.linear
    dt = float(linear.time[1] - linear.time[0])
    substeps = substeps_for(model, dt) if substeps is None else int(substeps)
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], linear.reference.shape[0]
    steps = linear.time.size
    rows = n_cand * n_scen
    histories = [np.empty((rows, steps)) for _ in range(6)]
    diverged = np.zeros(rows, dtype=np.bool_)
    noisy = linear.noise is not None
    noise = np.ascontiguousarray(linear.noise) if noisy else np.zeros((1, 1))
    _closed_loop(
        x0, held, command, output, wave_index, float(bias), float(operating),
        np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
        np.repeat(gains[:, 2] * filter_bandwidth, n_scen), math.exp(-filter_bandwidth * dt),
        dt, substeps, float(limit), saturate, float(setpoint_weight),
        derivative == "measurement", noise, noisy, np.ascontiguousarray(linear.reference),
        np.ascontiguousarray(scenarios.current),
        np.ascontiguousarray(scenarios.wave), n_scen, linear.error_bound, *model.arrays(),
        *histories, diverged)
    shape = (n_cand, n_scen, steps)
    outputs, controls, thrust, moment, roll, pitch = (a.reshape(shape) for a in histories)
    return NonlinearResult(outputs=outputs, controls=controls, thrust_demand=thrust,
                           roll_moment_demand=moment, roll=roll, pitch=pitch,
                           diverged=diverged.reshape(n_cand, n_scen))
