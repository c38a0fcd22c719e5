"""The compiled kernel of :mod:`auvtune.sim.simulate`: blocks of :data:`LANES` rows
(candidate-scenario pairs of one plant) stepped through the horizon with the sampled PID,
the integral costs accumulated on the way; blocks in parallel over the cores, or a single
block in the calling thread.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from auvtune.loop.sampled_pid import read_law
from auvtune.loop.surge_drag import drag_current

__all__ = ["LANES"]

# Rows stepped together by one thread. Each of the kernel's per-row loops runs over the
# LANES rows of a block, with a constant trip count long enough that the compiler vectorises
# it (8 float64 per AVX-512 register) instead of unrolling it into scalar code.
LANES = 64
# per-lane quantities of a block, each a LANES-long slice of one buffer, so that the
# compiler sees constant, disjoint offsets into one array (no aliasing to check)
(_Y, _INTEGRAL, _FILTER, _U, _IAE, _ISE, _ITAE, _ITSE, _TV, _SQUARES, _DEAD, _DEAD_AT,
 _OUTSIDE, _KP, _KI, _KDN, _R, _D, _NOISE, _CURRENT, _FIELDS) = range(21)


@njit(cache=True)
def _step_block(ad, first_column, n, bu, bd, c, lower, upper, drag, gains, scenario, law,
                reference, disturbance, noise, noisy, current, bound, step_index, band,
                record, costs, diverged, divergence_step, last_outside, outputs, controls,
                first_row):  # pragma: no cover - numba
    """Step the LANES rows of one block (one plant) through the horizon; see
    :func:`_simulate_blocks`."""
    (dt, decay, setpoint_weight, on_measurement, saturate, backcalc,
     tracking_gain) = read_law(law)  # the record of auvtune.loop.sampled_pid.LAW_FIELDS
    # the quadratic surge drag's correction as a current, drag_gain (|u_r| - U) u_r
    drag_gain, cruise = drag[0], drag[1]
    dragged = drag_gain != 0.0
    steps = reference.shape[1]
    n_max = ad.shape[0]
    lanes = LANES
    buf = np.zeros(_FIELDS * lanes)
    x = np.zeros((n_max, lanes))  # state i of every lane
    x_next = np.zeros((n_max, lanes))
    for lane in range(lanes):
        buf[_KP * lanes + lane] = gains[lane, 0]
        buf[_KI * lanes + lane] = gains[lane, 1]
        buf[_KDN * lanes + lane] = gains[lane, 2]
        buf[_DEAD_AT * lanes + lane] = steps
        buf[_OUTSIDE * lanes + lane] = -1.0
    bounds = np.zeros(lanes + 1, dtype=np.int64)  # lanes bounds[m]:bounds[m + 1] share s
    runs = 0
    for lane in range(1, lanes + 1):
        if lane == lanes or scenario[lane] != scenario[lane - 1]:
            runs += 1
            bounds[runs] = lane
    for k in range(steps):
        t = k * dt
        tracking = step_index >= 0 and k >= step_index
        for run in range(runs):  # the signals of each run of lanes on one scenario
            s = scenario[bounds[run]]
            r_k = reference[s, k]
            d_k = disturbance[s, k]
            n_k = noise[s, k] if noisy else 0.0
            c_k = current[s, k] if dragged else 0.0
            for lane in range(bounds[run], bounds[run + 1]):
                buf[_R * lanes + lane] = r_k
                buf[_D * lanes + lane] = d_k
                buf[_NOISE * lanes + lane] = n_k
                buf[_CURRENT * lanes + lane] = c_k
        for lane in range(lanes):
            y = buf[_Y * lanes + lane]
            r = buf[_R * lanes + lane]
            if dragged:  # held over the sample, from the true speed at its start
                u_r = y - buf[_CURRENT * lanes + lane]
                buf[_D * lanes + lane] = buf[_D * lanes + lane] + \
                    drag_current(u_r, drag_gain, cruise)
            was_dead = buf[_DEAD * lanes + lane] != 0.0
            e = r - y
            gone = was_dead | (not (abs(e) <= bound))  # also catches NaN and inf
            newly = gone & (not was_dead)
            buf[_DEAD_AT * lanes + lane] = k if newly else buf[_DEAD_AT * lanes + lane]
            buf[_DEAD * lanes + lane] = 1.0 if gone else 0.0
            e = bound if gone else e  # after divergence the error is held at the bound
            late = tracking & (not gone) & (abs(e) > band * abs(r))
            buf[_OUTSIDE * lanes + lane] = k if late else buf[_OUTSIDE * lanes + lane]
            y_m = y + buf[_NOISE * lanes + lane] if noisy else y
            e_m = r - y_m  # the error the controller sees (e itself without noise)
            e_d = -y_m if on_measurement else e_m
            filt = buf[_FILTER * lanes + lane]
            # clamping keeps the error's integral I (term ki I); back-calculation the
            # integral term z itself, so that its tracking correction is in actuator units
            integral = buf[_INTEGRAL * lanes + lane]
            ki_lane = buf[_KI * lanes + lane]
            i_term = integral if backcalc else ki_lane * integral
            v = buf[_KP * lanes + lane] * (setpoint_weight * r - y_m) + \
                i_term + buf[_KDN * lanes + lane] * (e_d - filt)
            if saturate:
                v_sat = min(max(v, lower), upper)
                if backcalc:  # z += dt (ki e_m + (u - v) / Tt): continuous in the gains
                    integral = integral + dt * (ki_lane * e_m + tracking_gain * (v_sat - v))
                else:  # clamping: integrate unless saturated with the error pushing out
                    hold = ((v > upper) & (e_m > 0.0)) | ((v < lower) & (e_m < 0.0))
                    integral = integral if hold else integral + e_m * dt
                v = v_sat
            else:
                integral = integral + dt * ki_lane * e_m if backcalc else integral + e_m * dt
            buf[_INTEGRAL * lanes + lane] = integral
            buf[_FILTER * lanes + lane] = decay * filt + (1.0 - decay) * e_d
            squares = buf[_SQUARES * lanes + lane]
            buf[_SQUARES * lanes + lane] = squares if gone else squares + v * v
            ae = abs(e)
            buf[_IAE * lanes + lane] = buf[_IAE * lanes + lane] + ae * dt
            buf[_ISE * lanes + lane] = buf[_ISE * lanes + lane] + e * e * dt
            buf[_ITAE * lanes + lane] = buf[_ITAE * lanes + lane] + t * ae * dt
            buf[_ITSE * lanes + lane] = buf[_ITSE * lanes + lane] + t * e * e * dt
            variation = buf[_TV * lanes + lane]
            step = abs(v - buf[_U * lanes + lane])
            buf[_TV * lanes + lane] = variation if gone | (k == 0) else variation + step
            buf[_U * lanes + lane] = v
        if record:
            for lane in range(lanes):
                dead = buf[_DEAD * lanes + lane] != 0.0
                outputs[first_row + lane, k] = np.nan if dead else buf[_Y * lanes + lane]
                controls[first_row + lane, k] = np.nan if dead else buf[_U * lanes + lane]
        for i in range(n):
            b_u = bu[i]
            b_d = bd[i]
            for lane in range(lanes):
                x_next[i, lane] = b_u * buf[_U * lanes + lane] + b_d * buf[_D * lanes + lane]
            # four terms per pass over the lanes, added in the same order as one by one
            j = first_column[i]
            while j + 3 < n:
                a_0, a_1, a_2, a_3 = ad[i, j], ad[i, j + 1], ad[i, j + 2], ad[i, j + 3]
                for lane in range(lanes):
                    x_next[i, lane] = x_next[i, lane] + a_0 * x[j, lane] + \
                        a_1 * x[j + 1, lane] + a_2 * x[j + 2, lane] + a_3 * x[j + 3, lane]
                j += 4
            while j < n:
                a_0 = ad[i, j]
                for lane in range(lanes):
                    x_next[i, lane] = x_next[i, lane] + a_0 * x[j, lane]
                j += 1
        for lane in range(lanes):
            buf[_Y * lanes + lane] = 0.0
        i = 0
        while i + 3 < n:
            c_0, c_1, c_2, c_3 = c[i], c[i + 1], c[i + 2], c[i + 3]
            for lane in range(lanes):
                buf[_Y * lanes + lane] = buf[_Y * lanes + lane] + c_0 * x_next[i, lane] + \
                    c_1 * x_next[i + 1, lane] + c_2 * x_next[i + 2, lane] + \
                    c_3 * x_next[i + 3, lane]
            i += 4
        while i < n:
            c_0 = c[i]
            for lane in range(lanes):
                buf[_Y * lanes + lane] = buf[_Y * lanes + lane] + c_0 * x_next[i, lane]
            i += 1
        x, x_next = x_next, x
    for lane in range(lanes):
        row = first_row + lane
        costs[row, 0] = buf[_IAE * lanes + lane]
        costs[row, 1] = buf[_ISE * lanes + lane]
        costs[row, 2] = buf[_ITAE * lanes + lane]
        costs[row, 3] = buf[_ITSE * lanes + lane]
        costs[row, 4] = buf[_TV * lanes + lane]
        costs[row, 5] = buf[_SQUARES * lanes + lane]
        diverged[row] = buf[_DEAD * lanes + lane] != 0.0
        divergence_step[row] = int(buf[_DEAD_AT * lanes + lane])
        last_outside[row] = int(buf[_OUTSIDE * lanes + lane])


@njit(cache=True, parallel=True)
def _simulate_blocks(plants, gains, scenario, law, signals, checks, record,
                     results):  # pragma: no cover - numba
    """Step every (plant, row) through the horizon, LANES rows per block, blocks in parallel.

    ``plants`` is ``(ad, first_column, order, bu, bd, c, lower, upper, drag)`` of the
    stacked plants, ``drag[p] = (g, U)`` the quadratic surge drag's correction as a current
    ``g (|u_r| - U) u_r`` added to the disturbance (``g = 0``: none;
    :mod:`auvtune.loop.surge_drag`); ``gains`` (rows, 3) ``[kp, ki, K_d g]`` per kernel
    row and ``scenario`` its scenario; ``law`` the controller's coefficient record
    (:data:`auvtune.loop.sampled_pid.LAW_FIELDS`: dt, the filter's decay, setpoint weight,
    derivative on the measurement, saturation, back-calculation, its tracking gain 1/Tt);
    ``signals`` ``(reference, disturbance, noise, noisy, current)``, ``current`` the
    scenarios' current [m/s] that the drag's water speed ``u_r = y - u_c`` needs;
    ``checks`` ``(bound, step_index, band)``; ``results`` ``(costs, diverged,
    divergence_step, last_outside, outputs, controls)``, written.

    Kernel row ``p * W + q`` is plant p's row q (``W = gains.shape[0]``, a multiple of
    LANES), the candidate-scenario pair the caller put there. A block is LANES consecutive
    rows of one plant, so the plant's matrices are shared by the block and every per-row
    update runs across its rows in vector lanes. Every row does exactly the operations of a
    scalar, one-row kernel in the same order (branches become selects per lane; no sum
    across rows), so a row's result does not depend on its block, its thread or the number
    of threads.

    Accumulates IAE, ISE, ITAE, ITSE of the true error r - y (rectangle rule,
    :mod:`auvtune.sim.cost`), the total variation of the actuator command,
    sum |u_k - u_(k-1)|, and sum u_k^2 in ``costs``.
    After divergence the error is held at ``bound`` for the rest of the horizon.
    The controller sees y_m = y + noise: proportional on b r - y_m, integral on r - y_m,
    derivative on r - y_m (error) or -y_m (measurement); the command saturates in
    ``[lower, upper]`` of its plant, with clamping or back-calculation anti-windup
    (docs/model.md, "The sampled controller"). A latency is a delay line in the plant's
    states (auvtune.loop.discrete). ``last_outside[row]`` is the last sample at or after
    ``step_index`` with |r - y| > band |r| (-1: none).
    """
    per_plant = gains.shape[0] // LANES
    for block in prange(plants[0].shape[0] * per_plant):
        _run_block(block, per_plant, plants, gains, scenario, law, signals, checks, record,
                   results)


@njit(cache=True)
def _run_block(block, per_plant, plants, gains, scenario, law, signals, checks, record,
               results):  # pragma: no cover - numba
    """Block ``block`` of :func:`_simulate_blocks`: plant ``block // per_plant``, its rows
    ``LANES`` from ``(block % per_plant) * LANES``. A batch of a single block calls this
    directly, ``_run_block(0, 1, ...)``, in the calling thread: a parallel region would only
    make it wait for idle threads, which on a busy machine can take longer than the block."""
    ad, first_column, order, bu, bd, c, lower, upper, drag = plants
    reference, disturbance, noise, noisy, current = signals
    bound, step_index, band = checks
    costs, diverged, divergence_step, last_outside, outputs, controls = results
    plant = block // per_plant
    q = (block % per_plant) * LANES
    _step_block(ad[plant], first_column[plant], order[plant], bu[plant], bd[plant],
                c[plant], lower[plant], upper[plant], drag[plant], gains[q:q + LANES],
                scenario[q:q + LANES], law, reference, disturbance, noise, noisy, current,
                bound, step_index, band, record, costs, diverged, divergence_step,
                last_outside, outputs, controls, block * LANES)
