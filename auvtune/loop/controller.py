"""The deployable controller: every coefficient of the sampled PID a run simulated, in one
description (:class:`ControllerCoefficients`) that the C code, the JSON/YAML files and the
python-control view of ``auvtune export`` are all generated from.

Per sample k, with measurement y_m, reference r, derivative-filter state f and integral
term z (the sampled controller of docs/model.md)::

    e_m = r - y_m;  e_d = e_m (derivative on the error) or -y_m (on the measurement)
    v = kp (b r - y_m) + z + kdn (e_d - f)         kdn = kd N
    u = min(max(v, u_min), u_max)                  (u = v without saturation)
    clamp:    z += ki dt e_m, unless (v > u_max and e_m > 0) or (v < u_min and e_m < 0)
    backcalc: z += dt (ki e_m + (u - v) / Tt)
    f = decay f + (1 - decay) e_d                  decay, kdn: SampledPID's

and the actuator receives u from ``latency_samples`` samples earlier (zeros before).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from auvtune.errors import ConfigError
from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant
from auvtune.loop.sampled_pid import SampledPID
from auvtune.model.caudal import CAUDAL_STATES, PolePlacement

__all__ = ["ANTIWINDUP", "CAUDAL_STATE_UNITS", "ControllerCoefficients", "InnerLoop",
           "PARAMETER_UNITS", "controller_coefficients", "controller_state_space",
           "loop_plant_systems"]

ANTIWINDUP = ("clamp", "backcalc")
# the caudal fin's states (auvtune.model.caudal): plunge, angle, their rates, and the
# Theodorsen filter's states (controllable canonical form driven by the downwash [m/s])
CAUDAL_STATE_UNITS = ("m", "rad", "m/s", "rad/s", "m*s^2", "m*s", "m")


@dataclass(frozen=True)
class InnerLoop:
    """The caudal fin's inner loop as the run closes it: ``[F_a, tau_a] = N [F_a_cmd,
    tau_a_cmd] - K x`` on the fin's seven states (continuous full-state feedback in the
    simulation).

    Attributes
    ----------
    method : str
        ``placement`` or ``lqr`` (``none`` has no inner loop).
    gain : tuple of tuple of float
        K, 2 x 7 [N or N*m per unit of each state, :data:`CAUDAL_STATE_UNITS`].
    reference_gain : tuple of tuple of float
        N, 2 x 2 [N/N, N/(N*m); N*m/N, N*m/(N*m)].
    """

    method: str
    gain: tuple[tuple[float, ...], ...]
    reference_gain: tuple[tuple[float, ...], ...]
    states: tuple[str, ...] = tuple(CAUDAL_STATES)
    commands: tuple[str, str] = ("F_a_cmd", "tau_a_cmd")
    actuators: tuple[str, str] = ("F_a", "tau_a")


@dataclass(frozen=True)
class ControllerCoefficients:
    """Every number of one loop's sampled controller, with the signal names and units.

    Gains are in the loop's command unit per output unit (``kp`` [u/y], ``ki`` [u/(y*s)],
    ``kd`` [u*s/y]); ``u_min``/``u_max`` in the command's unit; ``dt`` and
    ``tracking_time`` [s] (``tracking_time`` is used by ``backcalc`` only).
    """

    loop: str
    command: str
    output: str
    command_unit: str
    output_unit: str
    dt: float
    kp: float
    ki: float
    kd: float
    filter_bandwidth: float
    setpoint_weight: float
    derivative: str
    saturate: bool
    u_min: float
    u_max: float
    antiwindup: str = "clamp"
    tracking_time: float | None = None
    latency_samples: int = 0
    inner: InnerLoop | None = field(default=None)
    discretisation: str = "step-invariant"

    def __post_init__(self) -> None:
        if self.derivative not in ("error", "measurement"):
            raise ConfigError(f"derivative {self.derivative!r}: expected error or measurement")
        if self.antiwindup not in ANTIWINDUP:
            raise ConfigError(f"antiwindup {self.antiwindup!r}: expected clamp or backcalc")
        if self.antiwindup == "backcalc" and not (self.tracking_time or 0) > 0:
            raise ConfigError("antiwindup backcalc needs a tracking_time > 0 s")
        if not (isinstance(self.latency_samples, int) and self.latency_samples >= 0):
            raise ConfigError(f"latency_samples must be an integer >= 0, got "
                              f"{self.latency_samples!r}")
        if not self.u_min < self.u_max:
            raise ConfigError(f"u_min {self.u_min!r} must be below u_max {self.u_max!r}")
        SampledPID(self.filter_bandwidth, self.dt, self.discretisation)  # checks it

    @property
    def pid(self) -> SampledPID:
        """The controller's discretisation (:class:`auvtune.loop.sampled_pid.SampledPID`)."""
        return SampledPID(self.filter_bandwidth, self.dt, self.discretisation)

    @property
    def kdn(self) -> float:
        """Kd g [u/y], the derivative term's gain on ``e_d - f`` (as the simulator forms it)."""
        return self.pid.kdn(self.kd)

    @property
    def decay(self) -> float:
        """The derivative filter's pole [-] (:attr:`SampledPID.decay`)."""
        return self.pid.decay

    @property
    def gains(self) -> PIDGains:
        return PIDGains(self.kp, self.ki, self.kd)


