"""Disturbances (paper Sec. 3.6): ocean-current steps and second-order wave noise.

The wave filter (Eq. 46) in Fossen's linear form (model-notes erratum 8)::

    h(s) = K_w s / (s^2 + 2 lambda omega_0 s + omega_0^2),   K_w = 2 lambda omega_0 sigma

driven by white noise of unit two-sided spectral density, so the output spectrum is
``|h(j omega)|^2``. ``form="paper"`` uses the printed numerator ``K_w`` without ``s``.
Defaults are Table 3 (omega_0 = 0.7302 rad/s, sigma = 1639.98) and lambda = 0.1
(assumed; parameters.md Sec. 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal

from auvtune.errors import ConfigError

__all__ = ["WaveSpec", "current_step", "wave_filter", "wave_realisation"]


@dataclass(frozen=True)
class WaveSpec:
    """Second-order wave filter parameters.

    Attributes
    ----------
    omega0 : float
        Dominant wave frequency [rad/s] (Table 3: 0.7302).
    intensity : float
        Wave intensity sigma (Table 3: 1639.98).
    damping_ratio : float
        lambda [-] (not in the paper; 0.1 as in Fossen's MSS examples).
    form : str
        ``"fossen"`` (K_w s numerator, default) or ``"paper"`` (Eq. 46 as printed).
    height, length : float
        Table 3 wave height [m] and length [m]; recorded, not used by the filter.
    """

    omega0: float = 0.7302
    intensity: float = 1639.98
    damping_ratio: float = 0.1
    form: str = "fossen"
    height: float = 4.1
    length: float = 77.0

    def __post_init__(self) -> None:
        for name in ("omega0", "intensity", "damping_ratio", "height", "length"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(f"wave {name.replace('_', '-')} must be > 0, got {value:g}")
        if self.form not in ("fossen", "paper"):
            raise ConfigError(f"wave form must be 'fossen' or 'paper', got {self.form!r}")

    @property
    def gain(self) -> float:
        """K_w = 2 lambda omega_0 sigma."""
        return 2 * self.damping_ratio * self.omega0 * self.intensity


def wave_filter(spec: WaveSpec) -> ct.StateSpace:
    """The wave filter as a ``StateSpace`` (input white noise ``n``, output ``y_wave``)."""
    num = [spec.gain, 0.0] if spec.form == "fossen" else [spec.gain]
    den = [1.0, 2 * spec.damping_ratio * spec.omega0, spec.omega0**2]
    return ct.ss(ct.tf(num, den), inputs=["n"], outputs=["y_wave"], name="wave")


def wave_realisation(spec: WaveSpec, time: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One realisation of the filter output on a uniform time grid.

    White noise of unit spectral density is held over each step as ``N(0, 1) / sqrt(dt)``
    and the filter is discretised exactly (zero-order hold), so the output spectrum equals
    ``|h(j omega)|^2`` well below the Nyquist frequency.
    """
    dt = float(time[1] - time[0])
    system = wave_filter(spec)
    discrete = scipy.signal.cont2discrete((system.A, system.B, system.C, system.D), dt, "zoh")
    noise = rng.standard_normal(time.size) / math.sqrt(dt)
    return scipy.signal.dlsim(discrete, noise)[1][:, 0]


def current_step(time: np.ndarray, speed: float, step_time: float) -> np.ndarray:
    """Current speed along body x [m/s]: zero, then ``speed`` from ``step_time`` [s] on."""
    return np.where(time >= step_time, speed, 0.0)
