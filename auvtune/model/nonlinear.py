"""Nonlinear 6-DOF model of the vehicle in Fossen's vector form, from the same vehicle file.

.. math::

    M_{RB} \\dot\\nu + C_{RB}(\\nu)\\nu + M_A \\dot\\nu_r + C_A(\\nu_r)\\nu_r
        - D_L \\nu_r - D_Q |\\nu_r| \\nu_r - g(\\eta) = \\tau, \\qquad
    \\dot\\nu_r = \\dot\\nu + [\\omega \\times R^T v_c, 0], \\qquad
    \\dot\\eta = J(\\eta)\\nu, \\qquad
    \\dot x_f = (A_f - B_f K) x_f + B_f N [F_{a,cmd}, \\tau_{a,cmd}]^T

(Fossen 2011, *Handbook of Marine Craft Hydrodynamics and Motion Control*: Ch. 2
kinematics, Ch. 3 rigid-body kinetics, Ch. 4 restoring forces, Ch. 6 added mass and its
Coriolis matrix, Ch. 7 the underwater-vehicle model, Ch. 8 currents; SNAME signs: ``D_L``
and ``D_Q`` hold the coefficients <= 0). The added mass and its Coriolis forces act on the
velocity relative to the water, as in the equations of motion in relative velocity (Fossen
2021, 2nd ed., Sec. 10.3) for an irrotational current constant in NED: its body-axis
components R^T v_c change as the vehicle turns, ``d/dt (R^T v_c) = -omega x R^T v_c``.

Symbols
-------
nu = [u, v, w, p, q, r] : body velocities [m/s, rad/s]; nu_r = nu - R^T v_c, the velocity
    relative to an irrotational current v_c given in the NED frame [m/s].
eta = [x, y, z, phi, theta, psi] : NED position [m] and Euler angles (zyx) [rad].
x_f : the caudal fin's seven states (:mod:`auvtune.model.caudal`), closed by its
    pole-placement loop (Sec. 4.2.1) as in the linear loops.
M_RB, M_A : rigid-body inertia about the body origin with the centre of gravity at
    r_g (inertias I_x, I_y, I_z of the vehicle file taken about the origin, as the linear
    models do) and the added mass of the vehicle file.
C_RB, C_A : Coriolis-centripetal forces from the inertia (Sagatun & Fossen 1991; Fossen
    2011 Ch. 3, 6): ``[w x p1, w x p2 + v x p1]`` with ``p = M nu`` for C_RB, the
    skew-symmetric matrix form for C_A. C_A acting on nu_r gives the Munk moment by itself;
    ``munk_factor`` (1 with ``hull.munk``, else 0) scales its Munk entries.
g(eta) : weight W at r_g and buoyancy B = W at r_b = r_g - [x_gb, 0, z_gb] (Fossen 2011 Ch. 4).
tau : caudal thrust tau_X = thrust_gain Z clipped to [min_thrust, max_thrust] and roll moment
    tau_K = roll_moment_gain alpha clipped to +-max_roll_moment, both at the body origin;
    dorsal tau_Y, tau_N and pectoral tau_Z, tau_M as commanded; external (wave) forces.

Damping: the linear coefficients of the vehicle file plus the quadratic ones
(``X_u_abs_u`` ...). In surge the two are split so that the drag at cruise speed U is the
linear model's: ``X(u_r) = (X_u - X_u|u| U) u_r + X_u|u| |u_r| u_r`` (so ``X(U) = X_u U``);
the other axes are at rest at the cruise trim, where the quadratic terms have zero slope.
Options of the vehicle file (off in the shipped one): ``hull.body_lift`` adds the hull's lift
and ``hull.cross_flow_strips`` replaces the diagonal sway, heave, pitch and yaw drag by the
spheroid's strips (:mod:`auvtune.model.hull_flow`).

The state vector is :data:`STATES` (19), the inputs :data:`INPUTS` (6). The right-hand side
is compiled (numba) for one state vector in :mod:`auvtune.model.motion`; :func:`derivatives`
is its Python entry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from auvtune.errors import ModelError, exact
from auvtune.model.caudal import CAUDAL_STATES, PolePlacement, stabilised_caudal_fin
from auvtune.model.hull import fin_lift_terms
from auvtune.model.hull_flow import body_lift_coefficients, cross_flow_strips
from auvtune.model.motion import MUNK_ENTRIES, rhs
from auvtune.model.vehicle import Vehicle

__all__ = ["STATES", "INPUTS", "NonlinearModel", "nonlinear_model", "derivatives",
           "kinetic_energy", "trim", "linearise", "fin_forces"]

STATES = ["u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi", *CAUDAL_STATES]
INPUTS = ["F_a_cmd", "tau_a_cmd", "tau_Y", "tau_N", "tau_Z", "tau_M"]


@dataclass(frozen=True)
class NonlinearModel:
    """Matrices and limits of the nonlinear model (SI units, body axes at the origin).

    Attributes
    ----------
    rigid_mass, added_mass : (6, 6) ndarray
        M_RB and M_A [kg, kg*m, kg*m^2].
    mass_inverse : (6, 6) ndarray
        (M_RB + M_A)^-1.
    coriolis_added_mass : (6, 6) ndarray
        Symmetric part of M_A, from which C_A is formed (Fossen's C_A assumes M_A = M_A^T).
    munk_factor : float
        Fraction of C_A's Munk-moment entries kept: 1 (``hull.munk = true``) is Fossen's
        C_A in full, 0 drops the Munk moments in pitch and yaw and their skew-symmetric
        partners, as PythonVehicleSimulator's REMUS 100 and the linear model do.
    linear_damping : (6, 6) ndarray
        D_L, SNAME signs (force = D_L nu_r) [kg/s, kg*m/s, kg*m^2/s].
    quadratic_damping : (6,) ndarray
        D_Q diagonal (force = D_Q |nu_r| nu_r) [kg/m, kg*m^2/rad^2].
    r_g, r_b : (3,) ndarray
        Centres of gravity and buoyancy from the origin [m].
    weight, buoyancy : float
        W and B [N].
    fin_a, fin_b, fin_c : ndarray
        The caudal fin closed by pole placement: (7, 7), (7, 2) from the commands, (2, 7)
        to the unclipped thrust and roll moment.
    fin_limits : (4,) ndarray
        ``[min_thrust, max_thrust, -max_roll_moment, max_roll_moment]`` [N, N, N*m, N*m].
    cruise_speed : float
        U [m/s], the speed the fin model and the linear loops are built at.
    body_lift : (2,) ndarray
        The hull's lift and induced-drag coefficients [kg/m] (zeros: off).
    strips : (n, 2) ndarray
        The cross-flow strips' centroids [m] and weights [kg/m^2] (none: off; their drag then
        replaces the quadratic sway, heave, pitch and yaw damping).
    """

    rigid_mass: np.ndarray
    added_mass: np.ndarray
    mass_inverse: np.ndarray
    coriolis_added_mass: np.ndarray
    munk_factor: float
    linear_damping: np.ndarray
    quadratic_damping: np.ndarray
    r_g: np.ndarray
    r_b: np.ndarray
    weight: float
    buoyancy: float
    fin_a: np.ndarray
    fin_b: np.ndarray
    fin_c: np.ndarray
    fin_limits: np.ndarray
    cruise_speed: float
    body_lift: np.ndarray = field(default_factory=lambda: np.zeros(2))
    strips: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def arrays(self) -> tuple:
        """The arguments of the compiled right-hand side, in its order."""
        return (self.mass_inverse, self.rigid_mass, self.coriolis_added_mass, self.munk_factor,
                MUNK_ENTRIES, self.linear_damping, self.quadratic_damping, self.r_g, self.r_b,
                self.weight, self.buoyancy, self.fin_a, self.fin_b, self.fin_c, self.fin_limits,
                self.added_mass, self.body_lift, self.strips)


def _skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b (Fossen 2011 Ch. 2)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def nonlinear_model(vehicle: Vehicle, placement: PolePlacement | None = None) -> NonlinearModel:
    """Build the nonlinear model of ``vehicle``.

    Parameters
    ----------
    vehicle : Vehicle
    placement : PolePlacement, optional
        The caudal fin's inner loop; placed for ``vehicle`` by default (as the linear loops).

    Raises
    ------
    ModelError
        If the quadratic surge drag is so large that the linear remainder
        ``X_u - X_u|u| U`` would push the vehicle forward (> 0).
    """
    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    m = h.mass
    r_g = np.array([h.x_g, h.y_g, h.z_g])
    rigid = np.zeros((6, 6))
    rigid[:3, :3] = m * np.eye(3)
    rigid[:3, 3:] = -m * _skew(r_g)
    rigid[3:, :3] = m * _skew(r_g)
    rigid[3:, 3:] = np.diag([h.I_x, h.I_y, h.I_z])
    added = -np.array([
        [h.X_udot, 0, 0, 0, 0, 0],
        [0, h.Y_vdot, 0, 0, 0, h.Y_rdot],
        [0, 0, h.Z_wdot, 0, h.Z_qdot, 0],
        [0, 0, 0, h.K_pdot, 0, 0],
        [0, 0, h.M_wdot, 0, h.M_qdot, 0],
        [0, h.N_vdot, 0, 0, 0, h.N_rdot],
    ], dtype=float)
    surge_linear = h.X_u - h.X_u_abs_u * speed
    if surge_linear > 0:
        raise ModelError(
            f"hull.X_u_abs_u = {exact(h.X_u_abs_u)} kg/m is below X_u / U = {h.X_u / speed:g} "
            "kg/m: "
            "the linear remainder of the surge drag would be a thrust")
    damping = np.array([
        [surge_linear, 0, 0, 0, 0, 0],
        [0, h.Y_v, 0, 0, 0, h.Y_r],
        [0, 0, h.Z_w, 0, h.Z_q, 0],
        [0, 0, 0, h.K_p, 0, 0],
        [0, 0, h.M_w, 0, h.M_q, 0],
        [0, h.N_v, 0, 0, 0, h.N_r],
    ], dtype=float)
    # the side fins' lift (hull.fin_lift) acts on the relative velocity at each fin,
    # w_r - x_f q and v_r + x_f r, with the speed factor of the angle of attack at cruise
    lift = fin_lift_terms(vehicle)
    for (row, col), name in {(2, 2): "Z_w", (2, 4): "Z_q", (4, 2): "M_w", (4, 4): "M_q",
                             (1, 1): "Y_v", (1, 5): "Y_r", (5, 1): "N_v",
                             (5, 5): "N_r"}.items():
        damping[row, col] += lift[name]
    quadratic = np.array([h.X_u_abs_u, h.Y_v_abs_v, h.Z_w_abs_w, h.K_p_abs_p, h.M_q_abs_q,
                          h.N_r_abs_r])
    strips = cross_flow_strips(vehicle)
    if strips.size:  # the strips' drag replaces the hull's diagonal cross-flow terms
        quadratic[[1, 2, 4, 5]] = 0.0
    fin = stabilised_caudal_fin(vehicle, placement)
    c = vehicle.caudal_fin
    return NonlinearModel(
        rigid_mass=rigid,
        added_mass=added,
        mass_inverse=np.linalg.inv(rigid + added),
        coriolis_added_mass=(added + added.T) / 2,
        munk_factor=1.0 if h.munk else 0.0,
        linear_damping=damping,
        quadratic_damping=quadratic,
        r_g=r_g,
        r_b=r_g - np.array([h.x_gb, 0.0, h.z_gb]),
        weight=vehicle.weight,
        buoyancy=vehicle.weight,  # neutrally buoyant, as the linear model (Vehicle.weight)
        fin_a=np.ascontiguousarray(fin.A),
        fin_b=np.ascontiguousarray(fin.B),
        fin_c=np.ascontiguousarray(fin.C),
        fin_limits=np.array([c.min_thrust, c.max_thrust, -c.max_roll_moment,
                             c.max_roll_moment]),
        cruise_speed=speed,
        body_lift=body_lift_coefficients(vehicle),
        strips=strips,
    )


def derivatives(model: NonlinearModel, state: np.ndarray, inputs: np.ndarray,
                current: np.ndarray | None = None,
                external: np.ndarray | None = None) -> np.ndarray:
    """Time derivative of the state.

    Parameters
    ----------
    model : NonlinearModel
    state : (19,) ndarray
        :data:`STATES`.
    inputs : (6,) ndarray
        :data:`INPUTS` [N, N*m].
    current : (3,) ndarray, optional
        Current velocity in the NED frame [m/s]; none by default.
    external : (6,) ndarray, optional
        Further body forces and moments, e.g. waves [N, N*m].
    """
    out = np.empty(len(STATES))
    current = np.zeros(3) if current is None else np.asarray(current, dtype=float)
    external = np.zeros(6) if external is None else np.asarray(external, dtype=float)
    rhs(np.asarray(state, dtype=float), np.asarray(inputs, dtype=float), current, external,
         *model.arrays(), out)
    return out


def fin_forces(model: NonlinearModel, fin_states: np.ndarray) -> tuple[np.ndarray, ...]:
    """Unclipped and clipped thrust [N] and roll moment [N*m] of fin states ``(..., 7)``."""
    demand = fin_states @ model.fin_c.T
    lim = model.fin_limits
    return (demand[..., 0], np.clip(demand[..., 0], lim[0], lim[1]), demand[..., 1],
            np.clip(demand[..., 1], lim[2], lim[3]))


def kinetic_energy(model: NonlinearModel, state: np.ndarray) -> np.ndarray:
    """Kinetic energy of the vehicle and the water it carries, ``nu^T M nu / 2`` [J].

    Uses the symmetric part of M_A, the inertia the Coriolis forces are formed from.
    """
    nu = np.asarray(state)[..., :6]
    mass = model.rigid_mass + model.coriolis_added_mass
    return 0.5 * np.einsum("...i,ij,...j->...", nu, mass, nu)


def trim(model: NonlinearModel, speed: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Steady straight flight at ``speed`` (cruise by default), no current.

    Solves the 15 steady-state equations (nu, roll and pitch, fin states) for the force
    command, the other velocities, roll, pitch and the fin states; position and heading
    stay zero, the torque command and the side fins zero.

    Returns
    -------
    state : (19,) ndarray
    inputs : (6,) ndarray

    Raises
    ------
    ModelError
        If no trim is found (e.g. the thrust it needs is beyond the fin's limits).
    """
    speed = model.cruise_speed if speed is None else float(speed)
    free = [1, 2, 3, 4, 5, 9, 10, *range(12, 19)]
    rows = [0, 1, 2, 3, 4, 5, 9, 10, *range(12, 19)]

    def unpack(z):
        state = np.zeros(len(STATES))
        state[0] = speed
        state[free] = z[1:]
        inputs = np.zeros(len(INPUTS))
        inputs[0] = z[0]
        return state, inputs

    def residual(z):
        state, inputs = unpack(z)
        return derivatives(model, state, inputs)[rows]

    # initial guess: the fin's DC gain against the drag with every other motion at rest
    dc = model.fin_c @ np.linalg.solve(-model.fin_a, model.fin_b)
    drag = model.linear_damping[0, 0] * speed + model.quadratic_damping[0] * speed**2
    command = -drag / dc[0, 0]
    guess = np.zeros(len(free) + 1)
    guess[0] = command
    guess[-7:] = np.linalg.solve(-model.fin_a, model.fin_b @ np.array([command, 0.0]))
    solution = scipy.optimize.root(residual, guess, method="hybr", options={"xtol": 1e-13})
    state, inputs = unpack(solution.x)
    scale = max(1.0, abs(drag))
    if not solution.success or np.max(np.abs(residual(solution.x))) > 1e-8 * scale:
        raise ModelError(f"no trim at {speed:g} m/s: {solution.message}")
    demand = float(model.fin_c[0] @ state[12:])
    low, high = model.fin_limits[:2]
    if not low <= demand <= high:
        raise ModelError(f"trim at {speed:g} m/s needs {demand:.4g} N of thrust, outside the "
                         f"fin's [{low:g}, {high:g}] N")
    return state, inputs


def linearise(model: NonlinearModel, state: np.ndarray, inputs: np.ndarray,
              step: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians ``A = df/dx`` (19, 19) and ``B = df/du`` (19, 6) by central differences.

    ``step`` is relative to ``max(1, |x_i|)``. The quadratic drag terms ``c |v| v`` have a
    central difference of ``c h`` at ``v = 0`` instead of 0, an error of order ``step``.
    """
    state = np.asarray(state, dtype=float)
    inputs = np.asarray(inputs, dtype=float)

    def jacobian(point, evaluate):
        columns = []
        for i in range(point.size):
            h = step * max(1.0, abs(point[i]))
            up, down = point.copy(), point.copy()
            up[i] += h
            down[i] -= h
            columns.append((evaluate(up) - evaluate(down)) / (2 * h))
        return np.column_stack(columns)

    a = jacobian(state, lambda x: derivatives(model, x, inputs))
    b = jacobian(inputs, lambda u: derivatives(model, state, u))
    return a, b
