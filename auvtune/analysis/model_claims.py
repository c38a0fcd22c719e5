"""The paper's claims about its model (Secs. 2-5, 7 and 8): stress, stability analysis,
coefficients and disturbances. Each group function returns its :class:`Claim` list and
registers its figures (:mod:`auvtune.analysis.reproduce`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from auvtune.analysis.claim import READINGS, Claim, fmt
from auvtune.model.vehicle import Vehicle

__all__ = ["analysis_claims", "model_claims", "stress_claims"]


def stress_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.analysis.stress import PAPER_STRESS_MPA, assess_stress

    report = assess_stress(vehicle)
    fast = assess_stress(vehicle, current=4.0)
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
              {"model": fmt(parts["hull"], 4, "MPa")}, "mismatch",
              f"Thin-cylinder hoop stress p D / (2 t) with the assumed D = {h.diameter} m and "
              f"t = {h.wall_thickness * 1e3:g} mm (Table 1 is missing). The paper's value "
              f"corresponds to D/t = {h.diameter / ratio:.0f} (t = {ratio * 1e3:.2f} mm)."),
    ]
    for number, part in (("C04", "caudal"), ("C05", "dorsal"), ("C06", "pectoral")):
        claims.append(Claim(
            number, "Sec. 5.1", f"{part.capitalize()} fin stress",
            f"{PAPER_STRESS_MPA[part]} MPa", {"model": fmt(parts[part], 4, "MPa")}, "mismatch",
            f"Root bending under the peak Theodorsen lift {report.fin_force_n[part]:.4g} N at "
            "the fin's maximum frequency (docs/model.md); the paper states neither its method "
            "nor its loads, and the motion amplitudes are assumed."))
    buckling = report.modes["hull_buckling"]
    rise = fast.total_mpa - report.total_mpa
    claims += [
        Claim("C07", "Sec. 7.1", "Total stress (sum over parts)",
              f"{PAPER_STRESS_MPA['total']} MPa", {"model": fmt(report.total_mpa, 4, "MPa")},
              "mismatch", "The sum of C03-C06; it differs because its parts do."),
        Claim("C08", "Sec. 7.1", "The vehicle's stress is within the material's allowable "
              "range (safe at 40 m)", "safe (52.08 MPa < 240 MPa)",
              {"model": f"hoop yield factor {report.modes['hull_hoop_yield'].safety_factor:.2f}"
                        f"; buckling factor {buckling.safety_factor:.2f} "
                        f"(needs {buckling.required_safety_factor:g}); collapse at "
                        f"{report.collapse_depth_m:.1f} m"},
              "mismatch" if not report.within_allowable else "match",
              "Stress alone passes, but a thin unstiffened aluminium shell buckles first "
              "(Windenburg-Trilling); the paper does not check buckling although Sec. 7.1 "
              "names it as a constraint."),
        Claim("C09", "Sec. 7.1", "Disturbances raise the total stress by 30-50 MPa",
              "+30 to +50 MPa", {"model": f"+{rise:.3g} MPa with a 4 m/s current (hull "
                                          f"+{fast.part_stress_mpa['hull'] - parts['hull']:.2g}"
                                          " MPa)"},
              "match" if 30 <= rise <= 50 else "mismatch",
              "A current raises the dynamic pressure on the hull (0.5 rho ((U + u_c)^2 - U^2) "
              "= 18 kPa at 4 m/s, a small change) and the fins' lift, which grows with the "
              "flow speed squared and carries almost all of the rise. The paper's own method "
              "is not given, so the agreement in size is not a check of it."),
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

        rep = reports[inner].systems["coupled_stabilised"]
        return all((m.gain_margin_db is None or m.gain_margin_db > 0)
                   and (m.phase_margin_deg is None or m.phase_margin_deg > 0)
                   for m in rep.margins if (m.input, m.output) in MAIN_CHANNELS)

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
              "partial",
              "Not asymptotically stable (the free plunge and pitch give two zero "
              "eigenvalues), but no pole lies in the right half-plane."),
        Claim("C12", "Sec. 4.1, Fig. 9", "Phase margin of Gcfin4 (tau_a -> tau_K) is -180 deg",
              "-180 deg", {"model": fmt(tau_k.phase_margin_deg, 4, "deg")},
              "match" if tau_k.phase_margin_deg is not None
              and abs(abs(tau_k.phase_margin_deg) - 180) < 1 else "mismatch",
              "python-control stability_margins of the channel as a unity-feedback loop."),
        Claim("C13", "Sec. 4.2.1", "Pole placement puts the fin's poles at the targets",
              "placed (targets not given)", {"placement": f"max miss {miss:.2g} 1/s"},
              "match" if miss < 1e-3 else "mismatch",
              "Targets from the vehicle file (the paper gives none); python-control place. "
              "The placement is fragile: +-10 % on the pivot offset destabilises it "
              "(docs/model.md)."),
        Claim("C14", "Sec. 4.3, Eq. 53", "The coupled system has seven inputs and outputs",
              "7 inputs, 7 outputs",
              {"model": f"{len(coupled.inputs)} inputs ({len(coupled.inputs) - 3} actuators "
                        f"+ 3 disturbances), {len(coupled.outputs)} outputs"},
              "mismatch", "The paper does not list them; six actuator inputs follow from its "
              "subsystems, and roll and pitch angles are needed as outputs by its loops."),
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
              "depends on reading" if len({positive(i) for i in READINGS}) > 1
              else ("match" if positive("placement") else "mismatch"),
              "Margins of each actuator's own channel read as unity-feedback loops "
              "(python-control); channels without a crossover have none. Positive margins "
              "do not prove stability: under `none` the fin's zero eigenvalues remain."),
        Claim("C17", "Sec. 8", "The coupled system is completely state controllable",
              "controllable", {"model": f"rank {coupled.controllability_rank}/"
                                        f"{coupled.n_states}"},
              "match" if coupled.controllability_rank == coupled.n_states else "mismatch",
              "Orthogonal Krylov basis of the balanced system (the literal matrix gives 4)."),
        Claim("C18", "Sec. 8", "The coupled system is stable",
              "stable", {inner: "stable" if stable[inner] else "not stable" for inner in READINGS},
              "depends on reading" if len(set(stable.values())) > 1
              else ("match" if stable["placement"] else "mismatch"),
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
              "partial",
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
    roll_load = build_loop(vehicle, "roll").sea_wave_gain(pm.omega0, 5.0)
    return [
        Claim("C20", "Sec. 2", "Bare-hull drag 26.14 N at 2.57 m/s (CFD)", "26.14 N",
              {"model": fmt(-h.X_u * speed, 4, "N")}, "match",
              "By construction: X_u is the secant of the CFD drag at cruise (vehicle file)."),
        Claim("C21", "Sec. 3.2, Table 2, Eq. 36", "A full command (127 N, 10.16 N*m) gives "
              "100 N of thrust and 2 N*m of roll moment", "100 N, 2 N*m", thrust,
              "depends on reading",
              "With an inner loop its reference gain N is normalised to Table 2; without one "
              "the fin's plunge is free and has no steady state."),
        Claim("C22", "Table 3", "Dominant wave frequency of a 77 m wave", "0.7302 rad/s",
              {"model": f"{dispersion:.4g} rad/s (deep-water dispersion)"}, "mismatch",
              "w = sqrt(2 pi g / lambda) for deep water; auvtune keeps 0.7302 rad/s as the "
              "peak frequency of the sea state."),
        Claim("C23", "Table 3, Eq. 46", "Wave intensity sigma = 1639.98 drives the filter",
              "sigma = 1639.98",
              {"model": f"PM sigma {pm.sigma:.3g}, lambda {pm.damping_ratio:.3g}; JONSWAP "
                        f"sigma {js.sigma:.3g}, lambda {js.damping_ratio:.3g} (Hs 4.1 m)"},
              "mismatch",
              "1639.98 W/m^2 is an energy flux, not a filter gain; fitting Fossen's filter to "
              "a 4.1 m sea gives sigma = sqrt(S(w0)) of order 1-2 m s^0.5 "
              "(--wave-form paper keeps the printed number)."),
        Claim("C24", "Sec. 7.2", "An ocean current produces no rotation", "no roll or pitch",
              {"model": f"largest reach of u_c into p, phi, q, theta: {rotation:.2g}"},
              "match" if rotation < 1e-9 else "mismatch",
              "The subspace the current can reach in the coupled system has no roll or pitch "
              "component: the current is a relative surge velocity (Eq. 45), and a body of "
              "revolution at zero incidence gets no moment from it (by the linear model's "
              "structure, not a measurement)."),
        Claim("C25", "Sec. 7.2", "Roll and pitch influence is negligible under water",
              "negligible", {"model": f"wave roll moment {roll_load:.3g} N*m per m of "
                                      "elevation at 5 m (sea-state model)"}, "match",
              "An axisymmetric hull feels no roll moment from waves; only the dorsal fin's "
              "added mass does, and the orbital motion decays as e^(-kz)."),
    ]
