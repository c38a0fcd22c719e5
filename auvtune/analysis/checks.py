"""The verdict's checks: each figure of a gain set judged PASS, WARN or FAIL against its
thresholds. Pure: figures in, :class:`Check` records out (:mod:`auvtune.analysis.verdict`
computes the figures).

A figure exactly on a threshold passes it (``Ms = 2`` passes ``Ms <= 2``). Besides the three
judgements a check can be ``SKIP`` (not computed at this ``--checks`` level, or nothing to
judge), and a scenario the actuator cannot hold at all is ``LIMIT``, for every gain set alike.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from auvtune.analysis.validate import ITAE_THRESHOLD

__all__ = ["CHECK_COLUMNS", "Check", "RECOVERY_SLACK_S", "STATUSES", "above", "below",
           "delay_check", "gm_check", "noise_check", "nonlinear_check", "overall", "recovery_check",
           "robust_ms_check", "sampled_checks", "saturation_check", "stable_fraction_check"]

STATUSES = ("PASS", "WARN", "FAIL", "SKIP", "LIMIT")
CHECK_COLUMNS = ["source", "group", "check", "status", "value", "unit", "warn", "fail",
                 "sense", "detail"]


@dataclass(frozen=True)
class Check:
    """One check of one gain set: its figure, thresholds and judgement.

    ``sense`` is ``"max"`` (the figure must not exceed ``warn``/``fail``), ``"min"`` (must
    not fall below them) or ``"below"`` (must stay strictly below: the spectral radius); a
    threshold the check does not have is NaN.
    """

    source: str
    group: str
    check: str
    status: str
    value: float
    unit: str = ""
    warn: float = math.nan
    fail: float = math.nan
    sense: str = "max"
    detail: str = ""

    def row(self) -> dict:
        """The record as a row of checks.csv (:data:`CHECK_COLUMNS`)."""
        return asdict(self)

    def limit_text(self) -> str:
        """The thresholds as text, e.g. ``"WARN > 2"`` or ``"FAIL < 1, WARN < 2"``."""
        sign = {"max": ">", "min": "<", "below": ">="}[self.sense]
        parts = [f"{name} {sign} {value:.4g}" for name, value in
                 (("FAIL", self.fail), ("WARN", self.warn)) if not math.isnan(value)]
        return ", ".join(parts)


def above(value: float, warn: float = math.nan, fail: float = math.nan) -> str:
    """PASS, WARN or FAIL for a figure that must stay at or below its thresholds (NaN: no
    such threshold); a NaN figure fails (it could not be computed)."""
    if math.isnan(value):
        return "FAIL"
    if not math.isnan(fail) and value > fail:
        return "FAIL"
    return "WARN" if not math.isnan(warn) and value > warn else "PASS"


def below(value: float, warn: float = math.nan, fail: float = math.nan) -> str:
    """As :func:`above` for a figure that must stay at or above its thresholds."""
    if math.isnan(value):
        return "FAIL"
    if not math.isnan(fail) and value < fail:
        return "FAIL"
    return "WARN" if not math.isnan(warn) and value < warn else "PASS"


def _max(source, group, name, value, unit="", warn=math.nan, fail=math.nan, detail=""):
    return Check(source, group, name, above(value, warn, fail), float(value), unit,
                 float(warn), float(fail), "max", detail)


def _min(source, group, name, value, unit="", warn=math.nan, fail=math.nan, detail=""):
    return Check(source, group, name, below(value, warn, fail), float(value), unit,
                 float(warn), float(fail), "min", detail)


def gm_check(source: str, gain_margin_db: float, least: float) -> Check:
    """The gain margin in either direction: a negative margin [dB] is the gain reduction
    that destabilises the loop (a conditionally stable loop, which saturation can upset)."""
    if math.isnan(gain_margin_db) or math.isinf(gain_margin_db):
        return Check(source, "sampled loop", "GM", "PASS", float(gain_margin_db), "dB",
                     float(least), sense="min", detail="no phase crossover")
    detail = ("a gain reduction destabilises the loop (saturation reduces the gain)"
              if gain_margin_db < 0 else "")
    check = _min(source, "sampled loop", "GM", abs(gain_margin_db), "dB", warn=least,
                 detail=detail)
    return Check(**{**check.row(), "value": float(gain_margin_db)})


def delay_check(source: str, delay_margin_s: float, latency_s: float, factor: float) -> Check:
    """The delay margin as a multiple of the latency: FAIL below 1, WARN below ``factor``."""
    ratio = delay_margin_s / latency_s if latency_s > 0 else math.inf
    check = _min(source, "sampled loop", "delay margin", ratio, "x latency", warn=factor,
                 fail=1.0, detail=f"{delay_margin_s:.3g} s against a latency of "
                                  f"{latency_s:.3g} s")
    return check


def sampled_checks(source: str, figures: dict, thresholds, latency_s: float) -> list[Check]:
    """Stability, Ms, Mt, GM, PM and delay margin of the sampled loop.

    ``figures``: the gain set's row of gains.csv (``spectral_radius``, ``ms``, ``mt``,
    ``gain_margin_db``, ``phase_margin_deg``, ``delay_margin_s``); ``thresholds``: the
    run's :class:`auvtune.settings.checks.CheckSettings`.
    """
    group = "sampled loop"
    radius = float(figures["spectral_radius"])
    checks = [Check(source, group, "stable", "PASS" if radius < 1 else "FAIL", radius,
                    "spectral radius", fail=1.0, sense="below", detail="" if radius < 1 else
                    "the linear sampled loop is unstable")]
    checks.append(_max(source, group, "Ms", float(figures["ms"]), warn=thresholds.ms))
    checks.append(_max(source, group, "Mt", float(figures["mt"]), warn=thresholds.mt))
    checks.append(gm_check(source, float(figures["gain_margin_db"]), thresholds.gm))
    pm = float(figures["phase_margin_deg"])
    checks.append(_min(source, group, "PM", pm, "deg", warn=thresholds.pm) if not math.isnan(pm)
                  else Check(source, group, "PM", "PASS", pm, "deg", thresholds.pm,
                             sense="min", detail="no gain crossover"))
    checks.append(delay_check(source, float(figures["delay_margin_s"]), latency_s,
                              thresholds.delay))
    if radius >= 1:  # the margins of an unstable loop say nothing more
        checks = checks[:1] + [Check(**{**c.row(), "status": "FAIL"}) for c in checks[1:]]
    return checks


def noise_check(source: str, rms: float, half_range: float, sigma: float, limit: float,
                sigma_unit: str, command_unit: str) -> Check:
    """Control RMS from sensor noise of standard deviation ``sigma`` as a fraction of the
    actuator's half range; SKIP without noise."""
    if not sigma > 0:
        return Check(source, "noise", "control RMS", "SKIP", math.nan, "of ½ range",
                     fail=limit, detail="no sensor noise given (--sensor-noise or the "
                                        "vehicle file's sensors)")
    return _max(source, "noise", "control RMS", rms / half_range, "of ½ range", fail=limit,
                detail=f"{rms:.3g} {command_unit} from {sigma:g} {sigma_unit} of noise")


