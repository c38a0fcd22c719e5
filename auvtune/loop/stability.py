"""Stability of the sampled loop without eigenvalues, for a whole GA population: the
characteristic polynomial in the bilinear variable and the Routh-Hurwitz test
(:class:`StabilityTest`).

The loop is that of :mod:`auvtune.loop.frequency`. With the plant ``P = N/D`` and the
controller ``C(z) = K_p + K_i dt/(z - 1) + K_d N_f (z - 1)/(z - a)``, the closed loop's
characteristic polynomial is affine in the gains,

.. math::

    p(z) = D(z)(z - 1)(z - a) + N(z)\\,[K_p (z - 1)(z - a) + K_i\\,dt\\,(z - a)
           + K_d N_f (z - 1)^2],

and its roots are the eigenvalues of :func:`auvtune.loop.frequency.closed_loop_matrices`.
In ``z`` these polynomials lose every digit that matters: at dt = 0.05 s the poles crowd
near z = 1. The bilinear map ``z = (1 + w)/(1 - w)`` takes the unit disc to the open left
half plane and a pole at ``1 - e`` to ``w ~ -e/2``, so that, multiplied by
``(1 - w)^(n + 2)``, every factor ``z - r`` becomes ``(1 + r) w + (1 - r)``: each basis
polynomial is a product of such factors, built from the plant's poles (the diagonal of its
Schur form) and zeros (a generalised eigenvalue problem), to the relative precision of its
factors. The candidates' polynomials are then one matrix product, and the Routh-Hurwitz test
of each (compiled, ``~n**2/4`` operations) says whether all its roots are in the left half
plane, i.e. the sampled loop is stable.

The test *certifies*: a candidate counts as stable only if every pivot of its Routh array
is positive by a margin (:data:`PIVOT_MARGIN`) far above the rounding of the polynomial's
coefficients, so that a loop within rounding of the stability boundary is never certified.
Whatever is not certified is decided by the eigenvalues, as before; the spectral radius, the
violation of an unstable loop, comes from those alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.frequency import as_gains, plant_response

__all__ = ["PIVOT_MARGIN", "StabilityTest", "routh_certified", "stability_test"]

# A Routh pivot counts as positive only above this fraction of the terms it is the
# difference of: rounding in the coefficients (~1e-15 relative) and in ~n**2/4 steps
# stays orders of magnitude below.
PIVOT_MARGIN = 1e-9
# the plant's ratio N/D must reproduce P(z) to this on the unit circle, or the polynomial
# test is not used for that plant (every candidate then goes to the eigenvalues)
_FIT_TOLERANCE = 1e-9


def _bilinear_factors(alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Coefficients (highest first) of ``prod((beta + alpha) w + (beta - alpha))``, the
    factors ``z - alpha/beta`` (``beta = 0``: a root at infinity) times ``(1 - w)``."""
    poly = np.array([1.0 + 0j])
    for a, b in zip(alpha, beta, strict=True):
        poly = np.convolve(poly, [b + a, b - a])
    return poly


@dataclass(frozen=True)
class StabilityTest:
    """A plant's basis polynomials in ``w`` for one derivative filter (see
    :func:`stability_test`): ``p(w) = basis[0] + kp basis[1] + ki basis[2] + kd basis[3]``.

    ``basis`` is ``None`` when the plant's polynomials could not be checked against its
    frequency response; :meth:`certified` then certifies nothing.
    """

    basis: np.ndarray | None  # (4, n + 3), highest power first

    def certified(self, gains: np.ndarray) -> np.ndarray:
        """``(P,)`` bool: the sampled closed loop of each candidate is certified stable."""
        gains = as_gains(gains)
        if self.basis is None:
            return np.zeros(gains.shape[0], dtype=bool)
        weights = np.column_stack([np.ones(gains.shape[0]), gains])
        return routh_certified(weights @ self.basis, gains[:, 1] == 0.0)


