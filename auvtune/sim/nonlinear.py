"""Batched closed-loop simulation on the nonlinear 6-DOF model: every candidate of a
population on every scenario at once, the nonlinear counterpart of
:func:`auvtune.sim.simulate.simulate_batch` (``--plant nonlinear``).

The nonlinear loop is the linear evaluation's in every respect but the plant: the same
sample time ``dt``, the same sampled PID (forward-rectangle integrator, exactly discretised
derivative filter on the error or the measurement, the setpoint weight of the proportional
term, saturation with clamping or back-calculation anti-windup, a command latency), the
same sensor-noise record on the measured output, the command held over each sample, the
caudal fin closed by the run's inner loop, and the same scenarios (reference, current
steps, seeded waves). Between samples the plant is integrated by fixed-step RK4 with
``substeps`` steps per sample, chosen so that ``h |lambda| <=`` :data:`STEP_BOUND` for the
fastest fin pole.
Rows (candidate-scenario pairs) run in blocks of :data:`NL_LANES` in one compiled kernel
(:mod:`auvtune.sim.nonlinear_kernel`), blocks in parallel over the cores; a row's result is
the same bits whatever the other rows and the thread count.

Loops on the nonlinear model
----------------------------
velocity : PID -> ``F_a_cmd``, output ``u``; starts at rest as the linear loop does.
roll : PID -> ``tau_a_cmd``, output ``phi``; pitch : PID -> ``tau_M``, output ``theta``.
    Both start at the cruise trim with ``F_a_cmd`` held at its trim value.

Disturbances: the current is a NED velocity along north (the vehicle's initial heading),
entering through ``nu_r = nu - R^T v_c``; waves are a body force (surge, velocity loop) or
moment (roll, pitch) of ``wave gain * filter output``, the linear loop's signals.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auvtune.errors import ConfigError, ModelError
from auvtune.loop.plants import LoopPlant
from auvtune.loop.sampled_pid import as_sampled_pid
from auvtune.model.caudal import inner_feedback
from auvtune.model.nonlinear import INPUTS, STATES, NonlinearModel, nonlinear_model, trim
from auvtune.model.vehicle import Vehicle
from auvtune.settings import RunSettings
from auvtune.sim.disturbances import current_step, wave_realisation
from auvtune.sim.metrics import RECOVERY_BAND
from auvtune.sim.nonlinear_kernel import NL_LANES, _nonlinear_blocks, _run_block
from auvtune.sim.scenarios import build_scenarios, wave_disturbance_gain
from auvtune.sim.simulate import _COST_ORDER, BatchResult, Scenarios, _recovery_time

__all__ = ["LOOP_SIGNALS", "NL_LANES", "KernelRows", "NonlinearBatch", "NonlinearScenarios",
           "controller_options", "nonlinear_evaluation", "nonlinear_scenarios", "run_rows",
           "STEP_BOUND", "simulate_nonlinear_batch", "substeps_for"]

# The RK4 step's bound on h |lambda| of the fin's fastest pole: 3 steps per 50 ms sample
# (the fin's poles reach 40 rad/s). Against a 60-step reference the ITAE is then within
# 2e-4 relative on tuned velocity gains (7e-5 with the 0.5 of the replay, 5 steps), the
# velocity error being set mostly by the thrust clip that RK4 steps across; roll 2e-6,
# pitch 1e-6 (docs/nonlinear-plant.md, "Integration step").
STEP_BOUND = 0.7

# loop -> (index of the commanded input, index of the output state, wave force component)
LOOP_SIGNALS = {
    "velocity": (INPUTS.index("F_a_cmd"), STATES.index("u"), 0),
    "roll": (INPUTS.index("tau_a_cmd"), STATES.index("phi"), 3),
    "pitch": (INPUTS.index("tau_M"), STATES.index("theta"), 4),
}


@dataclass(frozen=True)
class NonlinearScenarios:
    """The linear scenarios with their disturbance split into its physical parts.

    Attributes
    ----------
    linear : Scenarios
    current : (S, T) ndarray
        Current speed along north [m/s].
    wave : (S, T) ndarray
        Wave force [N] (velocity loop) or moment [N*m] (roll, pitch).
    current_time : float or None
        Time of the current step [s], if there is one.
    """

    linear: Scenarios
    current: np.ndarray
    wave: np.ndarray
    current_time: float | None


@dataclass(frozen=True)
class NonlinearBatch:
    """:class:`BatchResult` of the nonlinear loop (costs ``(P, S)``; ``outputs`` and
    ``controls`` with ``record``) and, with ``record``, the histories ``(P, S, T)`` of the
    fin's thrust [N] and roll-moment [N*m] demands (before clipping), roll and pitch [rad]."""

    result: BatchResult
    thrust_demand: np.ndarray | None = None
    roll_moment_demand: np.ndarray | None = None
    roll: np.ndarray | None = None
    pitch: np.ndarray | None = None


