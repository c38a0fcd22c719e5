"""Frequency response and closed-loop matrix of the sampled loop, the pieces that
:mod:`auvtune.loop.sampled` (one gain set) and :mod:`auvtune.loop.screening` (a whole
population) are built from.

The loop (:class:`SampledLoop`) is the zero-order-hold plant of
:func:`auvtune.loop.discrete.discretise` closed by the sampled PID of
:class:`auvtune.loop.sampled_pid.SampledPID` (no saturation, its ``C(z)``), with
``y_k = c x_k``; the loop gain is ``L(z) = C(z) P(z)`` with ``P(z) = c (zI - A_d)^{-1} b_u``. Every
figure is computed on the unit circle ``z = exp(j w dt)`` for ``0 <= w <= pi/dt`` (the
Nyquist frequency). The continuous PID on the continuous plant is another loop: at
dt = 0.05 s its margins can be several times too optimistic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.sampled_pid import SampledPID, as_sampled_pid

__all__ = ["POINTS_PER_DECADE", "DECADES", "SampledLoop", "as_gains", "closed_loop_matrices",
           "complex_schur", "controller_response", "frequency_grid", "loop_frequency_response",
           "noise_gain", "peak_values", "phase_margin_deg", "plant_response", "spectral_radius"]

# Log-spaced grid: points per decade and decades below the Nyquist frequency. At 200 points
# per decade a peak of |S| with the sharpness of Ms ~ 4 is sampled within 1e-3 of its top;
# the highest sample is then refined, so that only a second, sharper peak can be missed.
POINTS_PER_DECADE = 200
DECADES = 6
_DOUBLINGS = 64  # Smith's doubling steps of noise_gain, at most


def frequency_grid(dt: float, points_per_decade: int = POINTS_PER_DECADE,
                   decades: int = DECADES) -> np.ndarray:
    """Log-spaced frequencies [rad/s] from ``10**-decades`` times the Nyquist frequency up to
    and including the Nyquist frequency ``pi / dt``."""
    nyquist = math.pi / dt
    return np.geomspace(nyquist * 10.0**-decades, nyquist, decades * points_per_decade + 1)


def complex_schur(model: DiscreteLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper-triangular complex form ``(T, b, c)`` of the plant for back substitution."""
    t, z = scipy.linalg.rsf2csf(model.ad, np.eye(model.ad.shape[0]))
    return t, z.conj().T @ model.bu, model.c @ z


def plant_response(model: DiscreteLoop, omega: np.ndarray, schur=None) -> np.ndarray:
    """``P(exp(j w dt))`` for an array of frequencies of any shape.

    Back substitution on the triangular ``(zI - T) x = b``, vectorised over frequencies:
    ``n**2 / 2`` array operations, stable because T is unitarily similar to ``A_d``.
    """
    t, b, c = complex_schur(model) if schur is None else schur
    z = np.exp(1j * np.asarray(omega, dtype=float) * model.dt)
    n = t.shape[0]
    x = [None] * n
    response = np.zeros(z.shape, dtype=complex)
    for i in range(n - 1, -1, -1):
        acc = np.full(z.shape, b[i], dtype=complex)
        for j in range(i + 1, n):
            acc += t[i, j] * x[j]
        x[i] = acc / (z - t[i, i])
        response += c[i] * x[i]
    return response


def controller_response(gains: np.ndarray, filter_bandwidth, dt: float,
                        omega: np.ndarray) -> np.ndarray:
    """``C(exp(j w dt))``; ``gains`` (P, 3) against ``omega`` (W,) or (P, K);
    ``filter_bandwidth`` N [rad/s] or a :class:`~auvtune.loop.sampled_pid.SampledPID`."""
    return as_sampled_pid(filter_bandwidth, dt).response(gains, omega)


