"""The nonlinear model in a current against Fossen's equations of motion in relative velocity.

The reference below is written from the textbook in plain numpy, sharing no code with
auvtune: Fossen 2021, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed.
(Eq. numbers of that edition): the rotation R_zyx as the product of the principal rotations
(Eq. 2.18), T(Theta) (Eq. 2.41), M_RB about the body origin (Eq. 3.44), the rigid body's
Newton-Euler equations about the origin (Eqs. 3.19-3.20) for C_RB(nu) nu, C_A(nu_r) from
M_A (Eq. 6.43), restoring forces g(eta) (Eq. 4.6), and the equations of motion in relative
velocity (Sec. 10.3): M_RB nu' + C_RB(nu) nu + M_A nu_r' + C_A(nu_r) nu_r + D(nu_r) nu_r
+ g(eta) = tau, with nu_r = nu - [R^T v_c, 0]. The rate of R^T v_c is taken by a complex
step of R(Theta) along Theta' = T(Theta) omega (exact to rounding), not from the identity
d/dt R^T = -S(omega) R^T that the model uses. Only coefficient data (damping matrices,
weight, buoyancy, centres) are read from the model.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from auvtune.model import motion_lanes as lanes
from auvtune.model.nonlinear import derivatives, nonlinear_model

# PythonVehicleSimulator's remus100 zeroes these entries of C_A (0-based), the Munk moments
# and their skew-symmetric partners, which is what hull.munk = false means
_REMUS_ZEROED = ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5))


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _rotation(phi, theta, psi):
    """R_zyx = R_z(psi) R_y(theta) R_x(phi), Fossen 2021 Eq. 2.18 (accepts complex)."""
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    r_x = np.array([[one, zero, zero], [zero, np.cos(phi), -np.sin(phi)],
                    [zero, np.sin(phi), np.cos(phi)]])
    r_y = np.array([[np.cos(theta), zero, np.sin(theta)], [zero, one, zero],
                    [-np.sin(theta), zero, np.cos(theta)]])
    r_z = np.array([[np.cos(psi), -np.sin(psi), zero], [np.sin(psi), np.cos(psi), zero],
                    [zero, zero, one]])
    return r_z @ r_y @ r_x


def _euler_rates(phi, theta):
    """T(Theta), Fossen 2021 Eq. 2.41."""
    return np.array([[1, np.sin(phi) * np.tan(theta), np.cos(phi) * np.tan(theta)],
                     [0, np.cos(phi), -np.sin(phi)],
                     [0, np.sin(phi) / np.cos(theta), np.cos(phi) / np.cos(theta)]])


def fossen_relative(hull, model, nu, eta, tau, v_c, munk):
    """nu' and eta' of Fossen's relative-velocity equations for a current v_c (NED)."""
    m = hull.mass
    r_g = np.array([hull.x_g, hull.y_g, hull.z_g])
    inertia = np.diag([hull.I_x, hull.I_y, hull.I_z])  # about the origin
    m_rb = np.block([[m * np.eye(3), -m * _skew(r_g)], [m * _skew(r_g), inertia]])
    m_a = -np.array([
        [hull.X_udot, 0, 0, 0, 0, 0], [0, hull.Y_vdot, 0, 0, 0, hull.Y_rdot],
        [0, 0, hull.Z_wdot, 0, hull.Z_qdot, 0], [0, 0, 0, hull.K_pdot, 0, 0],
        [0, 0, hull.M_wdot, 0, hull.M_qdot, 0], [0, hull.N_vdot, 0, 0, 0, hull.N_rdot]])
    phi, theta, psi = eta[3:]
    rot = _rotation(phi, theta, psi)
    v, w = nu[:3], nu[3:]
    # current in body axes and its rate along the motion, by a complex step
    step = 1e-30
    angles = eta[3:] + 1j * step * (_euler_rates(phi, theta) @ w)
    flow_rate = np.imag(_rotation(*angles).T @ v_c) / step
    nu_c = np.concatenate([rot.T @ v_c, np.zeros(3)])
    nu_c_dot = np.concatenate([flow_rate, np.zeros(3)])
    nu_r = nu - nu_c
    # Newton-Euler about the origin: m (w x v + w x (w x r_g)), w x I w + m r_g x (w x v)
    c_rb_nu = np.concatenate([m * (np.cross(w, v) + np.cross(w, np.cross(w, r_g))),
                              np.cross(w, inertia @ w) + m * np.cross(r_g, np.cross(w, v))])
    a = m_a[:3, :3] @ nu_r[:3] + m_a[:3, 3:] @ nu_r[3:]
    b = m_a[3:, :3] @ nu_r[:3] + m_a[3:, 3:] @ nu_r[3:]
    c_a = np.block([[np.zeros((3, 3)), -_skew(a)], [-_skew(a), -_skew(b)]])  # Eq. 6.43
    if not munk:
        for i, j in _REMUS_ZEROED:
            c_a[i, j] = 0.0
    damping = -(model.linear_damping @ nu_r + model.quadratic_damping * np.abs(nu_r) * nu_r)
    weight, buoyancy = model.weight, model.buoyancy
    x_b, y_b, z_b = model.r_b
    x_g, y_g, z_g = r_g
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    restoring = np.array([  # Eq. 4.6
        (weight - buoyancy) * st,
        -(weight - buoyancy) * ct * sf,
        -(weight - buoyancy) * ct * cf,
        -(y_g * weight - y_b * buoyancy) * ct * cf + (z_g * weight - z_b * buoyancy) * ct * sf,
        (z_g * weight - z_b * buoyancy) * st + (x_g * weight - x_b * buoyancy) * ct * cf,
        -(x_g * weight - x_b * buoyancy) * ct * sf - (y_g * weight - y_b * buoyancy) * st])
    # (M_RB + M_A) nu' = tau - C_RB nu - C_A nu_r - D nu_r - g + M_A nu_c'
    rhs = tau - c_rb_nu - c_a @ nu_r - damping - restoring + m_a @ nu_c_dot
    nu_dot = np.linalg.solve(m_rb + m_a, rhs)
    eta_dot = np.concatenate([rot @ v, _euler_rates(phi, theta) @ w])
    return nu_dot, eta_dot, m_a @ nu_c_dot