def nonlinear_scenarios(loop: LoopPlant, settings: RunSettings, cruise_speed: float,
                        force_per_disturbance: float,
                        noise_std: float | None = None) -> NonlinearScenarios:
    """The run's scenarios (same seed, same order) with current and waves kept apart.

    ``noise_std`` [m/s or rad] is the run's sensor noise (the linear scenarios' record, so
    both loops measure the same noise); ``None``: ``--sensor-noise`` alone, as
    :func:`auvtune.sim.scenarios.build_scenarios`.

    ``force_per_disturbance`` turns the linear loop's wave disturbance into the nonlinear
    model's force or moment: ``-X_u`` [N*s/m] for the velocity loop, whose waves enter as an
    equivalent current, 1 for roll and pitch, whose disturbance is a moment.

    Raises
    ------
    ConfigError
        As :func:`auvtune.sim.scenarios.build_scenarios`.
    ModelError
        If current and waves do not add up to the linear scenarios' disturbance.
    """
    spec = settings.scenario
    linear = build_scenarios(loop, spec, cruise_speed, np.random.default_rng(settings.seed),
                             noise_std=noise_std)
    time = linear.time
    rng = np.random.default_rng(settings.seed)  # build_scenarios draws only the waves
    currents = [current_step(time, speed, spec.current_time) for speed in spec.currents]
    waves = ([wave_realisation(spec.wave, time, rng) for _ in range(spec.wave_realisations)]
             if spec.wave is not None else [])
    zero = np.zeros(time.size)
    if currents and waves:
        pairs = [(c, w) for c in currents for w in waves]
    else:
        pairs = [(c, zero) for c in currents] or [(zero, w) for w in waves] or [(zero, zero)]
    current = np.vstack([c for c, _ in pairs])
    wave = np.vstack([w for _, w in pairs])
    gain = wave_disturbance_gain(loop, spec.wave) if spec.wave is not None else 0.0
    rebuilt = current + gain * wave
    if not np.allclose(rebuilt, linear.disturbance, rtol=0, atol=1e-12):
        raise ModelError("cannot split the run's disturbance into current and waves: "
                         "the scenarios module builds them differently from this one")
    return NonlinearScenarios(linear=linear, current=current,
                              wave=force_per_disturbance * gain * wave,
                              current_time=spec.current_time if spec.currents else None)


def substeps_for(model: NonlinearModel, dt: float, bound: float = STEP_BOUND) -> int:
    """RK4 steps per sample so that ``h |lambda| <= bound`` for the fin's fastest pole."""
    fastest = float(np.max(np.abs(np.linalg.eigvals(model.fin_a))))
    return max(1, math.ceil(dt * fastest / bound))


def controller_options(settings: RunSettings, loop: LoopPlant) -> dict:
    """The controller of ``settings`` on ``loop`` as :func:`simulate_nonlinear_batch` takes
    it: the run's resolved latency, anti-windup and discretisation (the paper's under
    ``--idealised``) and the command's range, ``(u_min, u_max)`` as flown or the
    symmetric ``limit``."""
    flown = loop.lower is not None or loop.upper is not None
    return {"filter_bandwidth": settings.filter_bandwidth, "saturate": settings.saturate,
            "setpoint_weight": settings.setpoint_weight, "derivative": settings.derivative,
            "antiwindup": settings.antiwindup, "tracking_time": settings.tracking_time,
            "latency": int(settings.latency), "discretisation": settings.discretisation,
            "limit": (loop.u_min, loop.u_max) if flown else loop.limit}


