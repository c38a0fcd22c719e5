"""Nonlinear 6-DOF model: linearisation against the plant factory, energy, trim, vehicle file."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from auvtune.model import dorsal_fin, hull_surge_roll, pectoral_fin, stabilised_caudal_fin
from auvtune.model.nonlinear import (
    INPUTS,
    STATES,
    derivatives,
    kinetic_energy,
    linearise,
    nonlinear_model,
    trim,
)
from auvtune.model.vehicle import default_vehicle_path, load_vehicle

NEW_ENTRIES = ("X_u_abs_u", "Y_v_abs_v", "Z_w_abs_w", "K_p_abs_p", "M_q_abs_q", "N_r_abs_r",
               "max_thrust", "min_thrust", "max_roll_moment")
DAMPING = ("X_u", "K_p", "Y_v", "Y_r", "N_v", "N_r", "Z_w", "Z_q", "M_w", "M_q", "X_u_abs_u",
           "Y_v_abs_v", "Z_w_abs_w", "K_p_abs_p", "M_q_abs_q", "N_r_abs_r")


def _index(names):
    return [STATES.index(n) for n in names]


def _block_close(actual, expected, rtol=1e-6):
    """Equal to ``rtol`` relative to the block's largest entry."""
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def _side_blocks_close(a, pitch_vehicle, yaw_vehicle):
    """Heave-pitch and sway-yaw blocks of ``a`` against the linear models of the vehicles."""
    heave_pitch, sway_yaw = _index(["w", "q", "theta"]), _index(["v", "r"])
    _block_close(a[np.ix_(heave_pitch, heave_pitch)], pectoral_fin(pitch_vehicle).A)
    _block_close(a[np.ix_(sway_yaw, sway_yaw)], dorsal_fin(yaw_vehicle).A)


@pytest.fixture(scope="module")
def linearised(vehicle):
    model = nonlinear_model(vehicle)
    state, inputs = trim(model)
    return linearise(model, state, inputs)


def test_linearisation_matches_plant_factory(vehicle, linearised):
    """Central differences at the cruise trim against the linear hull, fin and side-fin
    matrices, to 1e-6 of each block's largest entry."""
    a, b = linearised
    hull, fin = hull_surge_roll(vehicle), stabilised_caudal_fin(vehicle)
    roll = _index(["p", "phi"])
    _block_close(a[np.ix_(roll, roll)], hull.A[1:, 1:])
    fin_states = list(range(12, 19))
    _block_close(a[np.ix_(fin_states, fin_states)], fin.A)
    _block_close(b[np.ix_(fin_states, [0, 1])], fin.B)
    # the fin's thrust and roll moment drive surge and roll through the hull's input matrix
    _block_close(a[np.ix_(_index(["u", "p"]), fin_states)],
                 np.diag([hull.B[0, 0], hull.B[1, 1]]) @ fin.C)
    for names, linear, columns in ((["v", "r"], dorsal_fin(vehicle), ["tau_Y", "tau_N"]),
                                   (["w", "q", "theta"], pectoral_fin(vehicle),
                                    ["tau_Z", "tau_M"])):
        rows = _index(names)
        _block_close(a[np.ix_(rows, rows)], linear.A)
        _block_close(b[np.ix_(rows, [INPUTS.index(c) for c in columns])], linear.B[:, :2])


def test_surge_linearisation_is_the_quadratic_drag_tangent(vehicle, linearised):
    """The one intended difference (docs/model.md): the linear X_u is the drag's secant at
    cruise, the nonlinear drag's slope there is X_u + X_u|u| U (twice the secant here)."""
    a, _ = linearised
    h, speed = vehicle.hull, vehicle.environment.cruise_speed
    tangent = (h.X_u + h.X_u_abs_u * speed) / (h.mass - h.X_udot)
    u = STATES.index("u")
    assert a[u, u] == pytest.approx(tangent, rel=1e-6)
    assert a[u, u] == pytest.approx(2 * hull_surge_roll(vehicle).A[0, 0], rel=1e-4)


def test_no_coupling_between_the_linear_subsystems_at_trim(linearised):
    """Caudal fin + surge-roll, sway-yaw and heave-pitch are decoupled at trim, as in Eq. 53."""
    a, _ = linearised
    groups = [_index(["u", "p", "phi"]) + list(range(12, 19)), _index(["v", "r"]),
              _index(["w", "q", "theta"])]
    for i, rows in enumerate(groups):
        for j, cols in enumerate(groups):
            if i != j:
                assert np.max(np.abs(a[np.ix_(rows, cols)])) < 1e-6, (i, j)


