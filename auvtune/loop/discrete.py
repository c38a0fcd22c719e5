"""The loop as the simulator steps it: the loop plant discretised by an exact zero-order hold,
put in real Schur form, and the controller's latency appended as a delay line."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from auvtune.loop.plants import LoopPlant
from auvtune.loop.surge_drag import SurgeDrag
from auvtune.model.linalg import minimal_realisation

__all__ = ["DiscreteLoop", "discretise"]


@dataclass(frozen=True)
class DiscreteLoop:
    """Zero-order-hold discretisation of a loop plant: x+ = Ad x + bu u + bd d, y = c x.

    ``first_column[i]`` is the first non-zero column of row i of ``ad``: the matrix is in
    real Schur form (quasi upper triangular), so the kernel skips the zeros below it.

    With a latency of ``n`` samples the last ``n`` states are the delay line
    ``w_1 .. w_n`` (``w_1+ = u``, ``w_i+ = w_(i-1)``) and the plant is driven by ``w_n``:
    ``P(z) z^-n``, ``n`` poles at z = 0, still upper triangular. Every analysis of the
    sampled loop and the simulator then see the delay without a formula of their own.
    The command saturates in ``[lower, upper]`` (``limit = max(|lower|, |upper|)``).
    ``surge_drag`` (the loop plant's) adds the quadratic surge drag's correction to the
    disturbance input in simulation (:mod:`auvtune.loop.surge_drag`); the matrices, and so
    every analysis of the sampled loop, are the linear model's.
    """

    ad: np.ndarray
    bu: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    dt: float
    limit: float
    first_column: np.ndarray
    lower: float | None = None
    upper: float | None = None
    latency: int = 0
    surge_drag: SurgeDrag | None = None

    @property
    def bounds(self) -> tuple[float, float]:
        """``(u_min, u_max)``: the command's saturation [actuator unit]."""
        low = -self.limit if self.lower is None else self.lower
        high = self.limit if self.upper is None else self.upper
        return low, high


def discretise(loop: LoopPlant, dt: float, latency: int = 0) -> DiscreteLoop:
    """Exact zero-order-hold discretisation of the loop plant, in few and cheap states.

    The plant is first reduced to its minimal realisation (the velocity loop's roll states,
    for one, do not reach its output), discretised with one matrix exponential, and put in
    real Schur form by an orthogonal change of state: the same input-output map with about
    half the multiplications per step. ``latency`` samples of delay between the command
    and the actuator are appended as a delay line (:class:`DiscreteLoop`).
    """
    a, b, c = minimal_realisation(loop.plant.A, loop.plant.B, loop.plant.C)
    a_d, b_d, *_ = scipy.signal.cont2discrete((a, b, c, np.zeros((1, 2))), dt, "zoh")
    schur, z = scipy.linalg.schur(a_d, output="real")
    schur = np.triu(schur, -1)  # rounding below the quasi-triangle is exactly zero now
    bu, bd, c = z.T @ b_d[:, 0], z.T @ b_d[:, 1], z.T @ np.asarray(c[0])
    if latency:  # states [x, w_n, ..., w_1]: x+ = A x + b w_n, w_n+ = w_(n-1), w_1+ = u
        m, size = schur.shape[0], schur.shape[0] + latency
        ad = np.zeros((size, size))
        ad[:m, :m] = schur
        ad[:m, m] = bu
        ad[m:-1, m + 1:] = np.eye(latency - 1)
        bu = np.zeros(size)
        bu[-1] = 1.0
        bd = np.concatenate([bd, np.zeros(latency)])
        c = np.concatenate([c, np.zeros(latency)])
        schur = ad
    first = [i - 1 if i > 0 and schur[i, i - 1] != 0.0 else i for i in range(len(schur))]
    return DiscreteLoop(
        ad=np.ascontiguousarray(schur),
        bu=bu,
        bd=bd,
        c=c,
        dt=dt,
        limit=loop.limit,
        first_column=np.array(first, dtype=np.int64),
        lower=loop.lower,
        upper=loop.upper,
        latency=int(latency),
        surge_drag=loop.surge_drag,
    )
