"""The paper's equations checked against each other (Secs. 3.3-4.3): the sway-yaw and
heave-pitch models as printed, their output rows, the sign of the state feedback and the
caudal fin's instability inside a stable coupled system. Each claim computes what the
printed equation gives with the vehicle file's coefficients (docs/errata.md, E21-E31); the
group function returns its :class:`Claim` list (:mod:`auvtune.analysis.reproduce`)."""

from __future__ import annotations

import numpy as np

from auvtune.analysis.claim import Claim
from auvtune.model.vehicle import Vehicle

__all__ = ["equation_claims", "printed_heave_pitch", "printed_sway_yaw"]


def printed_sway_yaw(vehicle: Vehicle) -> np.ndarray:
    """State matrix [1/s] of Eq. 38 as printed: ``M [vdot, rdot] + N [v, r] = tau`` with
    Eq. 39's mass matrix ``M`` and ``N = [[0, m U], [0, m x_g U]]`` (Eq. 38's Coriolis
    column; no damping, docs/errata.md#E7)."""
    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    mass = np.array([[h.mass - h.Y_vdot, h.mass * h.x_g - h.Y_rdot],
                     [h.mass * h.x_g - h.N_vdot, h.I_z - h.N_rdot]])
    coriolis = np.array([[0.0, h.mass * speed], [0.0, h.mass * h.x_g * speed]])
    return -np.linalg.solve(mass, coriolis)


def printed_heave_pitch(vehicle: Vehicle) -> np.ndarray:
    """State matrix [1/s] of Eq. 42 as printed, in ``w, q, theta``: Eq. 42's mass matrix
    (``+m x_g`` in the heave row) and damping, ``theta_dot = q`` from Eq. 41, and no
    restoring moment (Eq. 42 has none)."""
    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    mass = np.array([[h.mass - h.Z_wdot, h.mass * h.x_g - h.Z_qdot],
                     [-h.mass * h.x_g - h.M_wdot, h.I_y - h.M_qdot]])
    forces = np.array([[h.Z_w, h.Z_q + h.mass * speed, 0.0],
                       [h.M_w, h.M_q - h.mass * h.x_g * speed, 0.0]])
    a = np.zeros((3, 3))
    a[:2] = np.linalg.solve(mass, forces)
    a[2, 1] = 1.0
    return a


def _poles(a: np.ndarray) -> str:
    return ", ".join(f"{p.real + 0.0:.3g}" + (f"{p.imag:+.3g}j" if abs(p.imag) > 1e-12 else "")
                     for p in sorted(np.linalg.eigvals(a), key=lambda p: (p.real, p.imag)))


def _dc_row(system, row: np.ndarray, inputs: tuple[str, ...]) -> str:
    """Steady output of the output row ``row`` per unit of each force [N] and moment [N*m]
    input (the DC gain)."""
    columns = [system.input_labels.index(name) for name in inputs]
    units = {name: "N*m" if name in ("tau_N", "tau_M") else "N" for name in inputs}
    gain = row @ np.linalg.solve(-system.A, system.B[:, columns])
    gain = np.where(np.abs(gain) > 1e-9 * np.abs(gain).max(), gain, 0.0)  # rounding residue
    return "steady value " + ", ".join(f"{value:.3g} per {units[name]} of {name}"
                                       for value, name in zip(gain, inputs, strict=True))


