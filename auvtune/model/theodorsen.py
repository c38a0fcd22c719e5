"""Theodorsen's lift-deficiency function: exact value and rational state-space approximation.

Symbols
-------
k : reduced frequency omega a / U (the paper's sigma), a the half chord [m].
s_bar : reduced Laplace variable s a / U.
C(k) : Theodorsen's function, C(k) = H1(k) / (H1(k) + i H0(k)), Hankel functions of the
    second kind (Theodorsen 1935).
"""

from __future__ import annotations

import numpy as np
from scipy.special import hankel2

from auvtune.model.vehicle import Theodorsen

__all__ = [
    "theodorsen_exact",
    "theodorsen_rational",
    "theodorsen_state_space",
    "approximation_error",
]


def theodorsen_exact(k: np.ndarray | float) -> np.ndarray:
    """Exact Theodorsen function C(k) for reduced frequency ``k > 0`` (dimensionless).

    ``k = 0`` returns the quasi-steady limit 1.
    """
    k = np.atleast_1d(np.asarray(k, dtype=float))
    out = np.ones(k.shape, dtype=complex)
    nonzero = k > 0
    h1 = hankel2(1, k[nonzero])
    h0 = hankel2(0, k[nonzero])
    out[nonzero] = h1 / (h1 + 1j * h0)
    return out


def theodorsen_rational(coef: Theodorsen, k: np.ndarray | float) -> np.ndarray:
    """The rational approximation of Eq. 20 evaluated at ``s_bar = i k``."""
    s = 1j * np.atleast_1d(np.asarray(k, dtype=float))
    num = coef.a3 * s**3 + coef.a2 * s**2 + coef.a1 * s + coef.a0
    den = s**3 + coef.b2 * s**2 + coef.b1 * s + coef.b0
    return num / den


def theodorsen_state_space(
    coef: Theodorsen, half_chord: float, speed: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Controllable-canonical realisation of C(s) in physical time (Eqs. 29-30, corrected).

    With ``r = U / a`` the coefficients in physical ``s`` are ``a_i r^(3-i)`` and
    ``b_i r^(3-i)``. The output row is ``[a0 - a3 b0, a1 - a3 b1, a2 - a3 b2]`` and the
    feed-through ``a3`` (the printed Eq. 30 row is wrong: docs/errata.md#E1).

    Returns
    -------
    A : (3, 3) ndarray [1/s]
    B : (3, 1) ndarray
    C : (1, 3) ndarray
    D : float
    """
    r = speed / half_chord
    den = np.array([coef.b0 * r**3, coef.b1 * r**2, coef.b2 * r])
    num = np.array([coef.a0 * r**3, coef.a1 * r**2, coef.a2 * r])
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], -den])
    b = np.array([[0.0], [0.0], [1.0]])
    c = (num - coef.a3 * den)[np.newaxis, :]
    return a, b, c, coef.a3


def approximation_error(coef: Theodorsen, k_max: float, n: int = 2000) -> tuple[float, float]:
    """Worst |C_approx(ik) - C(k)| over ``0 < k <= k_max`` and the k where it occurs."""
    k = np.linspace(k_max / n, k_max, n)
    err = np.abs(theodorsen_rational(coef, k) - theodorsen_exact(k))
    worst = int(np.argmax(err))
    return float(err[worst]), float(k[worst])
