"""Spectral radius of many candidates' sampled closed loops at once
(:func:`spectral_radii`): the loop in a Hessenberg form made once per plant, LAPACK's
Hessenberg QR algorithm per candidate, candidates in parallel.

The closed-loop matrix of :func:`auvtune.loop.frequency.closed_loop_matrices` is a fixed
matrix plus a rank-one term in the gains, ``F + beta k(g)^T``: ``beta = [b; 0; 0]`` is
where the command enters, ``k(g)`` is affine in ``(K_p, K_i, K_d)``. An orthogonal change
of state ``Q`` with ``Q^T beta = gamma e_1`` that reduces ``F`` to upper Hessenberg form
``H`` (a reflection that takes ``beta`` to ``e_1``, then the usual reduction, which leaves
``e_1`` alone) turns every candidate's matrix into ``H + gamma e_1 (Q^T k(g))^T``: Hessenberg
again, its first row the only one that depends on the gains. Each candidate's eigenvalues
are then those of LAPACK's ``dhseqr`` (what ``numpy.linalg.eigvals`` runs after balancing
and its own reduction, which this form makes unnecessary): the same spectral radius to
~1e-12 relative for gains over four decades around the baselines (balancing first changes
nothing measurable there), at a third to a quarter of the cost. Without
integral gain the integrator's eigenvalue 1 is replaced by 0 (another ``F``, made as well).
LAPACK is scipy's, called from compiled code through ``scipy.linalg.cython_lapack``.
"""

from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit, prange
from numba.extending import get_cython_function_address

from auvtune.loop.discrete import DiscreteLoop

__all__ = ["HessenbergLoop", "hessenberg_loop", "spectral_radii"]

_POINTER = ctypes.c_void_p


@functools.cache  # a constant of the process: scipy's routine at its fixed address
def _lapack(name: str, arguments: int):
    """scipy's LAPACK routine ``name`` as a ctypes function that compiled code can call."""
    address = get_cython_function_address("scipy.linalg.cython_lapack", name)
    return ctypes.CFUNCTYPE(None, *[_POINTER] * arguments)(address)


@dataclass(frozen=True)
class HessenbergLoop:
    """A plant's closed loop in Hessenberg form for one derivative filter (see
    :func:`hessenberg_loop`).

    ``hessenberg[v]`` is ``H`` and ``first_row[v]`` the weights ``(3, m)`` of
    ``(K_p, K_i, K_d)`` in its first row, ``v = 0`` with integral gain, ``v = 1`` without.
    """

    hessenberg: np.ndarray  # (2, m, m), m = plant order + 2
    first_row: np.ndarray  # (2, 3, m)

    def matrices(self, gains: np.ndarray) -> np.ndarray:
        """Every candidate's closed-loop matrix ``(P, m, m)`` in this form (for tests)."""
        variant = (np.asarray(gains)[:, 1] == 0.0).astype(int)
        out = self.hessenberg[variant].copy()
        out[:, 0, :] += np.einsum("pg,pgm->pm", gains, self.first_row[variant])
        return out


def hessenberg_loop(model: DiscreteLoop, filter_bandwidth: float) -> HessenbergLoop:
    """The closed loop of ``model`` with the sampled PID, in the form of the module docstring.

    Parameters
    ----------
    model : DiscreteLoop
    filter_bandwidth : float
        Derivative filter N [rad/s].
    """
    n = model.ad.shape[0]
    m = n + 2
    a = math.exp(-filter_bandwidth * model.dt)
    b, c = model.bu, model.c
    beta = np.concatenate([b, [0.0, 0.0]])
    reflector = beta.copy()
    reflector[0] += math.copysign(np.linalg.norm(beta), beta[0])
    reflector /= np.linalg.norm(reflector)
    householder = np.eye(m) - 2.0 * np.outer(reflector, reflector)  # beta -> -+|beta| e_1
    # k(g) = -(K_p + K_d N) [c, 0, 0] + K_i e_n - K_d N e_(n+1), per gain
    output = np.concatenate([c, [0.0, 0.0]])
    unit = np.eye(m)
    gain_rows = np.array([-output, unit[n], -filter_bandwidth * (output + unit[n + 1])])
    forms, rows = [], []
    for integrator in (1.0, 0.0):
        fixed = np.zeros((m, m))
        fixed[:n, :n] = model.ad
        fixed[n, :n] = -model.dt * c
        fixed[n, n] = integrator
        fixed[n + 1, :n] = -(1.0 - a) * c
        fixed[n + 1, n + 1] = a
        hessenberg, q = scipy.linalg.hessenberg(householder @ fixed @ householder, calc_q=True)
        q = householder @ q
        gamma = float((q.T @ beta)[0])
        forms.append(np.triu(hessenberg, -1))  # exact zeros below the subdiagonal
        rows.append(gamma * gain_rows @ q)
    return HessenbergLoop(hessenberg=np.array(forms), first_row=np.array(rows))


@njit(cache=True, parallel=True)
def _radii(hseqr, hessenberg, first_row, gains, out):  # pragma: no cover - numba
    m = hessenberg.shape[1]
    for r in prange(gains.shape[0]):
        if not (math.isfinite(gains[r, 0]) and math.isfinite(gains[r, 1])
                and math.isfinite(gains[r, 2])):
            out[r] = math.nan  # LAPACK would refuse the matrix, and print why
            continue
        variant = 0 if gains[r, 1] != 0.0 else 1
        h = np.empty((m, m))  # column-major for LAPACK: h[j, i] is row i, column j
        for j in range(m):
            for i in range(m):
                h[j, i] = hessenberg[variant, i, j]
        for j in range(m):
            h[j, 0] += (gains[r, 0] * first_row[variant, 0, j]
                        + gains[r, 1] * first_row[variant, 1, j]
                        + gains[r, 2] * first_row[variant, 2, j])
        real, imaginary = np.empty(m), np.empty(m)
        unused, work = np.empty(1), np.empty(4 * m)
        flags = np.array([ord("E"), ord("N")], dtype=np.uint8)  # eigenvalues only, no Z
        ints = np.array([m, 1, m, m, 1, 4 * m, 0], dtype=np.int32)  # n ilo ihi ldh ldz lwork info
        hseqr(flags[0:].ctypes, flags[1:].ctypes, ints[0:].ctypes, ints[1:].ctypes,
              ints[2:].ctypes, h.ctypes, ints[3:].ctypes, real.ctypes, imaginary.ctypes,
              unused.ctypes, ints[4:].ctypes, work.ctypes, ints[5:].ctypes, ints[6:].ctypes)
        largest = 0.0
        for i in range(m):
            largest = max(largest, math.hypot(real[i], imaginary[i]))
        out[r] = largest if ints[6] == 0 else math.nan


def spectral_radii(form: HessenbergLoop, gains: np.ndarray) -> np.ndarray:
    """Largest |eigenvalue| ``(P,)`` of each candidate's sampled closed loop (< 1: stable).

    NaN where LAPACK fails to converge or the gains are not finite.
    """
    gains = np.ascontiguousarray(gains, dtype=float)
    out = np.empty(gains.shape[0])
    if gains.shape[0]:
        _radii(_lapack("dhseqr", 14), form.hessenberg, form.first_row, gains, out)
    return out
