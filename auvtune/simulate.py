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

__all__ = ["DiscreteLoop", "Scenarios", "BatchResult", "discretise", "simulate_batch"]

_COST_ORDER = ("iae", "ise", "itae", "itse", "control_tv")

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
    """

    time: np.ndarray
    reference: np.ndarray
    disturbance: np.ndarray
    names: list[str]
    error_bound: float


@dataclass(frozen=True)
class BatchResult:
    """Costs ``(P, S)`` of every candidate on every scenario, and optional trajectories.

    ``costs`` holds ``iae, ise, itae, itse`` and ``control_tv``, the total variation of the
    actuator command [actuator unit].
    """

    costs: dict[str, np.ndarray]
    diverged: np.ndarray
    divergence_time: np.ndarray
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
                   divergence_step, outputs, controls):  # pragma: no cover - compiled by numba
    """Step every (candidate, scenario) row through the horizon; row = cand * n_scen + s.

    Accumulates IAE, ISE, ITAE, ITSE (rectangle rule, :mod:`auvtune.cost`) and the total
    variation of the actuator command, sum |u_k - u_(k-1)|, in ``costs``.
    After divergence the error is held at ``bound`` for the rest of the horizon.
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
        iae = ise = itae = itse = total_variation = 0.0
        u_previous = 0.0
        for k in range(steps):
            t = k * dt
            e = reference[s, k] - y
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
            u = kp[row] * e + ki[row] * integral + kdn[row] * (e - filt)
            if saturate:
                u_sat = min(max(u, -limit), limit)
                # clamping: integrate unless saturated with the error pushing further out
                if u_sat == u or e * u < 0.0:
                    integral += e * dt
                u = u_sat
            else:
                integral += e * dt
            filt = decay * filt + (1.0 - decay) * e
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


def simulate_batch(
    model: DiscreteLoop,
    gains: np.ndarray,
    scenarios: Scenarios,
    *,
    filter_bandwidth: float,
    saturate: bool = True,
    record: bool = False,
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
    _simulate_rows(
        np.ascontiguousarray(model.ad), model.first_column, model.bu, model.bd, model.c,
        np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
        np.repeat(gains[:, 2] * filter_bandwidth, n_scen),
        math.exp(-filter_bandwidth * model.dt), model.dt, model.limit, saturate,
        np.ascontiguousarray(scenarios.reference), np.ascontiguousarray(scenarios.disturbance),
        n_scen, scenarios.error_bound, record, costs, diverged, divergence_step, outputs,
        controls,
    )
    shape = (n_cand, n_scen)
    return BatchResult(
        costs={name: costs[:, i].reshape(shape) for i, name in enumerate(_COST_ORDER)},
        diverged=diverged.reshape(shape),
        divergence_time=(divergence_step * model.dt).reshape(shape),
        outputs=outputs.reshape(n_cand, n_scen, steps) if record else None,
        controls=controls.reshape(n_cand, n_scen, steps) if record else None,
    )
