"""Caudal fin with Theodorsen unsteady hydrodynamics (paper Eqs. 16-36), and its stabilisation
by pole placement (Sec. 4.2.1).

Symbols
-------
Z : plunge (lateral) displacement of the foil [m]; alpha : foil angle [rad].
phi_1..phi_3 : states of the Theodorsen filter (controllable canonical form).
F_a : actuator force [N]; tau_a : actuator torque [N*m] (Eqs. 16-17).
a : half chord [m]; b : pivot offset along the chord [m]; U : free stream [m/s].
tau_X : thrust [N]; tau_K : roll moment [N*m] delivered to the hull (Eq. 36).

Equations (per unit span, then times the span: docs/errata.md#E2)::

    w_c   = -Zdot + U alpha + (a/2 - b) alphadot            (downwash, docs/errata.md#E4)
    L     = 2 pi rho a U C{w_c} + pi rho a^2 (-Zddot + U alphadot - b alphaddot)
    M     = -pi rho a^3 U / 2 alphadot + pi rho a^2 U C{w_c} - pi/8 rho a^4 alphaddot
    m (Zddot + b alphaddot) = L + F_a
    J alphaddot             = M + tau_a - b F_a

where ``C{.}`` is the Theodorsen filter of :mod:`auvtune.model.theodorsen`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

from auvtune.errors import ModelError
from auvtune.model.scales import guarded_builder
from auvtune.model.theodorsen import theodorsen_state_space
from auvtune.model.vehicle import Vehicle
from auvtune.model.vehicle_rules import placement_problem
from auvtune.settings import INNER_LOOPS

__all__ = [
    "INNER_LOOPS",
    "LQR_STATE_WEIGHT_FLOOR",
    "PolePlacement",
    "caudal_fin",
    "inner_feedback",
    "lqr_caudal",
    "place_caudal_poles",
    "stabilised_caudal_fin",
]

# Readings of the caudal fin's inner loop (docs/model.md, "Inner loop"):
# placement = Sec. 4.2.1's pole placement inside the PID loop; lqr = a robust state feedback;
# none = Sec. 6.1 literally, the PID drives the applied force and torque directly.

# LQR state weight on every state beyond the Bryson output weights (makes Q > 0)
LQR_STATE_WEIGHT_FLOOR = 1e-6

CAUDAL_STATES = ["Z", "alpha", "Z_dot", "alpha_dot", "phi_1", "phi_2", "phi_3"]


@guarded_builder("caudal fin", "[caudal_fin], [theodorsen] and [environment]")
def caudal_fin(vehicle: Vehicle) -> ct.StateSpace:
    """Open-loop caudal-fin model (7 states, 2 inputs, 2 outputs).

    The matrices are derived from Eqs. 16-22 directly: the printed Eqs. 33-35 swap the
    roles of ``F_1``/``F_2`` and use an undefined ``K_f`` (docs/errata.md#E3), and the
    printed ``C`` has six columns for seven states (docs/errata.md#E5).

    Returns
    -------
    control.StateSpace
        States ``Z, alpha, Z_dot, alpha_dot, phi_1, phi_2, phi_3``; inputs ``F_a`` [N],
        ``tau_a`` [N*m]; outputs ``tau_X`` [N], ``tau_K`` [N*m].
    """
    fin = vehicle.caudal_fin
    rho = vehicle.environment.water_density
    speed = vehicle.environment.cruise_speed
    a, b, span = fin.half_chord, fin.pivot_offset, fin.span

    added_mass = np.pi * rho * a**2 * span
    added_inertia = np.pi / 8 * rho * a**4 * span
    e1 = np.array(
        [
            [fin.mass + added_mass, (fin.mass + added_mass) * b],
            [0.0, fin.inertia + added_inertia],
        ]
    )
    e2 = np.array(
        [
            [0.0, added_mass * speed],
            [0.0, -np.pi * rho * a**3 / 2 * speed * span],
        ]
    )
    e3 = np.array([[2 * np.pi * rho * a * speed * span], [np.pi * rho * a**2 * speed * span]])
    b0 = np.array([[1.0, 0.0], [-b, 1.0]])
    c_fk = np.array([[0.0, speed]])
    c_fd = np.array([[-1.0, a / 2 - b]])
    at, bt, ct_, dt = theodorsen_state_space(vehicle.theodorsen, a, speed)

    e1_inv = np.linalg.inv(e1)
    a_mat = np.zeros((7, 7))
    a_mat[0:2, 2:4] = np.eye(2)
    a_mat[2:4, 0:2] = e1_inv @ (dt * e3 @ c_fk)
    a_mat[2:4, 2:4] = e1_inv @ (e2 + dt * e3 @ c_fd)
    a_mat[2:4, 4:7] = e1_inv @ e3 @ ct_
    a_mat[4:7, 0:2] = bt @ c_fk
    a_mat[4:7, 2:4] = bt @ c_fd
    a_mat[4:7, 4:7] = at
    b_mat = np.zeros((7, 2))
    b_mat[2:4, :] = e1_inv @ b0
    c_mat = np.zeros((2, 7))
    c_mat[0, 0] = fin.thrust_gain
    c_mat[1, 1] = fin.roll_moment_gain
    return ct.ss(
        a_mat,
        b_mat,
        c_mat,
        np.zeros((2, 2)),
        states=CAUDAL_STATES,
        inputs=["F_a", "tau_a"],
        outputs=["tau_X", "tau_K"],
        name="caudal",
    )


@dataclass(frozen=True)
class PolePlacement:
    """Full-state feedback ``u = N v - K x`` for the caudal fin (Sec. 4.2.1).

    Also holds the other inner-loop readings (:func:`inner_feedback`): LQR, and ``none``
    (``K = 0``, ``N = I``: the command is the applied force and torque).

    Attributes
    ----------
    gain : (2, 7) ndarray
        State-feedback gain K, [N or N*m per state unit].
    target_poles : ndarray of complex
        Poles asked for [1/s].
    closed_loop_poles : ndarray of complex
        Eigenvalues of ``A - B K`` [1/s].
    reference_gain : (2, 2) ndarray
        N: scales the command so a steady full command (F_a = 127 N, tau_a = 10.16 N*m)
        gives the Table 2 thrust (100 N) and roll moment (2 N*m).
    """

    gain: np.ndarray
    target_poles: np.ndarray
    closed_loop_poles: np.ndarray
    reference_gain: np.ndarray
    method: str = "placement"


@guarded_builder("caudal fin", "[caudal_fin]")
def place_caudal_poles(vehicle: Vehicle, poles: tuple[complex, ...] | None = None) -> PolePlacement:
    """Place the caudal fin's poles (python-control ``place``) and normalise its DC gain.

    Parameters
    ----------
    vehicle : Vehicle
    poles : sequence of complex, optional
        Seven target poles [1/s]; the vehicle file's ``caudal_fin.poles`` by default.

    Raises
    ------
    ModelError
        If the number of poles is not seven, a pole is not in the open left half-plane,
        complex poles lack their conjugates, or placement fails.
    """
    plant = caudal_fin(vehicle)
    target = np.asarray(poles if poles is not None else vehicle.caudal_fin.poles, dtype=complex)
    # the vehicle file's poles were checked on loading, naming the file and key
    where = "" if poles is not None else " (the vehicle file's caudal_fin.poles)"
    problem = placement_problem(target, plant.nstates, np.linalg.matrix_rank(plant.B))
    if problem:
        raise ModelError(problem + where)
    try:
        with warnings.catch_warnings():
            # the YT iteration may stop short of its tolerance; what counts is checked below
            warnings.simplefilter("ignore", UserWarning)
            gain = np.asarray(ct.place(plant.A, plant.B, target))
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ModelError(f"pole placement failed: {exc}{where}") from None
    a_cl = plant.A - plant.B @ gain
    reached = np.sort_complex(np.linalg.eigvals(a_cl))
    miss = np.max(np.abs(reached - np.sort_complex(target)) / np.maximum(np.abs(target), 1.0))
    if miss > 1e-4:
        raise ModelError(f"pole placement missed its targets (relative error {miss:.2g}): "
                         f"choose distinct poles{where}")
    return PolePlacement(
        gain=gain,
        target_poles=target,
        closed_loop_poles=np.linalg.eigvals(a_cl),
        reference_gain=_reference_gain(vehicle, plant, a_cl),
    )


def _reference_gain(vehicle: Vehicle, plant: ct.StateSpace, a_cl: np.ndarray) -> np.ndarray:
    """N such that a steady full command gives the Table 2 thrust and roll moment."""
    dc = plant.C @ np.linalg.solve(-a_cl, plant.B)
    fin = vehicle.caudal_fin
    wanted = np.diag(
        [fin.thrust_gain / fin.max_force, fin.roll_moment_gain / fin.max_torque]
    )  # [N/N, N*m/(N*m)] per unit of state: Table 2 thrust at a full command
    return np.linalg.solve(dc, wanted)


def lqr_caudal(vehicle: Vehicle) -> PolePlacement:
    """LQR state feedback for the caudal fin, with Bryson's weights (python-control ``lqr``).

    ``J = int x^T Q x + u^T R u dt`` with ``Q = C^T diag(1/tau_X,max^2, 1/tau_K,max^2) C +
    1e-6 I`` (the Table 2 thrust and roll moment as the outputs' full scale, a small floor
    on every state so that Q > 0) and ``R = diag(1/F_a,max^2, 1/tau_a,max^2)`` (the actuator
    limits): Bryson's rule, each term normalised by its largest acceptable value. The
    reference gain N is normalised as for the pole placement.
    """
    plant = caudal_fin(vehicle)
    fin = vehicle.caudal_fin
    output_weight = np.diag([1 / fin.thrust_gain**2, 1 / fin.roll_moment_gain**2])
    q = plant.C.T @ output_weight @ plant.C + LQR_STATE_WEIGHT_FLOOR * np.eye(plant.nstates)
    r = np.diag([1 / fin.max_force**2, 1 / fin.max_torque**2])
    gain, _, poles = ct.lqr(plant.A, plant.B, q, r)
    gain = np.asarray(gain)
    a_cl = plant.A - plant.B @ gain
    return PolePlacement(gain=gain, target_poles=np.asarray(poles, dtype=complex),
                         closed_loop_poles=np.linalg.eigvals(a_cl),
                         reference_gain=_reference_gain(vehicle, plant, a_cl), method="lqr")


def inner_feedback(
    vehicle: Vehicle, inner: str | None = None, poles: tuple[complex, ...] | None = None
) -> PolePlacement:
    """The caudal fin's inner loop under one reading of the paper.

    Parameters
    ----------
    vehicle : Vehicle
    inner : {"placement", "lqr", "none"}, optional
        The vehicle file's ``caudal_fin.inner`` by default.
    poles : sequence of complex, optional
        Pole-placement targets (``placement`` only).

    Raises
    ------
    ModelError
        For an unknown reading, or a failed pole placement.
    """
    inner = inner if inner is not None else vehicle.caudal_fin.inner
    if inner == "placement":
        return place_caudal_poles(vehicle, poles)
    if inner == "lqr":
        return lqr_caudal(vehicle)
    if inner == "none":
        plant = caudal_fin(vehicle)
        return PolePlacement(gain=np.zeros((2, plant.nstates)), target_poles=np.array([]),
                             closed_loop_poles=np.linalg.eigvals(plant.A),
                             reference_gain=np.eye(2), method="none")
    raise ModelError(f"unknown inner loop {inner!r}: expected one of {', '.join(INNER_LOOPS)}")


def stabilised_caudal_fin(
    vehicle: Vehicle, placement: PolePlacement | None = None
) -> ct.StateSpace:
    """Caudal fin closed by its inner loop, driven by force and torque commands.

    ``placement`` is the inner loop; the vehicle file's ``caudal_fin.inner`` by default.

    Returns
    -------
    control.StateSpace
        Inputs ``F_a_cmd`` [N], ``tau_a_cmd`` [N*m]; outputs ``tau_X``, ``tau_K``; states
        as :func:`caudal_fin`.
    """
    plant = caudal_fin(vehicle)
    placement = placement if placement is not None else inner_feedback(vehicle)
    return ct.ss(
        plant.A - plant.B @ placement.gain,
        plant.B @ placement.reference_gain,
        plant.C,
        np.zeros((2, 2)),
        states=CAUDAL_STATES,
        inputs=["F_a_cmd", "tau_a_cmd"],
        outputs=["tau_X", "tau_K"],
        name="caudal_stabilised",
    )
