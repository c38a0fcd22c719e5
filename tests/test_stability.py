"""The polynomial stability test of the sampled loop (auvtune.loop.stability) against the
eigenvalues of closed-loop matrices built here from python-control's ``c2d`` plant, and the
Routh-Hurwitz test against textbook polynomials."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from test_sampled import _closed_loop_matrix

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LOOPS, build_loop
from auvtune.loop.sampled import constraint_metrics, plant_on_grid
from auvtune.loop.stability import routh_certified, stability_test
from auvtune.tuning.constraints import Constraints, violation

FILTER = 20.0  # [rad/s], the default derivative filter


@pytest.fixture(scope="module")
def loops(vehicle):
    return {name: build_loop(vehicle, name) for name in LOOPS}


def _c2d(loop, dt: float) -> ct.StateSpace:
    """python-control's zero-order hold of the full (non-minimal) command-to-output plant."""
    return ct.c2d(ct.ss(loop.plant.A, loop.plant.B[:, [0]], loop.plant.C, 0), dt, "zoh")


def _reference_radius(loop, gains: np.ndarray, dt: float, bandwidth: float,
                      plant: ct.StateSpace | None = None) -> np.ndarray:
    """max |eig| of the loop built here on python-control's zero-order hold of the full
    plant; without integral gain the integrator's state (which then feeds nothing) is left
    out, as auvtune.loop.frequency.closed_loop_matrices does."""
    plant = _c2d(loop, dt) if plant is None else plant
    n = plant.A.shape[0]
    radii = []
    for kp, ki, kd in gains:
        matrix = _closed_loop_matrix(plant, PIDGains(kp, ki, kd), dt, bandwidth)
        if ki == 0.0:
            matrix = np.delete(np.delete(matrix, n, axis=0), n, axis=1)
        radii.append(np.abs(np.linalg.eigvals(matrix)).max())
    return np.array(radii)


def _population(loop, rng, size: int) -> np.ndarray:
    """Gains spread over six decades around the loop's baseline, some with a zero gain."""
    gains = imc_baseline(loop).as_array() * 10.0 ** rng.uniform(-3, 3, size=(size, 3))
    gains[::7, 1] = 0.0
    gains[::11, 2] = 0.0
    gains[::13, 0] = 0.0
    return gains


@pytest.mark.parametrize("dt, bandwidth", [(0.05, FILTER), (0.01, FILTER), (0.2, 5.0),
                                           (0.05, 100.0)])
def test_certificates_agree_with_eigenvalues_built_here(loops, dt, bandwidth):
    """Never a certificate for an unstable loop; every loop clear of the boundary certified.
    dt = 0.01 s crowds the poles nearer z = 1 than the default does."""
    rng = np.random.default_rng(7)
    for name, loop in loops.items():
        gains = _population(loop, rng, 300)
        test = stability_test(discretise(loop, dt), bandwidth)
        certified = test.certified(gains)
        if test.basis is None:  # the plant's polynomial failed its check: nothing certified
            assert dt != 0.05 and not certified.any(), name
            continue
        radius = _reference_radius(loop, gains, dt, bandwidth)
        assert not np.any(certified & (radius >= 1.0)), name
        clear = radius < 1.0 - 1e-6
        np.testing.assert_array_equal(certified[clear], True, err_msg=name)
        assert 0 < certified.sum() < gains.shape[0], name  # both kinds are in the table


def test_polynomial_roots_are_the_closed_loop_eigenvalues(loops):
    """p(w) = [1, kp, ki, kd] @ basis mapped back by z = (1 + w)/(1 - w), against the
    eigenvalues of the matrix built here on the same discretised plant."""
    rng = np.random.default_rng(3)
    for name, loop in loops.items():
        model = discretise(loop, 0.05)
        test = stability_test(model, FILTER)
        for kp, ki, kd in imc_baseline(loop).as_array() * 10.0 ** rng.uniform(-1, 1, (5, 3)):
            roots = np.roots(np.array([1.0, kp, ki, kd]) @ test.basis)
            from_polynomial = np.sort_complex((1.0 + roots) / (1.0 - roots))
            plant = ct.ss(model.ad, model.bu[:, None], model.c[None, :], 0, 0.05)
            matrix = _closed_loop_matrix(plant, PIDGains(kp, ki, kd))
            eigenvalues = np.sort_complex(np.linalg.eigvals(matrix))
            np.testing.assert_allclose(from_polynomial, eigenvalues, rtol=0, atol=1e-9,
                                       err_msg=name)