def saturation_check(source: str, share: float, scenario: str, limit: float) -> Check:
    """The largest share of a scenario's horizon with the command at its limit."""
    detail = f"worst: {scenario}" if scenario else "no scenario the actuator can hold"
    if not scenario:
        return Check(source, "noise", "saturated", "SKIP", math.nan, "of horizon",
                     limit, detail=detail)
    return _max(source, "noise", "saturated", share, "of horizon", warn=limit,
                detail=detail)


def stable_fraction_check(source: str, fraction: float, samples: int, spread: float,
                          least: float, unstable_plants: int = 0) -> Check:
    """The fraction of perturbed vehicles on which the sampled loop is stable;
    ``unstable_plants``: on how many the loop plant itself (the fin's inner loop) is."""
    plants = (f"; the plant itself (fin and inner loop) is unstable on {unstable_plants}: "
              "try --inner lqr" if unstable_plants else "")
    return _min(source, "robustness", "stable fraction", fraction, "", fail=least,
                detail=f"{samples} vehicles at ±{100 * spread:g} %{plants}")


def robust_ms_check(source: str, worst_ms: float | None, most: float) -> Check:
    """The worst Ms over the stable perturbed vehicles; SKIP if none is stable."""
    if worst_ms is None:
        return Check(source, "robustness", "worst Ms", "SKIP", math.nan, "", most,
                     detail="no stable vehicle")
    return _max(source, "robustness", "worst Ms", worst_ms, warn=most)


def nonlinear_check(source: str, ratio: float, diverged: bool, scenario: str, most: float,
                    cause: str) -> Check:
    """Nonlinear / linear ITAE on the worst scenario the actuator can hold: FAIL above
    ``most`` or on divergence, WARN above validate's :data:`ITAE_THRESHOLD`."""
    if not scenario:
        return Check(source, "nonlinear", "ITAE ratio", "SKIP", math.nan, "x linear",
                     1 + ITAE_THRESHOLD, most, detail="no scenario the actuator can hold")
    if diverged:
        return Check(source, "nonlinear", "ITAE ratio", "FAIL", math.inf, "x linear",
                     1 + ITAE_THRESHOLD, most, detail=f"diverged on {scenario}"
                     + (f"; {cause}" if cause else ""))
    return _max(source, "nonlinear", "ITAE ratio", ratio, "x linear", warn=1 + ITAE_THRESHOLD,
                fail=most, detail=f"worst: {scenario}" + (f"; {cause}" if cause else ""))


RECOVERY_SLACK_S = 1.0  # s: a loop that recovers at once on the linear model may take a second


def recovery_check(source: str, nonlinear_s: float, linear_s: float, factor: float,
                   scenario: str) -> Check:
    """Nonlinear against linear recovery time after the current step (the scenario where
    they differ most): FAIL if only the linear loop recovers, WARN beyond ``factor`` times
    the linear time plus :data:`RECOVERY_SLACK_S`."""
    name = "recovery time"
    if math.isnan(linear_s):
        return Check(source, "nonlinear", name, "SKIP", nonlinear_s, "s", detail=(
            "no current step, or the linear loop does not recover either"))
    warn = factor * linear_s + RECOVERY_SLACK_S
    if math.isnan(nonlinear_s):
        return Check(source, "nonlinear", name, "FAIL", math.inf, "s", warn, detail=(
            f"does not recover on the nonlinear model ({scenario}); linear {linear_s:.3g} s"))
    return _max(source, "nonlinear", name, nonlinear_s, "s", warn=warn,
                detail=f"linear {linear_s:.3g} s ({scenario})")


def overall(statuses: list[str]) -> str:
    """A gain set's verdict: FAIL if any check fails, else WARN if any warns, else PASS."""
    for status in ("FAIL", "WARN"):
        if status in statuses:
            return status
    return "PASS"
