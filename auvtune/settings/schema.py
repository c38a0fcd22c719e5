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

from pydantic import Field, PlainValidator, ValidationInfo
from pydantic import model_validator as _model_validator

from auvtune import limits
from auvtune.errors import ConfigError
from auvtune.settings.base import (  # noqa: F401 (the schema's names, in one place)
    ANTIWINDUP,
    COMBINE,
    COSTS,
    DERIVATIVE_MODES,
    INNER_LOOPS,
    JONSWAP_GAMMA,
    LOOPS,
    SPECTRA,
    TABLE3_OMEGA0,
    TABLE3_PEAK_PERIOD,
    WAVE_FORMS,
    Antiwindup,
    Combine,
    Cost,
    Derivative,
    Inner,
    Loop,
    Plant,
    Section,
    Seed,
    Spectrum,
    WaveForm,
    partial,
)
from auvtune.settings.checks import CheckLevel, CheckSettings
from auvtune.settings.fields import (
    Bounds,
    Count,
    GainSets,
    Number,
    Override,
    option,
    parse_spread,
)
from auvtune.settings.objectives import Objectives, Pick, parse_pick
from auvtune.settings.scenario import ScenarioSettings

__all__ = ["COMBINE", "COSTS", "DERIVATIVE_MODES", "INNER_LOOPS", "LOOPS", "SPECTRA",
           "TABLE3_PEAK_PERIOD", "WAVE_FORMS", "ConstraintSettings", "ControllerSettings",
           "GAOptions", "ROBUST_COMBINE", "RobustTuningSettings", "RunSettings",
           "ScenarioSettings", "run_settings"]

RobustCombine = Literal["mean", "worst"]
ROBUST_COMBINE = get_args(RobustCombine)


class GAOptions(Section):
    """The genetic algorithm's size and the gains' search interval."""

    population: Count(4, limits.MAX_POPULATION) = option(
        40, f"GA population size (4 to {limits.MAX_POPULATION:,}).")
    generations: Count(1, limits.MAX_GENERATIONS) = option(
        15, f"GA generations (1 to {limits.MAX_GENERATIONS:,}).")
    bounds: Bounds = option(
        None, "Gain bounds LOW:HIGH for kp,ki,kd, e.g. 0:100,0:20,0:50 (default: 0, and "
              "1e-3x to 1000x the larger of the baseline and paper gains on a log scale).")
    objectives: Objectives = option(
        None, "Multi-objective tuning: two or three of itae, iae, ise, itse, effort, ms, "
            "recovery, noise (NSGA-II, NSGA-III), e.g. itae,effort; writes pareto.csv and "
            "pareto.png.")
    pick: Pick = option(
        "knee", "With --objectives, the front's point that becomes the ga gains: knee, or "
                "bounds on objectives then the best first one, e.g. 'ms<=1.6'.")


# the derivative filter's discretisations (auvtune.loop.sampled_pid)
Discretisation = Literal["step-invariant", "tustin", "tustin-prewarp", "backward-euler"]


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
    latency_samples: Count(0, limits.MAX_LATENCY_SAMPLES) = option(
        1, "Computation and actuation latency [samples]: the command computed at sample k "
           "reaches the actuator at k + n, in the simulation and the sampled-loop analysis "
           "(0 with --idealised).", flag="--latency")
    antiwindup: Antiwindup = option(
        "backcalc", "Anti-windup: backcalc (back-calculation, continuous in the gains) or "
                    "clamp (conditional integration, the paper's; always with --idealised).")
    tracking_time: Number(0, low_open=True, unit="s") = option(
        0.25, "Back-calculation tracking time Tt [s]: the integral term relaxes toward the "
              "saturated command at rate 1/Tt.", unit="s")
    discretisation: Discretisation = option(
        "tustin", "The derivative filter's discretisation: tustin (bilinear, the closest to "
                  "the continuous Kd N s/(s + N) at the default dt), tustin-prewarp (exact "
                  "at N), backward-euler, or step-invariant (the paper's idealised loop; "
                  "always with --idealised).")


