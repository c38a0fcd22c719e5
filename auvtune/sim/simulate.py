"""Batched closed-loop simulation: every candidate of a population on every scenario (and
every plant) at once.

This is the GA's hot path. The loop plant is discretised once (exact zero-order hold); all
``P`` candidates times ``K`` plants times ``S`` scenarios are stepped with the sampled PID
of :mod:`auvtune.loop.pid` (saturation and clamping anti-windup optional) by one compiled kernel
(numba), which accumulates the integral costs as it goes, so no history is stored unless
asked for. Rows run in blocks of :data:`LANES` across vector lanes, blocks in parallel
over the cores (:func:`set_threads`); each row does the operations of a one-row scalar
loop in the same order, so results are the same bits for any thread count and row order.
No python-control call happens inside the time loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from auvtune.errors import ConfigError, ModelError
from auvtune.loop.discrete import DiscreteLoop
from auvtune.sim.metrics import RECOVERY_BAND

__all__ = ["Scenarios", "BatchResult", "set_threads", "simulate_batch"]

_COST_ORDER = ("iae", "ise", "itae", "itse", "control_tv", "control_rms")

# |e| beyond this multiple of the scenario's scale counts as divergence (see auvtune.sim.cost)
ERROR_BOUND_FACTOR = 1e3


@dataclass(frozen=True)
class Scenarios:
    """Reference and disturbance signals on a shared time grid.

    Attributes
    ----------
    time : (T,) ndarray [s]
    reference : (S, T) ndarray, in the loop output's unit
    disturbance : (S, T) ndarray, in the disturbance input's unit
    names : list of str, one per scenario
    error_bound : float
        |e| above which a run counts as diverged.
    noise : (S, T) ndarray or None
        Sensor noise added to the measured output (the controller's input only; the costs
        are of the true error r - y).
    step_index : int
        Sample of the disturbance (current) step that recovery times are measured from;
        -1 when the scenarios have no step.
    """

    time: np.ndarray
    reference: np.ndarray
    disturbance: np.ndarray
    names: list[str]
    error_bound: float
    noise: np.ndarray | None = None
    step_index: int = -1


@dataclass(frozen=True)
class BatchResult:
    """Costs ``(P, S)`` of every candidate on every scenario, and optional trajectories.

    ``costs`` holds ``iae, ise, itae, itse``, ``control_tv``, the total variation of the
    actuator command [actuator unit], and ``control_rms``, its root mean square [actuator
    unit]. ``recovery_time`` [s] runs from the disturbance step to the last sample at which
    |e| was outside 2 % of |r| plus one sample (0 if it never left the band, ``inf`` if it
    is still outside at the end or diverged; NaN without a step).
    """

    costs: dict[str, np.ndarray]
    diverged: np.ndarray
    divergence_time: np.ndarray
    recovery_time: np.ndarray | None = None
    outputs: np.ndarray | None = None
    controls: np.ndarray | None = None


# Rows stepped together by one thread. Each of the kernel's per-row loops runs over the
# LANES rows of a block, with a constant trip count long enough that the compiler vectorises
# it (8 float64 per AVX-512 register) instead of unrolling it into scalar code.
LANES = 64
# per-lane quantities of a block, each a LANES-long slice of one buffer, so that the
# compiler sees constant, disjoint offsets into one array (no aliasing to check)
(_Y, _INTEGRAL, _FILTER, _U, _IAE, _ISE, _ITAE, _ITSE, _TV, _SQUARES, _DEAD, _DEAD_AT,
 _OUTSIDE, _KP, _KI, _KDN, _R, _D, _NOISE, _FIELDS) = range(20)


@njit(cache=True)
def _step_block(ad, first_column, n, bu, bd, c, limit, kp, ki, kdn, scenario, decay, dt,
                saturate, reference, disturbance, bound, costs, diverged, divergence_step,
                record, outputs, controls, first_row, setpoint_weight, on_measurement, noise,
                noisy, step_index, band, last_outside):  # pragma: no cover - numba
    """Step the LANES rows of one block (one plant) through the horizon; see
    :func:`_simulate_blocks`."""
    steps = reference.shape[1]
    n_max = ad.shape[0]
    lanes = LANES
    buf = np.zeros(_FIELDS * lanes)
    x = np.zeros((n_max, lanes))  # state i of every lane
    x_next = np.zeros((n_max, lanes))
    for lane in range(lanes):
        buf[_KP * lanes + lane] = kp[lane]
        buf[_KI * lanes + lane] = ki[lane]
        buf[_KDN * lanes + lane] = kdn[lane]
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
            for lane in range(bounds[run], bounds[run + 1]):
                buf[_R * lanes + lane] = r_k
                buf[_D * lanes + lane] = d_k
                buf[_NOISE * lanes + lane] = n_k
        for lane in range(lanes):
            y = buf[_Y * lanes + lane]
            r = buf[_R * lanes + lane]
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
            integral = buf[_INTEGRAL * lanes + lane]
            v = buf[_KP * lanes + lane] * (setpoint_weight * r - y_m) + \
                buf[_KI * lanes + lane] * integral + buf[_KDN * lanes + lane] * (e_d - filt)
            if saturate:
                v_sat = min(max(v, -limit), limit)
                # clamping: integrate unless saturated with the error pushing further out
                push = (v_sat == v) | (e_m * v < 0.0)
                integral = integral + e_m * dt if push else integral
                v = v_sat
            else:
                integral = integral + e_m * dt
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
def _simulate_blocks(ad, first_column, order, bu, bd, c, limit, kp, ki, kdn, scenario, decay,
                     dt, saturate, reference, disturbance, bound, record, costs, diverged,
                     divergence_step, outputs, controls, setpoint_weight, on_measurement,
                     noise, noisy, step_index, band, last_outside):  # pragma: no cover - numba
    """Step every (plant, row) through the horizon, LANES rows per block, blocks in parallel.

    Kernel row ``p * W + q`` is plant p's row q (``W = kp.size``, a multiple of LANES),
    the candidate-scenario pair the caller put there (``scenario[q]`` is its scenario, its
    gains are ``kp[q], ki[q], kdn[q]``). A block is LANES consecutive rows of one plant, so
    the plant's matrices are shared by the block and every per-row update runs across its
    rows in vector lanes. Every row does exactly the operations of a scalar, one-row
    kernel in the same order (branches become selects per lane; no sum across rows), so a
    row's result does not depend on its block, its thread or the number of threads.

    Accumulates IAE, ISE, ITAE, ITSE of the true error r - y (rectangle rule,
    :mod:`auvtune.sim.cost`), the total variation of the actuator command,
    sum |u_k - u_(k-1)|, and sum u_k^2 in ``costs``.
    After divergence the error is held at ``bound`` for the rest of the horizon.
    The controller sees y_m = y + noise: proportional on b r - y_m, integral on r - y_m,
    derivative on r - y_m (error) or -y_m (measurement). ``last_outside[row]`` is the
    last sample at or after ``step_index`` with |r - y| > band |r| (-1: none).
    """
    width = kp.size
    per_plant = width // LANES
    for block in prange(ad.shape[0] * per_plant):
        plant = block // per_plant
        q = (block % per_plant) * LANES
        _step_block(ad[plant], first_column[plant], order[plant], bu[plant], bd[plant],
                    c[plant], limit[plant], kp[q:q + LANES], ki[q:q + LANES],
                    kdn[q:q + LANES], scenario[q:q + LANES], decay, dt, saturate, reference,
                    disturbance, bound, costs, diverged, divergence_step, record, outputs,
                    controls, block * LANES, setpoint_weight, on_measurement, noise, noisy,
                    step_index, band, last_outside)


def _recovery_time(last_outside, diverged, step_index, steps, dt) -> np.ndarray:
    """Recovery time [s] from the kernel's last sample outside the 2 % band."""
    if step_index < 0:
        return np.full(last_outside.shape, np.nan)
    recovery = np.where(last_outside < 0, 0.0, (last_outside + 1 - step_index) * dt)
    return np.where(diverged | (last_outside == steps - 1), np.inf, recovery)