def equation_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.model import caudal_fin, coupled_system, dorsal_fin, inner_feedback, pectoral_fin

    h = vehicle.hull
    sway = printed_sway_yaw(vehicle)
    sway_poles = np.linalg.eigvals(sway)
    heave = printed_heave_pitch(vehicle)
    heave_poles = np.linalg.eigvals(heave)
    dorsal, pectoral = dorsal_fin(vehicle), pectoral_fin(vehicle)
    fin = caudal_fin(vehicle)
    feedback = inner_feedback(vehicle, "placement")
    minus = np.linalg.eigvals(fin.A - fin.B @ feedback.gain).real.max()
    plus = np.linalg.eigvals(fin.A + fin.B @ feedback.gain).real.max()
    fin_poles = np.linalg.eigvals(fin.A)
    coupled = np.linalg.eigvals(coupled_system(vehicle).A)
    shared = sum(bool(np.min(np.abs(coupled - p)) < 1e-6 * max(1.0, abs(p))) for p in fin_poles)
    return [
        Claim("C35", "Sec. 3.3, Eqs. 38-39; Sec. 8", "The sway-yaw model (Eq. 38) is part of "
              "a stable system", "stable (Sec. 8)",
              {"Eq. 38 as printed": f"poles {_poles(sway)} 1/s",
               "auvtune's model": f"poles {_poles(dorsal.A)} 1/s (linear damping kept)"},
              "paper inconsistent" if np.abs(sway_poles).min() < 1e-9 else "mismatch",
              "Eigenvalues of Eq. 38 with the vehicle file's masses and x_g: the printed "
              "equation has no term in v, so sway is a pure integrator (a pole at exactly 0) "
              "whatever the coefficients, against Sec. 8's stable system (docs/errata.md#E7, "
              "#E25). auvtune keeps the linear damping Y_v, Y_r, N_v, N_r."),
        Claim("C36", "Sec. 3.3, Eq. 40; Sec. 3.5", "The dorsal subsystem's output is "
              "y = [40 0.4] [v r]", "y = 40 v + 0.4 r (one output)",
              {"model": "outputs v [m/s] and r [rad/s] (C = I)",
               "Eq. 40's row": _dc_row(dorsal, np.array([40.0, 0.4]), ("tau_Y", "tau_N"))},
              "paper inconsistent",
              "Eq. 40 gives one output for two states, weighted by Table 2's 40 N and 0.4 N*m, "
              "so it adds a speed and a rate with force units; Sec. 3.5 says the dorsal "
              "subsystem outputs the two velocities (and calls them 'sway and heave'). The "
              "row is shown as the steady output per unit force and moment in auvtune's "
              "model; auvtune outputs v and r, which the coupled system needs "
              "(docs/errata.md#E26)."),
        Claim("C37", "Sec. 3.4, Eq. 44; Sec. 3.5", "The pectoral subsystem's output is "
              "y = [50 1] [w q]", "y = 50 w + q (one output)",
              {"model": "outputs w [m/s], q [rad/s] and theta [rad] (C = I)",
               "Eq. 44's row": _dc_row(pectoral, np.array([50.0, 1.0, 0.0]),
                                       ("tau_Z", "tau_M"))},
              "paper inconsistent",
              "As Eq. 40: one output for two states, weighted by Table 2's 50 N and 1 N*m; "
              "Sec. 3.5 says the outputs are the heave and pitch velocities, and the pitch "
              "loop (Sec. 6.2) needs the pitch angle, which Eq. 44 has no place for "
              "(docs/errata.md#E26)."),
        Claim("C38", "Sec. 3.4, Eqs. 41-42", "Eq. 42 linearises Eq. 41", "Eq. 42",
              {"Eq. 42 as printed": f"poles {_poles(heave)} 1/s",
               "auvtune's model": f"poles {_poles(pectoral.A)} 1/s (restoring moment "
                        f"-W z_gb = {-vehicle.weight * h.z_gb:.3g} N*m/rad)"},
              "paper inconsistent" if np.abs(heave_poles).min() < 1e-9 else "mismatch",
              "Eq. 41 has the restoring moment x_gb W cos(theta) + z_gb W sin(theta); Eq. 42 "
              "drops it (and writes Z_q for Eq. 41's Z_uq u, and M_w U where Eq. 41 has no "
              "M_uw term), so the printed heave-pitch model has no pitch stiffness: theta "
              "integrates q, a pole at exactly 0. auvtune linearises Eq. 41's restoring "
              "moment (docs/errata.md#E27)."),
        Claim("C39", "Sec. 4.2.1, Eqs. 51-52", "U_c = K x gives x' = (A - B K) x",
              "A - B K",
              {"A - B K (auvtune's K)": f"largest real part {minus:.3g} 1/s",
               "A + B K (Eq. 51 substituted)": f"largest real part {plus:.3g} 1/s"},
              "paper inconsistent",
              "Substituting Eq. 51, U_c = K x, into Eq. 47 gives A + B K, not Eq. 52's "
              "A - B K. With the pole-placement gain (python-control's place, u = -K x) the "
              "sign decides stability: the eigenvalues of the caudal fin closed each way "
              "(docs/errata.md#E28)."),
        Claim("C40", "Sec. 4.1 against Secs. 4.3, 7 and 8", "An unstable caudal fin inside a "
              "coupled system that satisfies the Lyapunov equation", "both",
              {"model": f"{shared} of the fin's {len(fin_poles)} eigenvalues are eigenvalues "
                        f"of the coupled system (largest real part of the fin's: "
                        f"{fin_poles.real.max() + 0.0:.3g} 1/s)"},
              "paper inconsistent" if shared == len(fin_poles) else "mismatch",
              "The caudal fin is in cascade with the hull (Sec. 3.5), so its eigenvalues are "
              "eigenvalues of the coupled system of Eq. 53: if the fin is unstable "
              "(Sec. 4.1), the coupled system is not Hurwitz and no P solves Eq. 56. The "
              "paper's statements agree only if Eq. 53 contains the pole placement of Sec. "
              "4.2.1, which it does not say (docs/errata.md#E29; C15, C18)."),
    ]