class ConstraintSettings(Section):
    """Limits on the sampled loop; ``None`` leaves a quantity free."""

    enabled: bool = option(True, "Unconstrained search: no margin, peak or stability "
                                 "constraint.", flag="--no-constraints")
    max_ms: Number(1, low_open=True) | None = option(
        2.0, "Constraint: sensitivity peak Ms = max|S| of the sampled loop.")
    max_ms_roll: Number(1, low_open=True) | None = option(
        1.8, "Constraint on the roll loop as flown: Ms at most this too (the smaller bound "
             "holds; not with --idealised). Roll's Ms grows most with the model's errors "
             "(pivot offset, z_gb): on vehicles at +-10 % its 95th percentile is 1.18 times "
             "the nominal, so 1.8 keeps Ms <= 2.2 on 95 % of them (docs/model.md).")
    min_gm: Number(0, low_open=True, unit="dB") | None = option(
        None, "Constraint: least gain margin [dB] of the sampled loop.", unit="dB")
    min_pm: Number(0, 180, low_open=True, high_open=True, unit="deg") | None = option(
        None, "Constraint: least phase margin [deg] of the sampled loop.", unit="deg")
    max_mt: Number(1, low_open=True) | None = option(
        None, "Constraint: complementary sensitivity peak Mt = max|T|.")
    max_recovery: Number(0, low_open=True, unit="s") | None = option(
        None, "Constraint: recovery time [s] after the current step (|e| back within 2 % of "
              "the reference).", unit="s")
    min_delay_margin: Number(0, low_open=True) | None = option(
        1.0, "Constraint: delay margin of the sampled loop with its latency (the extra delay "
             "it tolerates) at least this many times the latency, so that a latency twice "
             "the modelled one keeps it stable (off without latency).")
    max_noise_rms: Number(0, low_open=True) | None = option(
        0.05, "Constraint: RMS of the command from the sensor noise alone (linear sampled "
              "loop) at most this fraction of the actuator range u_max - u_min, so noise "
              "does not wear the actuator or eat its authority (off without noise).")
    verdict_margins: bool = option(True, "As flown (not --idealised), also Mt <= --check-mt, "
                                         "PM >= --check-pm (Ms <= 2 allows Mt 3, PM 29 deg).")


