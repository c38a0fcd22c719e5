"""Batched closed-loop simulation: every candidate of a population on every scenario at once.

This is the GA's hot path. The loop plant is discretised once (exact zero-order hold); the
states of all ``P`` candidates times ``S`` scenarios are one ``(P*S, n)`` array stepped
together, with the sampled PID of :mod:`auvtune.pid` (saturation and clamping anti-windup
optional). No python-control call happens inside the time loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from auvtune.cost import integral_costs
from auvtune.loops import LoopPlant

__all__ = ["DiscreteLoop", "Scenarios", "BatchResult", "discretise", "simulate_batch"]

# |e| beyond this multiple of the scenario's scale counts as divergence (see auvtune.cost)
ERROR_BOUND_FACTOR = 1e3


@dataclass(frozen=True)
class DiscreteLoop:
    """Zero-order-hold discretisation of a loop plant: x+ = Ad x + bu u + bd d, y = c x."""

    ad: np.ndarray
    bu: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    dt: float
    limit: float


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
    """Costs ``(P, S)`` of every candidate on every scenario, and optional trajectories."""

    costs: dict[str, np.ndarray]
    diverged: np.ndarray
    divergence_time: np.ndarray
    outputs: np.ndarray | None = None
    controls: np.ndarray | None = None


def discretise(loop: LoopPlant, dt: float) -> DiscreteLoop:
    """Exact zero-order-hold discretisation of the loop plant (one matrix exponential)."""
    a, b, c = loop.plant.A, loop.plant.B, loop.plant.C
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    phi = scipy.linalg.expm(block * dt)
    return DiscreteLoop(
        ad=phi[:n, :n],
        bu=phi[:n, n].copy(),
        bd=phi[:n, n + 1].copy(),
        c=np.asarray(c[0]).copy(),
        dt=dt,
        limit=loop.limit,
    )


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
        Keep the output and control histories ``(P, S, T)``.
    """
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    time, dt = scenarios.time, model.dt
    steps = time.size
    rows = n_cand * n_scen
    kp = np.repeat(gains[:, 0], n_scen)
    ki = np.repeat(gains[:, 1], n_scen)
    kdn = np.repeat(gains[:, 2] * filter_bandwidth, n_scen)
    decay = math.exp(-filter_bandwidth * dt)
    # time-major (T, rows) so each step reads and writes contiguous rows; row = cand * S + s
    reference = np.ascontiguousarray(np.tile(scenarios.reference.T, (1, n_cand)))
    disturbance = np.ascontiguousarray(np.tile(scenarios.disturbance.T, (1, n_cand)))
    n = model.ad.shape[0]
    limit = model.limit
    # One matmul per step: z = [x, u, d] times [[Ad^T | Ad^T c], [bu | bu.c], [bd | bd.c]]
    # gives the next state and the next output together.
    step_matrix = np.vstack([model.ad.T, model.bu, model.bd])
    step_matrix = np.column_stack([step_matrix, step_matrix @ model.c])
    z = np.zeros((rows, n + 2))
    advanced = np.zeros((rows, n + 1))
    y = np.zeros(rows)
    integral = np.zeros(rows)
    filt = np.zeros(rows)
    error = np.empty((steps, rows))
    controls = np.empty((steps, rows)) if record else None
    outputs = np.empty((steps, rows)) if record else None
    diverged = np.zeros(rows, dtype=bool)
    divergence_step = np.full(rows, steps)
    bound = scenarios.error_bound
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            e = reference[k] - y
            u = kp * e + ki * integral + kdn * (e - filt)
            if saturate:
                u_sat = np.minimum(np.maximum(u, -limit), limit)
                # clamping: integrate unless saturated with the error pushing further out
                integrate = (u == u_sat) | (e * u < 0)
                integral += np.where(integrate, e * dt, 0.0)
                u = u_sat
            else:
                integral += e * dt
            filt = decay * filt + (1.0 - decay) * e
            error[k] = e
            if record:
                outputs[k] = y
                controls[k] = u
            z[:, n] = u
            z[:, n + 1] = disturbance[k]
            np.matmul(z, step_matrix, out=advanced)
            z[:, :n] = advanced[:, :n]
            y = advanced[:, n].copy()
            if k % 25 == 24 or k == steps - 1:
                bad = ~np.isfinite(e) | (np.abs(e) > bound)
                new = bad & ~diverged
                if new.any():
                    divergence_step[new] = k
                    diverged |= new
                    z[new] = 0.0  # keep the numbers finite; the run is already penalised
                    y[new] = 0.0
                    integral[new] = 0.0
                    filt[new] = 0.0
    # a diverged run's error is held at the bound: its cost stays finite (and is penalised)
    error = np.clip(np.where(np.isfinite(error), error, bound), -bound, bound).T
    costs = {
        name: value.reshape(n_cand, n_scen) for name, value in integral_costs(error, time).items()
    }
    shape = (n_cand, n_scen)
    return BatchResult(
        costs=costs,
        diverged=diverged.reshape(shape),
        divergence_time=(divergence_step * dt).reshape(shape),
        outputs=outputs.T.reshape(n_cand, n_scen, steps) if record else None,
        controls=controls.T.reshape(n_cand, n_scen, steps) if record else None,
    )