def simulate_nonlinear_batch(
    model: NonlinearModel,
    loop: str,
    gains: np.ndarray,
    scenarios: NonlinearScenarios,
    *,
    filter_bandwidth: float,
    limit: float | tuple[float, float],
    saturate: bool = True,
    record: bool = False,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
    bias: float = 0.0,
    operating: float = 0.0,
    substeps: int | None = None,
    setpoint_weight: float = 1.0,
    derivative: str = "error",
    antiwindup: str = "clamp",
    tracking_time: float | None = None,
    latency: int = 0,
    discretisation: str = "step-invariant",
) -> NonlinearBatch:
    """Simulate ``P`` gain sets on ``S`` scenarios on the nonlinear model, all at once.

    Parameters
    ----------
    model : NonlinearModel
    loop : str
        velocity, roll or pitch.
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    scenarios : NonlinearScenarios
        Their ``linear.noise`` (none if ``None``) is the sensor noise, the linear record.
    filter_bandwidth : float or SampledPID
        Derivative filter N [rad/s], discretised by ``discretisation``
        (:data:`auvtune.loop.sampled_pid.DISCRETISATIONS`), or the controller's SampledPID.
    limit : float or (float, float)
        Actuator limits of the loop's command, ``+-limit`` or ``(u_min, u_max)`` [N or N*m].
    saturate : bool
        Clip the command at the limits, with anti-windup.
    record : bool
        Keep the histories ``(P, S, T)`` (NaN from divergence on).
    initial : (state, inputs), optional
        Initial state (19,) and the inputs held on the other channels (6,); by default
        rest for the velocity loop and the cruise trim for roll and pitch.
    bias : float
        Command added to the PID's output [N or N*m] (the trim command when starting at
        trim with a PID at rest).
    operating : float
        Output at the linear loop's operating point [m/s or rad]: the PID acts on the
        deviations of reference and measured output from it, as the linear loop does.
    substeps : int, optional
        RK4 steps per sample (:func:`substeps_for` by default).
    setpoint_weight, derivative
        As :func:`auvtune.sim.simulate.simulate_batch`.
    antiwindup : {"clamp", "backcalc"}
        Clamping (no integration while saturated with the error pushing further out) or
        back-calculation with ``tracking_time`` Tt [s] (Astrom & Hagglund 2006).
    latency : int
        Samples between computing a command and its reaching the actuator (>= 0).

    Raises
    ------
    ConfigError
        For an unknown loop or anti-windup, a negative latency, or back-calculation
        without a positive tracking time.
    """
    if loop not in LOOP_SIGNALS:
        raise ConfigError(f"unknown loop {loop!r}: expected one of {', '.join(LOOP_SIGNALS)}")
    if antiwindup not in ("clamp", "backcalc"):
        raise ConfigError(f"unknown anti-windup {antiwindup!r}: expected clamp or backcalc")
    backcalc = antiwindup == "backcalc"
    if backcalc and not (tracking_time is not None and tracking_time > 0):
        raise ConfigError(f"back-calculation needs a tracking time > 0 s, got {tracking_time}")
    if latency < 0:
        raise ConfigError(f"latency must be >= 0 samples, got {latency}")
    low, high = (-float(limit), float(limit)) if np.ndim(limit) == 0 else map(float, limit)
    command, output, wave_index = LOOP_SIGNALS[loop]
    if initial is None:
        initial = ((np.zeros(len(STATES)), np.zeros(len(INPUTS))) if loop == "velocity"
                   else trim(model))
    linear = scenarios.linear
    n_scen = linear.reference.shape[0]
    x0, held = (np.tile(np.asarray(v, dtype=float), (n_scen, 1)) for v in initial)
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    rows = run_rows(
        model, gains[:, None, :], x0=x0, held=held, commands=[command], outputs=[output],
        wave_index=np.full(n_scen, wave_index), bias=np.full((n_scen, 1), float(bias)),
        operating=np.full((n_scen, 1), float(operating)), ranges=[(low, high)],
        reference=linear.reference[:, None, :],
        noise=None if linear.noise is None else linear.noise[:, None, :],
        current=scenarios.current, wave=scenarios.wave, error_bound=[linear.error_bound],
        step_index=np.full(n_scen, linear.step_index), record=record,
        dt=float(linear.time[1] - linear.time[0]),
        filter_bandwidth=filter_bandwidth, substeps=substeps, saturate=saturate,
        setpoint_weight=setpoint_weight, derivative=derivative, antiwindup=antiwindup,
        tracking_time=tracking_time, latency=latency, discretisation=discretisation)
    traces = [h[:, :, 0] if h is not None and h.ndim == 4 else h for h in rows.histories]
    result = BatchResult(
        costs={name: values[:, :, 0] for name, values in rows.costs.items()},
        diverged=rows.diverged[:, :, 0], divergence_time=rows.divergence_time,
        recovery_time=rows.recovery_time[:, :, 0], outputs=traces[0], controls=traces[1])
    return NonlinearBatch(result=result, thrust_demand=traces[2],
                          roll_moment_demand=traces[3], roll=traces[4], pitch=traces[5])


