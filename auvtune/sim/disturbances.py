"""Disturbances (paper Sec. 3.6): ocean-current steps and second-order wave noise.

The wave filter (Eq. 46) in Fossen's linear form (Fossen 2011, Ch. 8)::

    h(s) = K_w s / (s^2 + 2 lambda omega_0 s + omega_0^2),   K_w = 2 lambda omega_0 sigma

driven by white noise of unit one-sided spectral density in omega, so the output's
one-sided spectrum is ``|h(j omega)|^2`` and its peak ``sigma^2`` (Fossen's convention).

Forms (``--wave-form``, the scenario's ``wave_form``; the options and their defaults are
those of :class:`auvtune.settings.ScenarioSettings`):

- ``"sea-state"`` (default): omega_0, lambda, sigma fitted to a Pierson-Moskowitz or
  JONSWAP spectrum of significant height ``hs`` and peak period ``tp``
  (:mod:`auvtune.sim.seastate`); the output is the surface elevation [m], and the loads follow
  from the vehicle's inertia with depth attenuation
  (:meth:`auvtune.loop.plants.LoopPlant.sea_wave_gain`).
- ``"paper"``: Table 3's numbers as the paper prints them, omega_0 = 0.7302 rad/s and
  sigma = 1639.98, with lambda = 0.1 (assumed); 1639.98 is Table 3's wave *intensity*
  [W/m^2], not a filter gain, and the loads are the vehicle file's ``wave_*_gain`` per unit
  of this output (assumed). Kept to compare with the paper's set-up.
- ``"eq46"``: as ``"paper"`` with Eq. 46's printed numerator ``K_w`` (no ``s``).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import scipy.signal

from auvtune.settings import ScenarioSettings
from auvtune.sim.seastate import FilterFit, fit_wave_filter

__all__ = ["current_step", "filter_fit", "wave_filter", "wave_gain", "wave_realisation"]

def filter_fit(spec: ScenarioSettings) -> FilterFit:
    """omega0 [rad/s], lambda, sigma of the filter the scenario's wave options drive:
    fitted to the sea state (``sea-state``), or Table 3's as given (``paper``, ``eq46``)."""
    if spec.wave_form == "sea-state":
        return fit_wave_filter(spec.hs, spec.tp, spec.spectrum, spec.gamma)
    return FilterFit(spec.omega0, spec.wave_damping, spec.wave_intensity)


def wave_gain(spec: ScenarioSettings) -> float:
    """K_w = 2 lambda omega_0 sigma of the scenario's wave filter."""
    omega0, damping, sigma = filter_fit(spec)
    return 2 * damping * omega0 * sigma


def _polynomials(spec: ScenarioSettings) -> tuple[list[float], list[float]]:
    """Numerator and denominator of h(s), highest power first."""
    omega0, damping, _ = filter_fit(spec)
    gain = wave_gain(spec)
    num = [gain] if spec.wave_form == "eq46" else [gain, 0.0]
    return num, [1.0, 2 * damping * omega0, omega0**2]


def wave_filter(spec: ScenarioSettings) -> ct.StateSpace:
    """The wave filter as a ``StateSpace`` (input white noise ``n``, output ``y_wave``)."""
    return ct.ss(ct.tf(*_polynomials(spec)), inputs=["n"], outputs=["y_wave"], name="wave")


def wave_realisation(spec: ScenarioSettings, time: np.ndarray,
                     rng: np.random.Generator) -> np.ndarray:
    """One realisation of the filter output on a uniform time grid.

    White noise of unit one-sided spectral density in omega has the autocorrelation
    ``pi delta(tau)``; held over each step it is ``N(0, 1) sqrt(pi / dt)``. The filter is
    discretised exactly (zero-order hold), so the output's one-sided spectrum equals
    ``|h(j omega)|^2`` well below the Nyquist frequency.
    """
    dt = float(time[1] - time[0])
    num, den, _ = scipy.signal.cont2discrete(_polynomials(spec), dt, "zoh")
    noise = rng.standard_normal(time.size) * math.sqrt(math.pi / dt)
    return scipy.signal.lfilter(np.ravel(num), den, noise)  # a second-order recursion, in C


def current_step(time: np.ndarray, speed: float, step_time: float) -> np.ndarray:
    """Current speed along body x [m/s]: zero, then ``speed`` from ``step_time`` [s] on."""
    return np.where(time >= step_time, speed, 0.0)