def as_gains(gains) -> np.ndarray:
    """Gains as a ``(P, 3)`` float array of rows ``[kp, ki, kd]``."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    if gains.ndim != 2 or gains.shape[1] != 3:
        raise ValueError(f"gains must have shape (P, 3) with rows [kp, ki, kd], got {gains.shape}")
    return gains


@dataclass(frozen=True)
class SampledLoop:
    """The zero-order-hold plant closed by the sampled PID (module docstring): its loop
    gain, closed-loop matrices, noise gain and stability test, for any number of gain sets.

    Attributes
    ----------
    model : DiscreteLoop
    pid : SampledPID
        The controller's discretisation (of the plant's ``dt``).
    """

    model: DiscreteLoop
    pid: SampledPID

    @classmethod
    def of(cls, model: DiscreteLoop, controller) -> SampledLoop:
        """The loop of ``model`` with ``controller``: a SampledPID or a filter bandwidth N
        [rad/s] (step-invariant)."""
        return cls(model, as_sampled_pid(controller, model.dt))

    def loop_response(self, gains: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Loop gain ``L(exp(j w dt)) = C P`` ``(P, W)`` of every candidate on one grid
        ``omega`` (W,) [rad/s] (at most the Nyquist frequency ``pi / dt`` to be meaningful);
        the plant's response is computed once for the grid."""
        gains = as_gains(gains)
        omega = np.asarray(omega, dtype=float)
        plant = plant_response(self.model, omega)
        return self.pid.response(gains, omega) * plant[None, :]

    def basis(self, omega: np.ndarray, plant: np.ndarray) -> np.ndarray:
        """Real and imaginary parts ``(6, W)`` of ``P``, ``B_i = dt P/(z - 1)`` and
        ``B_d = g (z - 1) P/(z - a)`` on ``omega``, given ``plant = P`` there:
        ``L = kp P + ki B_i + kd B_d``."""
        z = np.exp(1j * omega * self.model.dt)
        integral = self.model.dt * plant / (z - 1.0)
        derivative = self.pid.derivative_factor(z) * plant
        return np.stack([part for response in (plant, integral, derivative)
                         for part in (response.real, response.imag)])

    def closed_loop_matrices(self, gains: np.ndarray) -> np.ndarray:
        """State matrices ``(P, n + 2, n + 2)`` of the linear sampled closed loop.

        State ``[x, I, f]`` (plant, integral of the error, derivative filter); with
        ``e = -c x`` (zero reference) and ``u = (K_p + K_d g) e + K_i I - K_d g f``. With
        ``K_i = 0`` the integrator no longer reaches ``u``: its eigenvalue 1 belongs to an
        unobservable state and is replaced by 0 so that it does not count against stability.
        """
        gains = as_gains(gains)
        model = self.model
        n = model.ad.shape[0]
        a = self.pid.decay
        kp, ki, kd = gains.T
        kdn = self.pid.kdn(kd)
        b, c = model.bu, model.c
        m = np.zeros((gains.shape[0], n + 2, n + 2))
        m[:, :n, :n] = model.ad[None] - (kp + kdn)[:, None, None] * np.outer(b, c)[None]
        m[:, :n, n] = ki[:, None] * b
        m[:, :n, n + 1] = -kdn[:, None] * b
        m[:, n, :n] = -model.dt * c
        m[:, n, n] = np.where(ki != 0.0, 1.0, 0.0)
        m[:, n + 1, :n] = -(1.0 - a) * c
        m[:, n + 1, n + 1] = a
        return m

    def spectral_radius(self, gains: np.ndarray) -> np.ndarray:
        """Largest |eigenvalue| ``(P,)`` of each candidate's closed-loop matrix; < 1 is
        stable."""
        return np.abs(np.linalg.eigvals(self.closed_loop_matrices(gains))).max(-1)

    def noise_gain(self, gains: np.ndarray) -> np.ndarray:
        """RMS of the command per unit std of white sensor noise ``(P,)`` [actuator unit per
        m/s or rad]: the H2 norm of the sampled map from noise to command, ``-C S``.

        With the noise n added to the measurement, ``e = -c x - n`` in the closed loop of
        :meth:`closed_loop_matrices` (state ``[x, I, f]``, matrix M), so
        ``s+ = M s + b_n n`` and ``u = c_u s + d_u n`` with ``b_n = -[(K_p + K_d g) b_u,
        dt, 1 - a]``, ``c_u = [-(K_p + K_d g) c, K_i, -K_d g]``, ``d_u = -(K_p + K_d g)``;
        the stationary variance is ``d_u^2 + c_u X c_u^T`` with ``X = M X M^T + b_n b_n^T``
        (discrete Lyapunov equation), solved for the whole population at once by Smith's
        doubling, ``X <- X + A X A^T, A <- A^2`` from ``X = b_n b_n^T, A = M`` (each step
        doubles the number of terms of ``sum M^k b_n b_n^T M^kT``; a sum of positive terms,
        so no cancellation). The same for the derivative on the error or on the measurement
        and any setpoint weight (the noise enters as the measurement does). ``inf`` where
        the loop is not stable (spectral radius >= 1).
        """
        gains = as_gains(gains)
        model = self.model
        out = np.full(gains.shape[0], np.inf)
        matrices = self.closed_loop_matrices(gains)
        stable = np.abs(np.linalg.eigvals(matrices)).max(axis=-1) < 1.0
        if not stable.any():
            return out
        a = matrices[stable]
        kp, ki, kd = gains[stable].T
        kdn = self.pid.kdn(kd)
        direct = kp + kdn
        count = a.shape[0]
        b_n = -np.column_stack([direct[:, None] * model.bu[None, :], np.full(count, model.dt),
                                np.full(count, 1.0 - self.pid.decay)])
        c_u = np.column_stack([-direct[:, None] * model.c[None, :], ki, -kdn])
        x = b_n[:, :, None] * b_n[:, None, :]
        for _ in range(_DOUBLINGS):  # 2**64 terms: any stable loop has converged by then
            x = x + a @ x @ np.swapaxes(a, 1, 2)
            a = a @ a
            if not np.abs(a).max() > 1e-30:  # the remaining terms are below rounding
                break
        variance = direct**2 + np.einsum("pi,pij,pj->p", c_u, x, c_u)
        out[stable] = np.sqrt(np.maximum(variance, 0.0))
        return out

    def stability_test(self):
        """The polynomial stability test of the loop
        (:func:`auvtune.loop.stability.stability_test`)."""
        from auvtune.loop.stability import stability_test  # it builds on this module

        return stability_test(self.model, self.pid)