@dataclass(frozen=True)
class KernelRows:
    """What :func:`run_rows` returns, arranged ``(P, S, ...)``: ``costs`` of each loop
    ``(P, S, C)`` (:data:`auvtune.sim.simulate._COST_ORDER`, ``control_rms`` the command's
    RMS), ``diverged`` ``(P, S, C)`` (the loops whose error left its bound), the row's
    ``divergence_time`` [s] ``(P, S)`` (the horizon if it did not), each loop's
    ``recovery_time`` [s] ``(P, S, C)`` (NaN without a current step; ``inf`` for a loop
    whose reference is 0 there, as roll's on the velocity scenarios, which never enters a
    band of 2 % of 0: each loop's own scenarios are the ones to read), and with ``record``
    the ``histories``: outputs and
    commands ``(P, S, C, T)``, the fin's thrust and roll-moment demands, roll and pitch
    ``(P, S, T)`` (NaN from divergence on); ``None`` each without."""

    costs: dict[str, np.ndarray]
    diverged: np.ndarray
    divergence_time: np.ndarray
    recovery_time: np.ndarray
    histories: tuple


def run_rows(model: NonlinearModel, gains: np.ndarray, *, dt: float, x0, held, commands,
             outputs,
             wave_index, bias, operating, ranges, reference, noise, current, wave,
             error_bound, step_index, record: bool, filter_bandwidth, substeps: int | None,
             saturate: bool, setpoint_weight: float, derivative: str, antiwindup: str,
             tracking_time: float | None, latency: int, discretisation: str) -> KernelRows:
    """Every gain set of ``gains`` ``(P, C, 3)`` (``[kp, ki, kd]`` of each of the ``C``
    loops closed together, in N or N*m per m/s or rad) on every scenario, through the
    compiled kernel (:func:`auvtune.sim.nonlinear_kernel._nonlinear_blocks`, whose docstring
    says what each per-scenario and per-loop array is): ``dt`` the sample time [s],
    ``reference`` ``(S, C, T)`` each loop's absolute reference [m/s or rad], ``noise``
    ``(S, C, T)`` its sensor noise [m/s or rad] or ``None``, ``ranges`` each command's
    ``(low, high)`` [N or N*m], ``current`` ``(S, T)`` [m/s], ``wave`` ``(S, T)`` [N or
    N*m]; the controller's keywords as :func:`simulate_nonlinear_batch`'s."""
    substeps = substeps_for(model, dt) if substeps is None else int(substeps)
    n_cand, loops = gains.shape[:2]
    n_scen, steps = reference.shape[0], reference.shape[2]
    # rows q = s * P + i, padded to whole blocks with copies of row 0 (dropped), as
    # simulate_batch lays them out
    used = n_scen * n_cand
    width = -(-used // NL_LANES) * NL_LANES
    q = np.arange(width)
    q[used:] = 0
    scenario, candidate = np.divmod(q, n_cand)
    costs = np.zeros((width, loops, len(_COST_ORDER)))
    diverged = np.zeros((width, loops), dtype=np.bool_)
    divergence_step = np.full(width, steps, dtype=np.int64)
    last_outside = np.full((width, loops), -1, dtype=np.int64)
    traced = 2 * loops + 4
    histories = np.zeros((traced, width, steps) if record else (traced, 1, 1))
    noisy = noise is not None
    pid = as_sampled_pid(filter_bandwidth, dt, discretisation)
    kp, ki, kdn = np.ascontiguousarray(np.moveaxis(pid.kernel_gains(gains[candidate]), -1, 0)
                                       .transpose(0, 2, 1))  # (3, C, width), Kd g
    law = pid.law(setpoint_weight=float(setpoint_weight), derivative=derivative,
                  saturate=bool(saturate), antiwindup=antiwindup,
                  tracking_time=float(tracking_time or 1.0))
    ranges = np.asarray(ranges, dtype=float)
    arrays = model.arrays()
    contiguous = np.ascontiguousarray
    arguments = (
        contiguous(x0, dtype=float), contiguous(held, dtype=float),
        np.asarray(commands, dtype=np.int64), np.asarray(outputs, dtype=np.int64),
        contiguous(wave_index, dtype=np.int64), contiguous(bias, dtype=float),
        contiguous(operating, dtype=float), kp, ki, kdn, scenario, law, substeps,
        contiguous(ranges[:, 0]), contiguous(ranges[:, 1]), int(latency),
        contiguous(noise) if noisy else np.zeros((1, 1, 1)), noisy, contiguous(reference),
        contiguous(current), contiguous(wave), np.asarray(error_bound, dtype=float),
        contiguous(step_index, dtype=np.int64), RECOVERY_BAND,
        arrays[:4] + arrays[5:],  # all but the Munk entries, which rhs_lanes writes out
        costs, diverged, divergence_step, last_outside, record, histories)
    if width > NL_LANES:
        _nonlinear_blocks(*arguments)
    else:  # one block: in the calling thread
        _run_block(0, *arguments)
    costs[:, :, 5] = np.sqrt(costs[:, :, 5] / steps)
    recovery = _recovery_time(last_outside, diverged.any(axis=1, keepdims=True),
                              np.asarray(step_index)[scenario][:, None], steps, dt)

    def arrange(values: np.ndarray) -> np.ndarray:
        """Kernel rows (width, ...) -> (P, S, ...)."""
        values = values[:used].reshape(n_scen, n_cand, *values.shape[1:])
        return np.ascontiguousarray(np.moveaxis(values, 1, 0))

    traces = (None,) * 6
    if record:
        per_loop = [arrange(np.moveaxis(histories[i * loops:(i + 1) * loops], 0, 1))
                    for i in range(2)]  # (P, S, C, T)
        traces = (*per_loop, *(arrange(h) for h in histories[2 * loops:]))
    return KernelRows(costs={name: arrange(costs[:, :, i]) for i, name in enumerate(_COST_ORDER)},
                      diverged=arrange(diverged), divergence_time=arrange(divergence_step * dt),
                      recovery_time=arrange(recovery), histories=traces)


def nonlinear_evaluation(vehicle: Vehicle, loop: LoopPlant,
                         settings: RunSettings) -> tuple[Callable, Scenarios]:
    """What ``--plant nonlinear`` evaluates candidates with: ``simulate(gains, record=False)
    -> BatchResult`` on the nonlinear model of ``vehicle`` (the run's inner loop, scenarios,
    controller and the loop's actuator limits), and the run's scenarios, the linear ones
    (the same signals; the fitness and the tables read their time grid and names).

    Raises
    ------
    ConfigError, ModelError
        As :func:`nonlinear_scenarios` and :func:`simulate_nonlinear_batch`.
    """
    model = nonlinear_model(vehicle, inner_feedback(vehicle, settings.inner_loop))
    force_per_disturbance = -vehicle.hull.X_u if loop.name == "velocity" else 1.0
    scenarios = nonlinear_scenarios(loop, settings, vehicle.environment.cruise_speed,
                                    force_per_disturbance,
                                    settings.noise_std(vehicle.sensors.of_loop(loop.name)))
    options = controller_options(settings, loop)
    substeps = substeps_for(model, settings.scenario.dt)

    def simulate(gains: np.ndarray, record: bool = False) -> BatchResult:
        return simulate_nonlinear_batch(model, loop.name, gains, scenarios, record=record,
                                        substeps=substeps, **options).result

    return simulate, scenarios.linear
