"""``auvtune reproduce``: every verifiable claim of the paper, checked on auvtune's model.

Each :class:`Claim` holds the paper's statement and value, auvtune's value (per inner-loop
reading where the reading matters: ``placement``, ``lqr``, ``none``; see docs/model.md), a
verdict and the explanation. Claims are grouped (:data:`GROUPS`) so that a subset can run
alone; :func:`reproduce` runs them and :func:`write_report` writes ``report.md``,
``report.json`` and the figures (analogues of the paper's Figs. 9 and 12-16).

Verdicts: ``match`` (auvtune reproduces the value or statement), ``mismatch`` (it does not),
``partial`` (part of the statement holds), ``depends on reading`` (it holds under some
inner-loop readings and not others), ``not verifiable`` (the paper's data are missing).
"""

from __future__ import annotations

import math
import time as clock
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from auvtune.errors import ConfigError
from auvtune.model.vehicle import Vehicle

__all__ = ["GROUPS", "VERDICTS", "Claim", "ReproduceReport", "reproduce", "write_report"]

VERDICTS = ("match", "mismatch", "partial", "depends on reading", "not verifiable")
READINGS = ("placement", "lqr", "none")


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what auvtune finds.

    Attributes
    ----------
    id : str
        Short stable identifier, e.g. ``"C01"``.
    section : str
        Where the paper makes it (section, equation, figure).
    statement : str
    paper : str
        The paper's value or statement.
    auvtune : dict of str
        auvtune's value, keyed by inner-loop reading, or ``"model"`` where it does not matter.
    verdict : str
        One of :data:`VERDICTS`.
    explanation : str
    """

    id: str
    section: str
    statement: str
    paper: str
    auvtune: dict[str, str]
    verdict: str
    explanation: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"claim {self.id}: verdict {self.verdict!r} not in {VERDICTS}")


@dataclass
class ReproduceReport:
    """All claims, the figures to draw and the run time."""

    vehicle: str
    claims: list[Claim]
    elapsed_s: float
    figures: dict[str, Callable[[Path], None]] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready summary (no run time, so that the same model gives the same bytes)."""
        counts = {v: sum(c.verdict == v for c in self.claims) for v in VERDICTS}
        return {"vehicle": self.vehicle,
                "claim_count": len(self.claims), "verdicts": counts,
                "figures": sorted(self.figures), "claims": [asdict(c) for c in self.claims]}


