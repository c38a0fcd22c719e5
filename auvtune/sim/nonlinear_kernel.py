"""The compiled kernel of :mod:`auvtune.sim.nonlinear`: blocks of :data:`NL_LANES` rows
(candidate-scenario pairs) stepped through the horizon with the sampled PID on the
nonlinear 6-DOF model (:func:`auvtune.model.motion_lanes.rhs_lanes`, RK4 between samples), the
integral costs accumulated on the way; blocks in parallel over the cores, or a single
block in the calling thread.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from auvtune.loop.sampled_pid import read_law
from auvtune.model.motion_lanes import (
    BUFFER_ROWS,
    CURRENT,
    DERIV,
    EXTERNAL,
    INPUTS,
    LANES,
    rhs_lanes,
)

__all__ = ["NL_LANES"]

# Rows stepped together by one thread, the lanes of the right-hand side's vector loops
NL_LANES = LANES


@njit(cache=True)
def _step_block(x0, held, command_index, output_index, wave_index, bias, operating, kp, ki,
                kdn, scenario, law, substeps, u_min, u_max, latency, noise, noisy,
                reference, current, wave, bound, step_index, band, model, costs, diverged,
                divergence_step, last_outside, record, histories,
                first_row):  # pragma: no cover - compiled by numba
    """Step the NL_LANES rows of one block through the horizon; see :func:`_nonlinear_blocks`."""
    (dt, decay, setpoint_weight, on_measurement, saturate, backcalc,
     tracking_gain) = read_law(law)
    (minv, m_rb, m_a, munk, d_lin, d_quad, r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c,
     limits, added, lift, strips) = model
    lanes = NL_LANES
    n = x0.size
    size = n * lanes
    steps = reference.shape[1]
    h = dt / substeps
    # lane l of state i at x[i * lanes + l]; b is rhs_lanes' buffer (its layout in motion.py)
    x = np.empty(size)
    for i in range(n):
        for lane in range(lanes):
            x[i * lanes + lane] = x0[i]
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    b = np.zeros(BUFFER_ROWS * lanes)
    for i in range(held.size):
        for lane in range(lanes):
            b[(INPUTS + i) * lanes + lane] = held[i]
    command_row = (INPUTS + command_index) * lanes
    wave_row = (EXTERNAL + wave_index) * lanes
    rate = DERIV * lanes
    integral = np.zeros(lanes)  # the integral of e_m (clamping), or the integral term z
    filt = np.zeros(lanes)
    previous = np.zeros(lanes)
    sums = np.zeros((6, lanes))  # iae, ise, itae, itse, total variation, sum of squares
    dead = np.zeros(lanes, dtype=np.bool_)
    dead_at = np.full(lanes, steps, dtype=np.int64)
    outside = np.full(lanes, -1, dtype=np.int64)
    idle = min(max(bias, u_min), u_max) if saturate else bias  # the PID's zero command
    pending = np.full((latency + 1, lanes), idle)  # commands on their way to the actuator
    for k in range(steps):
        t = k * dt
        tracking = step_index >= 0 and k >= step_index
        slot = k % (latency + 1)
        for lane in range(lanes):
            s = scenario[lane]
            y = x[output_index * lanes + lane]
            r_abs = reference[s, k]
            e = r_abs - y
            gone = dead[lane] | (not (abs(e) <= bound))  # also catches NaN and inf
            if gone and not dead[lane]:
                dead_at[lane] = k
            dead[lane] = gone
            e = bound if gone else e  # after divergence the error is held at the bound
            if tracking and not gone and abs(e) > band * abs(r_abs):
                outside[lane] = k
            r = r_abs - operating
            y_m = y - operating + noise[s, k] if noisy else y - operating
            e_m = r - y_m  # the error the controller sees (e itself without noise)
            e_d = -y_m if on_measurement else e_m
            term = integral[lane] if backcalc else ki[lane] * integral[lane]
            v = bias + (kp[lane] * (setpoint_weight * r - y_m) + term
                        + kdn[lane] * (e_d - filt[lane]))
            u = min(max(v, u_min), u_max) if saturate else v
            if backcalc:  # back-calculation (Astrom & Hagglund 2006), tracking time Tt
                integral[lane] += dt * (ki[lane] * e_m + tracking_gain * (u - v))
            elif not (saturate and ((v > u_max and e_m > 0.0) or (v < u_min and e_m < 0.0))):
                integral[lane] += e_m * dt  # clamping: not while pushing further out
            filt[lane] = decay * filt[lane] + (1.0 - decay) * e_d
            if not gone:
                sums[5, lane] += u * u
                if k > 0:
                    sums[4, lane] += abs(u - previous[lane])
            ae = abs(e)
            sums[0, lane] += ae * dt
            sums[1, lane] += e * e * dt
            sums[2, lane] += t * ae * dt
            sums[3, lane] += t * e * e * dt
            previous[lane] = u
            pending[slot, lane] = u
            b[command_row + lane] = pending[(k + 1) % (latency + 1), lane]
            b[CURRENT * lanes + lane] = current[s, k]
            b[wave_row + lane] = wave[s, k]
            if record:
                row = first_row + lane
                demand = 0.0
                moment = 0.0
                for j in range(7):
                    demand += fin_c[0, j] * x[(12 + j) * lanes + lane]
                    moment += fin_c[1, j] * x[(12 + j) * lanes + lane]
                values = (y, u, demand, moment, x[9 * lanes + lane], x[10 * lanes + lane])
                for i in range(6):
                    histories[i, row, k] = np.nan if gone else values[i]
            if gone:  # a diverged row rests at the start, keeping its numbers finite
                for i in range(n):
                    x[i * lanes + lane] = x0[i]
        for _ in range(substeps):  # RK4, the stages evaluated in b's first rows
            for i in range(size):
                b[i] = x[i]
            rhs_lanes(b, minv, m_rb, m_a, munk, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                      fin_a, fin_b, fin_c, limits, added, lift, strips)
            for i in range(size):
                k1[i] = b[rate + i]
                b[i] = x[i] + 0.5 * h * k1[i]
            rhs_lanes(b, minv, m_rb, m_a, munk, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                      fin_a, fin_b, fin_c, limits, added, lift, strips)
            for i in range(size):
                k2[i] = b[rate + i]
                b[i] = x[i] + 0.5 * h * k2[i]
            rhs_lanes(b, minv, m_rb, m_a, munk, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                      fin_a, fin_b, fin_c, limits, added, lift, strips)
            for i in range(size):
                k3[i] = b[rate + i]
                b[i] = x[i] + h * k3[i]
            rhs_lanes(b, minv, m_rb, m_a, munk, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                      fin_a, fin_b, fin_c, limits, added, lift, strips)
            for i in range(size):
                k4[i] = b[rate + i]
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for lane in range(lanes):
        row = first_row + lane
        for i in range(6):
            costs[row, i] = sums[i, lane]
        diverged[row] = dead[lane]
        divergence_step[row] = dead_at[lane]
        last_outside[row] = outside[lane]


@njit(cache=True)
def _run_block(block, x0, held, command_index, output_index, wave_index, bias, operating, kp,
               ki, kdn, scenario, law, substeps, u_min, u_max, latency, noise, noisy,
               reference, current, wave, bound, step_index, band, model, costs, diverged,
               divergence_step, last_outside, record,
               histories):  # pragma: no cover - compiled by numba
    """Block ``block`` of :func:`_nonlinear_blocks`, rows ``NL_LANES`` from
    ``block * NL_LANES``; a batch of a single block calls this directly in the calling
    thread (as :func:`auvtune.sim.kernel._run_block`)."""
    q = block * NL_LANES
    _step_block(x0, held, command_index, output_index, wave_index, bias, operating,
                kp[q:q + NL_LANES], ki[q:q + NL_LANES], kdn[q:q + NL_LANES],
                scenario[q:q + NL_LANES], law, substeps, u_min, u_max, latency, noise,
                noisy, reference, current, wave, bound, step_index, band, model, costs,
                diverged, divergence_step, last_outside, record, histories, q)


@njit(cache=True, parallel=True)
def _nonlinear_blocks(x0, held, command_index, output_index, wave_index, bias, operating, kp,
                      ki, kdn, scenario, law, substeps, u_min, u_max, latency, noise, noisy,
                      reference, current, wave, bound, step_index, band, model, costs,
                      diverged, divergence_step, last_outside, record,
                      histories):  # pragma: no cover - compiled by numba
    """Step every row through the horizon, NL_LANES rows per block, blocks in parallel.

    Row ``q`` is the candidate-scenario pair the caller put there: scenario ``scenario[q]``,
    gains ``kp[q], ki[q], kdn[q]``; ``law`` the controller's coefficient record, packed by
    :meth:`auvtune.loop.sampled_pid.SampledPID.law` as for the linear and joint kernels
    (:data:`auvtune.loop.sampled_pid.LAW_FIELDS`: dt, the filter's decay, setpoint weight,
    derivative on the measurement, saturation, back-calculation, its tracking gain 1/Tt).
    Every row does the operations of a one-row loop in the
    same order (no sum across rows), so its result does not depend on its block, its thread
    or the number of threads. The controller is the shared sampled PID on deviations from
    ``operating``: y_m = y + noise, v = bias + kp (b r - y_m) + I + kdn (e_d - f), the
    command u = v clipped to [u_min, u_max] (with ``saturate``), integral I = ki * int e_m
    with clamping, or the back-calculated term z (``backcalc``); u reaches the actuator
    ``latency`` samples later (the PID's zero command before). Costs as
    :func:`auvtune.sim.kernel._simulate_blocks`: IAE, ISE, ITAE, ITSE of the true error
    (held at ``bound`` after divergence), total variation and sum of squares of u.
    ``histories`` (6, rows, T) with ``record``: output, command, the fin's unclipped thrust
    and roll-moment demands, roll and pitch (NaN from divergence on).
    """
    for block in prange(kp.size // NL_LANES):
        _run_block(block, x0, held, command_index, output_index, wave_index, bias, operating,
                   kp, ki, kdn, scenario, law, substeps, u_min, u_max, latency, noise,
                   noisy, reference, current, wave, bound, step_index, band, model, costs,
                   diverged, divergence_step, last_outside, record, histories)
