"""Loop-at-a-time margins of the joint velocity-roll loop: each loop broken at its plant
input with the other loop closed (Skogestad & Postlethwaite, *Multivariable Feedback
Control*, 2nd ed., on decentralised control: the margins of one loop with the others in
place).

Breaking loop i at its command, with loop j closed by its sampled PID ``c_j``, leaves the
scalar plant ``g_ii - g_ij c_j g_ji / (1 + c_j g_jj)`` of :mod:`auvtune.loop.mimo` as a
state-space loop plant (:func:`broken_loop`): the joint ZOH plant (its latency included)
with loop j's PID states ``[I_j, f_j]`` appended and closed, driven by command i and
measured by output i. Closing it with loop i's own PID is the joint sampled loop again, so
its spectral radius is the joint one, and every figure of the single loop's sampled
analysis applies to it unchanged: the margins of :func:`auvtune.loop.sampled.sampled_margins`
(:func:`loop_margins`, the verdict's) and the GA's screening of
:func:`auvtune.loop.screening.constraint_metrics` (:func:`loop_delay_margins`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.frequency import controller_response
from auvtune.loop.mimo import DiscreteJoint, JointOnGrid, joint_closed_loop_matrices, seen_plant
from auvtune.loop.pid import PIDGains
from auvtune.loop.sampled import sampled_margins
from auvtune.loop.screening import PlantOnGrid, constraint_metrics

__all__ = ["MARGINS", "broken_loop", "loop_delay_margins", "loop_margins"]

# the figures of auvtune.loop.sampled.SampledMargins that loop_margins gives for each loop
MARGINS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "crossover_rad_s")


def broken_loop(model: DiscreteJoint, gains: np.ndarray, filter_bandwidth, loop: int,
                bounds: tuple[float, float] | None = None, latency: int = 0) -> DiscreteLoop:
    """Loop ``loop``'s plant (0 velocity, 1 roll) with the other loop closed by its PID.

    Parameters
    ----------
    model : DiscreteJoint
        The joint ZOH plant, latency included (:func:`auvtune.tuning.joint_search.with_latency`).
    gains : (6,) array
        Velocity ``kp, ki, kd``, then roll's; loop ``loop``'s own are not used.
    filter_bandwidth : float or SampledPID
        Both loops' derivative filter N [rad/s], or the run's discretised PID.
    loop : int
        The loop broken at its command.
    bounds : (float, float), optional
        Its command's range [actuator unit] (``model.limits`` symmetric by default).
    latency : int
        The latency in ``model`` [samples], recorded on the result.

    Returns
    -------
    DiscreteLoop
        State ``[x, I_j, f_j]`` in real Schur form: command ``loop`` in, output ``loop``
        out (no disturbance input: ``bd`` is zero).
    """
    gains = np.array(gains, dtype=float).reshape(1, 6)
    return _in_schur_form(model, _broken_matrices(model, gains, filter_bandwidth, loop)[0],
                          loop, bounds, latency)


def _broken_matrices(model: DiscreteJoint, gains: np.ndarray, filter_bandwidth,
                     loop: int) -> np.ndarray:
    """State matrices ``(P, n + 2, n + 2)`` of the plant ``[x, I_j, f_j]`` with loop j
    closed: the joint closed loop with loop ``loop``'s gains zero (its PID states then drive
    nothing and are dropped)."""
    opened = np.array(gains, dtype=float)
    opened[:, 3 * loop:3 * loop + 3] = 0.0
    n, other = model.ad.shape[0], 1 - loop
    keep = [*range(n), n + 2 * other, n + 2 * other + 1]
    return joint_closed_loop_matrices(model, opened, filter_bandwidth)[:, keep][:, :, keep]


def _in_schur_form(model: DiscreteJoint, ad: np.ndarray, loop: int, bounds, latency: int
                   ) -> DiscreteLoop:
    """The :class:`DiscreteLoop` of state matrix ``ad`` driven by command ``loop`` and
    measured by output ``loop``, in real Schur form (as :func:`auvtune.loop.discrete.discretise`
    leaves a loop plant)."""
    bu = np.concatenate([model.bu[:, loop], np.zeros(2)])
    c = np.concatenate([model.c[loop], np.zeros(2)])
    schur, z = scipy.linalg.schur(ad, output="real")
    schur = np.triu(schur, -1)  # rounding below the quasi-triangle is exactly zero
    first = [i - 1 if i > 0 and schur[i, i - 1] != 0.0 else i for i in range(len(schur))]
    limit = float(model.limits[loop])
    low, high = (-limit, limit) if bounds is None else bounds
    return DiscreteLoop(ad=np.ascontiguousarray(schur), bu=z.T @ bu, bd=np.zeros(len(bu)),
                        c=z.T @ c, dt=model.dt, limit=max(abs(low), abs(high)),
                        first_column=np.array(first, dtype=np.int64), lower=float(low),
                        upper=float(high), latency=int(latency))


def loop_margins(model: DiscreteJoint, gains: np.ndarray, filter_bandwidth
                 ) -> dict[str, np.ndarray]:
    """Each loop's gain margin [dB], phase margin [deg], delay margin [s] and gain crossover
    [rad/s] with the other loop closed, ``(P, 2)`` each (:data:`MARGINS`), by
    :func:`auvtune.loop.sampled.sampled_margins` on :func:`broken_loop` (its conventions:
    crossings exact, the delay margin 0 where the joint loop is unstable)."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    out = {name: np.empty((gains.shape[0], 2)) for name in MARGINS}
    for p, row in enumerate(gains):
        for i in range(2):
            found = sampled_margins(broken_loop(model, row, filter_bandwidth, i),
                                    PIDGains(*row[3 * i:3 * i + 3]), filter_bandwidth)
            for name in MARGINS:
                out[name][p, i] = getattr(found, name)
    return out


