"""Stability of the sampled loop without eigenvalues, for a whole GA population: the
characteristic polynomial in the bilinear variable and the Routh-Hurwitz test
(:class:`StabilityTest`).

The loop is that of :mod:`auvtune.loop.frequency`. With the plant ``P = N/D`` and the
controller ``C(z) = K_p + K_i dt/(z - 1) + K_d g (z - 1)/(z - a)``
(:class:`auvtune.loop.sampled_pid.SampledPID`), the closed loop's
characteristic polynomial is affine in the gains,

.. math::

    p(z) = D(z)(z - 1)(z - a) + N(z)\\,[K_p (z - 1)(z - a) + K_i\\,dt\\,(z - a)
           + K_d g (z - 1)^2],

and its roots are the eigenvalues of :func:`auvtune.loop.frequency.closed_loop_matrices`.
In ``z`` these polynomials lose every digit that matters: at dt = 0.05 s the poles crowd
near z = 1. The bilinear map ``z = (1 + w)/(1 - w)`` takes the unit disc to the open left
half plane and a pole at ``1 - e`` to ``w ~ -e/2``, so that, multiplied by
``(1 - w)^(n + 2)``, every factor ``z - r`` becomes ``(1 + r) w + (1 - r)``: each basis
polynomial is a product of such factors, built from the plant's poles (the diagonal of its
Schur form) and zeros (a generalised eigenvalue problem, balanced first), its gain fitted
to the plant's frequency response and checked against it point by point. The candidates'
polynomials are then one weighted sum, and the Routh-Hurwitz test of each (compiled, ``~n**2/4``
operations) says whether all its roots are in the left half plane, i.e. the sampled loop is
stable.

The test *certifies*; whatever it does not certify is decided by the eigenvalues, and the
spectral radius, the violation of an unstable loop, comes from those alone. The poles'
factors are exact to rounding, but zeros crowded near z = 1 carry absolute, not relative,
errors, so the polynomial can misplace the stability boundary: an independent search
(exact rational arithmetic, 280 plant configurations over dt = 1 ms to 1 s) found bare
Routh certificates up to 8e-10 (relative, in the gains) beyond the true boundary, with
spectral radius up to 1 + 3e-11, and one with an eigenvalue at exactly -1. So a candidate
is certified only if every pivot is positive by a margin (:data:`PIVOT_MARGIN`) and its
six neighbours at :data:`GUARD` (1e-6) relative steps of each gain pass as well: a loop
that near the boundary always has a neighbour beyond it. A second search then built plants
to fool this: a pole pair just inside the circle nearly cancelled by a zero pair just
outside, between two points of the fit's grid, in a realisation with ``b`` scaled by 1e9;
unbalanced, the pencil put the zeros inside and such loops (radius up to 1 + 2e-8) were
certified. Balancing the pencil removed all of them; on the three loops, nominal and
perturbed, with every inner loop, it found none in 1.2 million candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.frequency import as_gains, frequency_grid, plant_response
from auvtune.loop.sampled_pid import as_sampled_pid

__all__ = ["GUARD", "PIVOT_MARGIN", "StabilityTest", "routh_certified", "stability_test"]

# A Routh pivot counts as positive only above this fraction of the terms it is the
# difference of (rounding in ~n**2/4 steps stays far below).
PIVOT_MARGIN = 1e-9
# Relative step of each gain to the six neighbours that must pass too (StabilityTest.
# certified). On the boundary 1 + C P = 0 somewhere on the unit circle, so a relative error
# e of N/D there moves the boundary by about e in the gains: the step is 100 times the
# largest error the fit below lets through, and 1000 times the largest certificate error
# found without it (8e-10).
GUARD = 1e-6
# the plant's ratio N/D must reproduce P(z) to this, relative, at every frequency of a log
# grid over six decades up to Nyquist, or the polynomial test is not used for that plant
# (every candidate then goes to the eigenvalues)
_FIT_TOLERANCE = 1e-8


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
        """``(P,)`` bool: the sampled closed loop of each candidate is certified stable.

        A candidate counts only if it and its six neighbours, each gain in turn times
        ``1 -+ GUARD``, all pass the Routh test: a loop so near the boundary that the
        polynomial's own error could put it on the wrong side has a neighbour beyond it.
        """
        gains = np.ascontiguousarray(as_gains(gains))
        out = np.zeros(gains.shape[0], dtype=np.bool_)
        if self.basis is not None:
            _certify_guarded(self.basis, gains, GUARD, out)
        return out

def stability_test(model: DiscreteLoop, filter_bandwidth) -> StabilityTest:
    """The basis polynomials of the closed loop's characteristic polynomial in ``w``.

    Parameters
    ----------
    model : DiscreteLoop
    filter_bandwidth : float or SampledPID
        Derivative filter N [rad/s] (step-invariant), or the controller's discretisation.
    """
    pid = as_sampled_pid(filter_bandwidth, model.dt)
    n = model.ad.shape[0]
    dt = model.dt
    poles = np.linalg.eigvals(model.ad)
    # zeros of c (zI - A)^-1 b: the pencil [[A, b], [c, 0]] - z [[I, 0], [0, 0]]; its n + 1
    # eigenvalues are the finite zeros and (relative degree + 1) infinite ones, one of
    # which is not a factor of N (D has degree n, N at most n - 1)
    pencil = np.block([[model.ad, model.bu[:, None]], [model.c[None, :], np.zeros((1, 1))]])
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    # balanced first (a diagonal similarity, which leaves the mass matrix as it is): a badly
    # scaled b or c, or a nearly cancelled pole-zero pair, otherwise misplaces a zero
    pencil, _ = scipy.linalg.matrix_balance(pencil, permute=False)
    alpha, beta = scipy.linalg.eig(pencil, mass, right=False, homogeneous_eigvals=True)
    keep = np.argsort(np.abs(beta) / np.maximum(np.abs(alpha), np.finfo(float).tiny))[1:]
    numerator = _bilinear_factors(alpha[keep], beta[keep])
    denominator = _bilinear_factors(poles, np.ones(n))
    # the gain of N/D: least squares against P on the unit circle, where it is also checked,
    # point by point (the low frequencies see the zeros and poles near z = 1)
    theta = frequency_grid(dt, points_per_decade=10)  # [rad/s], up to Nyquist (pi/dt)
    w = 1j * np.tan(0.5 * theta * dt)  # z = exp(j theta dt)
    ratio = np.polyval(numerator, w) / np.polyval(denominator, w)
    plant = plant_response(model, theta)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a zero plant fails
        gain = np.vdot(ratio, plant) / np.vdot(ratio, ratio)
        misfit = np.max(np.abs(gain * ratio - plant) / np.abs(plant))
    if not (np.isfinite(misfit) and misfit <= _FIT_TOLERANCE and
            abs(gain.imag) <= _FIT_TOLERANCE * abs(gain)):
        return StabilityTest(basis=None)
    numerator = (gain.real * numerator).real
    denominator = denominator.real
    integrator, filt = pid.bilinear_factors()  # z - 1 -> 2 w, z - a -> (1 + a) w + 1 - a
    hold = np.array([-1.0, 1.0])  # 1 - w: the one power of (1 - w) K_i's term lacks
    both = np.convolve(integrator, filt)
    basis = np.stack([
        np.convolve(denominator, both),
        np.convolve(numerator, both),
        dt * np.convolve(numerator, np.convolve(filt, hold)),
        pid.derivative_gain * np.convolve(numerator, np.convolve(integrator, integrator)),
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
def _certify_guarded(basis, gains, guard, out):  # pragma: no cover - numba
    """:meth:`StabilityTest.certified`: each row and its six neighbours at ``1 -+ guard``."""
    width = basis.shape[1]
    polynomial = np.empty(width)
    for r in range(gains.shape[0]):
        degree = width - 2 if gains[r, 1] == 0.0 else width - 1  # see routh_certified
        passed = True
        for probe in range(7):
            g0, g1, g2 = gains[r, 0], gains[r, 1], gains[r, 2]
            if probe > 0:
                factor = 1.0 - guard if probe % 2 == 1 else 1.0 + guard
                which = (probe - 1) // 2
                if which == 0:
                    g0 *= factor
                elif which == 1:
                    g1 *= factor
                else:
                    g2 *= factor
            for k in range(width):
                polynomial[k] = (basis[0, k] + g0 * basis[1, k] + g1 * basis[2, k]
                                 + g2 * basis[3, k])
            if not _certified(polynomial, degree):
                passed = False
                break
        out[r] = passed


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
