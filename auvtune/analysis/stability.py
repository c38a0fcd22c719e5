"""Stability analysis (paper Sec. 4): poles, controllability, margins, pole placement, Lyapunov;
and the sampled loops closed by the paper's gains (:mod:`auvtune.loop.sampled`)."""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import control as ct
import numpy as np
import scipy.linalg

from auvtune.loop.discrete import discretise
from auvtune.loop.plants import PAPER_GAINS, build_loop
from auvtune.loop.sampled import SampledMargins, sampled_margins
from auvtune.loop.sampled_pid import SampledPID
from auvtune.model import coupled_system, inner_feedback, subsystems
from auvtune.model.caudal import PolePlacement
from auvtune.model.linalg import controllable_basis
from auvtune.model.theodorsen import approximation_error
from auvtune.model.vehicle import Vehicle
from auvtune.settings import ControllerSettings, ScenarioSettings

__all__ = [
    "write_bode_plots",
    "write_matrices",
    "ChannelMargin",
    "SystemReport",
    "LyapunovCertificate",
    "AnalysisReport",
    "PaperLoopMargins",
    "analyze",
    "channel_margins",
    "controllability_rank",
    "lyapunov_certificate",
    "paper_loop_margins",
    "reduced_frequency_max",
]


@dataclass(frozen=True)
class ChannelMargin:
    """Classical margins of one input-to-output channel (``None`` where not defined)."""

    input: str
    output: str
    gain_margin_db: float | None
    phase_margin_deg: float | None
    phase_crossover_rad_s: float | None
    gain_crossover_rad_s: float | None


@dataclass(frozen=True)
class LyapunovCertificate:
    """Solution of A^T P + P A = -Q with Q = I (Eqs. 55-56), where A is Hurwitz."""

    hurwitz: bool
    p_min_eigenvalue: float | None
    p_max_eigenvalue: float | None
    residual: float | None
    note: str


@dataclass(frozen=True)
class SystemReport:
    """What Sec. 4 asks of one (sub)system."""

    name: str
    n_states: int
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    poles: list[complex]
    asymptotically_stable: bool
    controllability_rank: int
    margins: list[ChannelMargin]
    lyapunov: LyapunovCertificate | None = None


@dataclass(frozen=True)
class PaperLoopMargins:
    """One loop closed by one of the paper's gain sets, as sampled (auvtune.loop.sampled)."""

    loop: str
    equation: str
    gains: list[float]
    dt: float
    filter_bandwidth: float
    margins: SampledMargins
    discretisation: str = "step-invariant"


# the paper's equation of each gain set of auvtune.loop.plants.PAPER_GAINS
_PAPER_EQUATIONS = {("velocity", False): "Eq. 60", ("velocity", True): "Eq. 61",
                    ("roll", True): "Eq. 62", ("pitch", True): "Eq. 63"}


