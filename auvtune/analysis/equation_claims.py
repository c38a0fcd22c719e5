"""The paper's equations checked against each other (Secs. 3.2-4.3): the sway-yaw and
heave-pitch models as printed, their output rows, the sign of the state feedback, the
caudal fin's instability inside a stable coupled system, the two forms of the Theodorsen
filter and the thrust of a displaced fin. Each claim computes what the printed equation
gives with the vehicle file's coefficients (docs/errata.md, E20-E29); the group function
returns its :class:`Claim` list (:mod:`auvtune.analysis.reproduce`)."""

from __future__ import annotations

import numpy as np

from auvtune.analysis.claim import Claim
from auvtune.model.vehicle import Vehicle

__all__ = ["eq29_literal_error", "equation_claims", "printed_heave_pitch", "printed_sway_yaw"]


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


def eq29_literal_error(vehicle: Vehicle, k_max: float, n: int = 2001) -> tuple[float, float]:
    """Eq. 29 read with Eq. 20's coefficients, ``a3 + (a2 s^2 + a1 s + a0) / (s^3 + b2 s^2 +
    b1 s + b0)``, against Eq. 20 itself at ``s = i k``: its quasi-steady value ``C(0)`` and
    the largest difference over ``0 <= k <= k_max`` [-]."""
    from auvtune.model.theodorsen import theodorsen_rational

    c = vehicle.theodorsen
    k = np.linspace(0.0, k_max, n)
    s = 1j * k
    literal = c.a3 + (c.a2 * s**2 + c.a1 * s + c.a0) / (s**3 + c.b2 * s**2 + c.b1 * s + c.b0)
    return float(literal[0].real), float(np.abs(literal - theodorsen_rational(c, k)).max())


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
    from auvtune.analysis.stability import reduced_frequency_max
    from auvtune.model import caudal_fin, coupled_system, dorsal_fin, inner_feedback, pectoral_fin
    from auvtune.model.theodorsen import theodorsen_rational

    h = vehicle.hull
    k_max = reduced_frequency_max(vehicle)
    steady29, error29 = eq29_literal_error(vehicle, k_max)
    steady20 = float(theodorsen_rational(vehicle.theodorsen, 0.0)[0].real)
    fin_spec = vehicle.caudal_fin
    stroke = fin_spec.max_thrust / fin_spec.thrust_gain  # Z for Table 2's thrust [m]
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
        Claim("C41", "Sec. 3.2, Eqs. 20 and 29", "Eq. 29 is Eq. 20 in the Laplace variable",
              "C(s) = a_c + (a2 s^2 + a1 s + a0) / (s^3 + b2 s^2 + b1 s + b0), a_c = a3",
              {"Eq. 20": f"C(0) = {steady20:.4g}",
               "Eq. 29 read literally": f"C(0) = {steady29:.4g}; differs from Eq. 20 by up to "
                                        f"{error29:.2g} over 0 <= k <= {k_max:.3g}"},
              "paper inconsistent" if error29 > 1e-3 else "match",
              "Both evaluated at s = i k with the vehicle file's Theodorsen coefficients, up to "
              "the fin's largest reduced frequency: Eq. 29 equals Eq. 20 only if its "
              "numerator's coefficients are a_i - a3 b_i, which the paper does not say; with "
              "the same symbols it adds a3 to Eq. 20 (docs/errata.md#E23)."),
        Claim("C42", "Sec. 3.2, Eq. 36 and Eqs. 16-19", "The fin's thrust is tau_X = 100 Z",
              "100 N at full thrust",
              {"model": f"Table 2's {fin_spec.max_thrust:g} N needs a steady Z = "
                        f"{stroke:.3g} m, {stroke / fin_spec.chord:.3g} chords of the fin; "
                        "Eqs. 18-19 give no force for a steady Z (Zdot = alpha = 0)"},
              "paper inconsistent",
              "Eq. 36 makes the thrust proportional to the fin's lateral displacement, while "
              "the paper's own lift model (Eq. 18, Theodorsen) depends on Z only through its "
              "rates: a displaced, still foil has no force. A flapping foil's thrust is the "
              "mean streamwise force over a stroke, quadratic in amplitude and frequency "
              "(docs/errata.md#E20). auvtune keeps Eq. 36 as the paper's reading."),
    ]