def _g(value: float, digits: int = 4, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    text = f"{value:.{digits}g}"
    return f"{text} {unit}".strip()


# --------------------------------------------------------------------------- groups


def _stress_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.analysis.stress import PAPER_STRESS_MPA, assess_stress

    report = assess_stress(vehicle)
    fast = assess_stress(vehicle, current=4.0)
    parts = report.part_stress_mpa
    h = vehicle.hull
    ratio = 0.392e6 * h.diameter / (2 * PAPER_STRESS_MPA["hull"] * 1e6)
    claims = [
        Claim("C01", "Sec. 5, Eq. 57", "Static pressure at 40 m", "0.392 MPa",
              {"model": _g(report.static_pressure_pa / 1e6, 4, "MPa")},
              "match" if abs(report.static_pressure_pa - 392400) < 1 else "mismatch",
              "P_s = rho g h with rho = 1000 kg/m^3, g = 9.81 m/s^2, h = 40 m."),
        Claim("C02", "Sec. 5, Eq. 58", "Dynamic pressure at 2.57 m/s", "3.302 kPa",
              {"model": _g(report.dynamic_pressure_pa / 1e3, 4, "kPa")},
              "match" if abs(report.dynamic_pressure_pa - 3302.45) < 1 else "mismatch",
              "P_d = rho v^2 / 2; the paper's printed formula drops the square but its number "
              "has it."),
        Claim("C03", "Sec. 5.1", "Hull stress", f"{PAPER_STRESS_MPA['hull']} MPa",
              {"model": _g(parts["hull"], 4, "MPa")}, "mismatch",
              f"Thin-cylinder hoop stress p D / (2 t) with the assumed D = {h.diameter} m and "
              f"t = {h.wall_thickness * 1e3:g} mm (Table 1 is missing). The paper's value "
              f"corresponds to D/t = {h.diameter / ratio:.0f} (t = {ratio * 1e3:.2f} mm)."),
    ]
    for number, part in (("C04", "caudal"), ("C05", "dorsal"), ("C06", "pectoral")):
        claims.append(Claim(
            number, "Sec. 5.1", f"{part.capitalize()} fin stress",
            f"{PAPER_STRESS_MPA[part]} MPa", {"model": _g(parts[part], 4, "MPa")}, "mismatch",
            f"Root bending under the peak Theodorsen lift {report.fin_force_n[part]:.4g} N at "
            "the fin's maximum frequency (docs/model.md); the paper states neither its method "
            "nor its loads, and the motion amplitudes are assumed."))
    buckling = report.modes["hull_buckling"]
    rise = fast.total_mpa - report.total_mpa
    claims += [
        Claim("C07", "Sec. 7.1", "Total stress (sum over parts)",
              f"{PAPER_STRESS_MPA['total']} MPa", {"model": _g(report.total_mpa, 4, "MPa")},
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


def _analysis_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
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
        return f"min GM {_g(worst_gm, 3, 'dB')}, min PM {_g(worst_pm, 3, 'deg')}"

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
              "-180 deg", {"model": _g(tau_k.phase_margin_deg, 4, "deg")},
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


def _model_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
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
              {"model": _g(-h.X_u * speed, 4, "N")}, "match",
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


def _velocity_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.analysis.readings import paper_velocity_runs

    readings = paper_velocity_runs(vehicle)

    def recovery(inner: str) -> str:
        values = readings[inner].eq61_recovery_s
        if any(math.isnan(v) for v in values):
            worst = readings[inner].eq61.response
            paper = worst[(worst["source"] == "paper")]
            end = paper.groupby("scenario", sort=False)["output"].last()
            return (f"not recovered by 300 s (u at 300 s: "
                    f"{', '.join(f'{v:.3g}' for v in end)} m/s)")
        return "recovered after " + ", ".join(f"{v:.0f}" for v in values) + " s"

    ok61 = {inner: all(v <= 80 for v in readings[inner].eq61_recovery_s) for inner in READINGS}
    ok60 = {inner: readings[inner].eq60_stable and not math.isnan(
        readings[inner].eq60_settling_s) for inner in READINGS}
    figures["fig13_14_velocity"] = lambda folder: _readings_figure(readings, folder)
    return [
        Claim("C26", "Sec. 6.1, Eq. 60, Fig. 13b", "Eq. 60 tracks the cruise speed without "
              "disturbance", "tracks (well tuned)",
              {inner: (f"settles in {readings[inner].eq60_settling_s:.1f} s" if ok60[inner]
                       else "linear loop unstable; saturated limit cycle")
               for inner in READINGS},
              "depends on reading",
              "Eq. 60 works with an inner loop around the fin and not without one."),
        Claim("C27", "Sec. 7.2, Eq. 61, Fig. 14", "Eq. 61 rejects 0.1-4 m/s current steps, "
              "steady state after 70 s", "steady after 70 s",
              {inner: recovery(inner) for inner in READINGS},
              "depends on reading",
              "Eq. 61 recovers as the paper says only read literally (no inner loop); with the "
              "pole placement or LQR inside, its small integral gain leaves a pole near "
              "-0.009 1/s. No reading makes both Eq. 60 and Eq. 61 work."),
        Claim("C28", "Sec. 6.1 and 7.2", "One model explains both velocity gain sets",
              "yes (implied)",
              {inner: f"Eq. 60 {'ok' if ok60[inner] else 'fails'}, Eq. 61 "
                      f"{'ok' if ok61[inner] else 'fails'}" for inner in READINGS},
              "mismatch" if not any(ok60[i] and ok61[i] for i in READINGS) else "match",
              "The two gain sets imply two different loop structures (docs/model.md, "
              "inner-loop readings)."),
    ]


def _readings_figure(readings, folder: Path) -> None:
    from auvtune.analysis.readings import paper_outputs
    from auvtune.plots import readings_png

    panels = {inner: [(run.scenarios, paper_outputs(run)) for run in (result.eq60, result.eq61)]
              for inner, result in readings.items()}
    readings_png(panels, folder / "fig13_14_velocity.png")


def _attitude_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.loop.plants import PAPER_GAINS, closed_loop_poles
    from auvtune.settings import RunSettings, ScenarioSettings
    from auvtune.tuning.tune import tune

    claims = []
    for number, loop, eq, fig in (("C29", "roll", "62", "15"), ("C30", "pitch", "63", "16")):
        values, improved = {}, {}
        runs = {}
        inners = READINGS if loop == "roll" else ("model",)
        for inner in inners:
            settings = RunSettings(loop=loop, inner=None if inner == "model" else inner,
                                   scenario=ScenarioSettings(horizon=200.0, wave=True))
            run = tune(vehicle, settings, optimise=False)
            runs[inner] = run
            frame = run.response
            rms = {source: float(np.sqrt(np.mean(frame[frame["source"] == source]["output"]
                                                 ** 2)))
                   for source in ("paper", "open_loop")}
            poles = closed_loop_poles(run.loop, PAPER_GAINS[(loop, True)], 20.0)
            stable = bool(np.all(poles.real < 0))
            improved[inner] = stable and rms["paper"] < rms["open_loop"]
            saturated = float(run.gains.set_index("source").loc["paper", "saturation_time_s"])
            values[inner] = (f"RMS {_g(math.degrees(rms['paper']), 3, 'deg')} against open "
                             f"loop {_g(math.degrees(rms['open_loop']), 3, 'deg')}; linear "
                             f"loop {'stable' if stable else 'unstable'}; actuator saturated "
                             f"{saturated:.3g} of {settings.scenario.horizon:g} s")
        verdict = ("match" if all(improved.values()) else
                   "depends on reading" if any(improved.values()) else "mismatch")
        claims.append(Claim(
            number, f"Sec. 6.2, Eq. {eq}, Fig. {fig}b",
            f"Eq. {eq} holds the {loop} angle against waves better than the open loop",
            "controlled response smaller than open loop", values, verdict,
            "Sea-state waves (PM, Hs 4.1 m, Tp 8.6 s) at 5 m depth, one seeded record, "
            "sampled at 0.05 s with the actuator limit. The paper's wave-force model is not "
            "given; auvtune's is stated in docs/model.md." + (_ROLL_NOTE if loop == "roll"
                                                               else "")))
        figures[f"fig{fig}_{loop}"] = _response_figure(runs[inners[0]], fig, loop)
    return claims


_ROLL_NOTE = (" Where the controlled RMS exceeds the open loop's, the sampled loop with Eq. "
              "62's large derivative gain (Kd N = 2631 N*m/rad) keeps the actuator saturated, "
              "although the continuous linear loop attenuates the wave band (|S(j w0)| = "
              "0.34 under placement).")


def _response_figure(run, fig: str, loop: str) -> Callable[[Path], None]:
    def draw(folder: Path) -> None:
        from auvtune.plots import response_png

        frame = run.response[run.response["source"].isin(["paper", "open_loop"])]
        response_png(frame, folder / f"fig{fig}_{loop}.png",
                     f"{loop} under waves, open loop and the paper's gains (analogue of "
                     f"Fig. {fig})", f"{run.loop.output} [rad]")

    return draw


def _ga_claims(vehicle: Vehicle, figures: dict) -> list[Claim]:
    from auvtune.settings import GAOptions, RunSettings, ScenarioSettings
    from auvtune.tuning.tune import tune

    ga = GAOptions(population=16, generations=6)
    settings = RunSettings(loop="velocity", ga=ga,
                           scenario=ScenarioSettings(horizon=300.0, current="0.1-4",
                                                     current_levels=3))
    run = tune(vehicle, settings)
    table = run.gains.set_index("source")
    ga_cost, paper_cost = float(table.loc["ga", "cost"]), float(table.loc["paper", "cost"])
    return [Claim(
        "C31", "Sec. 6.1", "A genetic algorithm finds velocity gains against the current "
        "steps (Eq. 61 came from one)", "GA gains (Eq. 61)",
        {"placement": f"GA (16 x 6, seed 0) Kp {table.loc['ga', 'kp']:.3g}, Ki "
                      f"{table.loc['ga', 'ki']:.3g}, Kd {table.loc['ga', 'kd']:.3g}: ITAE "
                      f"{ga_cost:.4g} against Eq. 61's {paper_cost:.4g} and the IMC "
                      f"baseline's {float(table.loc['baseline', 'cost']):.4g}"},
        "match" if ga_cost <= paper_cost else "mismatch",
        "A short GA run on auvtune's model (3 current levels). The gains differ from the "
        "paper's because the model's coefficients are reconstructed; the method reproduces.")]


GROUPS: dict[str, Callable[[Vehicle, dict], list[Claim]]] = {
    "stress": _stress_claims,
    "analysis": _analysis_claims,
    "model": _model_claims,
    "velocity": _velocity_claims,
    "attitude": _attitude_claims,
    "ga": _ga_claims,
}


def reproduce(vehicle: Vehicle, groups: tuple[str, ...] | None = None) -> ReproduceReport:
    """Check the paper's claims (all groups, or the named ones).

    Raises
    ------
    ConfigError
        For an unknown group.
    """
    chosen = tuple(GROUPS) if groups is None else groups
    unknown = [g for g in chosen if g not in GROUPS]
    if unknown:
        raise ConfigError(f"unknown claim group {unknown[0]!r}: expected one of "
                          f"{', '.join(GROUPS)}")
    started = clock.perf_counter()
    figures: dict = {}
    claims: list[Claim] = []
    for name in chosen:
        claims += GROUPS[name](vehicle, figures)
    figures = {name: draw for name, draw in figures.items() if draw is not None}
    return ReproduceReport(vehicle=vehicle.name, claims=claims, figures=figures,
                           elapsed_s=clock.perf_counter() - started)


def _markdown(report: ReproduceReport) -> str:
    data = report.to_dict()
    lines = [
        "# The paper's claims, checked by auvtune",
        "",
        f"Vehicle `{report.vehicle}`; {len(report.claims)} claims, computed by "
        "`auvtune reproduce`. Readings of the caudal fin's inner "
        "loop: `placement` (Sec. 4.2.1 pole placement inside the PID loop, auvtune's "
        "default), `lqr` (a robust LQR), `none` (Sec. 6.1 literally: the PID drives the "
        "applied force). See docs/model.md for the model and every deviation.",
        "",
        "Verdicts: " + ", ".join(f"{v} {n}" for v, n in data["verdicts"].items() if n) + ".",
        "",
        "| id | where | claim | paper | auvtune | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for claim in report.claims:
        values = "; ".join(f"{k}: {v}" if k != "model" else v for k, v in claim.auvtune.items())
        lines.append(f"| {claim.id} | {claim.section} | {claim.statement} | {claim.paper} | "
                     f"{values} | **{claim.verdict}** |")
    lines += ["", "## Explanations", ""]
    for claim in report.claims:
        lines.append(f"- **{claim.id}** ({claim.verdict}): {claim.explanation}")
    if report.figures:
        lines += ["", "## Figures", ""]
        lines += [f"![{name}]({name}.png)" for name in sorted(report.figures)]
    return "\n".join(lines) + "\n"


def write_report(report: ReproduceReport, folder: Path, *, force: bool = False) -> Path:
    """Write report.md, report.json and the figures into a new folder, atomically."""
    from auvtune.runs.folders import run_folder, write_json, write_text

    with run_folder(Path(folder), force=force) as staging:
        for draw in report.figures.values():
            draw(staging)
        write_json(staging / "report.json", report.to_dict())
        write_text(staging / "report.md", _markdown(report))
    return Path(folder)