def stability_test(model: DiscreteLoop, filter_bandwidth: float) -> StabilityTest:
    """The basis polynomials of the closed loop's characteristic polynomial in ``w``.

    Parameters
    ----------
    model : DiscreteLoop
    filter_bandwidth : float
        Derivative filter N [rad/s].
    """
    n = model.ad.shape[0]
    dt = model.dt
    a = math.exp(-filter_bandwidth * dt)
    poles = np.linalg.eigvals(model.ad)
    # zeros of c (zI - A)^-1 b: the pencil [[A, b], [c, 0]] - z [[I, 0], [0, 0]]; its n + 1
    # eigenvalues are the finite zeros and (relative degree + 1) infinite ones, one of
    # which is not a factor of N (D has degree n, N at most n - 1)
    pencil = np.block([[model.ad, model.bu[:, None]], [model.c[None, :], np.zeros((1, 1))]])
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    alpha, beta = scipy.linalg.eig(pencil, mass, right=False, homogeneous_eigvals=True)
    keep = np.argsort(np.abs(beta) / np.maximum(np.abs(alpha), np.finfo(float).tiny))[1:]
    numerator = _bilinear_factors(alpha[keep], beta[keep])
    denominator = _bilinear_factors(poles, np.ones(n))
    # the gain of N/D: least squares against P on the unit circle, where it is also checked
    theta = np.linspace(0.1, 3.0, 7) / dt  # frequencies [rad/s] below Nyquist (pi/dt)
    w = 1j * np.tan(0.5 * theta * dt)  # z = exp(j theta dt)
    ratio = np.polyval(numerator, w) / np.polyval(denominator, w)
    plant = plant_response(model, theta)
    with np.errstate(divide="ignore", invalid="ignore"):  # a plant that is zero fails
        gain = np.vdot(ratio, plant) / np.vdot(ratio, ratio)
        misfit = np.abs(gain * ratio - plant).max() / np.abs(plant).max()
    if not (np.isfinite(misfit) and misfit <= _FIT_TOLERANCE and
            abs(gain.imag) <= _FIT_TOLERANCE * abs(gain)):
        return StabilityTest(basis=None)
    numerator = (gain.real * numerator).real
    denominator = denominator.real
    integrator = np.array([2.0, 0.0])  # z - 1 -> 2 w
    filt = np.array([1.0 + a, 1.0 - a])  # z - a
    hold = np.array([-1.0, 1.0])  # 1 - w: the one power of (1 - w) K_i's term lacks
    both = np.convolve(integrator, filt)
    basis = np.stack([
        np.convolve(denominator, both),
        np.convolve(numerator, both),
        dt * np.convolve(numerator, np.convolve(filt, hold)),
        filter_bandwidth * np.convolve(numerator, np.convolve(integrator, integrator)),
    ])
    return StabilityTest(basis=basis)


@njit(cache=True)
def _certified(coefficients, degree):  # pragma: no cover - numba
    """Routh-Hurwitz with margins for one polynomial ``coefficients[:degree + 1]``."""
    sign = 1.0 if coefficients[0] > 0.0 else -1.0
    for k in range(degree + 1):
        if not sign * coefficients[k] > 0.0:  # NaN fails too
            return False  # a Hurwitz polynomial has coefficients of one sign
    width = degree // 2 + 1
    upper = np.zeros(width + 1)  # the array's rows two at a time, zero padded
    lower = np.zeros(width + 1)
    row = np.zeros(width + 1)
    for j in range(width):
        if 2 * j <= degree:
            upper[j] = sign * coefficients[2 * j]
        if 2 * j + 1 <= degree:
            lower[j] = sign * coefficients[2 * j + 1]
    for _ in range(degree - 1):  # rows 3 .. degree + 1; the first column must stay > 0
        pivot, top = lower[0], upper[0]
        for j in range(width):
            left, right = pivot * upper[j + 1], top * lower[j + 1]
            if j == 0 and not left - right > PIVOT_MARGIN * (abs(left) + abs(right)):
                return False
            row[j] = (left - right) / pivot
        for j in range(width + 1):
            upper[j], lower[j] = lower[j], row[j]
    return True


@njit(cache=True)
def _certify_all(polynomials, drop_constant, out):  # pragma: no cover - numba
    width = polynomials.shape[1]
    for r in range(polynomials.shape[0]):
        degree = width - 2 if drop_constant[r] else width - 1
        out[r] = _certified(polynomials[r], degree)


def routh_certified(polynomials: np.ndarray, drop_constant: np.ndarray) -> np.ndarray:
    """``(P,)`` bool: each row's polynomial (highest power first) is Hurwitz by margins.

    ``drop_constant`` rows have a root exactly at ``w = 0`` (no integral gain: the
    integrator's eigenvalue 1 is unobservable, see
    :func:`auvtune.loop.frequency.closed_loop_matrices`) and are tested without it.
    """
    polynomials = np.ascontiguousarray(polynomials, dtype=float)
    out = np.zeros(polynomials.shape[0], dtype=np.bool_)
    _certify_all(polynomials, np.asarray(drop_constant, dtype=np.bool_), out)
    return out
