"""A baseline PID computed from the model: IMC tuning on a first-order-plus-dead-time fit.

The loop plant's step response gives the gain K, and Smith's two-point method the time
constant and dead time from the times t28 and t63 at which it reaches 28.3 % and 63.2 % of
its final value: ``tau = 1.5 (t63 - t28)``, ``theta = t63 - tau``. The IMC-PID rules of
Rivera, Morari & Skogestad (1986) for that model with closed-loop time constant
``lambda = max(tau / 2, theta)`` give (parallel form)::

    Kp = (tau + theta/2) / (K (lambda + theta/2))
    Ki = Kp / (tau + theta/2)
    Kd = Kp tau theta / (2 tau + theta)
"""

from __future__ import annotations

from typing import NamedTuple

import control as ct
import numpy as np

from auvtune.errors import ModelError
from auvtune.loops import LoopPlant
from auvtune.pid import PIDGains

__all__ = ["FirstOrderFit", "fit_first_order", "imc_baseline"]


class FirstOrderFit(NamedTuple):
    """First-order-plus-dead-time model of a loop plant."""

    gain: float  # K [output unit per actuator unit]
    tau: float  # time constant [s]
    theta: float  # dead time [s]


def fit_first_order(loop: LoopPlant) -> FirstOrderFit:
    """Fit K, tau, theta to the command-to-output step response of the loop plant."""
    channel = loop.plant[0, 0]
    slowest = np.min(np.abs(np.linalg.eigvals(channel.A).real))
    horizon = 12.0 / max(slowest, 1e-3)
    time = np.linspace(0.0, horizon, 20001)
    y = np.asarray(ct.step_response(channel, time).outputs).ravel()
    gain = float(y[-1])
    if not np.isfinite(gain) or abs(gain) < 1e-12:
        raise ModelError(f"{loop.name} plant has no usable steady-state gain for the baseline")
    normalised = y / gain
    t28 = float(time[np.argmax(normalised >= 0.283)])
    t63 = float(time[np.argmax(normalised >= 0.632)])
    tau = max(1.5 * (t63 - t28), time[1])
    theta = max(t63 - tau, 0.0)
    return FirstOrderFit(gain, tau, theta)


def imc_baseline(loop: LoopPlant) -> PIDGains:
    """IMC-PID gains from the model's first-order-plus-dead-time fit."""
    gain, tau, theta = fit_first_order(loop)
    lam = max(tau / 2, theta)
    kp = (tau + theta / 2) / (gain * (lam + theta / 2))
    return PIDGains(kp=kp, ki=kp / (tau + theta / 2), kd=kp * tau * theta / (2 * tau + theta))