@pytest.fixture(scope="module")
def coupled(vehicle):
    """The shipped vehicle with added-mass cross terms and an offset centre of gravity, so
    that every block of M_A and M_RB is exercised (values within the hull's magnitudes)."""
    hull = dataclasses.replace(vehicle.hull, Z_qdot=-1.3, M_wdot=-1.3, Y_rdot=0.9,
                               N_vdot=0.9, y_g=0.004, z_g=0.01)
    return dataclasses.replace(vehicle, hull=hull)


def _draws(rng, count):
    """Random rotating states (|omega| ~ 0.5 rad/s, pitch within +-1.2 rad) and inputs."""
    for _ in range(count):
        nu = np.concatenate([[1.5, 0, 0] + 0.5 * rng.normal(size=3), 0.5 * rng.normal(size=3)])
        eta = np.concatenate([rng.normal(size=3),
                              [rng.uniform(-3, 3), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)]])
        side = 10 * rng.normal(size=4)  # tau_Y, tau_N, tau_Z, tau_M
        external = 5 * rng.normal(size=6)
        yield nu, eta, side, external


def _tau(side, external):
    """Body forces with the caudal fin at rest (no thrust, no roll moment)."""
    return np.array([0.0, side[0], side[2], 0.0, side[3], side[1]]) + external


@pytest.mark.parametrize("munk", [True, False])
def test_rates_match_fossens_relative_velocity_equations(vehicle, coupled, munk):
    """A constant 3-D current and a rotating vehicle: every velocity and pose rate of the
    model equals the textbook equations' to 1e-9 of the rates' scale; and the added mass on
    the relative acceleration, M_A nu_c', matters in these states (so the comparison would
    see it dropped)."""
    rng = np.random.default_rng(22)
    for veh in (vehicle, coupled):
        model = dataclasses.replace(nonlinear_model(veh), munk_factor=1.0 if munk else 0.0)
        for nu, eta, side, external in _draws(rng, 25):
            v_c = rng.normal(size=3)
            state = np.concatenate([nu, eta, np.zeros(7)])
            inputs = np.concatenate([[0.0, 0.0], side])
            rates = derivatives(model, state, inputs, v_c, external)
            nu_dot, eta_dot, relative = fossen_relative(veh.hull, model, nu, eta,
                                                        _tau(side, external), v_c, munk)
            scale = np.max(np.abs(nu_dot))
            np.testing.assert_allclose(rates[:6], nu_dot, rtol=1e-9, atol=1e-9 * scale)
            np.testing.assert_allclose(rates[6:12], eta_dot, rtol=1e-9,
                                       atol=1e-9 * np.max(np.abs(eta_dot)))
            dropped = np.linalg.solve(model.rigid_mass + model.added_mass, relative)
            assert np.max(np.abs(dropped)) > 1e-3 * scale


def test_vector_lanes_match_fossens_relative_velocity_equations(coupled):
    """The batched loop's right-hand side (north current, as the loops apply it) against the
    same textbook equations, lane by lane, to 1e-9."""
    rng = np.random.default_rng(5)
    model = nonlinear_model(coupled)
    draws = list(_draws(rng, lanes.LANES))
    buffer = np.zeros((lanes.BUFFER_ROWS, lanes.LANES))
    north = rng.normal(size=lanes.LANES)
    for lane, (nu, eta, side, external) in enumerate(draws):
        buffer[:12, lane] = np.concatenate([nu, eta])
        buffer[lanes.INPUTS + 2:lanes.INPUTS + 6, lane] = side
        buffer[lanes.EXTERNAL:lanes.EXTERNAL + 6, lane] = external
    buffer[lanes.CURRENT] = north
    flat = buffer.ravel().copy()
    arrays = model.arrays()
    lanes.rhs_lanes(flat, *arrays[:4], *arrays[5:])
    rates = flat.reshape(lanes.BUFFER_ROWS, lanes.LANES)[lanes.DERIV:lanes.DERIV + 12]
    for lane, (nu, eta, side, external) in enumerate(draws):
        nu_dot, eta_dot, _ = fossen_relative(coupled.hull, model, nu, eta, _tau(side, external),
                                             np.array([north[lane], 0.0, 0.0]),
                                             coupled.hull.munk)
        expected = np.concatenate([nu_dot, eta_dot])
        np.testing.assert_allclose(rates[:, lane], expected, rtol=1e-9,
                                   atol=1e-9 * np.max(np.abs(expected)))