def test_full_added_mass_coriolis_gives_the_munk_moment(vehicle):
    """With hull.munk = true (Fossen's C_A in full), C_A(nu) nu linearised about u = U adds (derived by hand from
    Fossen 2011 Ch. 6's C_A for a diagonal M_A): heave Z_q += -X_udot U, pitch
    M_w += (X_udot - Z_wdot) U (the Munk moment), sway Y_r += X_udot U, yaw
    N_v += (Y_vdot - X_udot) U."""
    full = vehicle.with_overrides({"hull.munk": True})
    model = nonlinear_model(full)
    state, inputs = trim(model)
    a, _ = linearise(model, state, inputs)
    h, speed = full.hull, full.environment.cruise_speed
    # the hand-derived terms added to the Munk-free hull
    pitch = vehicle.with_overrides({"hull.Z_q": h.Z_q - h.X_udot * speed,
                                    "hull.M_w": h.M_w + (h.X_udot - h.Z_wdot) * speed})
    yaw = vehicle.with_overrides({"hull.Y_r": h.Y_r + h.X_udot * speed,
                                  "hull.N_v": h.N_v + (h.Y_vdot - h.X_udot) * speed})
    _side_blocks_close(a, pitch, yaw)
    # and the linear plant factory's own consistent-hull option, built separately
    _side_blocks_close(a, full, full)
    heave_pitch = _index(["w", "q", "theta"])
    sway_yaw = _index(["v", "r"])
    # the bare hull is unstable with the Munk moments (docs/model.md)
    assert np.max(np.linalg.eigvals(a[np.ix_(heave_pitch, heave_pitch)]).real) > 1.0
    assert np.max(np.linalg.eigvals(a[np.ix_(sway_yaw, sway_yaw)]).real) > 1.0


def test_fin_lift_linearises_to_the_linear_model(vehicle):
    """With hull.munk and hull.fin_lift, the linearisation at trim has the Munk terms above
    plus the fin lift of tests/test_munk.py's hand calculation (k = 1/2 rho S a U):
    Z_w -= k, Z_q += k x_f, M_w += k x_f, M_q -= k x_f^2 (pectoral), Y_v -= k,
    Y_r -= k x_f, N_v -= k x_f, N_r -= k x_f^2 (dorsal)."""
    full = vehicle.with_overrides({"hull.munk": True, "hull.fin_lift": True})
    model = nonlinear_model(full)
    a, _ = linearise(model, *trim(model))
    h, speed = full.hull, full.environment.cruise_speed
    pec, dor = full.pectoral_fin, full.dorsal_fin
    k_p = 0.5 * 1000.0 * pec.lift_area * pec.lift_slope * speed
    k_d = 0.5 * 1000.0 * dor.lift_area * dor.lift_slope * speed
    pitch = vehicle.with_overrides({
        "hull.Z_w": h.Z_w - k_p, "hull.Z_q": h.Z_q - h.X_udot * speed + k_p * pec.x_cp,
        "hull.M_w": h.M_w + (h.X_udot - h.Z_wdot) * speed + k_p * pec.x_cp,
        "hull.M_q": h.M_q - k_p * pec.x_cp**2})
    yaw = vehicle.with_overrides({
        "hull.Y_v": h.Y_v - k_d, "hull.Y_r": h.Y_r + h.X_udot * speed - k_d * dor.x_cp,
        "hull.N_v": h.N_v + (h.Y_vdot - h.X_udot) * speed - k_d * dor.x_cp,
        "hull.N_r": h.N_r - k_d * dor.x_cp**2})
    _side_blocks_close(a, pitch, yaw)
    _side_blocks_close(a, full, full)


def test_fin_lift_acts_on_the_cross_flow_at_the_fin(vehicle):
    """A pitch rate with w = x_f q leaves no cross-flow at the pectoral fins (x_f = 0.075 m),
    so lift on and off give the same heave and pitch accelerations; w alone does not."""
    on = nonlinear_model(vehicle.with_overrides({"hull.fin_lift": True}))
    off = nonlinear_model(vehicle)
    state, inputs = trim(off)
    x_f = vehicle.pectoral_fin.x_cp
    moving = state.copy()
    moving[STATES.index("q")] = 0.2
    moving[STATES.index("w")] = x_f * 0.2
    rows = _index(["w", "q"])
    np.testing.assert_allclose(derivatives(on, moving, inputs)[rows],
                               derivatives(off, moving, inputs)[rows], rtol=0, atol=1e-12)
    moving[STATES.index("q")] = 0.0
    lift_accel = derivatives(on, moving, inputs) - derivatives(off, moving, inputs)
    assert np.max(np.abs(lift_accel[rows])) > 1e-3


def test_trim_needs_the_thrust_the_drag_implies(vehicle):
    model = nonlinear_model(vehicle)
    state, inputs = trim(model)
    thrust = float(model.fin_c[0] @ state[12:])
    # paper Sec. 2: 26.14 N of bare-hull drag at 2.57 m/s; the file keeps 5 digits of X_u
    assert thrust == pytest.approx(26.14, rel=1e-4)
    # the inner loop's reference gain maps a 127 N command to 100 N of thrust (docs/model.md)
    fin = vehicle.caudal_fin
    assert inputs[0] == pytest.approx(thrust * fin.max_force / fin.thrust_gain, rel=1e-9)
    h = vehicle.hull
    speed = 1.5
    slow_state, _ = trim(model, speed)
    drag = -((h.X_u - h.X_u_abs_u * 2.57) * speed + h.X_u_abs_u * speed**2)
    assert float(model.fin_c[0] @ slow_state[12:]) == pytest.approx(drag, rel=1e-9)
    assert np.max(np.abs(derivatives(model, slow_state, _)[:6])) < 1e-9