class RobustTuningSettings(Section):
    """Robust tuning (:mod:`auvtune.tuning.robust`): the perturbed vehicles every candidate
    is evaluated on besides the nominal one; off with ``samples = 0``."""

    samples: Count(0, limits.MAX_ROBUST_SAMPLES) = option(
        0, "Robust tuning: every candidate also on this many perturbed vehicles (auvtune "
           "robust's scheme, seeded from --seed), the constraints on every one (at most "
           f"{limits.MAX_ROBUST_SAMPLES:,}; 0: the nominal vehicle only).",
        flag="--robust-samples")
    spread: Annotated[float, PlainValidator(parse_spread)] = option(
        0.1, "Robust tuning: each coefficient's factor uniform in [1-s, 1+s], e.g. 10%.")
    combine: RobustCombine = option(
        "mean", "Robust tuning: combine the vehicles' costs, mean or worst.",
        flag="--robust-combine")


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
        None, "Caudal fin's inner loop: placement, lqr or none (default: lqr, robust to the "
              "model's errors; placement, the paper's, with --idealised).")
    plant: Plant = option(
        "linear", "Plant every candidate is simulated on: linear (the sampled linear loop) "
                  "or nonlinear (the 6-DOF model, about 100x slower); constraints stay on "
                  "the sampled linear loop.")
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
    robust: RobustTuningSettings = Field(default_factory=RobustTuningSettings)
    checks: CheckLevel = option(
        "fast", "The verdict after the run (checks.csv, run.json): none; fast, the sampled "
                "loop, sensor noise, saturation and a small robustness sample; full, also the "
                "nonlinear replay and a larger sample.")
    verdict: CheckSettings = Field(default_factory=CheckSettings)
    idealised: bool = option(
        False, "The paper's idealised loop (today's results): symmetric actuator limits, no "
               "latency, no sensor noise unless --sensor-noise, placement inner loop unless "
               "--inner, clamping anti-windup, linear surge drag.")
    surge_drag: Literal["quadratic", "linear"] = option(
        "quadratic", "Velocity loop's simulated surge drag: quadratic, X(u_r) as the vehicle "
        "has it (the secant X_u is 5x it at a fifth of the cruise speed: a following current), "
        "or linear (the paper's; always with --idealised); constraints stay on the linear loop.")

    @_model_validator(mode="after")
    def _whole_run(self, info: ValidationInfo) -> RunSettings:
        if partial(info):
            return self
        if self.loop is None:
            raise ConfigError("no loop given: expected velocity, roll or pitch")
        self.scenario.check_loop(self.loop)
        if self.constraints.max_recovery is not None and self.scenario.current is None:
            raise ConfigError("--max-recovery needs a current step (--current): recovery is "
                              "measured from it")
        self._check_objectives()
        if self.discretisation == "tustin-prewarp" and not (
                self.filter_bandwidth * self.scenario.dt < math.pi):
            raise ConfigError(f"--discretisation tustin-prewarp needs --filter below the "
                              f"Nyquist frequency pi/dt = {math.pi / self.scenario.dt:g} rad/s, "
                              f"got {self.filter_bandwidth:g}")
        if self.plant == "nonlinear" and self.robust.samples:
            raise ConfigError("--plant nonlinear cannot be combined with --robust-samples: "
                              "robust tuning perturbs the linear model (use one of the two)")
        if self.scenario.scenario_count > limits.MAX_SCENARIOS:
            raise ConfigError(f"--current-levels x --wave-realisations = "
                              f"{self.scenario.scenario_count:,} scenarios, above the limit of "
                              f"{limits.MAX_SCENARIOS:,} (see README, Limits)")
        return self

    def _check_objectives(self) -> None:
        """What multi-objective tuning needs of the rest of the run."""
        objectives, pick = self.objectives, self.ga.pick
        if not objectives:
            if pick.strip() != "knee":
                raise ConfigError(f"--pick {pick!r} chooses from a Pareto front: it needs "
                                  "--objectives")
            return
        if "recovery" in objectives and self.scenario.current is None:
            raise ConfigError("--objectives recovery needs a current step (--current): "
                              "recovery is measured from it")
        if "noise" in objectives and not (self.scenario.sensor_noise or 0.0) > 0:
            raise ConfigError("--objectives noise needs sensor noise (--sensor-noise > 0): it "
                              "is the control RMS under that noise")
        try:
            parse_pick(pick, objectives)
        except ValueError as exc:
            raise ConfigError(f"--pick {exc}") from None
        if self.ga.population % 4:
            algorithm = "NSGA-II" if len(objectives) == 2 else "NSGA-III"
            raise ConfigError(f"--population must be a multiple of 4 with --objectives (the "
                              f"tournament of {algorithm} draws fours), got "
                              f"{self.ga.population}")

    @property
    def objectives(self) -> tuple[str, ...]:
        """The objectives of multi-objective tuning; () for one cost."""
        return self.ga.objectives or ()

    @property
    def pick(self) -> str:
        """How the run's gains are chosen from the Pareto front."""
        return self.ga.pick

    def estimate(self, optimise: bool = True) -> limits.RunEstimate:
        """Memory and time the run will need (:func:`auvtune.limits.estimate_run`; a run
        admits it against the machine's memory with :func:`auvtune.limits.admit`)."""
        # the GA's best (when optimising), the baseline, the paper's gains and the user's
        return limits.estimate_run(steps=self.scenario.steps,
                                   scenarios=self.scenario.scenario_count,
                                   gain_sets=int(optimise) + 2 + len(self.gains),
                                   population=self.ga.population,
                                   generations=self.ga.generations, optimise=optimise,
                                   plants=1 + self.robust.samples)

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

    # the loop as it will fly, or the paper's idealised one (--idealised)
    @property
    def latency(self) -> int:
        """Latency [samples] of the simulated and analysed loop (0 when idealised)."""
        return 0 if self.idealised else self.controller.latency_samples

    @property
    def antiwindup(self) -> str:
        """``"clamp"`` or ``"backcalc"`` (clamp when idealised)."""
        return "clamp" if self.idealised else self.controller.antiwindup

    @property
    def tracking_time(self) -> float:
        """Back-calculation tracking time Tt [s]."""
        return self.controller.tracking_time

    @property
    def discretisation(self) -> str:
        """The derivative filter's discretisation (step-invariant when idealised)."""
        return "step-invariant" if self.idealised else self.controller.discretisation

    @property
    def inner_loop(self) -> str:
        """The caudal fin's inner loop: ``--inner``, else the LQR (chosen for robustness,
        docs/model.md "The loop as it will fly"), placement when idealised."""
        if self.inner is not None:
            return self.inner
        return "placement" if self.idealised else "lqr"

    @property
    def quadratic_drag(self) -> bool:
        """The velocity loop simulates the quadratic surge drag (never when idealised)."""
        return self.surge_drag == "quadratic" and not self.idealised

    @property
    def flown_limits(self) -> bool:
        """The command saturates at the vehicle's own range (not the paper's +-limit)."""
        return not self.idealised

    def noise_std(self, default: float) -> float:
        """Sensor noise std [m/s or rad]: ``--sensor-noise``, else ``default`` (the vehicle
        file's sensor for the loop's output), 0 when idealised."""
        if self.scenario.sensor_noise is not None:
            return self.scenario.sensor_noise
        return 0.0 if self.idealised else float(default)

    def simulation_options(self) -> dict:
        """The controller's keyword arguments of :func:`auvtune.sim.simulate.simulate_batch`."""
        return {"filter_bandwidth": self.filter_bandwidth, "saturate": self.saturate,
                "setpoint_weight": self.setpoint_weight, "derivative": self.derivative,
                "antiwindup": self.antiwindup, "tracking_time": self.tracking_time,
                "discretisation": self.discretisation}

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
    UsageError
        The first bad value in one line, named by its command-line flag (a
        :class:`~auvtune.errors.ConfigError`).

    Examples
    --------
    >>> from auvtune.settings import run_settings
    >>> run_settings(loop="pitch", ga={"population": 8}).ga.population
    8
    >>> run_settings(loop="roll", scenario={"horizon": -1.0})
    Traceback (most recent call last):
    ...
    auvtune.errors.UsageError: --horizon must be > 0 s, got -1
    """
    return RunSettings.checked(data, **values)
