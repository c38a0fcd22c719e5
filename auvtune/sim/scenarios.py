"""Scenarios of a tuning run: reference step, ocean-current steps, wave realisations."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from auvtune.errors import ConfigError
from auvtune.limits import (
    BYTES_PER_RESPONSE_ROW,
    MAX_ANGLE_REFERENCE,
    MAX_CURRENT_LEVELS,
    MAX_CURRENT_SPEED,
    MAX_SPEED_REFERENCE,
    MAX_STEPS,
    MAX_WAVE_REALISATIONS,
    check_count,
    human_bytes,
)
from auvtune.loop.plants import LoopPlant
from auvtune.sim.disturbances import WaveSpec, current_step, wave_realisation
from auvtune.sim.simulate import ERROR_BOUND_FACTOR, Scenarios

__all__ = ["ScenarioSpec", "build_scenarios", "parse_current", "wave_disturbance_gain",
           "DEFAULT_ATTITUDE_STEP"]

DEFAULT_ATTITUDE_STEP = math.radians(5.0)

# a speed is a plain or scientific decimal without sign; a range is two joined by "-"
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_CURRENT = re.compile(rf"({_NUMBER})(?:-({_NUMBER}))?")


def parse_current(text: str, levels: int) -> tuple[float, ...]:
    """``"0.1-4"`` -> ``levels`` evenly spaced speeds [m/s]; ``"2"`` -> one level.

    Raises
    ------
    ConfigError
        On a malformed range, a reversed range, a negative speed or ``levels < 1``.
    """
    check_count("--current-levels", levels, MAX_CURRENT_LEVELS)
    expected = "expected a speed in m/s such as 2 or a range LOW-HIGH such as 0.1-4"
    match = _CURRENT.fullmatch(text.strip())
    if match is None:
        if text.strip().startswith("-") or "--" in text:
            raise ConfigError(f"--current {text!r}: speeds must be >= 0 m/s (a range is LOW-HIGH)")
        raise ConfigError(f"--current {text!r}: {expected}")
    values = [float(v) for v in match.groups() if v is not None]
    if any(v > MAX_CURRENT_SPEED for v in values):
        raise ConfigError(f"--current {text!r}: speeds must be at most {MAX_CURRENT_SPEED:g} m/s "
                          "(the strongest tidal currents reach about 11 m/s)")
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
        steps = self.horizon / self.dt
        if steps > MAX_STEPS:  # before any signal is allocated
            need = human_bytes(4 * steps * BYTES_PER_RESPONSE_ROW)
            count = f"{steps:,.0f}" if steps < 1e15 else f"{steps:.3g}"
            raise ConfigError(
                f"--horizon {self.horizon:g} s at --dt {self.dt:g} s is {count} steps, above "
                f"the limit of {MAX_STEPS:,} (the recorded responses alone would need about "
                f"{need} of memory): shorten --horizon or raise --dt")
        if self.reference is not None and not math.isfinite(self.reference):
            raise ConfigError(f"--reference must be a finite number, got {self.reference!r}")
        if not (math.isfinite(self.current_time) and self.current_time >= 0):
            raise ConfigError(f"--current-time must be >= 0 s, got {self.current_time:g}")
        if self.currents and not (0 <= self.current_time < self.horizon):
            raise ConfigError(
                f"--current-time must lie in [0, horizon), got {self.current_time:g} s"
            )
        if not (math.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise ConfigError(f"--sensor-noise must be >= 0, got {self.sensor_noise:g}")
        if self.sensor_noise > MAX_SPEED_REFERENCE:  # the largest reference in m/s or rad
            raise ConfigError(f"--sensor-noise must be at most {MAX_SPEED_REFERENCE:g} (m/s or "
                              f"rad), got {self.sensor_noise:g}")
        check_count("--wave-realisations", self.wave_realisations, MAX_WAVE_REALISATIONS)
        if self.wave is not None and self.wave.omega0 >= math.pi / self.dt:
            raise ConfigError(f"--omega0 {self.wave.omega0:g} rad/s: must be below the Nyquist "
                              f"frequency pi/dt = {math.pi / self.dt:.4g} rad/s")
        if (self.wave is not None and self.wave.form == "sea-state"
                and 2 * math.pi / self.wave.tp >= math.pi / self.dt):
            raise ConfigError(f"--tp {self.wave.tp:g} s: the peak frequency 2 pi/tp must be "
                              f"below the Nyquist frequency pi/dt, so tp above 2 dt = "
                              f"{2 * self.dt:g} s")

    @property
    def steps(self) -> int:
        """Time steps of the horizon."""
        return int(round(self.horizon / self.dt))

    @property
    def scenario_count(self) -> int:
        """Scenarios simulated: current levels times wave records (or either, or one step)."""
        waves = self.wave_realisations if self.wave is not None else 0
        return max(len(self.currents), 1) * max(waves, 1)

    def check_loop(self, loop: str) -> None:
        """Refuse scenarios that make no sense for ``loop`` (before anything runs).

        Raises
        ------
        ConfigError
            For a current on roll/pitch (the current makes no rotation, paper Sec. 7.2), a
            roll/pitch run with neither waves nor a reference step, or a reference beyond
            the physical range (|u| <= 100 m/s, |angle| <= 90 deg).
        """
        if self.currents and loop != "velocity":
            raise ConfigError("--current applies to the velocity loop: a current makes no rotation")
        if loop != "velocity" and self.wave is None and self.reference == 0.0:
            raise ConfigError("nothing to tune: give --wave or a non-zero --reference")
        if self.reference is None:
            return
        if loop == "velocity" and abs(self.reference) > MAX_SPEED_REFERENCE:
            raise ConfigError(f"--reference {self.reference:g} m/s: must be within "
                              f"+-{MAX_SPEED_REFERENCE:g} m/s (beyond any underwater vehicle)")
        if loop != "velocity" and abs(self.reference) > MAX_ANGLE_REFERENCE:
            raise ConfigError(f"--reference {self.reference:g} rad: must be within +-pi/2 rad "
                              "(the loop is linearised about level flight)")

    def reference_for(self, loop: LoopPlant, cruise_speed: float) -> float:
        """The reference step of this loop [m/s or rad]."""
        if self.reference is not None:
            return self.reference
        if loop.name == "velocity":
            return cruise_speed
        return 0.0 if self.wave is not None else DEFAULT_ATTITUDE_STEP


def wave_disturbance_gain(loop: LoopPlant, wave: WaveSpec) -> float:
    """The loop's disturbance input per unit of the wave filter's output.

    Table 3's set-up (``--wave-form paper``) uses the vehicle file's wave gains; a sea state
    uses the wave load at the filter's fitted frequency and the vehicle's depth.
    """
    if wave.form == "sea-state":
        return loop.sea_wave_gain(wave.filter_fit().omega0, wave.depth)
    return loop.wave_gain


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
    steps = spec.steps
    time = np.arange(steps) * spec.dt
    reference = spec.reference_for(loop, cruise_speed)
    spec.check_loop(loop.name)
    if spec.wave is not None and loop.name == "velocity" and loop.wave_gain == 0.0:
        raise ConfigError("--wave on the velocity loop needs hull.X_u < 0 and "
                          "hull.wave_surge_gain > 0 in the vehicle file")
    currents = [(f"current {speed:.3g} m/s at {spec.current_time:g} s",
                 current_step(time, speed, spec.current_time)) for speed in spec.currents]
    waves = []
    if spec.wave is not None:
        gain = wave_disturbance_gain(loop, spec.wave)
        with np.errstate(all="ignore"):  # an overflow is refused below, not printed
            waves = [(f"waves #{index + 1}", gain * wave_realisation(spec.wave, time, rng))
                     for index in range(spec.wave_realisations)]
    if not all(np.isfinite(signal).all() for _, signal in waves):
        raise ConfigError("the wave options give a non-finite wave record: lower "
                          "--wave-intensity or --omega0")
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
