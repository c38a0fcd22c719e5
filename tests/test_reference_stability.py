"""A committed plant that needs the Routh certificate's guard (auvtune.loop.stability).

The docstring of :mod:`auvtune.loop.stability` says the bare Routh test of the polynomial in
the bilinear variable can certify loops just beyond the stability boundary, so a candidate
is certified only if its six neighbours at ``1 -+ GUARD`` in each gain pass too. The plant
below (found by a random search over plants and rays of gains, dt = 1 ms: a lightly damped
pair at 0.26 rad/s) is such a case. The oracle is exact: the closed-loop matrix of
:func:`auvtune.loop.frequency.closed_loop_matrices`'s form built here in rational arithmetic
from the floats as stored, its characteristic polynomial by Faddeev-LeVerrier, and the
Schur-Cohn test (Jury, Theory and Application of the z-Transform Method, 1964) for roots
inside the unit circle: no rounding anywhere.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.stability import GUARD, routh_certified, stability_test

DT, FILTER = 0.001, 20.0
AD = [[0.9999994053811718, 7.010146210660595e-05], [-0.0009999997654694288, 0.9999994053811718]]
BU = [-0.0009999995485715876, -1.0175178507081374e-07]
C = [-0.5542547371518498, 0.009076654819637353]
GAINS = [  # (Kp, Ki, Kd), each about 1e-11 beyond the boundary along its ray
    (43.56746074535328, 17281.28169730255, 176.90889297262356),
    (173.6353619564629, 0.0, 170.04213119854737),
]


def _plant() -> DiscreteLoop:
    return DiscreteLoop(ad=np.array(AD), bu=np.array(BU), bd=np.zeros(2), c=np.array(C),
                        dt=DT, limit=1.0, first_column=np.array([0, 0]))


def _exact_matrix(gains) -> list[list[Fraction]]:
    """State [x, I, f]: x+ = (A - (Kp + Kd N) b c) x + Ki b I - Kd N b f, I+ = I - dt c x
    (I absent from u without Ki: its eigenvalue taken as 0), f+ = a f - (1 - a) c x."""
    kp, ki, kd = (Fraction(g) for g in gains)
    a, kdn = Fraction(math.exp(-FILTER * DT)), kd * Fraction(FILTER)
    ad = [[Fraction(v) for v in row] for row in AD]
    b, c = [Fraction(v) for v in BU], [Fraction(v) for v in C]
    n = len(ad)
    m = [[Fraction(0)] * (n + 2) for _ in range(n + 2)]
    for i in range(n):
        for j in range(n):
            m[i][j] = ad[i][j] - (kp + kdn) * b[i] * c[j]
        m[i][n], m[i][n + 1] = ki * b[i], -kdn * b[i]
        m[n][i], m[n + 1][i] = -Fraction(DT) * c[i], -(1 - a) * c[i]
    m[n][n] = Fraction(1) if ki else Fraction(0)
    m[n + 1][n + 1] = a
    return m


def _characteristic_polynomial(m) -> list[Fraction]:
    """det(z I - m), highest power first (Faddeev-LeVerrier, exact)."""
    n = len(m)

    def times(x, y):
        return [[sum(x[i][k] * y[k][j] for k in range(n)) for j in range(n)] for i in range(n)]

    coefficients, power = [Fraction(1)], [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        power = [[v + (coefficients[-1] if i == j else 0) for j, v in enumerate(row)]
                 for i, row in enumerate(times(m, power))]
        coefficients.append(-sum(times(m, power)[i][i] for i in range(n)) / k)
    return coefficients


def _schur_cohn_stable(p) -> bool:
    """Every root of ``p`` strictly inside the unit circle: |p_n| < |p_0| at each step of
    the reduction p -> p_0 p - p_n p* (degree down by one)."""
    p = list(p)
    while len(p) > 1:
        if not abs(p[-1]) < abs(p[0]):
            return False
        n = len(p) - 1
        p = [p[0] * p[i] - p[n] * p[n - i] for i in range(n)]
    return True


def test_schur_cohn_against_textbook_polynomials():
    assert _schur_cohn_stable([Fraction(1), Fraction(-1, 2)])  # z - 1/2
    assert not _schur_cohn_stable([Fraction(1), Fraction(-1)])  # z - 1: on the circle
    assert _schur_cohn_stable([1, Fraction(-3, 2), Fraction(1, 2) + Fraction(1, 100)])
    assert not _schur_cohn_stable([1, Fraction(-5, 2), 1])  # (z - 2)(z - 1/2)


@pytest.mark.parametrize("gains", GAINS)
def test_the_guard_refuses_an_unstable_loop_the_bare_routh_test_certifies(gains):
    assert not _schur_cohn_stable(_characteristic_polynomial(_exact_matrix(gains)))
    test = stability_test(_plant(), FILTER)
    assert test.basis is not None
    kp, ki, kd = gains
    bare = np.array([[1.0, kp, ki, kd]]) @ test.basis
    assert routh_certified(bare, np.array([ki == 0.0]))[0]  # the case the guard is for
    assert not test.certified(np.array([gains]))[0]
    # what the docstring says refuses it: a neighbour at 1 -+ GUARD in one gain fails
    neighbours = [np.array(gains) * np.where(np.arange(3) == i, factor, 1.0)
                  for i in range(3) for factor in (1 - GUARD, 1 + GUARD)]
    polynomials = np.array([[1.0, *g] for g in neighbours]) @ test.basis
    assert not routh_certified(polynomials, np.full(6, ki == 0.0)).all()