def _boundary_scale(radius_of, low: float = 1.0, high: float = 1.0):
    """Bisection (80 halvings) for the scale where radius_of(scale) crosses 1, or None."""
    for _ in range(60):
        if radius_of(high) >= 1.0:
            break
        high *= 2.0
    for _ in range(60):
        if radius_of(low) < 1.0:
            break
        low /= 2.0
    if not radius_of(low) < 1.0 <= radius_of(high):
        return None
    for _ in range(80):
        middle = math.sqrt(low * high)
        low, high = (middle, high) if radius_of(middle) < 1.0 else (low, middle)
    return low, high


@pytest.mark.parametrize("dt", [0.05, 0.01])
def test_no_certificate_just_past_the_boundary(loops, dt):
    """Along random rays of gains, the scale where the radius of the matrix built here
    crosses 1: 1e-12, 1e-11 and 1e-10 beyond it nothing is certified, 1e-3 inside it
    everything is. (These rays pass without the guard's neighbours too: the plant that needs
    them is in test_reference_stability.py.)"""
    rng = np.random.default_rng(0)
    rays = 0
    for name, loop in loops.items():
        model, plant = discretise(loop, dt), _c2d(loop, dt)
        for bandwidth in (2.0, 20.0):
            test = stability_test(model, bandwidth)
            if test.basis is None:
                continue
            for _ in range(6):
                direction = imc_baseline(loop).as_array() * 10.0 ** rng.uniform(-2, 2, 3)
                if rng.random() < 0.3:
                    direction[1] = 0.0

                def radius_of(scale, direction=direction, bandwidth=bandwidth, plant=plant,
                              loop=loop):
                    return _reference_radius(loop, [scale * direction], dt, bandwidth,
                                             plant)[0]

                found = _boundary_scale(radius_of)
                if found is None:
                    continue
                low, high = found
                probes = [high * (1 + e) for e in (1e-12, 1e-11, 1e-10)] + [low * (1 - 1e-3)]
                certified = test.certified(np.outer(probes, direction))
                assert certified.tolist() == [False, False, False, True], (name, direction)
                rays += 1
    assert rays >= 20


@pytest.mark.parametrize("coefficients, hurwitz", [
    ([1, 6, 11, 6], True),  # (s + 1)(s + 2)(s + 3)
    ([1, 2, 3, 4, 5], False),  # Routh's first column 1, 2, 1, -6, 5: two roots right
    ([1, 1, 1, 1], False),  # (s + 1)(s^2 + 1): roots on the axis, a zero pivot
    ([1, 10, 35, 50, 24], True),  # (s + 1)(s + 2)(s + 3)(s + 4)
    ([-1, -10, -35, -50, -24], True),  # the same with the other sign
    ([1, 3, 3, 9], False),  # (s + 3)(s^2 + 3): the pivot 3*3 - 9 is 0
])
def test_routh_against_textbook_polynomials(coefficients, hurwitz):
    roots = np.roots(coefficients)
    assert (roots.real.max() < -1e-9) == routh_certified(np.array([coefficients], float),
                                                        np.array([False]))[0]


def test_routh_drops_the_root_at_zero_without_integral_gain():
    """s (s + 1)(s + 2): Hurwitz once the root at s = 0 is taken out."""
    polynomial = np.array([[1.0, 3.0, 2.0, 0.0]])
    assert not routh_certified(polynomial, np.array([False]))[0]
    assert routh_certified(polynomial, np.array([True]))[0]