@dataclass(frozen=True)
class AnalysisReport:
    """The whole analysis of one vehicle."""

    vehicle: str
    systems: dict[str, SystemReport]
    caudal_transfer_matrix: list[dict]
    pole_placement: PolePlacement
    theodorsen: dict = field(default_factory=dict)
    munk: dict = field(default_factory=dict)
    paper_loops: list[PaperLoopMargins] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready dict: complex numbers as ``[re, im]``, snake_case keys."""
        systems = {}
        for name, rep in self.systems.items():
            entry = asdict(rep)
            entry["poles"] = _complex_list(rep.poles)
            if name == "caudal":
                entry["pole_placement"] = {
                    "method": self.pole_placement.method,
                    "target_poles": _complex_list(self.pole_placement.target_poles),
                    "gain": self.pole_placement.gain.tolist(),
                    "closed_loop_poles": _complex_list(self.pole_placement.closed_loop_poles),
                    "reference_gain": self.pole_placement.reference_gain.tolist(),
                }
                entry["transfer_matrix"] = self.caudal_transfer_matrix
            systems[name] = entry
        paper_loops = []
        for entry in self.paper_loops:
            item = asdict(entry)
            item["margins"] = {key: value if isinstance(value, bool) else _finite(value)
                               for key, value in item["margins"].items()}
            paper_loops.append(item)
        return {"vehicle": self.vehicle, "systems": systems, "theodorsen": self.theodorsen,
                "paper_loops": paper_loops, "munk": self.munk}


def _complex_list(values) -> list[list[float]]:
    ordered = np.sort_complex(np.asarray(values, dtype=complex))
    return [[float(v.real), float(v.imag)] for v in ordered]


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def channel_margins(system: ct.StateSpace) -> list[ChannelMargin]:
    """Gain and phase margins of every input-to-output channel, as loop transfer functions.

    Each channel ``G_ij`` is read as the loop gain of a unity negative-feedback loop closed
    around it (python-control ``stability_margins``). Margins that do not exist (no phase or
    gain crossover) are ``None``.
    """
    result = []
    for j, inp in enumerate(system.input_labels):
        for i, out in enumerate(system.output_labels):
            channel = ct.ss(system.A, system.B[:, [j]], system.C[[i], :], system.D[[i], [j]])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gm, pm, _, wpc, wgc, _ = ct.stability_margins(channel)
            result.append(
                ChannelMargin(
                    input=inp,
                    output=out,
                    gain_margin_db=_finite(20 * np.log10(gm)) if gm and gm > 0 else None,
                    phase_margin_deg=_finite(pm),
                    phase_crossover_rad_s=_finite(wpc),
                    gain_crossover_rad_s=_finite(wgc),
                )
            )
    return result


def controllability_rank(a: np.ndarray, b: np.ndarray) -> int:
    """Dimension of the controllable subspace (:func:`auvtune.model.linalg.controllable_basis`)."""
    return int(controllable_basis(a, b).shape[1])


def lyapunov_certificate(a: np.ndarray) -> LyapunovCertificate:
    """Solve A^T P + P A = -I where A is Hurwitz; otherwise say that no certificate exists."""
    eig = np.linalg.eigvals(a)
    worst = float(np.max(eig.real))
    if worst >= -1e-9:
        return LyapunovCertificate(
            hurwitz=False,
            p_min_eigenvalue=None,
            p_max_eigenvalue=None,
            residual=None,
            note=f"A is not Hurwitz (largest real part {worst:.3g} 1/s): no P > 0 exists",
        )
    q = np.eye(a.shape[0])
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -q)
    p = (p + p.T) / 2
    p_eig = np.linalg.eigvalsh(p)
    residual = float(np.max(np.abs(a.T @ p + p @ a + q)))
    return LyapunovCertificate(
        hurwitz=True,
        p_min_eigenvalue=float(p_eig[0]),
        p_max_eigenvalue=float(p_eig[-1]),
        residual=residual,
        note="P = P^T > 0: asymptotically stable (Theorem 1)" if p_eig[0] > 0 else "P not > 0",
    )


def _report(name: str, system: ct.StateSpace, with_lyapunov: bool = False) -> SystemReport:
    poles = np.linalg.eigvals(system.A)
    return SystemReport(
        name=name,
        n_states=system.nstates,
        states=list(system.state_labels),
        inputs=list(system.input_labels),
        outputs=list(system.output_labels),
        poles=[complex(p) for p in np.sort_complex(poles)],
        asymptotically_stable=bool(np.all(poles.real < -1e-9)),
        controllability_rank=controllability_rank(system.A, system.B),
        margins=channel_margins(system),
        lyapunov=lyapunov_certificate(system.A) if with_lyapunov else None,
    )


def reduced_frequency_max(vehicle: Vehicle) -> float:
    """Largest reduced frequency k = 2 pi f_max a / U of the caudal and pectoral fins."""
    speed = vehicle.environment.cruise_speed
    fins = (vehicle.caudal_fin, vehicle.pectoral_fin)
    return max(2 * np.pi * fin.max_frequency * fin.half_chord / speed for fin in fins)


def _transfer_matrix(system: ct.StateSpace) -> list[dict]:
    tf = ct.ss2tf(system)

    def cleaned(coefficients) -> list[float]:
        # ss2tf leaves round-off (1e-14 against 1e6) where exact cancellation gives zero
        c = np.atleast_1d(np.asarray(coefficients, dtype=float))
        return np.where(np.abs(c) < 1e-9 * np.abs(c).max(initial=0.0), 0.0, c).tolist()

    rows = []
    for i, out in enumerate(system.output_labels):
        for j, inp in enumerate(system.input_labels):
            rows.append(
                {
                    "input": inp,
                    "output": out,
                    "num": cleaned(tf.num[i][j]),
                    "den": cleaned(tf.den[i][j]),
                }
            )
    return rows


def paper_loop_margins(vehicle: Vehicle, placement: PolePlacement | None = None, *,
                       dt: float = ScenarioSettings.model_fields["dt"].default,
                       filter_bandwidth: float = ControllerSettings.model_fields[
                           "filter_bandwidth"].default,
                       discretisation: str = "step-invariant"
                       ) -> list[PaperLoopMargins]:
    """Stability and margins of each loop closed by the paper's gains (Eqs. 60-63), sampled
    at ``dt`` [s] with the derivative filter ``filter_bandwidth`` [rad/s] discretised by
    ``discretisation``: the paper's idealised loop (no latency, the filter of
    ``--idealised``) as a tuning run with the default ``dt`` and filter simulates it."""
    pid = SampledPID(float(filter_bandwidth), float(dt), discretisation)
    result = []
    for (loop, disturbed), gains in PAPER_GAINS.items():
        model = discretise(build_loop(vehicle, loop, placement), dt)
        result.append(PaperLoopMargins(
            loop=loop, equation=_PAPER_EQUATIONS[(loop, disturbed)],
            gains=gains.as_array().tolist(), dt=dt, filter_bandwidth=filter_bandwidth,
            margins=sampled_margins(model, gains, pid), discretisation=discretisation))
    return result


def analyze(vehicle: Vehicle, poles: tuple[complex, ...] | None = None,
            inner: str | None = None) -> AnalysisReport:
    """Run the Sec. 4 analysis on every subsystem and on the coupled system, and the
    sampled-loop margins of the paper's gains (:func:`paper_loop_margins`).

    Parameters
    ----------
    vehicle : Vehicle
    poles : sequence of complex, optional
        Caudal-fin pole-placement targets [1/s]; the vehicle file's by default.
    inner : {"placement", "lqr", "none"}, optional
        The caudal fin's inner loop for the ``coupled_stabilised`` system; the vehicle
        file's by default.
    """
    placement = inner_feedback(vehicle, inner, poles)
    systems = {name: _report(name, sys) for name, sys in subsystems(vehicle).items()}
    systems["coupled"] = _report("coupled", coupled_system(vehicle), with_lyapunov=True)
    systems["coupled_stabilised"] = _report(
        "coupled_stabilised",
        coupled_system(vehicle, stabilised=True, placement=placement),
        with_lyapunov=True,
    )
    k_max = reduced_frequency_max(vehicle)
    worst, at_k = approximation_error(vehicle.theodorsen, k_max)
    munk = {}
    # without and with the Munk moment, and with the Munk moment and the fins' lift
    for label, munk_on, lift_on in (("without", False, False), ("with", True, False),
                                    ("with_fin_lift", True, True)):
        variant = subsystems(vehicle.with_overrides({"hull.munk": munk_on,
                                                     "hull.fin_lift": lift_on}))
        munk[label] = {
            name: {"poles": _complex_list(np.linalg.eigvals(variant[name].A)),
                   "asymptotically_stable": bool(np.all(np.linalg.eigvals(variant[name].A).real
                                                        < -1e-9))}
            for name in ("pectoral", "dorsal")}
    munk["vehicle_file"] = vehicle.hull.munk
    munk["vehicle_file_fin_lift"] = vehicle.hull.fin_lift
    return AnalysisReport(
        vehicle=vehicle.name,
        systems=systems,
        caudal_transfer_matrix=_transfer_matrix(subsystems(vehicle)["caudal"]),
        pole_placement=placement,
        theodorsen={
            "approximation": vehicle.theodorsen.approximation,
            "k_max": k_max,
            "max_abs_error": worst,
            "at_k": at_k,
        },
        munk=munk,
        paper_loops=paper_loop_margins(vehicle, placement),
    )


def write_bode_plots(vehicle: Vehicle, report: AnalysisReport, folder: Path, *,
                     force: bool = False, inputs=()) -> None:
    """Write the caudal fin's and the stabilised coupled system's Bode plots (paper Figs. 9
    and 12) into the new folder ``folder``; ``inputs``: what the command read (see
    :func:`auvtune.runs.folders.refuse_inputs`)."""
    from auvtune.model import caudal_fin, coupled_system
    from auvtune.model.coupled import MAIN_CHANNELS
    from auvtune.plots import bode_png
    from auvtune.runs.folders import run_folder

    caudal = caudal_fin(vehicle)
    coupled = coupled_system(vehicle, stabilised=True, placement=report.pole_placement)
    with run_folder(folder, force=force, kind="plots", inputs=inputs) as staging:
        bode_png(
            caudal,
            [(i, o) for i in caudal.input_labels for o in caudal.output_labels],
            staging / "caudal_bode.png",
            "Caudal fin MIMO Bode (paper Fig. 9)",
        )
        bode_png(
            coupled,
            list(MAIN_CHANNELS),
            staging / "coupled_bode.png",
            "Coupled biomimetic AUV, stabilised caudal fin (paper Fig. 12)",
        )


def write_matrices(vehicle: Vehicle, folder: Path, *, force: bool = False,
                   inputs=(), dt: float | None = None, inner: str | None = None) -> list[str]:
    """Write A, B, C, D of every subsystem and of the coupled system (open and with the
    caudal fin's inner loop) as CSV named by their signals into the new folder ``folder``;
    return the systems' names. ``inputs``: what the command read (see
    :func:`auvtune.runs.folders.refuse_inputs`).

    Also each loop plant as its PID closes it (:func:`auvtune.loop.controller.loop_plant_systems`,
    with the inner loop ``inner``, the vehicle file's by default): ``LOOP_plant`` continuous
    and ``LOOP_plant_discrete`` at ``dt`` [s] (the schema's default sample time by default);
    ``loop_plants.json`` records dt and the inner loop."""
    from auvtune.loop.controller import loop_plant_systems
    from auvtune.runs.folders import run_folder, state_space_frames, write_csv, write_json
    from auvtune.settings import LOOPS

    dt = ScenarioSettings().dt if dt is None else ScenarioSettings.checked(dt=dt).dt
    systems = subsystems(vehicle)
    systems["coupled"] = coupled_system(vehicle)
    systems["coupled_stabilised"] = coupled_system(vehicle, stabilised=True)
    placement = inner_feedback(vehicle, inner)
    for loop in LOOPS:
        systems.update(loop_plant_systems(build_loop(vehicle, loop, placement), dt))
    with run_folder(folder, force=force, kind="model", inputs=inputs) as staging:
        for name, system in systems.items():
            for matrix, frame in state_space_frames(system).items():
                write_csv(staging / f"{name}_{matrix}.csv", frame, index=True)
        write_json(staging / "loop_plants.json", {"dt_s": dt, "inner": placement.method})
    return list(systems)
