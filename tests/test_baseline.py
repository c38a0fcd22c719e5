"""The baseline's step responses: auvtune's one-product-per-sample recursion against
python-control's step_response, which it replaces for speed."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from auvtune.loop.baseline import _channel, _time_grid, step_output
from auvtune.loop.plants import build_loop


@pytest.mark.parametrize("loop_name", ["velocity", "roll", "pitch"])
def test_step_output_is_python_controls_step_response_bit_for_bit(vehicle, loop_name):
    """The same numbers as control.step_response on the grids the fit uses, for the loop
    plant (no feed-through) and for the output rate of its minimal channel (feed-through
    C B), so that the baseline gains stay those of earlier releases to the last bit."""
    loop = build_loop(vehicle, loop_name)
    channel = _channel(loop)
    rate = ct.ss(channel.A, channel.B, channel.C @ channel.A, channel.C @ channel.B)
    for system in (loop.plant[0, 0], rate):
        time = _time_grid(system.A)
        expected = np.asarray(ct.step_response(system, time).outputs).ravel()
        assert step_output(system, time).tobytes() == expected.tobytes()


def test_step_output_of_a_first_order_lag_is_its_analytic_response():
    """y = K (1 - exp(-t / tau)) at the samples of G(s) = K / (tau s + 1) from rest, to the
    accuracy of the matrix exponential (exact discretisation, no integration error)."""
    gain, tau = 2.5, 0.7
    time = np.linspace(0.0, 5.0, 501)
    y = step_output(ct.ss([[-1.0 / tau]], [[gain / tau]], [[1.0]], [[0.0]]), time)
    np.testing.assert_allclose(y, gain * (1.0 - np.exp(-time / tau)), rtol=1e-12, atol=1e-14)
