"""Step-response and actuator metrics of one recorded trajectory.

- overshoot_pct, rise_time_s, settling_time_s: python-control's ``step_info`` on the
  recorded samples with the reference step as the final value: peak beyond the step in % of
  it; from the first sample at 10 % to the first at 90 % of the step; the first sample
  after which the output stays inside a 2 % band around the step. NaN for a zero step, and
  NaN when the output diverged inside the window (a diverged run has no overshoot or
  settling time). Rise time is NaN if 90 % is never reached (overshoot is then 0); settling
  time is NaN if the output is still outside the band at the end of the window.
- steady_state_error: mean error over the last 10 % of the window [output unit].
- peak_control: largest |u| [actuator unit]; saturation_time_s: time spent at either end
  of the command's range (within 1e-9 of the larger of its ends), over the whole
  trajectory, the disturbance's response included (a fin idling at 0 N thrust after a
  current step it cannot hold counts).
- recovery_time_s (:func:`recovery_time`): from the disturbance (current) step until |e|
  stays within 2 % of |r|: the last sample outside that band, plus one sample, minus the
  step time (0 if it never leaves the band, NaN if still outside at the end).

The window ends at the current step when there is one, so the step metrics describe the
reference step and not the disturbance. Over several scenarios (:func:`worst_metrics`) a
NaN wins: not settled (or diverged) in one scenario is the worst case.
"""

from __future__ import annotations

import control as ct
import numpy as np

__all__ = ["RECOVERY_BAND", "SETTLING_BAND", "at_limit", "recovery_time", "step_metrics",
           "worst_metrics"]

RECOVERY_BAND = 0.02  # of |r|, as the kernel's (auvtune.sim.simulate)
SETTLING_BAND = 0.02  # of the step
RISE_LIMITS = (0.1, 0.9)  # of the step


def step_metrics(
    time: np.ndarray,
    output: np.ndarray,
    control: np.ndarray,
    reference: float,
    limits: tuple[float, float],
    window_end: float | None = None,
) -> dict[str, float]:
    """Metrics of one trajectory; see the module docstring for the definitions.

    ``limits`` is the command's range ``(u_min, u_max)`` [actuator unit]: the time at
    either end counts as saturated (a fin idling at 0 N thrust is at its limit too).
    """
    end = time.size if window_end is None else int(np.searchsorted(time, window_end))
    t, y = time[:end], output[:end]
    dt = float(time[1] - time[0])
    nan = float("nan")
    tail = max(1, end // 10)
    metrics = {
        "steady_state_error": float(np.mean(reference - y[-tail:])),
        "peak_control": float(np.max(np.abs(control))),
        "saturation_time_s": float(np.count_nonzero(at_limit(control, limits)) * dt),
        "overshoot_pct": nan,
        "rise_time_s": nan,
        "settling_time_s": nan,
    }
    if reference == 0.0 or not np.all(np.isfinite(y)):
        return metrics
    if not np.any(np.sign(reference) * (y - RISE_LIMITS[1] * reference) >= 0):
        # never reaches 90 % (step_info would fail): no peak beyond the step, not settled
        metrics["overshoot_pct"] = 0.0
        return metrics
    info = ct.step_info(y, t, yfinal=reference, SettlingTimeThreshold=SETTLING_BAND,
                        RiseTimeLimits=RISE_LIMITS)
    metrics["overshoot_pct"] = float(info["Overshoot"])
    metrics["rise_time_s"] = float(info["RiseTime"])
    metrics["settling_time_s"] = float(info["SettlingTime"])
    return metrics


def at_limit(control: np.ndarray, limits: tuple[float, float]) -> np.ndarray:
    """Where the commands are at either end of their range ``limits`` ``(u_min, u_max)``
    (to 1e-9 of its larger end; NaN after divergence is not)."""
    low, high = limits
    tolerance = 1e-9 * max(abs(low), abs(high))
    return (control >= high - tolerance) | (control <= low + tolerance)


def worst_metrics(per_scenario: list[dict[str, float]]) -> dict[str, float]:
    """The worst of each metric over scenarios: the largest (the largest in magnitude for the
    steady-state error), NaN if any scenario's is NaN (diverged, or not settled)."""
    worst = {}
    for key in per_scenario[0]:
        values = [m[key] for m in per_scenario]
        if any(np.isnan(values)):
            worst[key] = float("nan")
        elif key == "steady_state_error":
            worst[key] = max(values, key=abs)
        else:
            worst[key] = max(values)
    return worst


def recovery_time(time: np.ndarray, output: np.ndarray, reference: float,
                  step_time: float, band: float = RECOVERY_BAND) -> float:
    """Recovery time [s] after a disturbance step at ``step_time`` until the output stays
    within ``band * |reference|``; see the module docstring."""
    start = int(np.searchsorted(time, step_time))
    error = np.abs(reference - output[start:])
    outside = np.flatnonzero(~(error <= band * abs(reference)))  # NaN is outside
    if outside.size == 0:
        return 0.0
    if outside[-1] == error.size - 1:
        return float("nan")
    dt = float(time[1] - time[0])
    return float((outside[-1] + 1) * dt)