def test_plant_that_fails_its_check_certifies_nothing(loops):
    """A plant whose input never reaches its output (c = 0): no polynomial to trust, every
    candidate goes to the eigenvalues (the open loop's, stable here)."""
    model = discretise(loops["pitch"], 0.05)
    blind = DiscreteLoop(ad=model.ad, bu=model.bu, bd=model.bd, c=np.zeros_like(model.c),
                         dt=model.dt, limit=model.limit, first_column=model.first_column)
    assert stability_test(blind, FILTER).basis is None
    gains = np.array([[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    metrics = constraint_metrics(plant_on_grid(blind), gains, FILTER, radius_of_stable=False)
    # without integral gain the open loop's stable poles and the filter's; with it, the
    # integrator's pole at 1, which no feedback moves
    assert metrics["stable"].tolist() == [True, False]
    expected = max(np.abs(np.linalg.eigvals(model.ad)).max(), math.exp(-FILTER * 0.05))
    assert metrics["spectral_radius"][0] == pytest.approx(expected, rel=1e-12)
    assert metrics["spectral_radius"][1] == pytest.approx(1.0, rel=1e-12)


def test_constraint_metrics_without_radius_of_stable(loops):
    """The same stability and figures; the radius only where no certificate, equal there."""
    rng = np.random.default_rng(11)
    for name, loop in loops.items():
        plant = plant_on_grid(discretise(loop, 0.05))
        gains = _population(loop, rng, 60)
        full = constraint_metrics(plant, gains, FILTER, figures=("ms",), stable_only=True)
        fast = constraint_metrics(plant, gains, FILTER, figures=("ms",), stable_only=True,
                                  radius_of_stable=False)
        np.testing.assert_array_equal(fast["stable"], full["stable"], err_msg=name)
        np.testing.assert_array_equal(fast["ms"], full["ms"], err_msg=name)
        known = ~np.isnan(fast["spectral_radius"])
        assert (~fast["stable"] <= known).all(), name  # every unstable loop has its radius
        np.testing.assert_array_equal(fast["spectral_radius"][known],
                                      full["spectral_radius"][known], err_msg=name)
        constraints = Constraints(max_ms=2.0)
        np.testing.assert_array_equal(violation(constraints, fast),
                                      violation(constraints, full), err_msg=name)



def test_no_certificate_for_an_eigenvalue_at_minus_one():
    """x+ = -0.9 x + u with kp = 0.1 (to rounding): the closed loop has an eigenvalue at
    exactly -1 (z = -1 is w = infinity: the polynomial's leading coefficient is rounding)."""
    plant = DiscreteLoop(ad=np.array([[-0.9]]), bu=np.array([1.0]), bd=np.zeros(1),
                         c=np.array([1.0]), dt=0.1, limit=1.0, first_column=np.array([0]))
    gains = np.array([[1.0 + (-0.9), 0.0, 0.0]])
    matrix = _closed_loop_matrix(ct.ss(plant.ad, plant.bu[:, None], plant.c[None, :], 0, 0.1),
                                 PIDGains(*gains[0]), 0.1, FILTER)
    assert np.abs(np.linalg.eigvals(np.delete(np.delete(matrix, 1, 0), 1, 1))).max() >= 1.0
    assert not stability_test(plant, FILTER).certified(gains)[0]


def test_no_certificate_across_a_badly_scaled_pole_zero_pair():
    """A stable pole pair just inside the unit circle (1 - 1.8e-9) nearly cancelled by a
    zero pair just outside (1 + 6e-10), between two points of the fit's grid, in a
    realisation with b scaled by 1e9 and c by 1e-9 (the same transfer function): unbalanced,
    the pencil put that zero pair inside the circle and the loop below was certified, though
    its radius is 1 + 1.9e-8 (found by an independent search, checked in exact arithmetic)."""
    import scipy.linalg
    import scipy.signal

    dt, angle, zero, pole = 0.05, 1.767, 1 + 6e-10, 1 - 1.8e-9
    numerator = 0.05 * np.polymul([1, -0.5], [1, -2 * zero * math.cos(angle), zero**2])
    denominator = np.polymul(np.polymul([1, -0.9], [1, -0.7]),
                             [1, -2 * pole * math.cos(angle), pole**2])
    a, b, c, _ = scipy.signal.tf2ss(numerator, denominator)
    schur, basis = scipy.linalg.schur(a, output="real")
    schur = np.triu(schur, -1)
    first = [i - 1 if i > 0 and schur[i, i - 1] != 0 else i for i in range(4)]
    plant = DiscreteLoop(ad=np.ascontiguousarray(schur), bu=(basis.T @ b[:, 0]) * 1e9,
                         bd=np.zeros(4), c=(c[0] @ basis) / 1e9, dt=dt, limit=1.0,
                         first_column=np.array(first))
    gains = np.array([[50.765101837944776, 867.0388794926016, 0.040127720459210516]])
    matrix = _closed_loop_matrix(ct.ss(plant.ad, plant.bu[:, None], plant.c[None, :], 0, dt),
                                 PIDGains(*gains[0]), dt, 2.0)
    assert np.abs(np.linalg.eigvals(matrix)).max() - 1 == pytest.approx(1.9256e-8, rel=1e-3)
    assert not stability_test(plant, 2.0).certified(gains)[0]
