"""The loop as the simulator steps it: the loop plant discretised by an exact zero-order hold
and put in real Schur form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from auvtune.loop.plants import LoopPlant
from auvtune.model.linalg import minimal_realisation

__all__ = ["DiscreteLoop", "discretise"]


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
