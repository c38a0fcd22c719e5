"""A reference for the batched nonlinear loop: one row at a time on the scalar right-hand side.

This is the per-gain-set replay that ``auvtune validate`` ran before the batched kernel of
:mod:`auvtune.sim.nonlinear` replaced it, kept unchanged as its reference: every row stepped
alone through the horizon on :func:`auvtune.model.motion.rhs` (one state vector, not the
lanes of :func:`auvtune.model.motion_lanes.rhs_lanes`), symmetric limits, clamping anti-windup, no
latency. No command uses it; tests compare the batched loop with it row by row, and
``bench/bench_nonlinear.py`` times it as the baseline of ``speedup_vs_replay``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from auvtune.loop.sampled_pid import as_sampled_pid
from auvtune.model.motion import rhs
from auvtune.model.nonlinear import INPUTS, STATES, NonlinearModel, trim
from auvtune.sim.nonlinear import LOOP_SIGNALS, NonlinearScenarios, substeps_for

__all__ = ["REPLAY_STEP_BOUND", "replay_rows"]

# h |lambda| of the RK4 step as validate replayed runs before the batched kernel (5 steps per
# 50 ms sample; the batched loop's own is auvtune.sim.nonlinear.STEP_BOUND)
REPLAY_STEP_BOUND = 0.5


@njit(cache=True)
def _closed_loop(x0, held, command_index, output_index, wave_index, bias, operating, kp, ki,
                 kdn, decay, dt, substeps, limit, saturate, setpoint_weight, on_measurement,
                 noise, noisy, reference, current, wave, n_scen, bound, minv,
                 m_rb, m_a, munk, entries, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                 fin_a, fin_b, fin_c, limits, added, lift, strips, outputs, controls, thrust,
                 moment, roll, pitch, diverged):  # pragma: no cover - compiled by numba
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
                    r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, added, lift,
                    strips, k1)
                for i in range(n):
                    stage[i] = x[i] + 0.5 * h * k1[i]
                rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                    r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, added, lift,
                    strips, k2)
                for i in range(n):
                    stage[i] = x[i] + 0.5 * h * k2[i]
                rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                    r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, added, lift,
                    strips, k3)
                for i in range(n):
                    stage[i] = x[i] + h * k3[i]
                rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                    r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, added, lift,
                    strips, k4)
                for i in range(n):
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def replay_rows(model: NonlinearModel, loop: str, gains: np.ndarray,
                scenarios: NonlinearScenarios, *, filter_bandwidth: float, limit: float,
                saturate: bool = True, setpoint_weight: float = 1.0,
                derivative: str = "error", discretisation: str = "step-invariant",
                substeps: int | None = None) -> dict[str, np.ndarray]:
    """Histories ``(P, S, T)`` (``outputs``, ``controls``, ``thrust``, ``moment``, ``roll``,
    ``pitch``, NaN from divergence on) and ``diverged`` ``(P, S)`` of the loops started as
    :func:`auvtune.sim.nonlinear.simulate_nonlinear_batch` starts them (rest or trim, no
    bias), one row after another, with ``substeps`` RK4 steps per sample (by default the
    replay's own, ``h |lambda| <=`` :data:`REPLAY_STEP_BOUND` for the fin's fastest pole)."""
    command, output, wave_index = LOOP_SIGNALS[loop]
    x0, held = ((np.zeros(len(STATES)), np.zeros(len(INPUTS))) if loop == "velocity"
                else trim(model))
    linear = scenarios.linear
    dt = float(linear.time[1] - linear.time[0])
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], linear.reference.shape[0]
    steps = linear.time.size
    histories = [np.empty((n_cand * n_scen, steps)) for _ in range(6)]
    diverged = np.zeros(n_cand * n_scen, dtype=np.bool_)
    noisy = linear.noise is not None
    noise = np.ascontiguousarray(linear.noise) if noisy else np.zeros((1, 1))
    pid = as_sampled_pid(filter_bandwidth, dt, discretisation)
    _closed_loop(
        x0, held, command, output, wave_index, 0.0, 0.0,
        np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
        np.repeat(pid.kdn(gains[:, 2]), n_scen), pid.decay,
        dt, substeps_for(model, dt, REPLAY_STEP_BOUND) if substeps is None else int(substeps),
        float(limit), saturate, float(setpoint_weight),
        derivative == "measurement", noise, noisy, np.ascontiguousarray(linear.reference),
        np.ascontiguousarray(scenarios.current), np.ascontiguousarray(scenarios.wave), n_scen,
        linear.error_bound, *model.arrays(), *histories, diverged)
    names = ("outputs", "controls", "thrust", "moment", "roll", "pitch")
    out = {name: h.reshape(n_cand, n_scen, steps) for name, h in zip(names, histories,
                                                                     strict=True)}
    out["diverged"] = diverged.reshape(n_cand, n_scen)
    return out
