"""A baseline PID computed from the model: IMC/SIMC tuning on a low-order fit.

Self-regulating plants (every pole in the open left half-plane): the loop plant's step
response gives the gain K, and Smith's two-point method the time constant and dead time
from the times t28 and t63 at which it reaches 28.3 % and 63.2 % of its final value:
``tau = 1.5 (t63 - t28)``, ``theta = t63 - tau``. The IMC-PID rules of Rivera, Morari &
Skogestad (1986) for that model with closed-loop time constant
``lambda = max(tau / 2, theta)`` give (parallel form)::

    Kp = (tau + theta/2) / (K (lambda + theta/2))
    Ki = Kp / (tau + theta/2)
    Kd = Kp tau theta / (2 tau + theta)

Integrating plants (one pole at the origin, the others stable; for example the roll loop
of a hull without restoring moment): the step response ends as a ramp of slope k', and its
derivative is the step response of ``k' e^(-theta s) / (tau_2 s + 1)``, fitted by the same
two-point method. Skogestad's SIMC rules for ``k' e^(-theta s) / (s (tau_2 s + 1))``
(Skogestad 2003, J. Process Control 13:291-309) with ``tau_c = max(theta, tau_2 / 2)``::

    Kc = 1 / (k' (tau_c + theta)),  tau_I = 4 (tau_c + theta),  tau_D = tau_2   (series)
    Kp = Kc (1 + tau_D / tau_I),  Ki = Kc / tau_I,  Kd = Kc tau_D             (parallel)

Plants with more than one integrator or an unstable pole are refused.
"""

from __future__ import annotations

from typing import NamedTuple

import control as ct
import numpy as np
import scipy.linalg

from auvtune.errors import ModelError
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant
from auvtune.model.linalg import minimal_realisation

__all__ = ["FirstOrderFit", "fit_first_order", "imc_baseline", "integrator_count",
           "step_output"]

# a pole this close to the origin, relative to the fastest, is an integrator
_INTEGRATOR_RTOL = 1e-8


class FirstOrderFit(NamedTuple):
    """First-order-plus-dead-time model of a loop plant (or of its rate, if integrating)."""

    gain: float  # K [output unit per actuator unit], or k' [same per second] if integrating
    tau: float  # time constant [s]
    theta: float  # dead time [s]


def _channel(loop: LoopPlant) -> ct.StateSpace:
    """The command-to-output channel in a minimal realisation."""
    a, b, c = minimal_realisation(loop.plant.A, loop.plant.B[:, :1], loop.plant.C)
    return ct.ss(a, b, c, np.zeros((1, 1)))


def integrator_count(loop: LoopPlant) -> int:
    """Number of poles at the origin of the command-to-output channel (minimal realisation).

    Raises
    ------
    ModelError
        If the channel has a pole in the open right half-plane.
    """
    poles = np.linalg.eigvals(_channel(loop).A)
    scale = max(np.abs(poles).max(initial=0.0), 1.0)
    at_origin = np.abs(poles) <= _INTEGRATOR_RTOL * scale
    if np.any(poles.real[~at_origin] > 0):
        worst = float(poles.real.max())
        raise ModelError(f"{loop.name} plant is unstable (pole at {worst:.3g} 1/s): no "
                         "model-based baseline; stabilise it first (inner loop)")
    return int(at_origin.sum())


def _two_point(time: np.ndarray, y: np.ndarray, what: str) -> FirstOrderFit:
    gain = float(y[-1])
    if not np.isfinite(gain) or abs(gain) < 1e-12:
        raise ModelError(f"{what} has no usable steady-state gain for the baseline")
    normalised = y / gain
    t28 = float(time[np.argmax(normalised >= 0.283)])
    t63 = float(time[np.argmax(normalised >= 0.632)])
    tau = max(1.5 * (t63 - t28), time[1])
    theta = max(t63 - tau, 0.0)
    return FirstOrderFit(gain, tau, theta)


