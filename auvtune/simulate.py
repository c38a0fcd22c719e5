"""Batched closed-loop simulation: every candidate of a population on every scenario at once.

This is the GA's hot path. The loop plant is discretised once (exact zero-order hold); all
``P`` candidates times ``S`` scenarios are stepped with the sampled PID of
:mod:`auvtune.pid` (saturation and clamping anti-windup optional) by one compiled kernel
(numba), which accumulates the four integral costs as it goes, so no history is stored
unless asked for. No python-control call happens inside the time loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from numba import njit

from auvtune.linalg import minimal_realisation
from auvtune.loops import LoopPlant
from auvtune.metrics import RECOVERY_BAND

__all__ = ["DiscreteLoop", "Scenarios", "BatchResult", "discretise", "simulate_batch"]

_COST_ORDER = ("iae", "ise", "itae", "itse", "control_tv", "control_rms")
DERIVATIVE_MODES = ("error", "measurement")

# |e| beyond this multiple of the scenario's scale counts as divergence (see auvtune.cost)
ERROR_BOUND_FACTOR = 1e3


@dataclass(frozen=True)
class DiscreteLoop:
    """Zero-order-hold discretisation of a loop plant: x+ = Ad x + bu u + bd d, y = c x.

    ``first_column[i]`` is the first non-zero column of row i of ``ad``: the matrix is in
    real Schur form (quasi upper triangular), so the kernel skips the zeros below it.
    """

    ad: np.ndarray
    bu: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    dt: float
    limit: float
    first_column: np.ndarray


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


def discretise(loop: LoopPlant, dt: float) -> DiscreteLoop:
    """Exact zero-order-hold discretisation of the loop plant, in few and cheap states.

    The plant is first reduced to its minimal realisation (the velocity loop's roll states,
    for one, do not reach its output), discretised with one matrix exponential, and put in
    real Schur form by an orthogonal change of state: the same input-output map with about
    half the multiplications per step.
    """
    a, b, c = minimal_realisation(loop.plant.A, loop.plant.B, loop.plant.C)
    a_d, b_d, *_ = scipy.signal.cont2discrete((a, b, c, np.zeros((1, 2))), dt, "zoh")
    schur, z = scipy.linalg.schur(a_d, output="real")
    schur = np.triu(schur, -1)  # rounding below the quasi-triangle is exactly zero now
    first = [i - 1 if i > 0 and schur[i, i - 1] != 0.0 else i for i in range(len(schur))]
    return DiscreteLoop(
        ad=np.ascontiguousarray(schur),
        bu=z.T @ b_d[:, 0],
        bd=z.T @ b_d[:, 1],
        c=z.T @ np.asarray(c[0]),
        dt=dt,
        limit=loop.limit,
        first_column=np.array(first, dtype=np.int64),
    )


@njit(cache=True)
def _simulate_rows(ad, first_column, bu, bd, c, kp, ki, kdn, decay, dt, limit, saturate,
                   reference, disturbance, n_scen, bound, record, costs, diverged,
                   divergence_step, outputs, controls, setpoint_weight, on_measurement,
                   noise, noisy, step_index, band, last_outside):  # pragma: no cover - numba
    """Step every (candidate, scenario) row through the horizon; row = cand * n_scen + s.

    Accumulates IAE, ISE, ITAE, ITSE of the true error r - y (rectangle rule,
    :mod:`auvtune.cost`), the total variation of the actuator command,
    sum |u_k - u_(k-1)|, and sum u_k^2 in ``costs``.
    After divergence the error is held at ``bound`` for the rest of the horizon.
    The controller sees y_m = y + noise: proportional on b r - y_m, integral on r - y_m,
    derivative on r - y_m (error) or -y_m (measurement). ``last_outside[row]`` is the
    last sample at or after ``step_index`` with |r - y| > band |r| (-1: none).
    """
    rows = kp.size
    n = ad.shape[0]
    steps = reference.shape[1]
    for row in range(rows):
        s = row % n_scen
        x = np.zeros(n)
        x_next = np.zeros(n)
        y = 0.0
        integral = 0.0
        filt = 0.0
        iae = ise = itae = itse = total_variation = square_sum = 0.0
        u_previous = 0.0
        for k in range(steps):
            t = k * dt
            r = reference[s, k]
            e = r - y
            if not (abs(e) <= bound):  # also catches NaN and inf
                diverged[row] = True
                divergence_step[row] = k
                for j in range(k, steps):
                    tj = j * dt
                    iae += bound * dt
                    ise += bound * bound * dt
                    itae += tj * bound * dt
                    itse += tj * bound * bound * dt
                    if record:
                        outputs[row, j] = np.nan
                        controls[row, j] = np.nan
                break
            if step_index >= 0 and k >= step_index and abs(e) > band * abs(r):
                last_outside[row] = k
            y_m = y + noise[s, k] if noisy else y
            e_m = r - y_m  # the error the controller sees (e itself without noise)
            e_d = -y_m if on_measurement else e_m
            u = kp[row] * (setpoint_weight * r - y_m) + ki[row] * integral + kdn[row] * (
                e_d - filt)
            if saturate:
                u_sat = min(max(u, -limit), limit)
                # clamping: integrate unless saturated with the error pushing further out
                if u_sat == u or e_m * u < 0.0:
                    integral += e_m * dt
                u = u_sat
            else:
                integral += e_m * dt
            filt = decay * filt + (1.0 - decay) * e_d
            square_sum += u * u
            ae = abs(e)
            iae += ae * dt
            ise += e * e * dt
            itae += t * ae * dt
            itse += t * e * e * dt
            if k > 0:
                total_variation += abs(u - u_previous)
            u_previous = u
            if record:
                outputs[row, k] = y
                controls[row, k] = u
            d = disturbance[s, k]
            y = 0.0
            for i in range(n):
                acc = bu[i] * u + bd[i] * d
                for j in range(first_column[i], n):
                    acc += ad[i, j] * x[j]
                x_next[i] = acc
                y += c[i] * acc
            x, x_next = x_next, x
        costs[row, 0] = iae
        costs[row, 1] = ise
        costs[row, 2] = itae
        costs[row, 3] = itse
        costs[row, 4] = total_variation
        costs[row, 5] = square_sum


def _recovery_time(last_outside, diverged, step_index, steps, dt) -> np.ndarray:
    """Recovery time [s] from the kernel's last sample outside the 2 % band."""
    if step_index < 0:
        return np.full(last_outside.shape, np.nan)
    recovery = np.where(last_outside < 0, 0.0, (last_outside + 1 - step_index) * dt)
    return np.where(diverged | (last_outside == steps - 1), np.inf, recovery)


