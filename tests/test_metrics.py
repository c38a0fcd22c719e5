"""Step metrics (auvtune.sim.metrics) against textbook step responses, and what a diverged
or unsettled trajectory reports."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvtune.sim.metrics import step_metrics, worst_metrics

DT = 1e-3
TIME = np.arange(int(40 / DT)) * DT
NAN_METRICS = ("overshoot_pct", "rise_time_s", "settling_time_s")


def _metrics(output, reference=1.0, window_end=None):
    return step_metrics(TIME, output, np.zeros_like(output), reference, (-1.0, 1.0),
                        window_end)


def test_first_order_step():
    """y = r (1 - e^(-t/tau)) (Ogata, Modern Control Engineering, first-order systems):
    10-90 % rise time tau ln 9, 2 % settling time tau ln 50, no overshoot; sampled at dt, so
    each time is within one sample."""
    tau, reference = 2.0, -0.3  # a negative step: the band and thresholds follow its sign
    metrics = _metrics(reference * (1 - np.exp(-TIME / tau)), reference)
    assert metrics["rise_time_s"] == pytest.approx(tau * math.log(9), abs=DT)
    assert metrics["settling_time_s"] == pytest.approx(tau * math.log(50), abs=DT)
    assert metrics["overshoot_pct"] == 0.0


def test_second_order_overshoot():
    """Underdamped second order, zeta = 0.5, omega_n = 1 rad/s (Ogata, transient-response
    specifications): maximum overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 16.303 %."""
    zeta, wn = 0.5, 1.0
    wd = wn * math.sqrt(1 - zeta**2)
    phase = math.atan2(math.sqrt(1 - zeta**2), zeta)
    y = 1 - np.exp(-zeta * wn * TIME) * np.sin(wd * TIME + phase) / math.sqrt(1 - zeta**2)
    metrics = _metrics(y)
    assert metrics["overshoot_pct"] == pytest.approx(16.303, abs=1e-3)
    # the 2 % envelope e^(-zeta wn t) / sqrt(1 - zeta^2) = 0.02 bounds the settling time
    assert metrics["settling_time_s"] <= math.log(50 / math.sqrt(1 - zeta**2)) / (zeta * wn)


def test_a_run_diverged_at_30_s_reports_no_overshoot_and_no_settling_time():
    """Settled within 10 s, then diverged at 30 s (the simulator records NaN from there):
    a diverged run has no step characteristics, not 0 % overshoot and a settling time."""
    y = 1 - np.exp(-TIME / 2.0)
    y[TIME >= 30.0] = np.nan
    metrics = _metrics(y)
    for name in NAN_METRICS:
        assert math.isnan(metrics[name]), name
    # before a current step at 20 s the window holds only the settled response
    windowed = _metrics(y, window_end=20.0)
    assert windowed["settling_time_s"] == pytest.approx(2.0 * math.log(50), abs=DT)


def test_a_response_below_90_percent_has_no_rise_or_settling_time():
    metrics = _metrics(0.8 * (1 - np.exp(-TIME)))
    assert math.isnan(metrics["rise_time_s"]) and math.isnan(metrics["settling_time_s"])
    assert metrics["overshoot_pct"] == 0.0


def test_worst_over_scenarios_is_nan_if_one_scenario_never_settles():
    settled = _metrics(1 - np.exp(-TIME / 2.0))
    diverged = _metrics(np.where(TIME < 30.0, 1 - np.exp(-TIME / 2.0), np.nan))
    worst = worst_metrics([settled, diverged])
    for name in NAN_METRICS:
        assert math.isnan(worst[name]), name
    faster = _metrics(1 - np.exp(-TIME / 1.0))
    both = worst_metrics([faster, settled])
    assert both["settling_time_s"] == settled["settling_time_s"]


def test_saturation_counts_either_end_of_an_asymmetric_range():
    """A fin that cannot reverse ([0, 127] N): the samples at 0 N are at its limit as much as
    those at 127 N; a command inside the range (or at -127 N's magnitude) is not. Counted by
    hand: 3 samples at 127 N, 4 at 0 N, of dt."""
    control = np.full(TIME.size, 50.0)
    control[:3], control[10:14], control[20] = 127.0, 0.0, 1e-3
    metrics = step_metrics(TIME, np.ones_like(TIME), control, 1.0, (0.0, 127.0))
    assert metrics["saturation_time_s"] == pytest.approx(7 * DT, rel=1e-12)
    symmetric = step_metrics(TIME, np.ones_like(TIME), control, 1.0, (-127.0, 127.0))
    assert symmetric["saturation_time_s"] == pytest.approx(3 * DT, rel=1e-12)