def loop_delay_margins(grid: JointOnGrid, gains: np.ndarray, filter_bandwidth,
                       rows: np.ndarray | None = None) -> np.ndarray:
    """Each loop's delay margin [s] with the other loop closed ``(P, 2)``, by the GA's
    screening (:func:`auvtune.loop.screening.constraint_metrics`) on :func:`broken_loop`;
    only for the candidates ``rows`` (a boolean mask; all by default), NaN elsewhere.

    The broken loop's response on the grid is the joint plant's, prepared once per run
    (``grid``), with the other loop closed (:func:`auvtune.loop.mimo.seen_plant`); each
    candidate's plant is put in complex triangular form (one Schur decomposition) only for
    the screening's refinement of its crossings.
    """
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    out = np.full((gains.shape[0], 2), np.nan)
    chosen = np.arange(gains.shape[0]) if rows is None else np.flatnonzero(rows)
    if chosen.size == 0:
        return out
    model, omega = grid.model, grid.omega
    pairs = gains[chosen].reshape(-1, 2, 3)
    for i in range(2):
        other = controller_response(pairs[:, 1 - i], filter_bandwidth, model.dt, omega)
        seen = seen_plant(grid.response[None], other, i)  # (P, W)
        matrices = _broken_matrices(model, gains[chosen], filter_bandwidth, i)
        bu = np.concatenate([model.bu[:, i], np.zeros(2)])
        c = np.concatenate([model.c[i], np.zeros(2)])
        dense = np.zeros(bu.size, dtype=np.int64)  # no zeros to skip: not in Schur form
        for k, p in enumerate(chosen):
            # the screening reads the plant's closed loop and the triangular form given here
            plant = DiscreteLoop(ad=matrices[k], bu=bu, bd=np.zeros(bu.size), c=c,
                                 dt=model.dt, limit=float(model.limits[i]), first_column=dense)
            t, unitary = scipy.linalg.schur(matrices[k], output="complex")
            prepared = PlantOnGrid(model=plant, omega=omega, schur=(
                t, unitary.conj().T @ bu, c @ unitary), response=seen[k])
            found = constraint_metrics(prepared, pairs[k:k + 1, i], filter_bandwidth,
                                       figures=("delay_margin_s",))
            out[p, i] = found["delay_margin_s"][0]
    return out
