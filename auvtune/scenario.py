"""Scenarios of a tuning run: reference step, ocean-current steps, wave realisations."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvtune.disturbances import WaveSpec, current_step, wave_realisation
from auvtune.errors import ConfigError
from auvtune.loops import LoopPlant
from auvtune.simulate import ERROR_BOUND_FACTOR, Scenarios

__all__ = ["ScenarioSpec", "build_scenarios", "parse_current", "DEFAULT_ATTITUDE_STEP"]

DEFAULT_ATTITUDE_STEP = math.radians(5.0)


def parse_current(text: str, levels: int) -> tuple[float, ...]:
    """``"0.1-4"`` -> ``levels`` evenly spaced speeds [m/s]; ``"2"`` -> one level.

    Raises
    ------
    ConfigError
        On a malformed range, a reversed range, a negative speed or ``levels < 1``.
    """
    if levels < 1:
        raise ConfigError(f"--current-levels must be >= 1, got {levels}")
    expected = "expected a speed in m/s such as 2 or a range LOW-HIGH such as 0.1-4"
    parts = text.strip().split("-")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"--current {text!r}: {expected}") from None
    if len(values) not in (1, 2) or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"--current {text!r}: {expected}")
    if any(v < 0 for v in values):
        raise ConfigError(f"--current {text!r}: speeds must be >= 0 m/s")
    if len(values) == 1:
        return (values[0],)
    low, high = values
    if low >= high:
        raise ConfigError(f"--current {text!r}: LOW must be below HIGH, e.g. 0.1-4")
    return tuple(float(v) for v in np.linspace(low, high, levels))


@dataclass(frozen=True)
class ScenarioSpec:
    """What a run simulates.

    Attributes
    ----------
    horizon : float
        Simulated time [s].
    dt : float
        Sample time [s].
    reference : float or None
        Reference step at t = 0 in the loop output's unit (m/s or rad); ``None`` takes the
        loop default (cruise speed; 0 rad with waves, 5 deg without).
    currents : tuple of float
        Current speeds [m/s], one scenario each (velocity loop only).
    current_time : float
        Time of the current step [s] (paper: 150 s).
    wave : WaveSpec or None
        Waves (a moment on roll and pitch, a surge force on velocity).
    wave_realisations : int
        Independent wave records, one scenario each.
    sensor_noise : float
        Standard deviation of white noise added to the measured output, in the output's
        unit; one seeded record per scenario, the same for every candidate.
    """

    horizon: float = 300.0
    dt: float = 0.05
    reference: float | None = None
    currents: tuple[float, ...] = ()
    current_time: float = 150.0
    wave: WaveSpec | None = None
    wave_realisations: int = 1
    sensor_noise: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ConfigError(f"--horizon must be > 0 s, got {self.horizon:g}")
        if not (math.isfinite(self.dt) and 0 < self.dt <= self.horizon / 10):
            raise ConfigError(f"--dt must be > 0 s and at most horizon/10, got {self.dt:g}")
        if self.reference is not None and not math.isfinite(self.reference):
            raise ConfigError(f"--reference must be a finite number, got {self.reference!r}")
        if self.currents and not (0 <= self.current_time < self.horizon):
            raise ConfigError(
                f"--current-time must lie in [0, horizon), got {self.current_time:g} s"
            )
        if not (math.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise ConfigError(f"--sensor-noise must be >= 0, got {self.sensor_noise:g}")
        if self.wave_realisations < 1:
            raise ConfigError(f"--wave-realisations must be >= 1, got {self.wave_realisations}")

    def reference_for(self, loop: LoopPlant, cruise_speed: float) -> float:
        """The reference step of this loop [m/s or rad]."""
        if self.reference is not None:
            return self.reference
        if loop.name == "velocity":
            return cruise_speed
        return 0.0 if self.wave is not None else DEFAULT_ATTITUDE_STEP


def build_scenarios(
    loop: LoopPlant, spec: ScenarioSpec, cruise_speed: float, rng: np.random.Generator
) -> Scenarios:
    """The run's scenarios: one per current level, per wave record, or per pair of both.

    Raises
    ------
    ConfigError
        For a current on roll/pitch (the current makes no rotation, paper Sec. 7.2), or a
        roll/pitch run with neither waves nor a reference step.
    """
    steps = int(round(spec.horizon / spec.dt))
    time = np.arange(steps) * spec.dt
    reference = spec.reference_for(loop, cruise_speed)
    if spec.currents and loop.name != "velocity":
        raise ConfigError("--current applies to the velocity loop: a current makes no rotation")
    if spec.wave is not None and loop.name == "velocity" and loop.wave_gain == 0.0:
        raise ConfigError("--wave on the velocity loop needs hull.X_u < 0 and "
                          "hull.wave_surge_gain > 0 in the vehicle file")
    if loop.name != "velocity" and spec.wave is None and reference == 0.0:
        raise ConfigError("nothing to tune: give --wave or a non-zero --reference")
    currents = [(f"current {speed:.3g} m/s at {spec.current_time:g} s",
                 current_step(time, speed, spec.current_time)) for speed in spec.currents]
    waves = [(f"waves #{index + 1}", loop.wave_gain * wave_realisation(spec.wave, time, rng))
             for index in range(spec.wave_realisations)] if spec.wave is not None else []
    if currents and waves:  # every current level meets every wave record
        pairs = [(f"{c_name}, {w_name}", c + w) for c_name, c in currents for w_name, w in waves]
    else:
        pairs = currents or waves or [("step", np.zeros(steps))]
    names = [name for name, _ in pairs]
    disturbances = [signal for _, signal in pairs]
    n = len(names)
    # drawn after the waves, so that adding noise leaves the wave records unchanged
    noise = (spec.sensor_noise * rng.standard_normal((n, steps))
             if spec.sensor_noise > 0 else None)
    return Scenarios(
        time=time,
        reference=np.full((n, steps), reference),
        disturbance=np.vstack(disturbances),
        names=names,
        error_bound=ERROR_BOUND_FACTOR * max(1.0, abs(reference)),
        noise=noise,
        step_index=int(np.searchsorted(time, spec.current_time)) if spec.currents else -1,
    )
