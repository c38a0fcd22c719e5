"""Batched closed-loop simulation: every candidate of a population on every scenario (and
every plant) at once.

This is the GA's hot path. The loop plant is discretised once (exact zero-order hold); all
``P`` candidates times ``K`` plants times ``S`` scenarios are stepped with the sampled PID
of :class:`auvtune.loop.sampled_pid.SampledPID` (saturation and anti-windup optional) by
one compiled kernel (numba, :mod:`auvtune.sim.kernel`), which accumulates the integral
costs as it goes, so no history is stored unless asked for. Rows run in blocks of
:data:`LANES` across vector lanes, blocks in parallel over the cores (:func:`set_threads`);
each row does the operations of a one-row scalar loop in the same order, so results are the
same bits for any thread count and row order.
No python-control call happens inside the time loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numba
import numpy as np

from auvtune.errors import ConfigError, ModelError
from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.sampled_pid import as_sampled_pid
from auvtune.sim.kernel import LANES, _run_block, _simulate_blocks
from auvtune.sim.metrics import RECOVERY_BAND

__all__ = ["Scenarios", "BatchResult", "held_command_response", "set_threads",
           "simulate_batch", "threads_per_worker"]

_COST_ORDER = ("iae", "ise", "itae", "itse", "control_tv", "control_rms")

# |e| beyond this multiple of the scenario's scale counts as divergence (see auvtune.sim.cost)
ERROR_BOUND_FACTOR = 1e3


@dataclass(frozen=True)
class Scenarios:
    """Reference and disturbance signals on a shared time grid.

    Attributes
    ----------
    time : (T,) ndarray [s]
    reference : (S, T) ndarray, in the loop output's unit
    disturbance : (S, T) ndarray, in the disturbance input's unit
    names : list of str, one per scenario
    error_bound : float
        |e| above which a run counts as diverged.
    noise : (S, T) ndarray or None
        Sensor noise added to the measured output (the controller's input only; the costs
        are of the true error r - y).
    step_index : int
        Sample of the disturbance (current) step that recovery times are measured from;
        -1 when the scenarios have no step.
    noise_std : float
        The std [m/s or rad] that ``noise`` was drawn with (0 without noise).
    current : (S, T) ndarray or None
        The ocean current [m/s] alone (the velocity loop's disturbance may add waves as an
        equivalent current), for the quadratic surge drag's water speed ``u - u_c``; ``None``:
        no current.
    """

    time: np.ndarray
    reference: np.ndarray
    disturbance: np.ndarray
    names: list[str]
    error_bound: float
    noise: np.ndarray | None = None
    step_index: int = -1
    noise_std: float = 0.0
    current: np.ndarray | None = None


@dataclass(frozen=True)
class BatchResult:
    """Costs ``(P, S)`` of every candidate on every scenario, and optional trajectories.

    ``costs`` holds ``iae, ise, itae, itse``, ``control_tv``, the total variation of the
    actuator command [actuator unit], and ``control_rms``, its root mean square [actuator
    unit]. ``recovery_time`` [s] runs from the disturbance step to the last sample at which
    |e| was outside 2 % of |r| plus one sample (0 if it never left the band, ``inf`` if it
    is still outside at the end or diverged; NaN without a step).
    """

    costs: dict[str, np.ndarray]
    diverged: np.ndarray
    divergence_time: np.ndarray
    recovery_time: np.ndarray | None = None
    outputs: np.ndarray | None = None
    controls: np.ndarray | None = None


def _recovery_time(last_outside, diverged, step_index, steps, dt) -> np.ndarray:
    """Recovery time [s] from the kernel's last sample outside the 2 % band after the step at
    ``step_index`` (one for all rows, or one per row; NaN where it is -1: no step)."""
    step_index = np.asarray(step_index)
    recovery = np.where(last_outside < 0, 0.0, (last_outside + 1 - step_index) * dt)
    recovery = np.where(diverged | (last_outside == steps - 1), np.inf, recovery)
    return np.where(step_index < 0, np.nan, recovery)


def set_threads(threads: int | None) -> int:
    """Use ``threads`` cores for the evaluator (``None``: all that numba may use, i.e. the
    cores or the environment variable ``NUMBA_NUM_THREADS``); returns the number in use.

    The results do not depend on it: rows never share a sum.

    Raises
    ------
    ConfigError
        Unless ``1 <= threads <= NUMBA_NUM_THREADS``.
    """
    most = numba.config.NUMBA_NUM_THREADS
    if threads is None:
        threads = most
    if not 1 <= threads <= most:
        raise ConfigError(f"--threads must be between 1 and {most} (the cores, or "
                          f"NUMBA_NUM_THREADS), got {threads}")
    numba.set_num_threads(threads)
    return threads


def threads_per_worker(workers: int) -> int:
    """Evaluator threads for each of ``workers`` processes on this machine: numba's threads
    (the cores, by default) shared out, at least one."""
    return max(1, numba.config.NUMBA_NUM_THREADS // workers)


def _stack(models: Sequence[DiscreteLoop]) -> tuple[np.ndarray, ...]:
    """The plants' matrices zero-padded to the largest order, one leading index per plant,
    and each plant's surge-drag coefficients ``(g, U)`` (zeros: none)."""
    if len({m.dt for m in models}) != 1:
        raise ModelError("simulate_batch: all plants need the same sample time dt")
    count, n_max = len(models), max(m.ad.shape[0] for m in models)
    ad = np.zeros((count, n_max, n_max))
    vectors = np.zeros((3, count, n_max))
    first = np.zeros((count, n_max), dtype=np.int64)
    for p, m in enumerate(models):
        n = m.ad.shape[0]
        ad[p, :n, :n] = m.ad
        vectors[:, p, :n] = m.bu, m.bd, m.c
        first[p, :n] = m.first_column
    order = np.array([m.ad.shape[0] for m in models], dtype=np.int64)
    lower, upper = np.array([m.bounds for m in models], dtype=float).T.copy()
    drag = np.array([m.surge_drag.kernel_coefficients() if m.surge_drag is not None
                     else (0.0, 0.0) for m in models], dtype=float)
    return ad, first, order, vectors[0], vectors[1], vectors[2], lower, upper, drag


