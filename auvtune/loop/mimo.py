"""The velocity and roll loops closed together on the caudal fin (two inputs, two outputs).

Both loops of :mod:`auvtune.loop.plants` drive the same fin: the velocity PID its force
command ``F_a_cmd`` and the roll PID its torque command ``tau_a_cmd``. Each single loop's
plant is the coupled fin-hull model with the other command held at zero; here both
commands are inputs at once:

.. math::

    \\begin{bmatrix} u \\\\ \\phi \\end{bmatrix} = G(s)
    \\begin{bmatrix} F_{a,cmd} \\\\ \\tau_{a,cmd} \\end{bmatrix}
    + G_d(s) \\begin{bmatrix} u_c \\\\ K_{wave} \\end{bmatrix}

The sampled closed loop is the zero-order hold of that plant with both sampled PIDs of
:mod:`auvtune.loop.pid` exactly as the simulator steps them (no saturation): for loop i,
``u_i = (K_p + K_d N) e_i + K_i I_i - K_d N f_i``, ``I_i+ = I_i + dt e_i``,
``f_i+ = a f_i + (1 - a) e_i``, ``e_i = r_i - y_i``, with ``a`` and ``N`` the
:class:`auvtune.loop.sampled_pid.SampledPID`'s ``decay`` and ``derivative_gain``.

Loop-at-a-time sensitivity: with loop j closed, loop i sees the plant
``g_ii - g_ij c_j g_ji / (1 + c_j g_jj)``, so ``L_i = c_i (g_ii - g_ij c_j g_ji /
(1 + c_j g_jj))`` and ``S_i = 1 / (1 + L_i)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg
import scipy.signal

from auvtune.loop.frequency import controller_response, frequency_grid
from auvtune.loop.plants import LoopPlant, build_loop
from auvtune.loop.sampled_pid import as_sampled_pid
from auvtune.model import PolePlacement, hull_surge_roll, inner_feedback, stabilised_caudal_fin
from auvtune.model.linalg import minimal_realisation
from auvtune.model.vehicle import Vehicle

__all__ = ["JOINT_LOOPS", "JointPlant", "DiscreteJoint", "build_joint_plant", "cruise_command",
           "discretise_joint",
           "joint_closed_loop_matrices", "joint_noise_rms", "joint_spectral_radius", "JointOnGrid",
           "joint_on_grid", "loop_at_a_time", "relative_gain_array", "scenario_ranges",
           "seen_plant"]

# a peak on the grid is refined by _ZOOM_ROUNDS rounds of _ZOOM_POINTS points between its
# neighbours (the single-loop screening refines by golden section instead)
_ZOOM_POINTS = 17
_ZOOM_ROUNDS = 3
_DOUBLINGS = 64  # Smith's doubling steps of joint_noise_rms, at most

JOINT_LOOPS = ("velocity", "roll")
COMMANDS = ("F_a_cmd", "tau_a_cmd")
OUTPUTS = ("u", "phi")
DISTURBANCES = ("u_c", "K_wave")


@dataclass(frozen=True)
class JointPlant:
    """The two-input, two-output caudal-fin/hull plant and its two single loops.

    Attributes
    ----------
    plant : control.StateSpace
        Inputs ``F_a_cmd [N], tau_a_cmd [N*m], u_c [m/s], K_wave [N*m]``; outputs
        ``u [m/s], phi [rad]``; no feed-through.
    loops : tuple of LoopPlant
        The velocity and roll loops of :func:`auvtune.loop.plants.build_loop` (their limits,
        units and wave loads), built on the same inner loop.
    """

    plant: ct.StateSpace
    loops: tuple[LoopPlant, LoopPlant]

    @property
    def limits(self) -> np.ndarray:
        """Saturation of each command, ``[max_force, max_torque]``."""
        return np.array([loop.limit for loop in self.loops])


def build_joint_plant(vehicle: Vehicle, inner: str | None = None,
                      placement: PolePlacement | None = None,
                      loops: tuple[LoopPlant, LoopPlant] | None = None) -> JointPlant:
    """Assemble the caudal fin (closed by its inner loop) and the hull with both commands;
    ``loops``: the single loops to keep (their limits and units) instead of building them
    (a perturbed vehicle keeps the nominal's actuators)."""
    placement = inner_feedback(vehicle, inner) if placement is None else placement
    parts = [stabilised_caudal_fin(vehicle, placement), hull_surge_roll(vehicle)]
    inputs = [*COMMANDS, *DISTURBANCES]
    plant = ct.interconnect(parts, inplist=inputs, inputs=inputs, outlist=list(OUTPUTS),
                            outputs=list(OUTPUTS), name="joint_plant", check_unused=False)
    if loops is None:
        loops = tuple(build_loop(vehicle, name, placement=placement) for name in JOINT_LOOPS)
    return JointPlant(plant=ct.ss(plant), loops=loops)


@dataclass(frozen=True)
class DiscreteJoint:
    """ZOH discretisation of the joint plant: ``x+ = ad x + bu u + bd d``, ``y = c x``.

    ``bu`` (n, 2) takes ``[F_a_cmd, tau_a_cmd]``, ``bd`` (n, 2) ``[u_c, K_wave]``, ``c``
    (2, n) gives ``[u, phi]``; ``limits`` (2,) are the commands' saturations.
    """

    ad: np.ndarray
    bu: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    dt: float
    limits: np.ndarray


def discretise_joint(joint: JointPlant, dt: float) -> DiscreteJoint:
    """Exact zero-order hold of the joint plant's minimal realisation (one matrix exponential)."""
    a, b, c = minimal_realisation(joint.plant.A, joint.plant.B, joint.plant.C)
    a_d, b_d, *_ = scipy.signal.cont2discrete((a, b, c, np.zeros((2, 4))), dt, "zoh")
    return DiscreteJoint(ad=np.ascontiguousarray(a_d), bu=np.ascontiguousarray(b_d[:, :2]),
                         bd=np.ascontiguousarray(b_d[:, 2:]), c=np.ascontiguousarray(c),
                         dt=dt, limits=joint.limits)


def cruise_command(model: DiscreteJoint, speed: float) -> float:
    """The thrust command [N] that holds ``speed`` [m/s] in steady state with no roll,
    from the joint plant's steady gain (its linear surge drag: the secant at cruise)."""
    n = model.ad.shape[0]
    steady = model.c @ np.linalg.solve(np.eye(n) - model.ad, model.bu)
    return float(np.linalg.solve(steady, [speed, 0.0])[0])


def scenario_ranges(model: DiscreteJoint, bounds, owner: np.ndarray,
                    trim_speed: float | None = None) -> np.ndarray:
    """Each scenario's ``(u_min, u_max)`` of both commands, ``(S, 2, 2)`` [N, N*m]: the loops'
    own ``bounds`` ``(2, 2)``; with ``trim_speed`` [m/s] (as flown: a range of the thrust
    itself) the velocity command's less the cruise trim on the roll loop's scenarios
    (``owner`` 1), which hold the speed and the thrust as deviations from cruise."""
    ranges = np.repeat(np.asarray(bounds, dtype=float)[None], len(owner), axis=0)
    if trim_speed is not None:
        ranges[np.asarray(owner) == 1, 0] -= cruise_command(model, trim_speed)
    return ranges


def _split(gains: np.ndarray) -> np.ndarray:
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    if gains.ndim != 2 or gains.shape[1] != 6:
        raise ValueError("joint gains must have shape (P, 6): velocity kp, ki, kd, then roll "
                         f"kp, ki, kd; got {gains.shape}")
    return gains.reshape(-1, 2, 3)


def joint_closed_loop_matrices(model: DiscreteJoint, gains: np.ndarray,
                               filter_bandwidth: float) -> np.ndarray:
    """State matrices ``(P, n + 4, n + 4)`` of the linear sampled joint closed loop.

    State ``[x, I_1, f_1, I_2, f_2]`` (plant, then each PID's integral and derivative filter);
    zero references. As for one loop (:func:`auvtune.loop.sampled.closed_loop_matrices`), a
    loop with ``K_i = 0`` has an integrator that no longer reaches its command: its
    eigenvalue 1 is unobservable and is replaced by 0.
    """
    pairs = _split(gains)
    count, n = pairs.shape[0], model.ad.shape[0]
    pid = as_sampled_pid(filter_bandwidth, model.dt)
    a = pid.decay
    m = np.zeros((count, n + 4, n + 4))
    m[:, :n, :n] = model.ad
    for i in range(2):
        kp, ki, kd = pairs[:, i].T
        kdn = pid.kdn(kd)
        b, c = model.bu[:, i], model.c[i]
        m[:, :n, :n] -= (kp + kdn)[:, None, None] * np.outer(b, c)[None]
        m[:, :n, n + 2 * i] = ki[:, None] * b
        m[:, :n, n + 2 * i + 1] = -kdn[:, None] * b
        m[:, n + 2 * i, :n] = -model.dt * c
        m[:, n + 2 * i, n + 2 * i] = np.where(ki != 0.0, 1.0, 0.0)
        m[:, n + 2 * i + 1, :n] = -(1.0 - a) * c
        m[:, n + 2 * i + 1, n + 2 * i + 1] = a
    return m


def joint_spectral_radius(model: DiscreteJoint, gains: np.ndarray,
                          filter_bandwidth: float) -> np.ndarray:
    """Largest |eigenvalue| ``(P,)`` of each candidate's joint closed loop; < 1 is stable."""
    matrices = joint_closed_loop_matrices(model, gains, filter_bandwidth)
    return np.abs(np.linalg.eigvals(matrices)).max(-1)


def joint_noise_rms(model: DiscreteJoint, gains: np.ndarray, filter_bandwidth,
                    sigma: np.ndarray) -> np.ndarray:
    """RMS of each command ``(P, 2)`` [N, N*m] from white sensor noise of std ``sigma``
    ``[speed, roll]`` [m/s, rad] on both measurements, both loops closed (linear sampled
    loop, the model's latency included); ``inf`` where the joint loop is not stable.

    With the noise n added to the measurements, ``e_i = -c_i x - n_i`` in the closed loop of
    :func:`joint_closed_loop_matrices` (matrix M), so ``s+ = M s + B_n n`` and
    ``u = C_u s + D_u n``: for loop i, ``B_n``'s column i is ``-[(K_p + K_d g) b_i, dt,
    1 - a]`` in its plant, integral and filter rows, ``C_u``'s row i ``[-(K_p + K_d g) c_i,
    K_i, -K_d g]`` and ``D_u = -diag(K_p + K_d g)``. The stationary covariance is
    ``D_u W D_u^T + C_u X C_u^T`` with ``X = M X M^T + B_n W B_n^T``, ``W = diag(sigma^2)``
    (the discrete Lyapunov equation), solved for all gain sets at once by Smith's doubling
    as :meth:`auvtune.loop.frequency.SampledLoop.noise_gain` solves it for one loop.
    """
    pairs = _split(gains)
    n = model.ad.shape[0]
    pid = as_sampled_pid(filter_bandwidth, model.dt)
    weight = np.asarray(sigma, dtype=float) ** 2  # diag(W)
    out = np.full((pairs.shape[0], 2), np.inf)
    a = joint_closed_loop_matrices(model, gains, pid)
    stable = np.abs(np.linalg.eigvals(a)).max(axis=-1) < 1.0
    if not stable.any():
        return out
    a, pairs = a[stable], pairs[stable]
    count = a.shape[0]
    direct = pairs[:, :, 0] + pid.kdn(pairs[:, :, 2])  # (count, 2)
    b_n, c_u = np.zeros((count, n + 4, 2)), np.zeros((count, 2, n + 4))
    for i in range(2):
        b_n[:, :n, i] = -direct[:, i, None] * model.bu[None, :, i]
        b_n[:, n + 2 * i, i], b_n[:, n + 2 * i + 1, i] = -model.dt, -(1.0 - pid.decay)
        c_u[:, i, :n] = -direct[:, i, None] * model.c[i][None]
        c_u[:, i, n + 2 * i], c_u[:, i, n + 2 * i + 1] = pairs[:, i, 1], -pid.kdn(pairs[:, i, 2])
    x = (b_n * weight) @ np.swapaxes(b_n, 1, 2)
    for _ in range(_DOUBLINGS):  # sum of M^k B_n W B_n^T M^kT, 2**k terms after k steps
        x = x + a @ x @ np.swapaxes(a, 1, 2)
        a = a @ a
        if not np.abs(a).max() > 1e-30:  # the remaining terms are below rounding
            break
    variance = direct**2 * weight + np.einsum("pij,pjk,pik->pi", c_u, x, c_u)
    out[stable] = np.sqrt(np.maximum(variance, 0.0))
    return out


@dataclass(frozen=True)
class JointOnGrid:
    """The joint plant's frequency response ``G(exp(j w dt))`` (W, 2, 2) on a grid ``omega``."""

    model: DiscreteJoint
    omega: np.ndarray
    response: np.ndarray


def joint_on_grid(model: DiscreteJoint, omega: np.ndarray | None = None) -> JointOnGrid:
    """Frequency response of the ZOH plant on ``omega`` (default
    :func:`auvtune.loop.sampled.frequency_grid`), computed once per run."""
    omega = frequency_grid(model.dt) if omega is None else np.asarray(omega, dtype=float)
    return JointOnGrid(model=model, omega=omega, response=_plant_response(model, omega))


def _plant_response(model: DiscreteJoint, omega: np.ndarray) -> np.ndarray:
    """``G(exp(j w dt))`` (..., 2, 2) at frequencies ``omega`` of any shape.

    Back substitution on the complex Schur form ``(zI - T) x = Z^H B_u``, vectorised over
    frequencies (as :mod:`auvtune.loop.sampled` does for one input): stable because T is
    unitarily similar to ``A_d``, and ``n^2 / 2`` array operations instead of a solve per
    frequency.
    """
    schur, unitary = scipy.linalg.schur(model.ad, output="real")
    t, unitary = scipy.linalg.rsf2csf(schur, unitary)
    b, c = unitary.conj().T @ model.bu, model.c @ unitary
    z = np.exp(1j * np.asarray(omega, dtype=float) * model.dt)[..., None]
    n = t.shape[0]
    x = [None] * n
    response = np.zeros((*z.shape[:-1], 2, 2), dtype=complex)
    for i in range(n - 1, -1, -1):
        acc = np.broadcast_to(b[i], (*z.shape[:-1], 2)).astype(complex)
        for j in range(i + 1, n):
            acc += t[i, j] * x[j]
        x[i] = acc / (z - t[i, i])
        response += c[:, i][:, None] * x[i][..., None, :]
    return response


def seen_plant(g: np.ndarray, other_controller: np.ndarray, loop: int) -> np.ndarray:
    """Loop ``loop``'s plant with the other loop closed, ``g_ii - g_ij c_j g_ji / (1 + c_j
    g_jj)``, from the plant response ``g`` (..., W, 2, 2) and ``c_j`` (..., W)."""
    i, j = loop, 1 - loop
    c_j = other_controller
    with np.errstate(divide="ignore", invalid="ignore"):
        return g[..., i, i] - g[..., i, j] * c_j * g[..., j, i] / (1.0 + c_j * g[..., j, j])


def _loop_gains(g: np.ndarray, controllers: list[np.ndarray]) -> np.ndarray:
    """``[L_1, L_2]`` stacked on axis 1, from the plant response ``g`` (P or 1, W, 2, 2) and
    both controllers' (P, W)."""
    with np.errstate(invalid="ignore"):
        return np.stack([controllers[i] * seen_plant(g, controllers[1 - i], i)
                         for i in range(2)], axis=1)


def _zoom(model, pairs, filter_bandwidth, omega, values, kind):
    """Refine each row's and loop's highest grid sample of |S| (``kind`` 0) or |T| (1) by
    successive local log-spaced grids, as the single loop's peaks are."""
    best_index = np.nanargmax(values, axis=-1)  # (P, 2)
    best = np.take_along_axis(values, best_index[..., None], -1)[..., 0]
    low = omega[np.maximum(best_index - 1, 0)]
    high = omega[np.minimum(best_index + 1, omega.size - 1)]
    steps = np.linspace(0.0, 1.0, _ZOOM_POINTS)
    for _ in range(_ZOOM_ROUNDS):
        w = low[..., None] * (high / low)[..., None] ** steps  # (P, 2, K)
        for i in range(2):
            controllers = [controller_response(pairs[:, k], filter_bandwidth, model.dt,
                                                w[:, i]) for k in range(2)]
            loop = _loop_gains(_plant_response(model, w[:, i]), controllers)[:, i]
            with np.errstate(divide="ignore", invalid="ignore"):
                sensitivity = 1.0 / (1.0 + loop)
                local = np.abs(sensitivity if kind == 0 else 1.0 - sensitivity)
            j = np.nanargmax(local, axis=-1)
            best[:, i] = np.fmax(best[:, i], np.take_along_axis(local, j[:, None], -1)[:, 0])
            low[:, i] = np.take_along_axis(w[:, i], np.maximum(j - 1, 0)[:, None], -1)[:, 0]
            high[:, i] = np.take_along_axis(w[:, i], np.minimum(j + 1, _ZOOM_POINTS - 1)[:, None],
                                            -1)[:, 0]
    return best


def loop_at_a_time(grid: JointOnGrid, gains: np.ndarray, filter_bandwidth: float
                   ) -> dict[str, np.ndarray]:
    """Each loop's loop gain with the other loop closed, and its peaks, for every candidate.

    Returns
    -------
    dict
        ``loop_gain`` (P, 2, W) complex: ``L_i`` of the module docstring on the grid;
        ``ms`` and ``mt`` (P, 2): the peaks of ``|S_i|`` and ``|T_i| = |1 - S_i|``, the
        highest grid sample refined by local grids as for a single loop
        (:func:`auvtune.loop.sampled.constraint_metrics`).
    """
    pairs = _split(gains)
    model, omega = grid.model, grid.omega
    controllers = [controller_response(pairs[:, i], filter_bandwidth, model.dt, omega)
                   for i in range(2)]
    loop_gain = _loop_gains(grid.response[None], controllers)
    with np.errstate(divide="ignore", invalid="ignore"):
        sensitivity = 1.0 / (1.0 + loop_gain)
        peaks = [np.abs(sensitivity), np.abs(1.0 - sensitivity)]
    ms, mt = (_zoom(model, pairs, filter_bandwidth, omega, values, kind)
              for kind, values in enumerate(peaks))
    return {"loop_gain": loop_gain, "ms": ms, "mt": mt}


def relative_gain_array(gain: np.ndarray) -> np.ndarray:
    """Bristol's relative gain array ``G * (G^-1)^T`` (element-wise) of a square gain matrix.

    Rows are outputs (u, phi), columns inputs (F_a_cmd, tau_a_cmd); ``lambda_11`` near 1 means
    the pairing u-F_a, phi-tau_a is little disturbed by closing the other loop.
    """
    gain = np.asarray(gain)
    return gain * np.linalg.inv(gain).T
