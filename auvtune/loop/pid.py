"""PID controller in parallel form with a first-order derivative filter.

.. math::

    C(s) = K_p + \\frac{K_i}{s} + \\frac{K_d N s}{s + N}

with N the derivative-filter bandwidth [rad/s]. Sampled at dt with a zero-order hold on the
error (:class:`auvtune.loop.sampled_pid.SampledPID`): the integrator is the forward-rectangle
sum and the filter is discretised exactly (step-invariant).
Saturation clips the output to +-limit; anti-windup is conditional integration (clamping):
the integrator stops while the output is saturated and the error drives it further out.

Two-degree-of-freedom form (:func:`discrete_pid_2dof`): with setpoint weight b and the
derivative on the measurement, ``u = Kp (b r - y) + Ki int(r - y) + Kd N s/(s + N) (-y)``;
the feedback from y is unchanged, so are the loop's margins, but a reference step no longer
kicks the derivative (``Kd N r`` on the first sample) nor, with b < 1, the full proportional
term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from auvtune.errors import ConfigError
from auvtune.loop.sampled_pid import as_sampled_pid

__all__ = ["PIDGains", "pid_transfer_function", "discrete_pid",
           "discrete_pid_2dof"]


@dataclass(frozen=True)
class PIDGains:
    """Gains Kp [u/y], Ki [u/(y*s)], Kd [u*s/y], in the loop's actuator and output units."""

    kp: float
    ki: float
    kd: float

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ConfigError(f"gain {name} must be a finite number >= 0, got {value!r}")

    def as_array(self) -> np.ndarray:
        """``[kp, ki, kd]``."""
        return np.array([self.kp, self.ki, self.kd])


def pid_transfer_function(gains: PIDGains, filter_bandwidth: float) -> ct.TransferFunction:
    """The continuous PID C(s) (for margins)."""
    n = filter_bandwidth
    # Kp + Ki/s + Kd N s/(s+N) over the common denominator s (s + N)
    num = [gains.kp + gains.kd * n, gains.kp * n + gains.ki, gains.ki * n]
    return ct.tf(num, [1.0, n, 0.0])


def discrete_pid(gains: PIDGains, filter_bandwidth, dt: float) -> ct.StateSpace:
    """The sampled PID without saturation as a discrete ``StateSpace`` (input e, output u).

    States: integral of the error and the derivative filter's state;
    ``filter_bandwidth`` N [rad/s] or a :class:`~auvtune.loop.sampled_pid.SampledPID`.
    """
    a, b, c, d = as_sampled_pid(filter_bandwidth, dt).state_space(gains.kp, gains.ki,
                                                                   gains.kd)
    return ct.ss(a, b[:, :1], c, d[:, :1], dt, inputs=["e"], outputs=["u"],
                 states=["integral", "filter"], name="pid")


def discrete_pid_2dof(gains: PIDGains, filter_bandwidth, dt: float, *,
                      setpoint_weight: float = 1.0, derivative: str = "error") -> ct.StateSpace:
    """The sampled two-degree-of-freedom PID without saturation (inputs r, y; output u).

    As the kernel of :mod:`auvtune.sim.simulate` steps it: integral of r - y (forward
    rectangle), derivative filter on r - y (``derivative="error"``) or on -y
    (``"measurement"``), proportional on b r - y.
    """
    a, b, c, d = as_sampled_pid(filter_bandwidth, dt).state_space(
        gains.kp, gains.ki, gains.kd, setpoint_weight=setpoint_weight, derivative=derivative)
    return ct.ss(a, b, c, d, dt, inputs=["r", "y"], outputs=["u"],
                 states=["integral", "filter"], name="pid")