def simulate_batch(
    model: DiscreteLoop | Sequence[DiscreteLoop],
    gains: np.ndarray,
    scenarios: Scenarios,
    *,
    filter_bandwidth: float,
    saturate: bool = True,
    record: bool = False,
    setpoint_weight: float = 1.0,
    derivative: str = "error",
    antiwindup: str = "clamp",
    tracking_time: float = 1.0,
    discretisation: str = "step-invariant",
) -> BatchResult:
    """Simulate ``P`` gain sets on ``S`` scenarios (and ``K`` plants) together.

    All rows run in one compiled, multi-threaded call (see :func:`set_threads`; a single
    block of :data:`LANES` rows runs in the calling thread); each row's result is
    bit-identical whatever the thread count and the other rows.

    Parameters
    ----------
    model : DiscreteLoop or sequence of DiscreteLoop
        One loop plant, or ``K`` plants sharing ``dt`` (e.g. a nominal and perturbed
        vehicles, or operating points). Plants of different order are zero-padded; each is
        stepped with its own order and Schur structure. With a sequence, every array of
        the result gains a plant axis: ``(P, K, S)`` instead of ``(P, S)``.
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    scenarios : Scenarios
    filter_bandwidth : float or SampledPID
        Derivative filter N [rad/s] (step-invariant), or the controller's discretisation.
    saturate : bool
        Clip the command at the plant's ``[lower, upper]`` (:attr:`DiscreteLoop.bounds`)
        with anti-windup; off gives the linear loop.
    record : bool
        Keep the output and control histories ``(P, S, T)`` (NaN after divergence).
    setpoint_weight : float
        b of the proportional term Kp (b r - y); 1 is the error.
    derivative : {"error", "measurement"}
        What the derivative term differentiates: the error r - y, or -y (no kick on a
        reference step). ``"error"`` with ``b = 1`` is the textbook parallel PID.
    antiwindup : {"clamp", "backcalc"}
        Clamping (conditional integration), or back-calculation with tracking time
        ``tracking_time`` [s] (continuous in the gains; docs/model.md, "The sampled
        controller").
    discretisation : str
        The derivative filter's (:data:`auvtune.loop.sampled_pid.DISCRETISATIONS`) when
        ``filter_bandwidth`` is a number.
    """
    models = [model] if isinstance(model, DiscreteLoop) else list(model)
    if not models:
        raise ModelError("simulate_batch: no plant given")
    if antiwindup not in ("clamp", "backcalc") or not tracking_time > 0:
        raise ModelError(f"simulate_batch: antiwindup {antiwindup!r} with tracking time "
                         f"{tracking_time!r}: expected clamp or backcalc, and a time > 0 s")
    dt = models[0].dt
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    n_plants = len(models)
    steps = scenarios.time.size
    # a plant's rows q = s * P + i, padded to whole blocks with copies of row 0 (dropped)
    used = n_scen * n_cand
    width = -(-used // LANES) * LANES
    q = np.arange(width)
    q[used:] = 0
    scenario, candidate = np.divmod(q, n_cand)
    rows = n_plants * width
    costs = np.zeros((rows, len(_COST_ORDER)))
    diverged = np.zeros(rows, dtype=np.bool_)
    divergence_step = np.full(rows, steps, dtype=np.int64)
    shape_rec = (rows, steps) if record else (1, 1)
    outputs = np.zeros(shape_rec)
    controls = np.zeros(shape_rec)
    noisy = scenarios.noise is not None
    noise = np.ascontiguousarray(scenarios.noise) if noisy else np.zeros((1, 1))
    last_outside = np.full(rows, -1, dtype=np.int64)
    plants = _stack(models)
    dragged = bool(plants[-1][:, 0].any())  # a plant with the quadratic surge drag
    current = (np.ascontiguousarray(scenarios.current) if scenarios.current is not None
               else np.zeros(scenarios.reference.shape if dragged else (1, 1)))
    kernel = _simulate_blocks if rows > LANES else partial(_run_block, 0, 1)  # one block
    pid = as_sampled_pid(filter_bandwidth, dt, discretisation)
    law = pid.law(setpoint_weight=float(setpoint_weight), derivative=derivative,
                  saturate=saturate, antiwindup=antiwindup, tracking_time=tracking_time)
    kernel(plants, pid.kernel_gains(gains[candidate]), scenario, law,
           (np.ascontiguousarray(scenarios.reference),
            np.ascontiguousarray(scenarios.disturbance), noise, noisy, current),
           (float(scenarios.error_bound), int(scenarios.step_index), RECOVERY_BAND), record,
           (costs, diverged, divergence_step, last_outside, outputs, controls))
    costs[:, 5] = np.sqrt(costs[:, 5] / steps)
    recovery = _recovery_time(last_outside, diverged, scenarios.step_index, steps, dt)

    def arrange(values: np.ndarray) -> np.ndarray:
        """Kernel rows (K, width, ...) -> (P, K, S, ...), or (P, S, ...) for one plant."""
        values = values.reshape(n_plants, width, *values.shape[1:])[:, :used]
        values = np.moveaxis(values.reshape(n_plants, n_scen, n_cand, *values.shape[2:]), 2, 0)
        return np.ascontiguousarray(values[:, 0] if isinstance(model, DiscreteLoop) else values)

    return BatchResult(
        costs={name: arrange(costs[:, i]) for i, name in enumerate(_COST_ORDER)},
        diverged=arrange(diverged),
        divergence_time=arrange(divergence_step * dt),
        recovery_time=arrange(recovery),
        outputs=arrange(outputs) if record else None,
        controls=arrange(controls) if record else None,
    )


def held_command_response(model: DiscreteLoop, command: float,
                          scenarios: Scenarios) -> np.ndarray:
    """Outputs ``(S, T)`` of the plant under a constant ``command`` (no controller), every
    scenario at once, with the plant's surge drag as the evaluator steps it.

    The loop from rest, ``x+ = Ad x + bu u + bd (d + dX / -X_u)``, ``y = c x``, the
    correction ``dX`` of :mod:`auvtune.loop.surge_drag` (none without ``model.surge_drag``)
    from the output and the scenario's current at each sample's start, as the kernel.
    """
    disturbance = scenarios.disturbance
    current = (scenarios.current if scenarios.current is not None
               else np.zeros_like(disturbance))
    state = np.zeros((disturbance.shape[0], model.ad.shape[0]))
    outputs = np.empty(disturbance.shape)
    for k in range(disturbance.shape[1]):
        outputs[:, k] = y = state @ model.c
        d = disturbance[:, k]
        if model.surge_drag is not None:
            d = d + model.surge_drag.force(y - current[:, k]) / -model.surge_drag.X_u
        state = state @ model.ad.T + command * model.bu + d[:, None] * model.bd
    return outputs
