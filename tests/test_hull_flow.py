"""The hull's lift and strip cross-flow drag (``hull.body_lift``, ``hull.cross_flow_strips``)
against hand computations: Hoerner's cylinder coefficient integrated in closed form, the
spheroid's strips by quadrature, Fossen's forceLiftDrag formulas evaluated by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.integrate

from auvtune.model import motion_lanes as lanes
from auvtune.model.hull_flow import (
    STRIPS,
    body_lift_coefficients,
    cross_flow_strips,
    hull_flow_forces,
)
from auvtune.model.nonlinear import derivatives, linearise, nonlinear_model, trim

C_DC = 1.1  # Hoerner 1965, Fluid-Dynamic Drag, Ch. 3: circular cylinder, subcritical
NO_LIFT, NO_STRIPS = np.zeros(2), np.zeros((0, 2))


@pytest.fixture(scope="module")
def flowing(vehicle):
    """The shipped vehicle with both options on."""
    hull = dataclasses.replace(vehicle.hull, body_lift=True, cross_flow_strips=True)
    return dataclasses.replace(vehicle, hull=hull)


def _cylinder_by_hand(v, r, length, weight):
    """Sway force and yaw moment of -w |v + x r| (v + x r) over x in [-L/2, L/2], in closed
    form: with s = v + x r, int |s| s dx = [|s| s^2 / 3] / r and int x |s| s dx =
    [|s| s^3 / 4 - v |s| s^2 / 3] / r^2."""
    lo, hi = v - r * length / 2, v + r * length / 2
    f2 = lambda s: abs(s) * s**2 / 3  # noqa: E731
    f3 = lambda s: abs(s) * s**3 / 4  # noqa: E731
    force = -weight * (f2(hi) - f2(lo)) / r
    moment = -weight * ((f3(hi) - f3(lo)) - v * (f2(hi) - f2(lo))) / r**2
    return force, moment


def test_cylinder_cross_flow_by_hand():
    """Strips of a cylinder (D = 0.3 m, L = 1.2 m, rho = 1000, Hoerner's c_dc = 1.1) in
    sway with yaw, the cross-flow changing sign along the hull, against the closed form:
    within the midpoint rule's error over 4000 strips (about 1e-7 of the force)."""
    length, diameter, rho = 1.2, 0.3, 1000.0
    weight = 0.5 * rho * C_DC * diameter  # per metre of hull
    n = 4000
    dx = length / n
    x = -length / 2 + dx * (np.arange(n) + 0.5)
    strips = np.column_stack([x, np.full(n, weight * dx)])
    for v, r, q, w in ((0.3, 0.4, -0.5, 0.2), (-0.1, 1.5, 0.7, 0.05), (0.5, 0.1, 0.0, -0.4)):
        fx, fy, fz, fm, fn = hull_flow_forces(2.0, v, w, q, r, NO_LIFT, strips)
        y, n_moment = _cylinder_by_hand(v, r, length, weight)
        assert fy == pytest.approx(y, rel=1e-6)
        assert fn == pytest.approx(n_moment, rel=1e-6)
        if q:  # heave: c = w - x q, the sway formula with r -> -q, moment M = -int x Z
            z, m_moment = _cylinder_by_hand(w, -q, length, weight)
            assert fz == pytest.approx(z, rel=1e-6)
            assert fm == pytest.approx(-m_moment, rel=1e-6)
        assert fx == 0.0


def test_spheroid_strips_give_the_diagonal_drag_exactly(vehicle, flowing):
    """A pure sway or heave: the strips' weights sum to 1/2 rho c_dc int D(x) dx =
    rho c_dc pi L D / 8, the vehicle file's Y_v|v| and Z_w|w| (-155.51 kg/m, 5 digits)."""
    h = vehicle.hull
    strips = cross_flow_strips(flowing)
    assert strips.shape == (STRIPS, 2)
    by_hand = vehicle.environment.water_density * C_DC * math.pi * h.length * h.diameter / 8
    assert strips[:, 1].sum() == pytest.approx(by_hand, rel=1e-13)
    assert -by_hand == pytest.approx(h.Y_v_abs_v, abs=0.01)
    _, fy, fz, fm, fn = hull_flow_forces(2.5, 0.3, -0.2, 0.0, 0.0, NO_LIFT, strips)
    assert fy == pytest.approx(-by_hand * 0.09, rel=1e-13)
    assert fz == pytest.approx(by_hand * 0.04, rel=1e-13)
    assert abs(fm) < 1e-12 and abs(fn) < 1e-12  # fore-aft symmetry


def test_spheroid_strips_against_quadrature(flowing):
    """Sway with yaw on the spheroid against scipy's quadrature of the same integrand: within
    the 20 strips' error, measured up to 1.5e-3 of the force and 6.1e-3 of the moment (the
    cross-flow changes sign inside a strip; the section's sqrt at the ends)."""
    h = flowing.hull
    rho = flowing.environment.water_density
    strips = cross_flow_strips(flowing)
    half = h.length / 2

    def section(x):
        return 0.5 * rho * C_DC * h.diameter * math.sqrt(max(0.0, 1 - (x / half) ** 2))

    for v, r in ((0.2, 0.6), (-0.05, 1.0), (0.4, -0.1)):
        def drag(x, v=v, r=r):
            return -section(x) * abs(v + x * r) * (v + x * r)
        kink = [-v / r] if abs(v / r) < half else None
        force = scipy.integrate.quad(drag, -half, half, points=kink, epsabs=1e-13)[0]
        moment = scipy.integrate.quad(lambda x: x * drag(x), -half, half, points=kink,
                                      epsabs=1e-13)[0]
        _, fy, _, _, fn = hull_flow_forces(2.5, v, 0.0, 0.0, r, NO_LIFT, strips)
        assert fy == pytest.approx(force, rel=3e-3, abs=1e-6)
        assert fn == pytest.approx(moment, rel=1.5e-2, abs=1e-6)


def test_body_lift_is_fossens_force_lift_drag_by_hand(flowing):
    """6.7 deg of angle of attack at 2.57 m/s: the formulas of forceLiftDrag (CD_0 = 0) by
    hand, span D = 0.30 m, planform S = 0.252 m^2, e = 0.7, rho = 1000: about 54 N of lift
    (against 14 N of the strips' cross-flow drag); the sway plane alike; from astern
    mirrored."""
    h = flowing.hull
    rho, span, area, e = flowing.environment.water_density, h.diameter, 0.252, 0.7
    aspect = span**2 / area
    slope = math.pi * aspect / (1 + math.sqrt(1 + (aspect / 2) ** 2))
    alpha, speed = math.radians(6.7), 2.57
    lift = 0.5 * rho * speed**2 * area * slope * alpha
    drag = 0.5 * rho * speed**2 * area * (slope * alpha) ** 2 / (math.pi * e * aspect)
    x_by_hand = math.cos(alpha) * -drag - math.sin(alpha) * -lift
    z_by_hand = math.sin(alpha) * -drag + math.cos(alpha) * -lift
    k = body_lift_coefficients(flowing)
    u, w = speed * math.cos(alpha), speed * math.sin(alpha)
    fx, fy, fz, fm, fn = hull_flow_forces(u, 0.0, w, 0.0, 0.0, k, NO_STRIPS)
    assert (fx, fz) == pytest.approx((x_by_hand, z_by_hand), rel=1e-12)
    assert fy == fm == fn == 0.0
    assert 50 < -fz < 58
    _, _, cross, _, _ = hull_flow_forces(u, 0.0, w, 0.0, 0.0, NO_LIFT, cross_flow_strips(flowing))
    assert 13 < -cross < 15
    fx, fy, fz, _, _ = hull_flow_forces(u, w, 0.0, 0.0, 0.0, k, NO_STRIPS)
    assert (fx, fy, fz) == pytest.approx((x_by_hand, z_by_hand, 0.0), rel=1e-12)
    fx, _, fz, _, _ = hull_flow_forces(-u, 0.0, w, 0.0, 0.0, k, NO_STRIPS)
    assert (fx, fz) == pytest.approx((-x_by_hand, z_by_hand), rel=1e-12)


def test_options_are_off_by_default(vehicle):
    """The shipped vehicle: no lift, no strips, the diagonal quadratic drag kept."""
    model = nonlinear_model(vehicle)
    assert not model.body_lift.any() and model.strips.shape == (0, 2)
    assert model.quadratic_damping[1] == vehicle.hull.Y_v_abs_v


def test_the_model_adds_the_hull_forces(vehicle, flowing):
    """With both options the rates change by exactly M^-1 of the hull forces (and of the
    diagonal drag they replace); at the cruise trim the lift's slope is -1/2 rho S C_La U
    in heave and sway (Fossen's lift linearised)."""
    on, off = nonlinear_model(flowing), nonlinear_model(vehicle)
    rng = np.random.default_rng(1)
    state = np.zeros(19)
    state[:6] = [2.0, 0.3, -0.2, 0.1, 0.2, -0.3]
    state[9:12] = rng.normal(scale=0.3, size=3)
    current = np.array([0.4, -0.2, 0.1])
    difference = derivatives(on, state, np.zeros(6), current) - \
        derivatives(off, state, np.zeros(6), current)
    rot_t = _rotation(*state[9:12]).T
    nu_r = state[:6] - np.concatenate([rot_t @ current, np.zeros(3)])
    hull = np.array(hull_flow_forces(*nu_r[[0, 1, 2, 4, 5]], on.body_lift, on.strips))
    forces = np.array([hull[0], hull[1], hull[2], 0.0, hull[3], hull[4]])
    diagonal = off.quadratic_damping * np.abs(nu_r) * nu_r
    diagonal[[0, 3]] = 0.0
    expected = off.mass_inverse @ (forces - diagonal)
    np.testing.assert_allclose(difference[:6], expected, rtol=1e-9,
                               atol=1e-12 * np.max(np.abs(expected)))
    x0, u0 = trim(on)
    a_on, _ = linearise(on, x0, u0)
    a_off, _ = linearise(off, *trim(off))
    speed, h = on.cruise_speed, flowing.hull
    aspect = h.diameter**2 / h.body_lift_area
    slope = math.pi * aspect / (1 + math.sqrt(1 + (aspect / 2) ** 2))
    z_w = -0.5 * flowing.environment.water_density * h.body_lift_area * slope * speed
    mass = on.rigid_mass + on.added_mass
    forces = mass @ (a_on - a_off)[:6, :6]
    assert forces[2, 2] == pytest.approx(z_w, rel=1e-5)
    assert forces[1, 1] == pytest.approx(z_w, rel=1e-5)


def _rotation(phi, theta, psi):
    """R_zyx (Fossen 2021 Eq. 2.18)."""
    c, s = np.cos, np.sin
    r_x = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    r_y = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    r_z = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return r_z @ r_y @ r_x


def test_vector_lanes_equal_the_scalar_rates_with_the_options(flowing):
    """The batched loop's right-hand side with both options, lane by lane, against the scalar
    one to 1e-13 (the same operations; sine and cosine within 2 ulp)."""
    model = nonlinear_model(flowing)
    x0, u0 = trim(model)
    rng = np.random.default_rng(4)
    buffer = np.zeros((lanes.BUFFER_ROWS, lanes.LANES))
    buffer[:19] = x0[:, None] + 0.3 * rng.normal(size=(19, lanes.LANES))
    buffer[lanes.INPUTS:lanes.INPUTS + 6] = u0[:, None] + 10 * rng.normal(size=(6, lanes.LANES))
    buffer[lanes.CURRENT] = rng.normal(size=lanes.LANES)
    flat = buffer.ravel().copy()
    arrays = model.arrays()
    lanes.rhs_lanes(flat, *arrays[:4], *arrays[5:])
    rates = flat.reshape(lanes.BUFFER_ROWS, lanes.LANES)[lanes.DERIV:lanes.DERIV + 19]
    for lane in range(lanes.LANES):
        expected = derivatives(model, buffer[:19, lane],
                               buffer[lanes.INPUTS:lanes.INPUTS + 6, lane],
                               np.array([buffer[lanes.CURRENT, lane], 0.0, 0.0]))
        np.testing.assert_allclose(rates[:, lane], expected, rtol=1e-13,
                                   atol=1e-13 * np.max(np.abs(expected)))
