"""``auvtune reproduce``: every verifiable claim of the paper, checked on auvtune's model.

Each :class:`Claim` holds the paper's statement and value, auvtune's value (per inner-loop
reading where the reading matters: ``placement``, ``lqr``, ``none``; see docs/model.md), a
verdict and the explanation. Claims are grouped (:data:`GROUPS`) so that a subset can run
alone; :func:`reproduce` runs them and :func:`write_report` writes ``report.md``,
``report.json`` and the figures (analogues of the paper's Figs. 9 and 12-16).

The claims themselves are in :mod:`auvtune.analysis.model_claims` (Secs. 2-5, 7, 8) and
:mod:`auvtune.analysis.loop_claims` (Secs. 6, 7.2), the equations against each other in
:mod:`auvtune.analysis.equation_claims`; the verdicts are described in
:mod:`auvtune.analysis.claim`.
"""

from __future__ import annotations

import time as clock
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from auvtune.analysis.claim import VERDICT_MEANINGS, VERDICTS, Claim
from auvtune.analysis.equation_claims import equation_claims
from auvtune.analysis.loop_claims import (
    IDEALISED,
    SAMPLE_TIMES,
    attitude_claims,
    ga_claims,
    velocity_claims,
)
from auvtune.analysis.model_claims import analysis_claims, model_claims, stress_claims
from auvtune.errors import ConfigError
from auvtune.model.vehicle import Vehicle

__all__ = ["GROUPS", "VERDICTS", "Claim", "ReproduceReport", "reproduce", "write_report"]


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
        return {"vehicle": self.vehicle, "loop": "idealised" if IDEALISED else "as flown",
                "claim_count": len(self.claims), "verdicts": counts,
                "figures": sorted(self.figures), "claims": [asdict(c) for c in self.claims]}



GROUPS: dict[str, Callable[[Vehicle, dict], list[Claim]]] = {
    "stress": stress_claims,
    "analysis": analysis_claims,
    "model": model_claims,
    "equations": equation_claims,
    "velocity": velocity_claims,
    "attitude": attitude_claims,
    "ga": ga_claims,
}


def reproduce(vehicle: Vehicle, groups: tuple[str, ...] | None = None,
              on_progress: Callable[[int, int, str], None] | None = None) -> ReproduceReport:
    """Check the paper's claims (all groups, or the named ones); ``on_progress(done,
    total, info)`` is called before each group of claims (:data:`GROUPS`) and at the end.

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
    for done, name in enumerate(chosen):
        if on_progress is not None:
            on_progress(done, len(chosen), f"{name} claims, {len(claims)} done")
        claims += GROUPS[name](vehicle, figures)
    if on_progress is not None:
        on_progress(len(chosen), len(chosen), f"{len(claims)} claims")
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
        "Every simulated loop is the paper's idealised one (`--idealised`: no latency, no "
        "sensor noise, the actuator's symmetric +-limit, clamping anti-windup, the placement "
        "inner loop unless a reading names another). The paper states none of the choices "
        "of auvtune's loop as flown, so with them this report would test auvtune's "
        "deployment settings rather than the paper's claims; and the loop simulated is then "
        "the one whose spectral radius `auvtune analyze` reports. The paper gives no sample "
        "time either: claims about its tuned loops give the continuous loop and the sampled "
        "one at " + ", ".join(f"{dt:g}" for dt in SAMPLE_TIMES) + " s.",
        "",
        "Verdicts: " + ", ".join(f"{v} {n}" for v, n in data["verdicts"].items() if n) + ".",
        "",
        *(f"- **{verdict}**: {meaning}." for verdict, meaning in VERDICT_MEANINGS.items()),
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


def write_report(report: ReproduceReport, folder: Path, *, force: bool = False,
                 inputs=()) -> Path:
    """Write report.md, report.json and the figures into a new folder, atomically;
    ``inputs``: what the command read (see :func:`auvtune.runs.folders.refuse_inputs`)."""
    from auvtune.runs.folders import run_folder, write_json, write_text

    with run_folder(Path(folder), force=force, kind="reproduce", inputs=inputs) as staging:
        for draw in report.figures.values():
            draw(staging)
        write_json(staging / "report.json", report.to_dict())
        write_text(staging / "report.md", _markdown(report))
    return Path(folder)
