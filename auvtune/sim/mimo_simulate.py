"""Batched simulation of the velocity and roll loops closed together (two PIDs, one fin).

Every candidate of a population runs on every scenario of both loops in one compiled,
multi-threaded call (numba, one row per candidate-scenario pair, rows in parallel). Each
PID step is the single-loop kernel's (:mod:`auvtune.sim.kernel`), read from the same
controller record (:data:`auvtune.loop.sampled_pid.LAW_FIELDS`): the controller sees the
measurement ``y + n`` (each output's own sensor noise), parallel PID on ``r - y - n`` with
the derivative filter, saturation at each command's own range with clamping or
back-calculation anti-windup, the error held at its bound once the loop diverged, and the
integral costs of the true error ``r - y`` accumulated by the rectangle rule. The velocity
scenarios' surge row carries the hull's quadratic surge drag as the single velocity loop
steps it (:mod:`auvtune.loop.surge_drag`: the correction as an equivalent current, from the
true speed and the current at each sample's start); the roll scenarios, whose speed is a
deviation from trim, keep the linear drag as the single roll loop does. Setpoint weighting
and the derivative on the measurement are single-loop options only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from auvtune.loop.mimo import DiscreteJoint
from auvtune.loop.sampled_pid import as_sampled_pid, read_law
from auvtune.loop.surge_drag import SurgeDrag, drag_current
from auvtune.sim.scenarios import noise_record
from auvtune.sim.simulate import Scenarios

__all__ = ["JointScenarios", "JointBatchResult", "joint_scenarios", "simulate_joint"]

_COSTS = ("iae", "ise", "itae", "itse", "control_tv")


@dataclass(frozen=True)
class JointScenarios:
    """The velocity loop's scenarios followed by the roll loop's, for both loops at once.

    Attributes
    ----------
    time : (T,) ndarray [s]
    reference, disturbance : (S, 2, T) ndarray
        ``[u, phi]`` references [m/s, rad] and ``[u_c, K_wave]`` disturbances [m/s, N*m].
        A velocity scenario keeps the roll reference and the waves at zero; a roll scenario
        keeps the speed reference (a deviation from trim) and the current at zero.
    owner : (S,) ndarray of int
        0 for a velocity scenario, 1 for a roll scenario.
    names : list of str
    error_bound : (2,) ndarray
        Each loop's divergence bound (its single-loop scenarios').
    noise : (S, 2, T) ndarray or None
        Sensor noise ``[speed, roll]`` [m/s, rad] added to each measured output (the
        controllers' inputs only); ``None`` without noise.
    noise_std : (2,) ndarray
        The std of each output's noise [m/s, rad] (0 without).
    current : (S, T) ndarray or None
        The ocean current [m/s] alone on each scenario (the velocity loop's
        :attr:`~auvtune.sim.simulate.Scenarios.current`, zero on the roll scenarios), for
        the quadratic surge drag's water speed ``u - u_c``; ``None``: no current.
    """

    time: np.ndarray
    reference: np.ndarray
    disturbance: np.ndarray
    owner: np.ndarray
    names: list[str]
    error_bound: np.ndarray
    noise: np.ndarray | None = None
    noise_std: np.ndarray = field(default_factory=lambda: np.zeros(2))
    current: np.ndarray | None = None


def joint_scenarios(velocity: Scenarios, roll: Scenarios,
                    rng: np.random.Generator | None = None) -> JointScenarios:
    """Stack the two loops' own scenarios (built as their single-loop runs build them).

    Each loop's own scenarios keep its single run's sensor-noise record bit for bit; the
    other output's noise on them (the roll sensor during the current steps, the speed
    sensor in the waves) is drawn from ``rng`` with that sensor's std, velocity scenarios
    first (:func:`auvtune.sim.scenarios.noise_record`). Every candidate meets the same
    records."""
    if velocity.time.shape != roll.time.shape or not np.array_equal(velocity.time, roll.time):
        raise ValueError("joint_scenarios: both loops need the same time grid")
    counts = (velocity.reference.shape[0], roll.reference.shape[0])
    steps = velocity.time.size
    reference = np.zeros((sum(counts), 2, steps))
    disturbance = np.zeros_like(reference)
    reference[:counts[0], 0], disturbance[:counts[0], 0] = velocity.reference, velocity.disturbance
    reference[counts[0]:, 1], disturbance[counts[0]:, 1] = roll.reference, roll.disturbance
    names = [f"velocity: {n}" for n in velocity.names] + [f"roll: {n}" for n in roll.names]
    current = None
    if velocity.current is not None:
        current = np.zeros((sum(counts), steps))
        current[:counts[0]] = velocity.current
    std = np.array([velocity.noise_std, roll.noise_std], dtype=float)
    noise = None
    if std.any():
        if rng is None:
            raise ValueError("joint_scenarios: noisy scenarios need rng for the other "
                             "output's noise")
        noise = np.zeros_like(reference)
        for rows, own, other in ((slice(0, counts[0]), velocity, 1),
                                 (slice(counts[0], None), roll, 0)):
            if own.noise is not None:
                noise[rows, 1 - other] = own.noise
            drawn = noise_record(std[other], own.reference.shape[0], steps, rng)
            if drawn is not None:
                noise[rows, other] = drawn
    return JointScenarios(time=velocity.time, reference=reference, disturbance=disturbance,
                          owner=np.repeat([0, 1], counts), names=names,
                          error_bound=np.array([velocity.error_bound, roll.error_bound]),
                          noise=noise, noise_std=std, current=current)


@dataclass(frozen=True)
class JointBatchResult:
    """Per loop costs ``(P, S, 2)`` and divergence, optional histories ``(P, S, 2, T)``.

    ``costs`` holds ``iae, ise, itae, itse`` of each loop's error and ``control_tv``, the
    total variation of each command; ``diverged`` and ``divergence_time`` [s] are per loop.
    """

    costs: dict[str, np.ndarray]
    diverged: np.ndarray
    divergence_time: np.ndarray
    outputs: np.ndarray | None = None
    controls: np.ndarray | None = None


@njit(cache=True, parallel=True)
def _simulate_rows(ad, bu, bd, c, limits, gains, candidate, scenario, law, reference,
                   disturbance, noise, noisy, drag_gain, cruise, current, bounds, record,
                   costs, diverged, dead_at, outputs, controls):  # pragma: no cover - numba
    """Step each row (a candidate-scenario pair) through the horizon; see the module.
    ``gains`` (P, 6) are ``[kp, ki, K_d g]`` of each loop, ``limits`` (S, 2, 2) each
    command's range on each scenario, ``law`` the controller's
    coefficient record (:data:`auvtune.loop.sampled_pid.LAW_FIELDS`; its dt, decay,
    saturation, back-calculation and tracking gain are read); ``noise`` (S, 2, T) is read
    when ``noisy``; ``drag_gain`` (S,) is each scenario's surge-drag gain g [s/m] (0: the
    linear drag) with the cruise speed ``cruise`` U [m/s] and ``current`` (S, T) [m/s]
    read where it is not 0."""
    dt, decay, _, _, saturate, backcalc, tracking_gain = read_law(law)
    n = ad.shape[0]
    steps = reference.shape[2]
    for row in prange(candidate.size):
        p, s = candidate[row], scenario[row]
        g = drag_gain[s]
        x = np.zeros(n)
        x_next = np.zeros(n)
        y = np.zeros(2)
        u = np.zeros(2)
        u_previous = np.zeros(2)
        integral = np.zeros(2)
        filt = np.zeros(2)
        dead = np.zeros(2, dtype=np.bool_)
        for loop in range(2):
            dead_at[row, loop] = steps
        for k in range(steps):
            t = k * dt
            for loop in range(2):
                kp = gains[p, 3 * loop]
                ki = gains[p, 3 * loop + 1]
                kdn = gains[p, 3 * loop + 2]
                bound = bounds[loop]
                e = reference[s, loop, k] - y[loop]
                gone = dead[loop] | (not (abs(e) <= bound))  # also catches NaN and inf
                if gone and not dead[loop]:
                    dead_at[row, loop] = k
                dead[loop] = gone
                e = bound if gone else e
                # the controller's error, on the measurement (the single-loop kernel's law)
                y_m = y[loop] + noise[s, loop, k] if noisy else y[loop]
                e_m = bound if gone else reference[s, loop, k] - y_m
                # clamping keeps the error's integral I, back-calculation the term ki I
                i_term = integral[loop] if backcalc else ki * integral[loop]
                v = kp * e_m + i_term + kdn * (e_m - filt[loop])
                lower, upper = limits[s, loop, 0], limits[s, loop, 1]
                if saturate:
                    v_sat = min(max(v, lower), upper)
                    if backcalc:
                        integral[loop] += dt * (ki * e_m + tracking_gain * (v_sat - v))
                    elif not (((v > upper) & (e_m > 0.0)) | ((v < lower) & (e_m < 0.0))):
                        integral[loop] += e_m * dt
                    v = v_sat
                else:
                    integral[loop] += dt * ki * e_m if backcalc else e_m * dt
                filt[loop] = decay * filt[loop] + (1.0 - decay) * e_m
                ae = abs(e)
                costs[row, loop, 0] += ae * dt
                costs[row, loop, 1] += e * e * dt
                costs[row, loop, 2] += t * ae * dt
                costs[row, loop, 3] += t * e * e * dt
                if not gone and k > 0:
                    costs[row, loop, 4] += abs(v - u_previous[loop])
                u_previous[loop] = v
                u[loop] = v
                if record:
                    outputs[row, loop, k] = np.nan if gone else y[loop]
                    controls[row, loop, k] = np.nan if gone else v
            d_0 = disturbance[s, 0, k]
            if g != 0.0:  # held over the sample, from the true speed at its start
                u_r = y[0] - current[s, k]
                d_0 = d_0 + drag_current(u_r, g, cruise)
            for i in range(n):
                acc = bu[i, 0] * u[0] + bu[i, 1] * u[1] + bd[i, 0] * d_0 + \
                    bd[i, 1] * disturbance[s, 1, k]
                for j in range(n):
                    acc += ad[i, j] * x[j]
                x_next[i] = acc
            for loop in range(2):
                acc = 0.0
                for i in range(n):
                    acc += c[loop, i] * x_next[i]
                y[loop] = acc
            x, x_next = x_next, x
        for loop in range(2):
            diverged[row, loop] = dead[loop]


def simulate_joint(model: DiscreteJoint, gains: np.ndarray, scenarios: JointScenarios, *,
                   filter_bandwidth: float, saturate: bool = True,
                   record: bool = False, bounds: np.ndarray | None = None,
                   antiwindup: str = "clamp", tracking_time: float = 1.0,
                   surge_drag: SurgeDrag | None = None) -> JointBatchResult:
    """Simulate ``P`` joint gain sets ``[kp_v, ki_v, kd_v, kp_r, ki_r, kd_r]`` on every scenario.

    Parameters
    ----------
    model : DiscreteJoint
    gains : (P, 6) ndarray
        Velocity gains [N per m/s, ...] then roll gains [N*m per rad, ...].
    scenarios : JointScenarios
    filter_bandwidth : float or SampledPID
        Derivative filter N [rad/s] of both PIDs (step-invariant), or their discretisation.
    saturate : bool
        Clip each command at its limit with anti-windup; off gives the linear loop.
    record : bool
        Keep the output and command histories ``(P, S, 2, T)`` (NaN after divergence).
    bounds : (2, 2) or (S, 2, 2) ndarray, optional
        Each command's range ``[lower, upper]`` [N, N*m] (``lower <= 0 <= upper``, e.g. the
        fin's thrust range as flown), for every scenario or per scenario (a command that is
        a deviation from trim on some scenarios has its range shifted there);
        ``+-model.limits`` by default.
    antiwindup, tracking_time : str, float
        ``"clamp"`` or ``"backcalc"`` with its tracking time Tt [s], both loops alike (as
        :func:`auvtune.sim.simulate.simulate_batch`).
    surge_drag : SurgeDrag, optional
        The hull's quadratic surge drag on the velocity scenarios (the single velocity
        loop's :attr:`~auvtune.loop.discrete.DiscreteLoop.surge_drag`); ``None``: the
        linear drag ``X_u u_r`` everywhere.

    The scenarios' sensor noise, if any, is on both measurements. Each row's result is the
    same whatever the thread count: rows share nothing.
    """
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    if gains.ndim != 2 or gains.shape[1] != 6:
        raise ValueError(f"joint gains must have shape (P, 6), got {gains.shape}")
    pid = as_sampled_pid(filter_bandwidth, model.dt)
    kernel_gains = pid.kernel_gains(gains.reshape(-1, 2, 3)).reshape(-1, 6)  # Kd g
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    steps = scenarios.time.size
    scenario, candidate = np.divmod(np.arange(n_cand * n_scen), n_cand)
    rows = candidate.size
    costs = np.zeros((rows, 2, len(_COSTS)))
    diverged = np.zeros((rows, 2), dtype=np.bool_)
    dead_at = np.zeros((rows, 2), dtype=np.int64)
    shape = (rows, 2, steps) if record else (1, 2, 1)
    outputs, controls = np.zeros(shape), np.zeros(shape)
    limits = np.asarray(model.limits, dtype=float)
    ranges = (np.column_stack([-limits, limits]) if bounds is None
              else np.asarray(bounds, dtype=float))
    ranges = np.ascontiguousarray(np.broadcast_to(ranges, (n_scen, 2, 2)))
    noisy = scenarios.noise is not None
    law = pid.law(saturate=saturate, antiwindup=antiwindup, tracking_time=tracking_time)
    drag_gain, cruise = (0.0, 0.0) if surge_drag is None else surge_drag.kernel_coefficients()
    drag_gains = np.where(scenarios.owner == 0, drag_gain, 0.0)  # the velocity scenarios'
    current = (np.zeros((1, 1)) if surge_drag is None
               else np.ascontiguousarray(scenarios.current) if scenarios.current is not None
               else np.zeros((n_scen, steps)))
    _simulate_rows(model.ad, model.bu, model.bd, model.c, ranges,
                   kernel_gains, candidate, scenario, law,
                   np.ascontiguousarray(scenarios.reference),
                   np.ascontiguousarray(scenarios.disturbance),
                   np.ascontiguousarray(scenarios.noise) if noisy else np.zeros((1, 2, 1)),
                   noisy, drag_gains, float(cruise), current,
                   np.asarray(scenarios.error_bound, dtype=float), record, costs, diverged,
                   dead_at, outputs, controls)

    def arrange(values: np.ndarray) -> np.ndarray:
        """Rows ``s * P + p`` -> ``(P, S, ...)``."""
        return np.ascontiguousarray(np.swapaxes(
            values.reshape(n_scen, n_cand, *values.shape[1:]), 0, 1))

    return JointBatchResult(
        costs={name: arrange(costs[:, :, i]) for i, name in enumerate(_COSTS)},
        diverged=arrange(diverged), divergence_time=arrange(dead_at * model.dt),
        outputs=arrange(outputs) if record else None,
        controls=arrange(controls) if record else None)
