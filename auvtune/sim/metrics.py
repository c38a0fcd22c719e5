"""Step-response and actuator metrics of one recorded trajectory, computed by auvtune itself.

- overshoot_pct: peak beyond the reference step, in % of the step (NaN for a zero step).
- rise_time_s: from 10 % to 90 % of the step (NaN if not reached).
- settling_time_s: last time the output is outside a 2 % band around the reference
  (NaN if it never settles inside the window).
- steady_state_error: mean error over the last 10 % of the window [output unit].
- peak_control: largest |u| [actuator unit]; saturation_time_s: time spent at the limit.
- recovery_time_s (:func:`recovery_time`): from the disturbance (current) step until |e|
  stays within 2 % of |r|: the last sample outside that band, plus one sample, minus the
  step time (0 if it never leaves the band, NaN if still outside at the end).

The window ends at the current step when there is one, so the step metrics describe the
reference step and not the disturbance.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RECOVERY_BAND", "recovery_time", "step_metrics"]

RECOVERY_BAND = 0.02  # of |r|, as the kernel's (auvtune.sim.simulate)


def step_metrics(
    time: np.ndarray,
    output: np.ndarray,
    control: np.ndarray,
    reference: float,
    limit: float,
    window_end: float | None = None,
) -> dict[str, float]:
    """Metrics of one trajectory; see the module docstring for the definitions."""
    end = time.size if window_end is None else int(np.searchsorted(time, window_end))
    t, y = time[:end], output[:end]
    dt = float(time[1] - time[0])
    nan = float("nan")
    tail = max(1, end // 10)
    metrics = {
        "steady_state_error": float(np.mean(reference - y[-tail:])),
        "peak_control": float(np.max(np.abs(control))),
        "saturation_time_s": float(np.count_nonzero(np.abs(control) >= limit * (1 - 1e-9)) * dt),
        "overshoot_pct": nan,
        "rise_time_s": nan,
        "settling_time_s": nan,
    }
    if reference == 0.0:
        return metrics
    normalised = y / reference
    metrics["overshoot_pct"] = float(max(0.0, normalised.max() - 1.0) * 100.0)
    above10 = np.flatnonzero(normalised >= 0.1)
    above90 = np.flatnonzero(normalised >= 0.9)
    if above10.size and above90.size:
        metrics["rise_time_s"] = float(t[above90[0]] - t[above10[0]])
    outside = np.flatnonzero(np.abs(normalised - 1.0) > 0.02)
    if outside.size == 0:
        metrics["settling_time_s"] = 0.0
    elif outside[-1] < end - 1:
        metrics["settling_time_s"] = float(t[outside[-1]] + dt)
    return metrics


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
