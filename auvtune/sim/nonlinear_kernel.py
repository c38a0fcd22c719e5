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
    loops = command_index.size
    n = x0.shape[1]
    size = n * lanes
    steps = reference.shape[2]
    h = dt / substeps
    # lane l of state i at x[i * lanes + l]; b is rhs_lanes' buffer (its layout in motion.py)
    x = np.empty(size)
    b = np.zeros(BUFFER_ROWS * lanes)
    for lane in range(lanes):
        s = scenario[lane]
        for i in range(n):
            x[i * lanes + lane] = x0[s, i]
        for i in range(held.shape[1]):
            b[(INPUTS + i) * lanes + lane] = held[s, i]
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    rate = DERIV * lanes
    integral = np.zeros((loops, lanes))  # the integral of e_m (clamping), or the term z
    filt = np.zeros((loops, lanes))
    previous = np.zeros((loops, lanes))
    sums = np.zeros((loops, 6, lanes))  # iae, ise, itae, itse, total variation, sum of u^2
    dead = np.zeros(lanes, dtype=np.bool_)
    dead_at = np.full(lanes, steps, dtype=np.int64)
    outside = np.full((loops, lanes), -1, dtype=np.int64)
    pending = np.empty((latency + 1, loops, lanes))  # commands on their way to the actuator
    for lane in range(lanes):
        for j in range(loops):
            b_sj = bias[scenario[lane], j]
            idle = min(max(b_sj, u_min[j]), u_max[j]) if saturate else b_sj  # PID's zero
            for slot in range(latency + 1):
                pending[slot, j, lane] = idle
    errors = np.empty(loops)
    values = np.empty(2 * loops + 4)
    for k in range(steps):
        t = k * dt
        slot = k % (latency + 1)
        for lane in range(lanes):
            s = scenario[lane]
            tracking = step_index[s] >= 0 and k >= step_index[s]
            gone = dead[lane]
            left = False
            for j in range(loops):
                errors[j] = reference[s, j, k] - x[output_index[j] * lanes + lane]
                if not gone and not (abs(errors[j]) <= bound[j]):  # also NaN and inf
                    diverged[first_row + lane, j] = True
                    left = True
            if left:
                dead_at[lane] = k
                gone = True
            dead[lane] = gone
            for j in range(loops):
                y = x[output_index[j] * lanes + lane]
                r_abs = reference[s, j, k]
                e = bound[j] if gone else errors[j]  # after divergence held at the bound
                if tracking and not gone and abs(e) > band * abs(r_abs):
                    outside[j, lane] = k
                r = r_abs - operating[s, j]
                y_m = y - operating[s, j] + noise[s, j, k] if noisy else y - operating[s, j]
                e_m = r - y_m  # the error the controller sees (e itself without noise)
                e_d = -y_m if on_measurement else e_m
                term = integral[j, lane] if backcalc else ki[j, lane] * integral[j, lane]
                v = bias[s, j] + (kp[j, lane] * (setpoint_weight * r - y_m) + term
                                  + kdn[j, lane] * (e_d - filt[j, lane]))
                u = min(max(v, u_min[j]), u_max[j]) if saturate else v
                if backcalc:  # back-calculation (Astrom & Hagglund 2006), tracking time Tt
                    integral[j, lane] += dt * (ki[j, lane] * e_m + tracking_gain * (u - v))
                elif not (saturate and ((v > u_max[j] and e_m > 0.0)
                                        or (v < u_min[j] and e_m < 0.0))):
                    integral[j, lane] += e_m * dt  # clamping: not while pushing further out
                filt[j, lane] = decay * filt[j, lane] + (1.0 - decay) * e_d
                if not gone:
                    sums[j, 5, lane] += u * u
                    if k > 0:
                        sums[j, 4, lane] += abs(u - previous[j, lane])
                ae = abs(e)
                sums[j, 0, lane] += ae * dt
                sums[j, 1, lane] += e * e * dt
                sums[j, 2, lane] += t * ae * dt
                sums[j, 3, lane] += t * e * e * dt
                previous[j, lane] = u
                pending[slot, j, lane] = u
                b[(INPUTS + command_index[j]) * lanes + lane] = pending[
                    (k + 1) % (latency + 1), j, lane]
                values[j] = y
                values[loops + j] = u
            b[CURRENT * lanes + lane] = current[s, k]
            b[(EXTERNAL + wave_index[s]) * lanes + lane] = wave[s, k]
            if record:
                row = first_row + lane
                demand = 0.0
                moment = 0.0
                for i in range(7):
                    demand += fin_c[0, i] * x[(12 + i) * lanes + lane]
                    moment += fin_c[1, i] * x[(12 + i) * lanes + lane]
                values[2 * loops] = demand
                values[2 * loops + 1] = moment
                values[2 * loops + 2] = x[9 * lanes + lane]
                values[2 * loops + 3] = x[10 * lanes + lane]
                for i in range(2 * loops + 4):
                    histories[i, row, k] = np.nan if gone else values[i]
            if gone:  # a diverged row rests at the start, keeping its numbers finite
                for i in range(n):
                    x[i * lanes + lane] = x0[s, i]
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
        for j in range(loops):
            for i in range(6):
                costs[row, j, i] = sums[j, i, lane]
            last_outside[row, j] = outside[j, lane]
        divergence_step[row] = dead_at[lane]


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
                kp[:, q:q + NL_LANES], ki[:, q:q + NL_LANES], kdn[:, q:q + NL_LANES],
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

    Row ``q`` is the candidate-scenario pair the caller put there: scenario
    ``s = scenario[q]``, with ``C`` loops closed at once (one for a single loop, two for
    velocity and roll together), loop ``j`` with gains ``kp[j, q], ki[j, q], kdn[j, q]``
    commanding input ``command_index[j]`` from state ``output_index[j]``. ``law`` is the
    controller's coefficient record, packed by :meth:`auvtune.loop.sampled_pid.SampledPID.law`
    as for the linear and joint kernels (:data:`auvtune.loop.sampled_pid.LAW_FIELDS`: dt,
    the filter's decay, setpoint weight, derivative on the measurement, saturation,
    back-calculation, its tracking gain 1/Tt), the same for every loop. Each scenario has
    its own start: state ``x0[s]``, inputs ``held[s]``, each loop's ``bias[s, j]`` and
    ``operating[s, j]``; its current ``current[s]`` [m/s] and the external force or moment
    ``wave[s]`` on component ``wave_index[s]``; its current step at ``step_index[s]`` (-1:
    none). Every row does the operations of a one-row loop in the same order (no sum across
    rows), so its result does not depend on its block, its thread or the number of threads.
    Each loop's controller is the shared sampled PID on deviations from ``operating``:
    y_m = y + noise, v = bias + kp (b r - y_m) + I + kdn (e_d - f), the command u = v
    clipped to [u_min[j], u_max[j]] (with ``saturate``), integral I = ki * int e_m with
    clamping, or the back-calculated term z (``backcalc``); u reaches the actuator
    ``latency`` samples later (the PID's zero command before). A row diverges when a loop's
    true error leaves its ``bound[j]`` (``diverged[q, j]`` marks the loops that did); from
    then on every loop's error is held at its bound and the state rests at the start.
    Costs ``(rows, C, 6)`` as :func:`auvtune.sim.kernel._simulate_blocks`: IAE, ISE, ITAE,
    ITSE of each true error, total variation and sum of squares of each command.
    ``histories`` (2 C + 4, rows, T) with ``record``: each output, each command, the fin's
    unclipped thrust and roll-moment demands, roll and pitch (NaN from divergence on).
    """
    for block in prange(scenario.size // NL_LANES):
        _run_block(block, x0, held, command_index, output_index, wave_index, bias, operating,
                   kp, ki, kdn, scenario, law, substeps, u_min, u_max, latency, noise,
                   noisy, reference, current, wave, bound, step_index, band, model, costs,
                   diverged, divergence_step, last_outside, record, histories)
