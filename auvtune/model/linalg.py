"""Numerically careful subspace tools shared by the analysis and the simulator."""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["controllable_basis", "minimal_realisation"]

# entries of A below this fraction of |A|_1 are rounding noise (a few hundred ulps)
_NOISE = 1e-13


def controllable_basis(a: np.ndarray, b: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis ``(n, r)`` of the controllable subspace of ``(A, B)``.

    The textbook matrix ``[B, AB, ..., A^(n-1) B]`` (paper Eq. 49) spans the same subspace,
    but its columns grow like ``|A|^k``: with the caudal fin's fast modes its numerical rank
    is wrong for the 15-state coupled system. Here A is balanced first and each new Krylov
    block is orthogonalised against the basis (block Arnoldi) before its rank is taken.
    """
    n = a.shape[0]
    t = _balancing_scale(a)
    # T^-1 A T (powers of two, so exact), in the column-major layout LAPACK returns
    a_bal = np.asfortranarray(a * (t[None, :] / t[:, None]))
    b_bal = b / t[:, None]
    norm_a = max(np.linalg.norm(a_bal, 2), 1.0)
    u, s, _ = np.linalg.svd(b_bal, full_matrices=False)
    block = u[:, s > rtol * max(s.max(initial=0.0), 1e-300)]
    basis = block
    while 0 < block.shape[1] and basis.shape[1] < n:
        w = a_bal @ block / norm_a
        for _ in range(2):  # re-orthogonalise: classical Gram-Schmidt twice is stable
            w -= basis @ (basis.T @ w)
        u, s, _ = np.linalg.svd(w, full_matrices=False)
        block = u[:, s > rtol * np.sqrt(n)]
        basis = np.hstack([basis, block])
    if basis.shape[1] == 0:
        return basis
    q, _ = np.linalg.qr(t[:, None] * basis)  # back to the original coordinates x = T x_bal
    return q


def _balancing_scale(a: np.ndarray) -> np.ndarray:
    """Diagonal of the balancing transformation T (powers of two) of A.

    Entries below ``_NOISE * |A|_1`` are rounding noise (a rotated basis turns an exact zero
    column, such as the roll angle's of a hull without restoring moment, into 1e-16
    entries); balancing would scale that noise up by 1e9 and hide real couplings under the
    rank tolerance, so the scale is computed with them set to zero.
    """
    scale = _NOISE * max(np.linalg.norm(a, 1), np.finfo(float).tiny)
    cleaned = np.where(np.abs(a) > scale, a, 0.0)
    _, (t, _) = scipy.linalg.matrix_balance(cleaned, permute=False, separate=True)
    return t


def minimal_realisation(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop the uncontrollable, then the unobservable part, by orthogonal projections.

    The controllable and observable subspaces are invariant, so the input-output map is
    unchanged (to rounding).
    """
    v = controllable_basis(a, b)
    a_c, b_c, c_c = v.T @ a @ v, v.T @ b, c @ v
    w = controllable_basis(a_c.T, c_c.T)
    return w.T @ a_c @ w, w.T @ b_c, c_c @ w
