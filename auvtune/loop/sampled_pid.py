"""The sampled PID as every part of auvtune steps and analyses it (:class:`SampledPID`): the
one place where the derivative filter is discretised, and the layout of the coefficient
record that the compiled kernels take (:data:`LAW_FIELDS`).

Per sample, with error e (or the derivative's input e_d), integral I and filter state f::

    u  = K_p e + K_i I + K_d g (e_d - f)
    I+ = I + dt e                         (forward rectangle)
    f+ = a f + (1 - a) e_d

so that the controller's transfer function is

.. math::

    C(z) = K_p + \\frac{K_i \\Delta t}{z - 1} + K_d\\, g\\, \\frac{z - 1}{z - a}.

The derivative term ``K_d g (z - 1)/(z - a)`` samples the continuous ``K_d N s/(s + N)``
by one of :data:`DISCRETISATIONS` (docs/model.md, "The sampled controller"):

=================  ==========================  =========================
discretisation     a                           g
=================  ==========================  =========================
step-invariant     exp(-N dt)                  N
tustin             (2 - N dt)/(2 + N dt)       2 N/(2 + N dt)
tustin-prewarp     (c - N)/(c + N)             c N/(c + N),  c = N/tan(N dt/2)
backward-euler     1/(1 + N dt)                N/(1 + N dt)
=================  ==========================  =========================

(``s -> (2/dt)(z - 1)/(z + 1)`` for Tustin, the same with ``2/dt`` replaced by ``c`` so that
the filter's corner N maps exactly, and ``s -> (z - 1)/(z dt)`` for backward Euler; the
step-invariant filter is the zero-order hold of the filter's own step response). The
integrator is the forward rectangle in every case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import get_args

import numpy as np
from numba import njit

from auvtune.errors import ConfigError
from auvtune.settings.schema import Discretisation

__all__ = ["DISCRETISATIONS", "LAW_FIELDS", "LAW_SIZE", "SampledPID", "as_sampled_pid",
           "controller_at", "read_law", "run_pid"]

DISCRETISATIONS = get_args(Discretisation)

# Slots of the coefficient record (one float64 array) the compiled kernels read, in order;
# flags are 0.0 or 1.0. ``tracking_gain`` is 1/Tt [1/s] of back-calculation.
LAW_FIELDS = ("dt", "decay", "setpoint_weight", "on_measurement", "saturate", "backcalc",
              "tracking_gain")
LAW_SIZE = len(LAW_FIELDS)
_SLOTS = tuple(LAW_FIELDS.index(name) for name in (
    "dt", "decay", "setpoint_weight", "on_measurement", "saturate", "backcalc",
    "tracking_gain"))


@njit(cache=True)
def read_law(law):  # pragma: no cover - compiled by numba
    """The record packed by :meth:`SampledPID.law`, in a compiled kernel: ``(dt, decay,
    setpoint_weight, on_measurement, saturate, backcalc, tracking_gain)``, flags as bools."""
    dt, decay, weight, measurement, saturate, backcalc, tracking = _SLOTS
    return (law[dt], law[decay], law[weight], law[measurement] != 0.0, law[saturate] != 0.0,
            law[backcalc] != 0.0, law[tracking])


@dataclass(frozen=True)
class SampledPID:
    """The discretised PID of one run: derivative filter bandwidth ``N`` [rad/s] at sample
    time ``dt`` [s], discretised by ``discretisation`` (one of :data:`DISCRETISATIONS`).

    Attributes
    ----------
    decay : float
        The derivative filter's pole ``a`` [-].
    derivative_gain : float
        ``g`` [rad/s]: the derivative term is ``K_d g (z - 1)/(z - a)``.
    """

    filter_bandwidth: float
    dt: float
    discretisation: str = "step-invariant"

    def __post_init__(self) -> None:
        if self.discretisation not in DISCRETISATIONS:
            raise ConfigError(f"discretisation {self.discretisation!r}: expected one of "
                             f"{', '.join(DISCRETISATIONS)}")
        if self.discretisation == "tustin-prewarp" and not (
                self.filter_bandwidth * self.dt < math.pi):
            raise ConfigError(f"tustin-prewarp needs the filter bandwidth "
                             f"{self.filter_bandwidth:g} rad/s below the Nyquist frequency "
                             f"pi/dt = {math.pi / self.dt:g} rad/s")

    def _bilinear_scale(self) -> float:
        """``c`` of ``s -> c (z - 1)/(z + 1)`` [1/s]."""
        if self.discretisation == "tustin":
            return 2.0 / self.dt
        return self.filter_bandwidth / math.tan(0.5 * self.filter_bandwidth * self.dt)

    @property
    def decay(self) -> float:
        """The filter's pole ``a`` [-] (module docstring's table)."""
        n, dt = self.filter_bandwidth, self.dt
        if self.discretisation == "step-invariant":
            return math.exp(-n * dt)
        if self.discretisation == "backward-euler":
            return 1.0 / (1.0 + n * dt)
        c = self._bilinear_scale()
        return (c - n) / (c + n)

    @property
    def derivative_gain(self) -> float:
        """``g`` [rad/s] of ``K_d g (z - 1)/(z - a)`` (module docstring's table)."""
        n, dt = self.filter_bandwidth, self.dt
        if self.discretisation == "step-invariant":
            return n
        if self.discretisation == "backward-euler":
            return n / (1.0 + n * dt)
        c = self._bilinear_scale()
        return c * n / (c + n)

    def kdn(self, kd):
        """``K_d g`` [u/y], the derivative term's gain on ``e_d - f`` (scalar or array)."""
        return kd * self.derivative_gain

    def kernel_gains(self, gains: np.ndarray) -> np.ndarray:
        """Rows ``[kp, ki, kd]`` as the kernels take them, ``[kp, ki, K_d g]`` (a copy)."""
        out = np.array(gains, dtype=float)
        out[..., 2] = self.kdn(out[..., 2])
        return out

    def derivative_factor(self, z: np.ndarray) -> np.ndarray:
        """``g (z - 1)/(z - a)``: the derivative term per unit ``K_d``."""
        return self.derivative_gain * (z - 1.0) / (z - self.decay)

    def response(self, gains: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """``C(exp(j w dt))``; ``gains`` (P, 3) against ``omega`` (W,) or (P, K)."""
        dt = self.dt
        z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
        if z.ndim == 1:
            z = z[None, :]
        kp, ki, kd = (gains[:, i:i + 1] for i in range(3))
        derivative = (z - 1.0) / (z - self.decay)
        with np.errstate(divide="ignore", invalid="ignore"):  # z = 1 at w = 0: integrator pole
            response = kp + (ki * dt) * (1.0 / (z - 1.0)) + self.kdn(kd) * derivative
        if np.any(z == 1.0):  # without integral gain C(1) is finite
            response = np.where((ki == 0.0) & (z == 1.0), kp + 0.0 * derivative, response)
        return response

    def bilinear_factors(self) -> tuple[np.ndarray, np.ndarray]:
        """``(z - 1, z - a)`` under ``z = (1 + w)/(1 - w)``, times ``1 - w``: the
        polynomials (highest power first) ``2 w`` and ``(1 + a) w + (1 - a)``."""
        a = self.decay
        return np.array([2.0, 0.0]), np.array([1.0 + a, 1.0 - a])

    def state_space(self, kp: float, ki: float, kd: float, *, setpoint_weight: float = 1.0,
                    derivative: str = "error", integral_gain_inside: bool = False):
        """``(A, B, C, D)`` of the linear controller, inputs ``[r, y]``, output u; states
        the integral I and the filter f, or (``integral_gain_inside``) the integral term
        ``z = K_i I`` (as back-calculation keeps it)."""
        a, dt, kdn = self.decay, self.dt, self.kdn(kd)
        on_reference = 0.0 if derivative == "measurement" else 1.0  # the derivative's r part
        rate, weight = (ki * dt, 1.0) if integral_gain_inside else (dt, ki)
        return (np.array([[1.0, 0.0], [0.0, a]]),
                np.array([[rate, -rate], [(1.0 - a) * on_reference, -(1.0 - a)]]),
                np.array([[weight, -kdn]]),
                np.array([[kp * setpoint_weight + kdn * on_reference, -(kp + kdn)]]))

    def law(self, *, setpoint_weight: float = 1.0, derivative: str = "error",
            saturate: bool = True, antiwindup: str = "clamp",
            tracking_time: float = 1.0) -> np.ndarray:
        """The coefficient record ``(LAW_SIZE,)`` of the compiled kernels (:data:`LAW_FIELDS`)."""
        values = {"dt": self.dt, "decay": self.decay, "setpoint_weight": setpoint_weight,
                  "on_measurement": derivative == "measurement", "saturate": saturate,
                  "backcalc": antiwindup == "backcalc", "tracking_gain": 1.0 / tracking_time}
        return np.array([float(values[name]) for name in LAW_FIELDS])


@njit(cache=True)
def controller_at(z, dt, decay, derivative_gain, kp, ki, kd):  # pragma: no cover - numba
    """``C(z)`` of one gain set at one point ``z`` (the module docstring's formula; ``decay``
    and ``derivative_gain`` are a :class:`SampledPID`'s ``a`` and ``g``), for compiled code
    that evaluates the loop point by point; :meth:`SampledPID.response` is its array form."""
    return kp + (ki * dt) / (z - 1.0) + (kd * derivative_gain) * ((z - 1.0) / (z - decay))


def as_sampled_pid(controller, dt: float,
                   discretisation: str = "step-invariant") -> SampledPID:
    """``controller`` if it is a :class:`SampledPID` (of sample time ``dt``), else the PID of
    filter bandwidth ``controller`` [rad/s] discretised by ``discretisation``."""
    if isinstance(controller, SampledPID):
        if controller.dt != dt:
            raise ValueError(f"the controller's dt {controller.dt!r} s is not the plant's "
                             f"{dt!r} s")
        return controller
    return SampledPID(float(controller), float(dt), discretisation)


def run_pid(settings, dt: float) -> SampledPID:
    """The PID a run simulates and analyses at ``dt`` [s]: ``settings``' (a RunSettings)
    filter bandwidth and resolved discretisation (step-invariant under ``--idealised``)."""
    return SampledPID(float(settings.filter_bandwidth), float(dt), settings.discretisation)
