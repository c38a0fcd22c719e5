"""The paper's claims about its model (Secs. 2-5, 7 and 8): stress, stability analysis,
coefficients and disturbances. Each group function returns its :class:`Claim` list and
registers its figures (:mod:`auvtune.analysis.reproduce`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from auvtune.analysis.claim import READINGS, Claim, by_reading, fmt
from auvtune.model.vehicle import Vehicle

__all__ = ["analysis_claims", "hull_friction_drag", "model_claims", "stress_claims"]


def stress_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.analysis.stress import (
        MATERIALS,
        PAPER_STRESS_MPA,
        assess_stress,
        buckling_pressure,
    )

    report = assess_stress(vehicle)
    fast = assess_stress(vehicle, current=-4.0)  # a head current: the worst case
    parts = report.part_stress_mpa
    h = vehicle.hull
    ratio = 0.392e6 * h.diameter / (2 * PAPER_STRESS_MPA["hull"] * 1e6)
    claims = [
        Claim("C01", "Sec. 5, Eq. 57", "Static pressure at 40 m", "0.392 MPa",
              {"model": fmt(report.static_pressure_pa / 1e6, 4, "MPa")},
              "match" if abs(report.static_pressure_pa - 392400) < 1 else "mismatch",
              "P_s = rho g h with rho = 1000 kg/m^3, g = 9.81 m/s^2, h = 40 m."),
        Claim("C02", "Sec. 5, Eq. 58", "Dynamic pressure at 2.57 m/s", "3.302 kPa",
              {"model": fmt(report.dynamic_pressure_pa / 1e3, 4, "kPa")},
              "match" if abs(report.dynamic_pressure_pa - 3302.45) < 1 else "mismatch",
              "P_d = rho v^2 / 2; the paper's substitution after Eq. 58 drops the square but "
              "its number has it (docs/errata.md#E10)."),
        Claim("C03", "Sec. 5.1", "Hull stress", f"{PAPER_STRESS_MPA['hull']} MPa",
              {"model": fmt(parts["hull"], 4, "MPa")}, "not checkable",
              f"Table 1 (the hull's dimensions) is missing, so the paper's number cannot be "
              f"checked. For scale: thin-cylinder hoop stress p D / (2 t) with the assumed "
              f"D = {h.diameter} m and t = {h.wall_thickness * 1e3:g} mm. The paper's value "
              f"corresponds to D/t = {h.diameter / ratio:.0f} (t = {ratio * 1e3:.2f} mm)."),
    ]
    for number, part in (("C04", "caudal"), ("C05", "dorsal"), ("C06", "pectoral")):
        claims.append(Claim(
            number, "Sec. 5.1", f"{part.capitalize()} fin stress",
            f"{PAPER_STRESS_MPA[part]} MPa", {"model": fmt(parts[part], 4, "MPa")},
            "not checkable",
            "The paper states neither its method nor its loads, and the motion amplitudes are "
            f"assumed. For scale: root bending under the peak Theodorsen lift "
            f"{report.fin_force_n[part]:.4g} N at the fin's maximum frequency (docs/model.md)."))
    buckling = report.modes["hull_buckling"]
    rise = fast.total_mpa - report.total_mpa
    # the paper's own hull: D/t from its hull stress at 40 m (C03) and L/D = 4 (Sec. 2); a
    # Windenburg-Trilling pressure depends on D/t and L/D only, so no dimension is assumed
    aluminium = MATERIALS["aluminium"]
    slenderness = h.diameter / ratio
    paper_collapse, _ = buckling_pressure(1.0, 1.0 / slenderness, 4.0,
                                          aluminium.elastic_modulus_gpa * 1e9,
                                          aluminium.poisson_ratio)
    rho_g = vehicle.environment.water_density * vehicle.environment.gravity
    claims += [
        Claim("C07", "Sec. 7.1", "Total stress (sum over parts)",
              f"{PAPER_STRESS_MPA['total']} MPa", {"model": fmt(report.total_mpa, 4, "MPa")},
              "paper inconsistent",
              "The paper adds the hull's hoop stress to the fins' root bending stresses: they "
              "act in different parts and directions, so their sum is the stress of no point "
              "of the vehicle and cannot be compared with an allowable stress. auvtune's sum of "
              "C03-C06 is shown for scale only."),
        Claim("C08", "Sec. 7.1", "The vehicle's stress is within the material's allowable "
              "range (safe at 40 m)", "safe (52.08 MPa < 240 MPa)",
              {"paper's D/t": f"D/t = {slenderness:.0f}, L/D = 4: buckling collapse at "
                              f"{paper_collapse / rho_g:.2f} m for any diameter",
               "model": f"hoop yield factor {report.modes['hull_hoop_yield'].safety_factor:.2f}"
                        f"; buckling factor {buckling.safety_factor:.2f} "
                        f"(needs {buckling.required_safety_factor:g}); collapse at "
                        f"{report.collapse_depth_m:.1f} m"},
              "mismatch" if paper_collapse < 0.392e6 else "match",
              "The paper's own numbers decide it without an assumed dimension: its hull stress "
              "at 40 m (C03) fixes D/t, Sec. 2 fixes L/D = 4, and an unstiffened aluminium "
              "tube of those proportions buckles (Windenburg-Trilling, E = 68.9 GPa) long "
              "before 40 m, whatever its diameter. The assumed 3 mm wall gives the same "
              "verdict. The paper does not check buckling although Sec. 7.1 names it."),
        Claim("C09", "Sec. 7.1", "Disturbances raise the total stress by 30-50 MPa",
              "+30 to +50 MPa", {"model": f"+{rise:.3g} MPa with a 4 m/s head current (hull "
                                          f"+{fast.part_stress_mpa['hull'] - parts['hull']:.2g}"
                                          " MPa)"},
              "not checkable",
              "The paper gives neither its method nor the disturbance it means, so its range "
              f"cannot be checked (auvtune's +{rise:.3g} MPa falls "
              f"{'inside' if 30 <= rise <= 50 else 'outside'} it). "
              "A current raises the dynamic pressure on the hull (0.5 rho ((U + u_c)^2 - U^2) "
              "= 18 kPa at 4 m/s, a small change) and the fins' lift, which grows with the "
              "flow speed squared and carries almost all of the rise."),
    ]
    figures["stress"] = None  # no figure; the table is in the report
    return claims


def analysis_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    import control as ct

    from auvtune.analysis.stability import analyze
    from auvtune.model import caudal_fin, coupled_system

    reports = {inner: analyze(vehicle, inner=inner) for inner in READINGS}
    base = reports["placement"]
    caudal = base.systems["caudal"]
    poles = np.asarray(caudal.poles)
    tau_k = next(m for m in caudal.margins if (m.input, m.output) == ("tau_a", "tau_K"))
    tau_x = next(m for m in caudal.margins if (m.input, m.output) == ("tau_a", "tau_X"))
    placement = base.pole_placement
    miss = np.max(np.abs(np.sort_complex(placement.closed_loop_poles)
                         - np.sort_complex(placement.target_poles)))
    coupled = base.systems["coupled"]
    lyap = {inner: reports[inner].systems["coupled_stabilised"].lyapunov for inner in READINGS}
    stable = {inner: reports[inner].systems["coupled_stabilised"].asymptotically_stable
              for inner in READINGS}

    def margins_positive(inner: str) -> str:
        from auvtune.model.coupled import MAIN_CHANNELS

        rep = reports[inner].systems["coupled_stabilised"]
        main = [m for m in rep.margins if (m.input, m.output) in MAIN_CHANNELS]
        gm = [m.gain_margin_db for m in main if m.gain_margin_db is not None]
        pm = [m.phase_margin_deg for m in main if m.phase_margin_deg is not None]
        worst_gm = min(gm) if gm else float("nan")
        worst_pm = min(pm) if pm else float("nan")
        return f"min GM {fmt(worst_gm, 3, 'dB')}, min PM {fmt(worst_pm, 3, 'deg')}"

    def positive(inner: str) -> bool:
        from auvtune.model.coupled import MAIN_CHANNELS

        main = [m for m in reports[inner].systems["coupled_stabilised"].margins
                if (m.input, m.output) in MAIN_CHANNELS]  # a phase margin must exist
        return any(m.phase_margin_deg is not None for m in main) and all(
            (m.gain_margin_db is None or m.gain_margin_db > 0)
            and (m.phase_margin_deg is None or m.phase_margin_deg > 0) for m in main)

    munk = base.munk
    lifted = munk["with_fin_lift"]
    claims = [
        Claim("C10", "Sec. 4.2, Eq. 50", "Caudal fin controllability rank", "7",
              {"model": str(caudal.controllability_rank)},
              "match" if caudal.controllability_rank == 7 else "mismatch",
              "Orthogonal Krylov basis of the balanced (A, B); the literal [B AB ... A^6 B] "
              "is numerically ill-conditioned but has the same rank here."),
        Claim("C11", "Sec. 4.1, Fig. 9", "The caudal fin is unstable with poles in the "
              "right half-plane", "unstable, RHP poles",
              {"model": f"largest real part {poles.real.max():.3g} 1/s; "
                        f"{int(np.sum(np.abs(poles) < 1e-9))} poles at the origin"},
              "mismatch" if poles.real.max() <= 1e-9 else "match",
              "Eigenvalues of the open-loop fin: it is unstable (the free plunge and pitch give "
              "a double zero eigenvalue whose response grows), but no pole lies in the right "
              "half-plane as the paper says."),
        Claim("C12", "Sec. 4.1, Fig. 9", "Phase margin of Gcfin4 (tau_a -> tau_K) is -180 deg",
              "-180 deg", {"tau_a -> tau_K": fmt(tau_k.phase_margin_deg, 4, "deg"),
                           "tau_a -> tau_X": f"PM {fmt(tau_x.phase_margin_deg, 3, 'deg')}, GM "
                                             f"{fmt(tau_x.gain_margin_db, 3, 'dB')}"},
              "match" if tau_k.phase_margin_deg is not None
              and abs(abs(tau_k.phase_margin_deg) - 180) < 1 else "mismatch",
              "python-control stability_margins of each channel as a unity-feedback loop. The "
              "named channel has a positive margin; the phase does cross -180 deg in the "
              "other torque channel, tau_a -> tau_X, whose margins are negative."),
        Claim("C13", "Sec. 4.2.1", "Pole placement puts the fin's poles at the targets",
              "placed (targets not given)", {"placement": f"max miss {miss:.2g} 1/s"},
              "by construction",
              "The paper gives no targets, so auvtune's are the vehicle file's and placing them "
              "is python-control's place doing what it is asked: no evidence about the paper. "
              "The placement is fragile: +-10 % on the pivot offset destabilises it "
              "(docs/model.md)."),
        Claim("C14", "Sec. 4.3, Eq. 53", "The coupled system has seven inputs and outputs",
              "7 inputs, 7 outputs",
              {"model": f"{len(coupled.inputs)} inputs ({len(coupled.inputs) - 3} actuators "
                        f"+ 3 disturbances), {len(coupled.outputs)} outputs"},
              "not checkable", "The paper does not list them (docs/errata.md#E16), so the count "
              "cannot be checked; auvtune's are its own design: six actuator inputs follow "
              "from the subsystems, and roll and pitch angles are needed as outputs by the "
              "loops."),
        Claim("C15", "Sec. 4.3, Eq. 56; Sec. 7", "The coupled system satisfies the Lyapunov "
              "equation (A Hurwitz, P > 0)", "satisfied",
              {inner: (f"P > 0, min eig {lyap[inner].p_min_eigenvalue:.3g}" if lyap[inner].hurwitz
                       else "not Hurwitz") for inner in READINGS}
              | {"open loop": "not Hurwitz" if not coupled.lyapunov.hurwitz else "P > 0"},
              "depends on reading",
              "The open-loop coupled system has the free fin's zero eigenvalues, so no P "
              "exists; with the fin closed by an inner loop it is Hurwitz."),
        Claim("C16", "Sec. 7, Fig. 12", "Gain and phase margins of the coupled system are "
              "positive", "positive",
              {inner: margins_positive(inner) for inner in READINGS},
              by_reading({inner: positive(inner) for inner in READINGS}),
              "Margins of each actuator's own channel read as unity-feedback loops "
              "(python-control). The claim holds where both margins exist and are positive: "
              "with an inner loop no channel has a gain crossover, so there is no phase "
              "margin (n/a) and 'positive phase margin' says nothing; only the gain margins "
              "are evidence there. Positive margins do not prove stability: under `none` "
              "they are positive and the fin's zero eigenvalues remain."),
        Claim("C17", "Sec. 8", "The coupled system is completely state controllable",
              "controllable", {"model": f"rank {coupled.controllability_rank}/"
                                        f"{coupled.n_states}"},
              "match" if coupled.controllability_rank == coupled.n_states else "mismatch",
              "Orthogonal Krylov basis of the balanced system (the literal matrix gives 4)."),
        Claim("C18", "Sec. 8", "The coupled system is stable",
              "stable", {inner: "stable" if stable[inner] else "not stable" for inner in READINGS},
              by_reading(stable),
              "Stable once the caudal fin is closed by its inner loop; read literally (no "
              "inner loop) the free fin keeps its zero eigenvalues."),
        Claim("C19", "Sec. 7 (Lyapunov), hull", "The hull's heave-pitch and sway-yaw dynamics "
              "are stable", "stable (implied)",
              {"munk off (default)": "stable" if munk["without"]["pectoral"]
               ["asymptotically_stable"] else "unstable",
               "munk on": "heave-pitch largest real part "
                          f"{max(p[0] for p in munk['with']['pectoral']['poles']):.3g} 1/s",
               "munk + fin lift": "heave-pitch largest real part "
                                  f"{max(p[0] for p in lifted['pectoral']['poles']):.3g} 1/s"},
              "depends on reading",
              "Stable only without the Munk moment; the same added masses give "
              "M_w = -(Z_wdot - X_udot) U and then heave-pitch diverges, as a bare body of "
              "revolution does. The paper gives no fin lift; the side fins' lift from their "
              "size (Helmbold's slope) does not balance the Munk moment at any position on the "
              "hull (docs/model.md)."),
    ]

    def fig9(folder: Path) -> None:
        from auvtune.plots import bode_png

        fin = caudal_fin(vehicle)
        bode_png(fin, [(i, o) for i in fin.input_labels for o in fin.output_labels],
                 folder / "fig09_caudal_bode.png", "Caudal fin MIMO Bode (analogue of Fig. 9)")

    def fig12(folder: Path) -> None:
        from auvtune.model.coupled import MAIN_CHANNELS
        from auvtune.plots import bode_png

        system = coupled_system(vehicle, stabilised=True, placement=placement)
        bode_png(ct.ss(system), list(MAIN_CHANNELS), folder / "fig12_coupled_bode.png",
                 "Coupled AUV, caudal fin with pole placement (analogue of Fig. 12)")

    figures["fig09_caudal_bode"] = fig9
    figures["fig12_coupled_bode"] = fig12
    return claims


# Seawater's kinematic viscosity at 15 deg C [m^2/s] (ITTC Recommended Procedure 7.5-02-01-03,
# fresh water and seawater properties), for the friction estimate of the hull's drag
_SEAWATER_VISCOSITY = 1.19e-6
# wetted area of a streamlined body of revolution as a fraction of its circumscribing
# cylinder's, pi D L [-] (assumed; it scales the drag and moves no optimum)
_WETTED_FRACTION = 0.75


def hull_friction_drag(length: float, diameter: float, speed: float, rho: float) -> float:
    """Drag [N] of a streamlined body of revolution from skin friction and its form factor.

    ITTC-57 friction line ``C_F = 0.075 / (log10 Re - 2)^2`` (Re on the length), Hoerner's
    form factor for bodies of revolution ``1 + 1.5 (D/L)^1.5 + 7 (D/L)^3`` (Hoerner 1965,
    *Fluid-Dynamic Drag*, Ch. 6), on the wetted area ``0.75 pi D L`` (assumed).
    """
    reynolds = speed * length / _SEAWATER_VISCOSITY
    friction = 0.075 / (math.log10(reynolds) - 2.0) ** 2
    form = 1.0 + 1.5 * (diameter / length) ** 1.5 + 7.0 * (diameter / length) ** 3
    return 0.5 * rho * speed**2 * _WETTED_FRACTION * math.pi * diameter * length * friction * form


def _best_slenderness(drag_at) -> tuple[float, float]:
    """The L/D in [1.5, 15] that minimises ``drag_at(L/D)``, and the drag at L/D = 4 over
    that minimum [-]."""
    import scipy.optimize

    found = scipy.optimize.minimize_scalar(drag_at, bounds=(1.5, 15.0), method="bounded",
                                           options={"xatol": 1e-6})
    return float(found.x), drag_at(4.0) / float(found.fun)


def model_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.loop.plants import build_loop
    from auvtune.model import inner_feedback
    from auvtune.sim.seastate import fit_wave_filter

    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    dispersion = math.sqrt(2 * math.pi * vehicle.environment.gravity / 77.0)
    pm = fit_wave_filter(4.1, 2 * math.pi / 0.7302, "pm")
    js = fit_wave_filter(4.1, 2 * math.pi / 0.7302, "jonswap")
    thrust = {}
    for inner in READINGS:
        feedback = inner_feedback(vehicle, inner)
        if inner == "none":
            thrust[inner] = "no steady thrust: the free fin integrates F_a"
            continue
        from auvtune.model import caudal_fin

        fin = caudal_fin(vehicle)
        a_cl = fin.A - fin.B @ feedback.gain
        dc = fin.C @ np.linalg.solve(-a_cl, fin.B @ feedback.reference_gain)
        thrust[inner] = (f"{dc[0, 0] * vehicle.caudal_fin.max_force:.4g} N, "
                         f"{dc[1, 1] * vehicle.caudal_fin.max_torque:.4g} N*m")
    from auvtune.model import coupled_system
    from auvtune.model.linalg import controllable_basis

    coupled = coupled_system(vehicle, stabilised=True)
    reach = controllable_basis(coupled.A, coupled.B[:, [coupled.input_labels.index("u_c")]])
    rows = [coupled.output_labels.index(name) for name in ("p", "phi", "q", "theta")]
    rotation = float(np.abs(coupled.C[rows] @ reach).max()) if reach.size else 0.0
    roll_loop, pitch_loop = build_loop(vehicle, "roll"), build_loop(vehicle, "pitch")
    roll_load = roll_loop.sea_wave_gain(pm.omega0, 5.0)
    pitch_load = pitch_loop.sea_wave_gain(pm.omega0, 5.0)
    significant = 4.1  # Table 3's sea, Hs [m]
    rho = vehicle.environment.water_density
    estimate = hull_friction_drag(h.length, h.diameter, speed, rho)
    # Fig. 4 does not say what is held as L/D changes: the volume (the payload), or the
    # diameter (the payload's section); the volume is that of the assumed hull, ~ D^2 L
    volume = h.diameter**2 * h.length
    at_volume = _best_slenderness(lambda r: hull_friction_drag(
        r * (volume / r) ** (1 / 3), (volume / r) ** (1 / 3), speed, rho))
    at_diameter = _best_slenderness(lambda r: hull_friction_drag(
        r * h.diameter, h.diameter, speed, rho))
    return [
        Claim("C20", "Sec. 2", "Bare-hull drag 26.14 N at 2.57 m/s (CFD)", "26.14 N",
              {"model": fmt(-h.X_u * speed, 4, "N"),
               "friction estimate": fmt(estimate, 3, "N")}, "by construction",
              "X_u is the secant of the CFD drag at cruise (vehicle file): the number is read "
              "back, not predicted. An independent estimate for the assumed hull (ITTC-57 "
              "friction with Hoerner's form factor, auvtune.analysis.model_claims."
              "hull_friction_drag) gives about half of it; the paper's hull dimensions "
              "(Table 1) are missing, so the two cannot be reconciled here."),
        Claim("C33", "Sec. 2, Fig. 4", "L/D = 4 gives the least drag (Gertler 4154 profile)",
              "optimum at L/D = 4",
              {"fixed volume": f"optimum L/D {at_volume[0]:.2g}; L/D = 4 costs "
                               f"{100 * (at_volume[1] - 1):.2g} % more drag",
               "fixed diameter": f"optimum L/D {at_diameter[0]:.2g}; L/D = 4 costs "
                                 f"{100 * (at_diameter[1] - 1):.2g} % more drag"},
              "mismatch" if min(abs(at_volume[0] - 4), abs(at_diameter[0] - 4)) > 0.5
              else "match",
              "Friction and form drag of a streamlined body of revolution (ITTC-57, Hoerner's "
              "form factor) against L/D at cruise speed, holding either the volume or the "
              "diameter of the assumed hull: neither reading puts the optimum at 4, though "
              "the curve is flat near its minimum. The paper's CFD is not given."),
        Claim("C34", "Sec. 2, Fig. 5", "The buoyant force rises with L/D", "rises",
              {"fixed diameter": "B = rho g V rises in proportion to L/D",
               "fixed volume": "B = rho g V does not change"},
              "depends on reading",
              "Geometry alone: at a fixed diameter a longer hull displaces more water; at a "
              "fixed volume (the usual design constraint) the buoyancy is the same at any "
              "L/D. The paper does not say which it holds."),
        Claim("C21", "Sec. 3.2, Table 2, Eq. 36", "A full command (127 N, 10.16 N*m) gives "
              "100 N of thrust and 2 N*m of roll moment", "100 N, 2 N*m", thrust,
              "by construction",
              "With an inner loop its reference gain N is normalised to Table 2, so the full "
              "command gives Table 2's numbers by construction; without one the fin's plunge "
              "is free and has no steady state."),
        Claim("C22", "Table 3", "Dominant wave frequency of a 77 m wave", "0.7302 rad/s",
              {"model": f"{dispersion:.4g} rad/s (deep-water dispersion)"}, "mismatch",
              "w = sqrt(2 pi g / lambda) for deep water; auvtune keeps 0.7302 rad/s as the "
              "peak frequency of the sea state."),
        Claim("C23", "Table 3, Eq. 46", "Wave intensity sigma = 1639.98 drives the filter",
              "sigma = 1639.98",
              {"model": f"PM sigma {pm.sigma:.3g}, lambda {pm.damping_ratio:.3g}; JONSWAP "
                        f"sigma {js.sigma:.3g}, lambda {js.damping_ratio:.3g} (Hs 4.1 m)"},
              "mismatch",
              "Fitting Fossen's second-order filter to a 4.1 m sea gives sigma = sqrt(S(w0)) "
              "of order 1-2 m s^0.5, three orders of magnitude below the printed number, "
              "whose meaning the paper does not state (docs/errata.md#E15; --wave-form paper "
              "keeps it)."),
        Claim("C24", "Sec. 7.2", "An ocean current produces no rotation", "no roll or pitch",
              {"model": f"largest reach of u_c into p, phi, q, theta: {rotation:.2g}"},
              "by construction",
              "The subspace the current can reach in the coupled system has no roll or pitch "
              "component: the current is a relative surge velocity (Eq. 45), and a body of "
              "revolution at zero incidence gets no moment from it: the linear model's "
              "structure allows nothing else, so this is no measurement."),
        Claim("C25", "Sec. 7.2", "Roll and pitch influence is negligible under water",
              "negligible",
              {"roll": f"wave moment {roll_load * significant / 4:.3g} N*m RMS "
                       f"({100 * roll_load * significant / 4 / roll_loop.limit:.2g} % of the "
                       "actuator)",
               "pitch": f"wave moment {pitch_load * significant / 4:.3g} N*m RMS "
                        f"({100 * pitch_load * significant / 4 / pitch_loop.limit:.2g} % of "
                        "the actuator)"},
              "mismatch" if pitch_load * significant / 4 > 0.1 * pitch_loop.limit else "match",
              "Sea-state model at 5 m depth, Hs 4.1 m (RMS elevation Hs/4), the moment per "
              "metre of elevation at the peak frequency. An axisymmetric hull feels no roll "
              "moment from waves, only the dorsal fin's added mass does, and the orbital "
              "motion decays as e^(-kz): roll is negligible. Pitch is not: the wave moment "
              "along the hull is a sizeable fraction of the pectoral fins' moment."),
        Claim("C32", "Sec. 3.1", "The caudal fin's propulsive efficiency is 78.74 %",
              "78.74 %", {"model": f"100 N / {vehicle.caudal_fin.max_force:g} N = "
                                   f"{100 * 100 / vehicle.caudal_fin.max_force:.2f} %"},
              "paper inconsistent",
              "A propulsive efficiency is a ratio of powers, but 78.74 % is exactly the ratio "
              "of the thrust, 100 N, to the fin's full force command, 127 N (Table 2): a force "
              "ratio, which the paper's model (Eq. 36) turns into thrust without any power."),
    ]