def loop_frequency_response(model: DiscreteLoop, gains: np.ndarray, filter_bandwidth,
                            omega: np.ndarray) -> np.ndarray:
    """:meth:`SampledLoop.loop_response` (``filter_bandwidth``: N [rad/s] or a SampledPID)."""
    return SampledLoop.of(model, filter_bandwidth).loop_response(gains, omega)


def closed_loop_matrices(model: DiscreteLoop, gains: np.ndarray, filter_bandwidth) -> np.ndarray:
    """:meth:`SampledLoop.closed_loop_matrices`."""
    return SampledLoop.of(model, filter_bandwidth).closed_loop_matrices(gains)


def spectral_radius(model: DiscreteLoop, gains: np.ndarray, filter_bandwidth) -> np.ndarray:
    """:meth:`SampledLoop.spectral_radius`: largest |eigenvalue| ``(P,)``; < 1 is stable."""
    return SampledLoop.of(model, filter_bandwidth).spectral_radius(gains)


def noise_gain(model: DiscreteLoop, gains: np.ndarray, filter_bandwidth) -> np.ndarray:
    """:meth:`SampledLoop.noise_gain`: RMS command per unit std of white sensor noise."""
    return SampledLoop.of(model, filter_bandwidth).noise_gain(gains)


def peak_values(loop: np.ndarray, kind: str) -> np.ndarray:
    """|S| (``kind="ms"``) or |T| (``"mt"``) of loop gains ``L``; |T| = 1 where L is infinite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        sensitivity = np.abs(1.0 / (1.0 + loop))
        if kind == "ms":
            return sensitivity
        return np.where(np.isfinite(loop), np.abs(loop) * sensitivity, 1.0)


def phase_margin_deg(loop: np.ndarray) -> np.ndarray:
    """``angle(L) mod 360 - 180`` [deg]: the phase margin at a gain crossover."""
    return np.remainder(np.angle(loop, deg=True), 360.0) - 180.0