# the unit of each scalar parameter: a command unit "u", an output unit "y", or a fixed one
PARAMETER_UNITS = {
    "dt": "s", "kp": "u/y", "ki": "u/(y*s)", "kd": "u*s/y", "filter_bandwidth": "rad/s",
    "setpoint_weight": "-", "derivative": "-", "saturate": "-", "u_min": "u", "u_max": "u",
    "antiwindup": "-", "tracking_time": "s", "latency_samples": "samples",
    "discretisation": "-",
}


def controller_coefficients(loop: LoopPlant, gains: PIDGains, controller, dt: float,
                            placement: PolePlacement | None = None,
                            limits: tuple[float, float] | None = None, *,
                            latency: int | None = None, antiwindup: str | None = None,
                            discretisation: str | None = None) -> ControllerCoefficients:
    """The coefficients of the controller a run simulated on ``loop``.

    Parameters
    ----------
    loop : LoopPlant
        The loop plant the PID closes (its command, output, units and limit).
    gains : PIDGains
    controller : ControllerSettings
        The run's ``settings.controller`` (filter, saturation, derivative mode, setpoint
        weight; latency and anti-windup where the settings have them).
    dt : float
        The run's sample time [s].
    placement : PolePlacement, optional
        The caudal fin's inner loop of the velocity and roll loops.
    limits : (float, float), optional
        ``(u_min, u_max)``; the loop's own (``loop.u_min``/``loop.u_max``) by default.
    latency, antiwindup, discretisation : optional
        The run's resolved values (``RunSettings.latency``, ``.antiwindup``,
        ``.discretisation``: the paper's under ``--idealised``); the raw ``controller``
        fields by default.
    """
    if limits is None:
        limits = (getattr(loop, "u_min", -loop.limit), getattr(loop, "u_max", loop.limit))
    inner = None
    if placement is not None and placement.method != "none" and loop.name != "pitch":
        inner = InnerLoop(method=placement.method,
                          gain=tuple(map(tuple, np.asarray(placement.gain, float).tolist())),
                          reference_gain=tuple(map(tuple, np.asarray(placement.reference_gain,
                                                                     float).tolist())))
    return ControllerCoefficients(
        loop=loop.name, command=loop.command, output=loop.output,
        command_unit=loop.units[loop.command], output_unit=loop.units[loop.output],
        dt=float(dt), kp=gains.kp, ki=gains.ki, kd=gains.kd,
        filter_bandwidth=float(controller.filter_bandwidth),
        setpoint_weight=float(controller.setpoint_weight), derivative=controller.derivative,
        saturate=bool(controller.saturate), u_min=float(limits[0]), u_max=float(limits[1]),
        antiwindup=antiwindup or getattr(controller, "antiwindup", "clamp"),
        tracking_time=getattr(controller, "tracking_time", None),
        latency_samples=int(latency if latency is not None
                            else getattr(controller, "latency_samples", 0)), inner=inner,
        discretisation=discretisation or getattr(controller, "discretisation",
                                                 "step-invariant"))


def controller_state_space(c: ControllerCoefficients) -> ct.StateSpace:
    """The controller's linear part (no saturation) as a discrete python-control
    ``StateSpace`` with ``dt`` set: inputs ``r`` and ``y`` (the measurement), output ``u``
    (what reaches the actuator, ``latency_samples`` samples after it was computed).

    States: the integral term z [u], the derivative filter f [y], then the delay line
    ``d1 .. dn`` [u] (``dn`` is the command computed n samples earlier).
    """
    n = c.latency_samples
    a_pid, b_pid, c_pid, d_pid = c.pid.state_space(
        c.kp, c.ki, c.kd, setpoint_weight=c.setpoint_weight, derivative=c.derivative,
        integral_gain_inside=True)
    states = ["z", "f", *[f"d{i + 1}" for i in range(n)]]
    a = np.zeros((2 + n, 2 + n))
    b = np.zeros((2 + n, 2))
    a[:2, :2], b[:2] = a_pid, b_pid
    if n:
        a[2, :2], b[2] = c_pid[0], d_pid[0]  # d1+ = v
        for i in range(1, n):
            a[2 + i, 1 + i] = 1.0  # d(i+1)+ = d(i)
        out_c, out_d = np.zeros((1, 2 + n)), np.zeros((1, 2))
        out_c[0, -1] = 1.0
    else:
        out_c, out_d = c_pid, d_pid
    return ct.ss(a, b, out_c, out_d, c.dt, inputs=["r", "y"], outputs=["u"], states=states,
                 name=f"{c.loop}_controller")


def loop_plant_systems(loop: LoopPlant, dt: float) -> dict[str, ct.StateSpace]:
    """The loop plant as its PID closes it (inputs command and disturbance, output the
    loop's output, with the caudal inner loop where the loop has one): continuous
    (``LOOP_plant``) and as the simulator steps it (``LOOP_plant_discrete``: minimal
    realisation, exact zero-order hold at ``dt``, real Schur form; :mod:`auvtune.loop.discrete`)."""
    model = discretise(loop, dt)
    order = model.ad.shape[0]
    discrete = ct.ss(model.ad, np.column_stack([model.bu, model.bd]), model.c[None, :],
                     np.zeros((1, 2)), dt, inputs=[loop.command, loop.disturbance],
                     outputs=[loop.output], states=[f"x{i}" for i in range(order)],
                     name=f"{loop.name}_plant_discrete")
    continuous = ct.ss(loop.plant.A, loop.plant.B, loop.plant.C, loop.plant.D,
                       inputs=[loop.command, loop.disturbance], outputs=[loop.output],
                       states=list(loop.plant.state_labels), name=f"{loop.name}_plant")
    return {continuous.name: continuous, discrete.name: discrete}