def simulate_batch(
    model: DiscreteLoop,
    gains: np.ndarray,
    scenarios: Scenarios,
    *,
    filter_bandwidth: float,
    saturate: bool = True,
    record: bool = False,
    setpoint_weight: float = 1.0,
    derivative: str = "error",
) -> BatchResult:
    """Simulate ``P`` gain sets on ``S`` scenarios together.

    Parameters
    ----------
    model : DiscreteLoop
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
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    steps = scenarios.time.size
    rows = n_cand * n_scen
    costs = np.zeros((rows, len(_COST_ORDER)))
    diverged = np.zeros(rows, dtype=np.bool_)
    divergence_step = np.full(rows, steps, dtype=np.int64)
    shape_rec = (rows, steps) if record else (1, 1)
    outputs = np.zeros(shape_rec)
    controls = np.zeros(shape_rec)
    noisy = scenarios.noise is not None
    noise = np.ascontiguousarray(scenarios.noise) if noisy else np.zeros((1, 1))
    last_outside = np.full(rows, -1, dtype=np.int64)
    _simulate_rows(
        np.ascontiguousarray(model.ad), model.first_column, model.bu, model.bd, model.c,
        np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
        np.repeat(gains[:, 2] * filter_bandwidth, n_scen),
        math.exp(-filter_bandwidth * model.dt), model.dt, model.limit, saturate,
        np.ascontiguousarray(scenarios.reference), np.ascontiguousarray(scenarios.disturbance),
        n_scen, scenarios.error_bound, record, costs, diverged, divergence_step, outputs,
        controls, float(setpoint_weight), derivative == "measurement", noise, noisy,
        scenarios.step_index, RECOVERY_BAND, last_outside,
    )
    costs[:, 5] = np.sqrt(costs[:, 5] / steps)
    shape = (n_cand, n_scen)
    return BatchResult(
        costs={name: costs[:, i].reshape(shape) for i, name in enumerate(_COST_ORDER)},
        diverged=diverged.reshape(shape),
        divergence_time=(divergence_step * model.dt).reshape(shape),
        recovery_time=_recovery_time(last_outside, diverged, scenarios.step_index, steps,
                                     model.dt).reshape(shape),
        outputs=outputs.reshape(n_cand, n_scen, steps) if record else None,
        controls=controls.reshape(n_cand, n_scen, steps) if record else None,
    )