def _coasting(vehicle, horizon=20.0, with_potential=False):
    """Free motion from a state with every velocity non-zero, no inputs, no current; the
    kinetic energy, or with ``with_potential`` the kinetic plus the potential energy of
    weight and buoyancy, ``-W z_gb cos(phi) cos(theta)`` for W = B and x_gb = 0 (the centre
    of gravity z_gb below the centre of buoyancy)."""
    model = nonlinear_model(vehicle)
    state = np.zeros(len(STATES))
    state[:6] = [1.5, 0.3, -0.2, 0.8, 0.4, -0.5]
    state[9:12] = [0.1, -0.05, 0.2]
    inputs = np.zeros(len(INPUTS))
    solution = scipy.integrate.solve_ivp(lambda t, x: derivatives(model, x, inputs),
                                         (0.0, horizon), state, method="DOP853", rtol=1e-11,
                                         atol=1e-12, dense_output=False,
                                         t_eval=np.linspace(0.0, horizon, 201))
    assert solution.success
    energy = kinetic_energy(model, solution.y.T)
    if with_potential:
        phi, theta = solution.y[9], solution.y[10]
        energy = energy - vehicle.weight * vehicle.hull.z_gb * np.cos(phi) * np.cos(theta)
    return energy


@pytest.mark.parametrize("munk", [False, True])
def test_kinetic_energy_is_conserved_without_damping(vehicle, munk):
    """C_RB and C_A are skew-symmetric, so nu^T C nu = 0 (Fossen 2011 Ch. 3, 6): without
    damping and restoring (z_gb = 0 puts B at G) the kinetic energy stays constant."""
    free = vehicle.with_overrides({**{f"hull.{k}": 0.0 for k in DAMPING}, "hull.z_gb": 0.0,
                                   "hull.munk": munk})
    energy = _coasting(free)
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-8


def test_kinetic_energy_does_not_increase_with_damping(vehicle):
    energy = _coasting(vehicle.with_overrides({"hull.z_gb": 0.0}))
    assert np.all(np.diff(energy) <= 1e-10 * energy[0])
    assert energy[-1] < 0.5 * energy[0]


def test_total_energy_with_restoring(vehicle):
    """Weight and buoyancy are conservative: kinetic plus potential energy is conserved
    without damping and does not increase with it."""
    assert vehicle.hull.x_gb == 0.0
    free = vehicle.with_overrides({f"hull.{k}": 0.0 for k in DAMPING})
    energy = _coasting(free, with_potential=True)
    assert np.max(np.abs(energy - energy[0])) < 1e-8 * abs(energy[0])
    damped = _coasting(vehicle, with_potential=True)
    assert np.all(np.diff(damped) <= 1e-10 * abs(damped[0]))


def test_quadratic_drag_entries_recomputed(vehicle):
    """Strip-theory cross-flow drag of the prolate spheroid (Prestero 2001) with
    Hoerner's c_dc = 1.1, and the surge drag from the paper's CFD drag."""
    h, rho = vehicle.hull, vehicle.environment.water_density
    length, diameter, c_dc = h.length, h.diameter, 1.1
    radius = lambda x: diameter / 2 * np.sqrt(np.clip(1 - (2 * x / length) ** 2, 0, None))  # noqa: E731
    projected = scipy.integrate.quad(lambda x: 2 * radius(x), -length / 2, length / 2)[0]
    moment = scipy.integrate.quad(lambda x: 2 * radius(x) * abs(x) ** 3, -length / 2,
                                  length / 2)[0]
    assert h.Y_v_abs_v == pytest.approx(-0.5 * rho * c_dc * projected, rel=1e-4)
    assert h.Z_w_abs_w == h.Y_v_abs_v
    assert h.M_q_abs_q == pytest.approx(-0.5 * rho * c_dc * moment, rel=1e-4)
    assert h.N_r_abs_r == h.M_q_abs_q
    speed = vehicle.environment.cruise_speed
    assert h.X_u_abs_u == pytest.approx(-26.14 / speed**2, rel=1e-4)  # paper Sec. 2 drag
    assert h.X_u - h.X_u_abs_u * speed <= 0  # the linear remainder is a drag


def test_new_entries_are_optional(tmp_path):
    """A vehicle file without the nonlinear model's entries loads with their defaults: no
    quadratic drag, Fossen's C_A in full, an unlimited, reversible fin."""
    text = default_vehicle_path().read_text(encoding="utf-8")
    kept = [line for line in text.splitlines()
            if line.split("=")[0].strip() not in NEW_ENTRIES]
    path = tmp_path / "old.toml"
    path.write_text("\n".join(kept) + "\n", encoding="utf-8")
    old = load_vehicle(path)
    assert old.hull.X_u_abs_u == 0.0
    assert old.caudal_fin.max_thrust == math.inf and old.caudal_fin.min_thrust == -math.inf
    assert old.sources["hull.N_r_abs_r"] == "default"
    model = nonlinear_model(old)
    assert model.linear_damping[0, 0] == old.hull.X_u
