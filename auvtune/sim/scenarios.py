"""Scenarios of a tuning run: reference step, ocean-current steps, wave realisations."""

from __future__ import annotations

import math

import numpy as np

from auvtune.errors import ConfigError
from auvtune.loop.plants import LoopPlant
from auvtune.settings import ScenarioSettings
from auvtune.sim.disturbances import current_step, filter_fit, wave_realisation
from auvtune.sim.simulate import ERROR_BOUND_FACTOR, Scenarios

__all__ = ["build_scenarios", "noise_record", "reference_for", "wave_disturbance_gain",
           "DEFAULT_ATTITUDE_STEP"]

DEFAULT_ATTITUDE_STEP = math.radians(5.0)


def reference_for(spec: ScenarioSettings, loop: LoopPlant, cruise_speed: float) -> float:
    """The reference step of ``loop`` [m/s or rad]: the scenario's, or the loop's default
    (the cruise speed; 0 rad with waves, 5 deg without)."""
    if spec.reference is not None:
        return spec.reference
    if loop.name == "velocity":
        return cruise_speed
    return 0.0 if spec.wave is not None else DEFAULT_ATTITUDE_STEP


def wave_disturbance_gain(loop: LoopPlant, wave: ScenarioSettings) -> float:
    """The loop's disturbance input per unit of the wave filter's output.

    Table 3's set-up (``--wave-form paper``) uses the vehicle file's wave gains; a sea state
    uses the wave load at the filter's fitted frequency and the vehicle's depth.
    """
    if wave.wave_form == "sea-state":
        return loop.sea_wave_gain(filter_fit(wave).omega0, wave.depth)
    return loop.wave_gain


def noise_record(std: float, count: int, steps: int,
                 rng: np.random.Generator) -> np.ndarray | None:
    """White sensor noise of standard deviation ``std`` [m/s or rad], one row of ``steps``
    samples per scenario ``(count, steps)``, drawn from ``rng``; ``None`` for ``std = 0``."""
    return std * rng.standard_normal((count, steps)) if std > 0 else None


def build_scenarios(
    loop: LoopPlant, spec: ScenarioSettings, cruise_speed: float, rng: np.random.Generator,
    noise_std: float | None = None,
) -> Scenarios:
    """The run's scenarios: one per current level, per wave record, or per pair of both.

    ``noise_std`` [m/s or rad] is the sensor noise (``spec.sensor_noise``, else none, by
    default); every candidate meets the same seeded record.

    Raises
    ------
    ConfigError
        For a current on roll/pitch (the current makes no rotation, paper Sec. 7.2), or a
        roll/pitch run with neither waves nor a reference step.
    """
    steps = spec.steps
    time = np.arange(steps) * spec.dt
    reference = reference_for(spec, loop, cruise_speed)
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
        flows = [c for _, c in currents for _ in waves]
    else:
        pairs = currents or waves or [("step", np.zeros(steps))]
        flows = [c for _, c in currents]
    names = [name for name, _ in pairs]
    disturbances = [signal for _, signal in pairs]
    n = len(names)
    # drawn after the waves, so that adding noise leaves the wave records unchanged
    std = (spec.sensor_noise or 0.0) if noise_std is None else noise_std
    noise = noise_record(std, n, steps, rng)
    return Scenarios(
        time=time,
        reference=np.full((n, steps), reference),
        disturbance=np.vstack(disturbances),
        names=names,
        error_bound=ERROR_BOUND_FACTOR * max(1.0, abs(reference)),
        noise=noise,
        step_index=int(np.searchsorted(time, spec.current_time)) if spec.currents else -1,
        noise_std=float(std) if std > 0 else 0.0,
        current=np.vstack(flows) if flows else None,
    )