def set_threads(threads: int | None) -> int:
    """Use ``threads`` cores for the evaluator (``None``: all that numba may use, i.e. the
    cores or the environment variable ``NUMBA_NUM_THREADS``); returns the number in use.

    The results do not depend on it: rows never share a sum.

    Raises
    ------
    ConfigError
        Unless ``1 <= threads <= NUMBA_NUM_THREADS``.
    """
    most = numba.config.NUMBA_NUM_THREADS
    if threads is None:
        threads = most
    if not 1 <= threads <= most:
        raise ConfigError(f"--threads must be between 1 and {most} (the cores, or "
                          f"NUMBA_NUM_THREADS), got {threads}")
    numba.set_num_threads(threads)
    return threads


def _stack(models: Sequence[DiscreteLoop]) -> tuple[np.ndarray, ...]:
    """The plants' matrices zero-padded to the largest order, one leading index per plant."""
    if len({m.dt for m in models}) != 1:
        raise ModelError("simulate_batch: all plants need the same sample time dt")
    count, n_max = len(models), max(m.ad.shape[0] for m in models)
    ad = np.zeros((count, n_max, n_max))
    vectors = np.zeros((3, count, n_max))
    first = np.zeros((count, n_max), dtype=np.int64)
    for p, m in enumerate(models):
        n = m.ad.shape[0]
        ad[p, :n, :n] = m.ad
        vectors[:, p, :n] = m.bu, m.bd, m.c
        first[p, :n] = m.first_column
    order = np.array([m.ad.shape[0] for m in models], dtype=np.int64)
    limit = np.array([m.limit for m in models], dtype=float)
    return ad, first, order, vectors[0], vectors[1], vectors[2], limit