def _time_grid(a: np.ndarray) -> np.ndarray:
    eig = np.abs(np.linalg.eigvals(a).real)
    eig = eig[eig > _INTEGRATOR_RTOL * max(eig.max(initial=0.0), 1.0)]
    slowest = eig.min(initial=1.0)
    return np.linspace(0.0, 12.0 / max(slowest, 1e-3), 20001)


def step_output(system: ct.StateSpace, time: np.ndarray) -> np.ndarray:
    """Unit step response of a single-input, single-output ``system`` at the samples of
    the uniform grid ``time`` [s] (from rest).

    The numbers of ``control.step_response(system, time)``, bit for bit: the same exact
    discretisation (one matrix exponential of python-control's augmented matrix, its
    first-order hold of the input) and the same additions in the same order, with the
    step's constant input terms formed once instead of by two matrix products at every
    sample, which halves the cost of the 20 001-sample responses the fit uses.
    """
    a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
    n, steps = a.shape[0], time.size
    dt = (time[-1] - time[0]) / (steps - 1)
    augmented = np.block([[a * dt, b * dt, np.zeros((n, 1))],
                          [np.zeros((1, n + 1)), np.identity(1)],
                          [np.zeros((1, n + 2))]])
    exp_m = scipy.linalg.expm(augmented)
    ad, bd1 = exp_m[:n, :n], exp_m[:n, n + 1:]
    bd0 = exp_m[:n, n:n + 1] - bd1
    unit = np.ones(1)
    u0, u1 = bd0 @ unit, bd1 @ unit
    x = np.zeros((steps, n))  # x[k] is the state at time[k]
    rows = list(x)  # views made once: indexing x three times a sample cost as much as the sums
    for previous, row in zip(rows[:-1], rows[1:], strict=True):
        np.matmul(ad, previous, out=row)
        row += u0
        row += u1
    # the output as python-control forms it: from states stored one per row
    return (c @ np.ascontiguousarray(x.T) + d @ np.ones((1, steps))).ravel()


def fit_first_order(loop: LoopPlant) -> FirstOrderFit:
    """Fit K, tau, theta to the command-to-output step response of the loop plant."""
    channel = loop.plant[0, 0]
    time = _time_grid(channel.A)
    return _two_point(time, step_output(channel, time), f"{loop.name} plant")


def fit_integrating(loop: LoopPlant) -> FirstOrderFit:
    """Fit k', tau_2, theta to the output rate's step response of an integrating plant.

    ``dy/dt = C A x + C B u`` (no feed-through), so the rate is the system ``(A, B, CA, CB)``.
    """
    channel = _channel(loop)
    rate = ct.ss(channel.A, channel.B, channel.C @ channel.A, channel.C @ channel.B)
    time = _time_grid(channel.A)
    return _two_point(time, step_output(rate, time), f"{loop.name} plant's rate")


def imc_baseline(loop: LoopPlant) -> PIDGains:
    """Model-based PID gains: IMC on a FOPDT fit, or SIMC if the plant integrates.

    Raises
    ------
    ModelError
        If the plant is unstable or has more than one integrator (no rule applies).
    """
    integrators = integrator_count(loop)
    if integrators > 1:
        raise ModelError(f"{loop.name} plant has {integrators} integrators: no model-based "
                         "baseline (IMC and SIMC need at most one)")
    if integrators == 1:
        slope, tau_2, theta = fit_integrating(loop)
        tau_c = max(theta, tau_2 / 2)
        kc = 1.0 / (slope * (tau_c + theta))
        tau_i = 4 * (tau_c + theta)
        return PIDGains(kp=kc * (1 + tau_2 / tau_i), ki=kc / tau_i, kd=kc * tau_2)
    gain, tau, theta = fit_first_order(loop)
    lam = max(tau / 2, theta)
    kp = (tau + theta / 2) / (gain * (lam + theta / 2))
    return PIDGains(kp=kp, ki=kp / (tau + theta / 2), kd=kp * tau * theta / (2 * tau + theta))
