"""The settings of a run: one pydantic model tree, the single source of every option's
default, range, unit and help text.

The sections mirror a run config file (``[scenario]``, ``[ga]``, ``[controller]``,
``[constraints]``); the command line, config and batch files, ``run.json`` and
``checkpoint.json`` all read and write this tree (``model_validate``/``model_dump``).
Validation says what is wrong in one line (:func:`~auvtune.settings.fields.settings_error`).
Checks that involve several options (the time grid, the loop's scenarios, the memory a run
needs) run once the whole tree is known; validating one source of a merge (a config file
alone) passes ``context={"partial": True}`` to leave them for the merged result.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, get_args

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
)
from pydantic import model_validator as _model_validator

from auvtune import limits
from auvtune.errors import ConfigError
from auvtune.settings.fields import (
    Bounds,
    Count,
    Current,
    GainSets,
    Number,
    Override,
    option,
    parse_current,
    problem,
)
from auvtune.settings.fields import settings_error as _settings_error

__all__ = ["COMBINE", "COSTS", "DERIVATIVE_MODES", "INNER_LOOPS", "LOOPS", "SPECTRA",
           "TABLE3_PEAK_PERIOD", "WAVE_FORMS", "ConstraintSettings", "ControllerSettings",
           "GAOptions", "RunSettings", "ScenarioSettings", "run_settings"]

Loop = Literal["velocity", "roll", "pitch"]
Cost = Literal["itae", "iae", "ise", "itse"]
Combine = Literal["mean", "max"]
Derivative = Literal["error", "measurement"]
Inner = Literal["placement", "lqr", "none"]
WaveForm = Literal["sea-state", "paper", "eq46"]
Spectrum = Literal["pm", "jonswap"]
LOOPS, COSTS, COMBINE = get_args(Loop), get_args(Cost), get_args(Combine)
DERIVATIVE_MODES, INNER_LOOPS = get_args(Derivative), get_args(Inner)
WAVE_FORMS, SPECTRA = get_args(WaveForm), get_args(Spectrum)

TABLE3_OMEGA0 = 0.7302  # rad/s, the paper's Table 3 dominant wave frequency
TABLE3_PEAK_PERIOD = 2 * math.pi / TABLE3_OMEGA0  # s, Table 3's omega_0 read as the peak
JONSWAP_GAMMA = 3.3  # the JONSWAP peak-enhancement factor's North Sea mean (DNV-RP-C205)
_MAX_SEED = 2**63 - 1  # seeds are stored in gains.csv as 64-bit integers


def _partial(info: ValidationInfo) -> bool:
    return bool(info.context and info.context.get("partial"))


class Section(BaseModel):
    """A part of the settings: strict types, no unknown keys, immutable.

    Constructing one raises pydantic's ``ValidationError`` for a bad value;
    :func:`run_settings` raises :class:`~auvtune.errors.ConfigError` with the one-line
    message of the command line instead.
    """

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True,
                              populate_by_name=True)

    @classmethod
    def checked(cls, data: dict | None = None, /, **values):
        """Validated from nested data and keyword values (these win); a bad value raises
        :class:`~auvtune.errors.ConfigError` in one line, named by its flag."""
        try:
            return cls.model_validate({**(data or {}), **values})
        except ValidationError as exc:
            raise _settings_error(exc, cls) from None


class ScenarioSettings(Section):
    """What a run simulates: the reference step, an ocean-current step and waves."""

    current: Current = option(
        None, "Current speed [m/s] stepping in at --current-time: 2, or a range 0.1-4 "
              "evaluated at --current-levels speeds (velocity loop; at most "
              f"{limits.MAX_CURRENT_SPEED:g} m/s).", unit="m/s")
    current_levels: Count(1, limits.MAX_CURRENT_LEVELS) = option(
        5, f"Evenly spaced speeds across a --current range (at most "
           f"{limits.MAX_CURRENT_LEVELS:,}).")
    current_time: Number(0, unit="s") = option(150.0, "Time of the current step [s].",
                                               unit="s")
    reference: Number() | None = option(
        None, "Reference step [m/s or rad] (default: cruise speed; 0 rad with --wave, 5 deg "
              f"without; within +-{limits.MAX_SPEED_REFERENCE:g} m/s or +-pi/2 rad).",
        unit="m/s or rad")
    horizon: Number(0, low_open=True, unit="s") = option(
        300.0, f"Simulated time [s]; horizon/dt at most {limits.MAX_STEPS:,} steps, and a run "
               f"estimated above {limits.human_bytes(limits.MEMORY_LIMIT_BYTES)} of memory is "
               "refused.", unit="s")
    dt: Number(0, low_open=True, unit="s") = option(0.05, "Sample time [s].", unit="s")
    wave_enabled: bool = option(
        False, "Wave disturbance (--wave-form: a sea state by default, or Table 3's set-up): "
               "a moment on roll/pitch, a surge force on velocity.", alias="wave",
        flag="--wave")
    wave_realisations: Count(1, limits.MAX_WAVE_REALISATIONS) = option(
        1, f"Independent wave records, one scenario each (at most "
           f"{limits.MAX_WAVE_REALISATIONS:,}; levels x records at most "
           f"{limits.MAX_SCENARIOS:,}).")
    omega0: Number(0, low_open=True, unit="rad/s") = option(
        TABLE3_OMEGA0, "Wave dominant frequency [rad/s] (paper, eq46).", unit="rad/s")
    wave_intensity: Number(0, limits.MAX_WAVE_INTENSITY, low_open=True,
                           why="larger overflow the wave record") = option(
        1639.98, "Wave intensity sigma (paper, eq46; Table 3's 1639.98).")
    wave_damping: Number(0, limits.MAX_WAVE_DAMPING, low_open=True,
                         why="the wave filter is a resonance") = option(
        0.1, "Wave damping ratio lambda (paper, eq46).")
    wave_height: Number(0, limits.MAX_SIGNIFICANT_HEIGHT, low_open=True, unit="m",
                        why="above any sea state") = option(
        4.1, "Wave height [m] (recorded).", unit="m")
    wave_form: WaveForm = option(
        "sea-state", "sea-state (filter fitted to --hs/--tp/--spectrum, physical loads), paper "
                     "(Table 3's omega0 and intensity as sigma, the vehicle file's wave gains) "
                     "or eq46 (paper, with Eq. 46's printed numerator).")
    hs: Number(0, limits.MAX_SIGNIFICANT_HEIGHT, low_open=True, unit="m",
               why="above any sea state") = option(
        4.1, "Significant wave height [m] (sea-state).", unit="m")
    tp: Number(0, limits.MAX_PEAK_PERIOD, low_open=True, unit="s",
               why="longer than any swell") = option(
        TABLE3_PEAK_PERIOD, "Peak period [s] (sea-state; default 2 pi / 0.7302).", unit="s")
    spectrum: Spectrum = option("pm", "pm or jonswap (sea-state).")
    gamma: Number(0, limits.MAX_JONSWAP_GAMMA, low_open=True,
                  why="DNV-RP-C205's range is 1 to 7") = option(
        JONSWAP_GAMMA, "JONSWAP peak-enhancement factor.")
    depth: Number(0, limits.MAX_DEPTH, unit="m", why="the deepest ocean") = option(
        5.0, "Vehicle depth [m] for the waves' e^(-kz) attenuation (sea-state).", unit="m")
    sensor_noise: Number(0, limits.MAX_SPEED_REFERENCE, unit="(m/s or rad)") = option(
        0.0, "Std of seeded white noise on the measured output [m/s or rad].",
        unit="m/s or rad")

    @property
    def currents(self) -> tuple[float, ...]:
        """Current speeds [m/s], one scenario each: ``--current-levels`` across a range."""
        if self.current is None:
            return ()
        if not isinstance(self.current, str):
            return tuple(self.current) if isinstance(self.current, tuple) else (self.current,)
        return parse_current(self.current, self.current_levels)

    @property
    def wave(self) -> ScenarioSettings | None:
        """The wave options (this section) if the run has waves, else ``None``."""
        return self if self.wave_enabled else None

    @property
    def steps(self) -> int:
        """Time steps of the horizon."""
        return int(round(self.horizon / self.dt))

    @property
    def scenario_count(self) -> int:
        """Scenarios simulated: current levels times wave records (or either, or one step)."""
        waves = self.wave_realisations if self.wave_enabled else 0
        return max(len(self.currents), 1) * max(waves, 1)

    @_model_validator(mode="after")
    def _grid(self, info: ValidationInfo) -> ScenarioSettings:
        if _partial(info):
            return self
        if not self.dt <= self.horizon / 10:
            raise ConfigError(f"--dt must be > 0 s and at most horizon/10, got {self.dt:g}")
        steps = self.horizon / self.dt
        if steps > limits.MAX_STEPS:  # before any signal is allocated
            need = limits.human_bytes(4 * steps * limits.BYTES_PER_RESPONSE_ROW)
            count = f"{steps:,.0f}" if steps < 1e15 else f"{steps:.3g}"
            raise ConfigError(
                f"--horizon {self.horizon:g} s at --dt {self.dt:g} s is {count} steps, above "
                f"the limit of {limits.MAX_STEPS:,} (the recorded responses alone would need "
                f"about {need} of memory): shorten --horizon or raise --dt")
        if self.current is not None and not self.current_time < self.horizon:
            raise ConfigError(f"--current-time must lie in [0, horizon), got "
                              f"{self.current_time:g} s")
        nyquist = math.pi / self.dt
        if self.wave_enabled and self.omega0 >= nyquist:
            raise ConfigError(f"--omega0 {self.omega0:g} rad/s: must be below the Nyquist "
                              f"frequency pi/dt = {nyquist:.4g} rad/s")
        if (self.wave_enabled and self.wave_form == "sea-state"
                and 2 * math.pi / self.tp >= nyquist):
            raise ConfigError(f"--tp {self.tp:g} s: the peak frequency 2 pi/tp must be below "
                              f"the Nyquist frequency pi/dt, so tp above 2 dt = "
                              f"{2 * self.dt:g} s")
        return self

    def check_loop(self, loop: str) -> None:
        """Refuse scenarios that make no sense for ``loop`` (before anything runs).

        Raises
        ------
        ConfigError
            For a current on roll/pitch (the current makes no rotation, paper Sec. 7.2), a
            roll/pitch run with neither waves nor a reference step, or a reference beyond
            the physical range (|u| <= 100 m/s, |angle| <= 90 deg).
        """
        if self.current is not None and loop != "velocity":
            raise ConfigError("--current applies to the velocity loop: a current makes no rotation")
        if loop != "velocity" and not self.wave_enabled and self.reference == 0.0:
            raise ConfigError("nothing to tune: give --wave or a non-zero --reference")
        if self.reference is None:
            return
        if loop == "velocity" and abs(self.reference) > limits.MAX_SPEED_REFERENCE:
            raise ConfigError(f"--reference {self.reference:g} m/s: must be within "
                              f"+-{limits.MAX_SPEED_REFERENCE:g} m/s (beyond any underwater "
                              "vehicle)")
        if loop != "velocity" and abs(self.reference) > limits.MAX_ANGLE_REFERENCE:
            raise ConfigError(f"--reference {self.reference:g} rad: must be within +-pi/2 rad "
                              "(the loop is linearised about level flight)")


class GAOptions(Section):
    """The genetic algorithm's size and the gains' search interval."""

    population: Count(4, limits.MAX_POPULATION) = option(
        40, f"GA population size (4 to {limits.MAX_POPULATION:,}).")
    generations: Count(1, limits.MAX_GENERATIONS) = option(
        25, f"GA generations (1 to {limits.MAX_GENERATIONS:,}).")
    bounds: Bounds = option(
        None, "Gain bounds LOW:HIGH for kp,ki,kd, e.g. 0:100,0:20,0:50 (default: 0, and "
              "1e-3x to 1000x the larger of the baseline and paper gains on a log scale).")


class ControllerSettings(Section):
    """The sampled PID: derivative filter, saturation, two-degree-of-freedom form."""

    filter_bandwidth: Number(0, limits.MAX_FILTER_BANDWIDTH, low_open=True,
                             unit="rad/s") = option(
        20.0, f"Derivative filter bandwidth N [rad/s] (at most "
              f"{limits.MAX_FILTER_BANDWIDTH:g}).", unit="rad/s", flag="--filter")
    saturate: bool = option(True, "Linear loop: no actuator limit.", flag="--no-saturation")
    derivative: Derivative = option(
        "error", "Derivative on the error or on the measurement (no reference kick).")
    setpoint_weight: Number(0, 1, interval=True) = option(
        1.0, "Setpoint weight b in [0, 1]: proportional term on b*r - y.")


class ConstraintSettings(Section):
    """Limits on the sampled loop; ``None`` leaves a quantity free."""

    enabled: bool = option(True, "Unconstrained search: no margin, peak or stability "
                                 "constraint.", flag="--no-constraints")
    max_ms: Number(1, low_open=True) | None = option(
        2.0, "Constraint: sensitivity peak Ms = max|S| of the sampled loop.")
    min_gm: Number(0, low_open=True, unit="dB") | None = option(
        None, "Constraint: least gain margin [dB] of the sampled loop.", unit="dB")
    min_pm: Number(0, 180, low_open=True, high_open=True, unit="deg") | None = option(
        None, "Constraint: least phase margin [deg] of the sampled loop.", unit="deg")
    max_mt: Number(1, low_open=True) | None = option(
        None, "Constraint: complementary sensitivity peak Mt = max|T|.")
    max_recovery: Number(0, low_open=True, unit="s") | None = option(
        None, "Constraint: recovery time [s] after the current step (|e| back within 2 % of "
              "the reference).", unit="s")


def _seed_check(value: int) -> int:
    if not 0 <= value <= _MAX_SEED:
        raise problem(f"must be an integer in [0, 2**63 - 1], got {value}")
    return value


Seed = Annotated[int, AfterValidator(_seed_check)]


class RunSettings(Section):
    """Everything a tuning run depends on: the loop, the search, the scenarios, the
    controller, the constraints, and which vehicle (file and overrides).

    Examples
    --------
    >>> from auvtune.settings import RunSettings
    >>> settings = RunSettings(loop="velocity", scenario={"current": "0.1-4"})
    >>> settings.scenario.currents[:2], settings.ga.population
    ((0.1, 1.075), 40)
    >>> settings.dump()["scenario"]["horizon"]
    300.0
    """

    loop: Loop | None = option(None, "velocity, roll or pitch.")
    seed: Seed = option(0, "Seed of the GA and the wave noise (0 to 2**63-1).")
    cost: Cost = option("itae", "itae, iae, ise or itse.")
    combine: Combine = option("mean", "Combine scenario costs: mean, or max (worst case).")
    effort_weight: Number(0, limits.MAX_EFFORT_WEIGHT, why="larger overflow the cost") = option(
        0.0, "Add this weight times the actuator command's total variation to the cost (a "
             "penalty on chatter).")
    inner: Inner | None = option(
        None, "Caudal fin's inner loop: placement, lqr or none (default: the vehicle file's "
              "caudal_fin.inner).")
    vehicle: str | None = option(
        None, "Vehicle TOML file (default: the shipped baauv.toml; at most "
              f"{limits.MAX_TEXT_FILE_BYTES >> 20} MiB).")
    vehicle_overrides: dict[str, Override] = Field(
        default_factory=dict, description="Vehicle coefficients replacing the file's, by "
                                          "dotted key (hull.X_u = -12.0).")
    gains: GainSets = option(
        (), f"Gains KP,KI,KD to evaluate beside the others (repeatable, at most "
            f"{limits.MAX_GAIN_SETS} times; each gain at most {limits.MAX_GAIN:g}).")
    scenario: ScenarioSettings = Field(default_factory=ScenarioSettings)
    ga: GAOptions = Field(default_factory=GAOptions)
    controller: ControllerSettings = Field(default_factory=ControllerSettings)
    constraints: ConstraintSettings = Field(default_factory=ConstraintSettings)

    @_model_validator(mode="after")
    def _whole_run(self, info: ValidationInfo) -> RunSettings:
        if _partial(info):
            return self
        if self.loop is None:
            raise ConfigError("no loop given: expected velocity, roll or pitch")
        self.scenario.check_loop(self.loop)
        if self.constraints.max_recovery is not None and self.scenario.current is None:
            raise ConfigError("--max-recovery needs a current step (--current): recovery is "
                              "measured from it")
        if self.scenario.scenario_count > limits.MAX_SCENARIOS:
            raise ConfigError(f"--current-levels x --wave-realisations = "
                              f"{self.scenario.scenario_count:,} scenarios, above the limit of "
                              f"{limits.MAX_SCENARIOS:,} (see README, Limits)")
        self.estimate()  # refuses a run beyond the memory limit
        return self

    def estimate(self, optimise: bool = True) -> limits.RunEstimate:
        """Memory and time the run will need (:func:`auvtune.limits.estimate_run`).

        Raises
        ------
        ConfigError
            If it needs more memory than :data:`auvtune.limits.MEMORY_LIMIT_BYTES`.
        """
        # the GA's best (when optimising), the baseline, the paper's gains and the user's
        return limits.estimate_run(steps=self.scenario.steps,
                                   scenarios=self.scenario.scenario_count,
                                   gain_sets=int(optimise) + 2 + len(self.gains),
                                   population=self.ga.population,
                                   generations=self.ga.generations, optimise=optimise)

    # the controller's options, as the evaluator reads them
    @property
    def filter_bandwidth(self) -> float:
        """Derivative filter bandwidth N [rad/s]."""
        return self.controller.filter_bandwidth

    @property
    def saturate(self) -> bool:
        """Clip the command at the actuator's limit (with anti-windup)."""
        return self.controller.saturate

    @property
    def derivative(self) -> str:
        """``"error"`` or ``"measurement"``: what the derivative term differentiates."""
        return self.controller.derivative

    @property
    def setpoint_weight(self) -> float:
        """Setpoint weight b of the proportional term."""
        return self.controller.setpoint_weight

    @property
    def bounds(self) -> tuple[tuple[float, float], ...] | None:
        """The gains' search interval, or ``None`` for the default around the baseline."""
        return self.ga.bounds

    def dump(self) -> dict:
        """The settings as JSON data (``run.json``, ``checkpoint.json``); floats exact."""
        return self.model_dump(mode="json", by_alias=True)


def run_settings(data: dict | None = None, /, **values) -> RunSettings:
    """Validated settings from nested data and keyword values (these win).

    Raises
    ------
    ConfigError
        The first bad value in one line, named by its command-line flag.

    Examples
    --------
    >>> from auvtune.settings import run_settings
    >>> run_settings(loop="pitch", ga={"population": 8}).ga.population
    8
    >>> run_settings(loop="roll", scenario={"horizon": -1.0})
    Traceback (most recent call last):
    ...
    auvtune.errors.ConfigError: --horizon must be > 0 s, got -1
    """
    return RunSettings.checked(data, **values)