def simulate_batch(
    model: DiscreteLoop | Sequence[DiscreteLoop],
    gains: np.ndarray,
    scenarios: Scenarios,
    *,
    filter_bandwidth: float,
    saturate: bool = True,
    record: bool = False,
    setpoint_weight: float = 1.0,
    derivative: str = "error",
) -> BatchResult:
    """Simulate ``P`` gain sets on ``S`` scenarios (and ``K`` plants) together.

    All rows run in one compiled, multi-threaded call (see :func:`set_threads`); each row's
    result is bit-identical whatever the thread count and the other rows.

    Parameters
    ----------
    model : DiscreteLoop or sequence of DiscreteLoop
        One loop plant, or ``K`` plants sharing ``dt`` (e.g. a nominal and perturbed
        vehicles, or operating points). Plants of different order are zero-padded; each is
        stepped with its own order and Schur structure. With a sequence, every array of
        the result gains a plant axis: ``(P, K, S)`` instead of ``(P, S)``.
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    scenarios : Scenarios
    filter_bandwidth : float
        Derivative filter N [rad/s].
    saturate : bool
        Clip the actuator at +-limit with clamping anti-windup; off gives the linear loop.
    record : bool
        Keep the output and control histories ``(P, S, T)`` (NaN after divergence).
    setpoint_weight : float
        b of the proportional term Kp (b r - y); 1 is the error.
    derivative : {"error", "measurement"}
        What the derivative term differentiates: the error r - y, or -y (no kick on a
        reference step). ``"error"`` with ``b = 1`` is the textbook parallel PID.
    """
    models = [model] if isinstance(model, DiscreteLoop) else list(model)
    if not models:
        raise ModelError("simulate_batch: no plant given")
    dt = models[0].dt
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    n_plants = len(models)
    steps = scenarios.time.size
    # a plant's rows q = s * P + i, padded to whole blocks with copies of row 0 (dropped)
    used = n_scen * n_cand
    width = -(-used // LANES) * LANES
    q = np.arange(width)
    q[used:] = 0
    scenario, candidate = np.divmod(q, n_cand)
    rows = n_plants * width
    costs = np.zeros((rows, len(_COST_ORDER)))
    diverged = np.zeros(rows, dtype=np.bool_)
    divergence_step = np.full(rows, steps, dtype=np.int64)
    shape_rec = (rows, steps) if record else (1, 1)
    outputs = np.zeros(shape_rec)
    controls = np.zeros(shape_rec)
    noisy = scenarios.noise is not None
    noise = np.ascontiguousarray(scenarios.noise) if noisy else np.zeros((1, 1))
    last_outside = np.full(rows, -1, dtype=np.int64)
    _simulate_blocks(
        *_stack(models), gains[candidate, 0], gains[candidate, 1],
        gains[candidate, 2] * filter_bandwidth, scenario, math.exp(-filter_bandwidth * dt), dt,
        saturate, np.ascontiguousarray(scenarios.reference),
        np.ascontiguousarray(scenarios.disturbance), scenarios.error_bound, record, costs,
        diverged, divergence_step, outputs, controls, float(setpoint_weight),
        derivative == "measurement", noise, noisy, scenarios.step_index, RECOVERY_BAND,
        last_outside,
    )
    costs[:, 5] = np.sqrt(costs[:, 5] / steps)
    recovery = _recovery_time(last_outside, diverged, scenarios.step_index, steps, dt)

    def arrange(values: np.ndarray) -> np.ndarray:
        """Kernel rows (K, width, ...) -> (P, K, S, ...), or (P, S, ...) for one plant."""
        values = values.reshape(n_plants, width, *values.shape[1:])[:, :used]
        values = np.moveaxis(values.reshape(n_plants, n_scen, n_cand, *values.shape[2:]), 2, 0)
        return np.ascontiguousarray(values[:, 0] if isinstance(model, DiscreteLoop) else values)

    return BatchResult(
        costs={name: arrange(costs[:, i]) for i, name in enumerate(_COST_ORDER)},
        diverged=arrange(diverged),
        divergence_time=arrange(divergence_step * dt),
        recovery_time=arrange(recovery),
        outputs=arrange(outputs) if record else None,
        controls=arrange(controls) if record else None,
    )
