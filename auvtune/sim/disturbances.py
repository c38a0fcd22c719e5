"""Disturbances (paper Sec. 3.6): ocean-current steps and second-order wave noise.

The wave filter (Eq. 46) in Fossen's linear form (Fossen 2011, Ch. 8)::

    h(s) = K_w s / (s^2 + 2 lambda omega_0 s + omega_0^2),   K_w = 2 lambda omega_0 sigma

driven by white noise of unit one-sided spectral density in omega, so the output's
one-sided spectrum is ``|h(j omega)|^2`` and its peak ``sigma^2`` (Fossen's convention).

Forms (``WaveSpec.form``):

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
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal

from auvtune import limits
from auvtune.errors import ConfigError
from auvtune.sim.seastate import SPECTRA, FilterFit, fit_wave_filter

__all__ = ["WAVE_FORMS", "WaveSpec", "current_step", "wave_filter", "wave_realisation"]

WAVE_FORMS = ("sea-state", "paper", "eq46")
TABLE3_PEAK_PERIOD = 2 * math.pi / 0.7302  # s, Table 3's omega_0 read as the peak


@dataclass(frozen=True)
class WaveSpec:
    """Wave filter parameters.

    Attributes
    ----------
    omega0 : float
        Dominant wave frequency [rad/s] (``paper``/``eq46``; Table 3: 0.7302).
    intensity : float
        sigma of the filter (``paper``/``eq46``; Table 3's 1639.98).
    damping_ratio : float
        lambda [-] (``paper``/``eq46``; not in the paper, 0.1 as in Fossen's MSS examples).
    form : str
        One of :data:`WAVE_FORMS`.
    height, length : float
        Table 3 wave height [m] and length [m]; recorded, not used by the filter.
    hs, tp : float
        Significant wave height [m] and peak period [s] (``sea-state``; default Table 3's
        4.1 m and 2 pi / 0.7302 = 8.60 s).
    spectrum : str
        ``"pm"`` or ``"jonswap"`` (``sea-state``).
    gamma : float
        JONSWAP peak-enhancement factor [-] (3.3, the North Sea mean).
    depth : float
        Depth of the vehicle below the surface [m] (``sea-state`` loads; 5 m assumed).
    """

    omega0: float = 0.7302
    intensity: float = 1639.98
    damping_ratio: float = 0.1
    form: str = "sea-state"
    height: float = 4.1
    length: float = 77.0
    hs: float = 4.1
    tp: float = TABLE3_PEAK_PERIOD
    spectrum: str = "pm"
    gamma: float = 3.3
    depth: float = 5.0

    def __post_init__(self) -> None:
        for name in ("omega0", "intensity", "damping_ratio", "height", "length", "hs", "tp",
                     "gamma"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(f"wave {name.replace('_', '-')} must be > 0, got {value:g}")
        if not (math.isfinite(self.depth) and self.depth >= 0):
            raise ConfigError(f"--depth must be >= 0 m, got {self.depth:g}")
        for flag, value, most, unit, why in (
                ("--hs", self.hs, limits.MAX_SIGNIFICANT_HEIGHT, " m", "above any sea state"),
                ("--wave-height", self.height, limits.MAX_SIGNIFICANT_HEIGHT, " m",
                 "above any sea state"),
                ("--tp", self.tp, limits.MAX_PEAK_PERIOD, " s", "longer than any swell"),
                ("--gamma", self.gamma, limits.MAX_JONSWAP_GAMMA, "",
                 "DNV-RP-C205's range is 1 to 7"),
                ("--depth", self.depth, limits.MAX_DEPTH, " m", "the deepest ocean"),
                ("--wave-damping", self.damping_ratio, limits.MAX_WAVE_DAMPING, "",
                 "the wave filter is a resonance"),
                ("--wave-intensity", self.intensity, limits.MAX_WAVE_INTENSITY, "",
                 "larger overflow the wave record")):
            if value > most:
                raise ConfigError(f"{flag} must be at most {most:g}{unit} ({why}), got "
                                  f"{value:g}")
        if self.form not in WAVE_FORMS:
            raise ConfigError(f"wave form must be one of {', '.join(WAVE_FORMS)}, "
                              f"got {self.form!r}")
        if self.spectrum not in SPECTRA:
            raise ConfigError(f"--spectrum {self.spectrum!r}: expected one of "
                              f"{', '.join(SPECTRA)}")

    def filter_fit(self) -> FilterFit:
        """omega0 [rad/s], lambda, sigma of the filter this spec drives."""
        if self.form == "sea-state":
            return fit_wave_filter(self.hs, self.tp, self.spectrum, self.gamma)
        return FilterFit(self.omega0, self.damping_ratio, self.intensity)

    @property
    def gain(self) -> float:
        """K_w = 2 lambda omega_0 sigma."""
        omega0, damping, sigma = self.filter_fit()
        return 2 * damping * omega0 * sigma


def _polynomials(spec: WaveSpec) -> tuple[list[float], list[float]]:
    """Numerator and denominator of h(s), highest power first."""
    omega0, damping, _ = spec.filter_fit()
    num = [spec.gain] if spec.form == "eq46" else [spec.gain, 0.0]
    return num, [1.0, 2 * damping * omega0, omega0**2]


def wave_filter(spec: WaveSpec) -> ct.StateSpace:
    """The wave filter as a ``StateSpace`` (input white noise ``n``, output ``y_wave``)."""
    return ct.ss(ct.tf(*_polynomials(spec)), inputs=["n"], outputs=["y_wave"], name="wave")


def wave_realisation(spec: WaveSpec, time: np.ndarray, rng: np.random.Generator) -> np.ndarray:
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
