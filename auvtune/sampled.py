"""Stand-in for the sampled-loop analysis of issue 9 (the analysis half replaces this file).

Batch API only: the loop exactly as :func:`auvtune.simulate.simulate_batch` steps it
(ZOH plant, forward-rectangle integral, exactly discretised derivative filter).
"""

from __future__ import annotations

import math

import numpy as np

from auvtune.simulate import DiscreteLoop

__all__ = ["loop_frequency_response", "spectral_radius", "constraint_metrics"]


def _grid(model: DiscreteLoop, points: int = 600) -> np.ndarray:
    nyquist = math.pi / model.dt
    return np.geomspace(1e-4, nyquist, points)


def loop_frequency_response(model, gains, filter_bandwidth, omega) -> np.ndarray:
    """L(e^{j w dt}) = C(z) P(z) of every candidate, ``(P, W)`` complex."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    z = np.exp(1j * np.asarray(omega) * model.dt)
    n = model.ad.shape[0]
    eye = np.eye(n)
    plant = np.array([model.c @ np.linalg.solve(zk * eye - model.ad, model.bu) for zk in z])
    a = math.exp(-filter_bandwidth * model.dt)
    kp, ki, kdn = gains[:, :1], gains[:, 1:2], gains[:, 2:3] * filter_bandwidth
    controller = kp + ki * model.dt / (z - 1.0) + kdn * (z - 1.0) / (z - a)
    return controller * plant


def spectral_radius(model, gains, filter_bandwidth) -> np.ndarray:
    """Largest |eigenvalue| of each candidate's closed loop, ``(P,)``."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n = model.ad.shape[0]
    a = math.exp(-filter_bandwidth * model.dt)
    dt = model.dt
    mats = np.zeros((gains.shape[0], n + 2, n + 2))
    for p, (kp, ki, kd) in enumerate(gains):
        kdn = kd * filter_bandwidth
        # state [x, integral, filter]; e = -c x; u = (kp + kdn) e + ki I - kdn f
        mats[p, :n, :n] = model.ad - np.outer(model.bu, (kp + kdn) * model.c)
        mats[p, :n, n] = model.bu * ki
        mats[p, :n, n + 1] = -model.bu * kdn
        mats[p, n, :n] = -dt * model.c
        mats[p, n, n] = 1.0
        mats[p, n + 1, :n] = -(1 - a) * model.c
        mats[p, n + 1, n + 1] = a
    return np.abs(np.linalg.eigvals(mats)).max(axis=1)


def constraint_metrics(model, gains, filter_bandwidth, omega=None) -> dict[str, np.ndarray]:
    """Spectral radius, stability, Ms, Mt, GM [dB], PM [deg] of every candidate."""
    omega = _grid(model) if omega is None else omega
    loop = loop_frequency_response(model, gains, filter_bandwidth, omega)
    rho = spectral_radius(model, gains, filter_bandwidth)
    s = 1.0 / (1.0 + loop)
    mag = np.abs(loop)
    phase = np.unwrap(np.angle(loop), axis=1)
    gm = np.full(len(rho), np.inf)
    pm = np.full(len(rho), np.inf)
    for p in range(len(rho)):
        wrapped = np.mod(phase[p] + np.pi, 2 * np.pi) - np.pi
        cross = np.flatnonzero(np.diff(np.sign(wrapped)) != 0)
        cross = cross[np.abs(wrapped[cross]) < 1.0]
        if cross.size:
            gm[p] = float(np.min(-20 * np.log10(mag[p, cross])))
        gc = np.flatnonzero(np.diff(np.sign(mag[p] - 1.0)) != 0)
        if gc.size:
            pm[p] = float(np.min(np.degrees(np.pi + np.angle(loop[p, gc]))))
    return {"spectral_radius": rho, "stable": rho < 1.0, "ms": np.abs(s).max(axis=1),
            "mt": np.abs(loop * s).max(axis=1), "gain_margin_db": gm, "phase_margin_deg": pm}
