"""Analysis of the sampled loop: stability, margins and sensitivity peaks of the loop as the
simulator steps it.

The loop is the zero-order-hold plant of :func:`auvtune.sim.simulate.discretise` closed by the
sampled PID of :mod:`auvtune.loop.pid` (no saturation), with ``y_k = c x_k`` and

.. math::

    u_k = K_p e_k + K_i I_k + K_d N (e_k - f_k), \\quad
    I_{k+1} = I_k + \\Delta t\\, e_k, \\quad
    f_{k+1} = a f_k + (1 - a) e_k, \\quad a = e^{-N \\Delta t},

so that the controller's transfer function is

.. math::

    C(z) = K_p + \\frac{K_i \\Delta t}{z - 1} + K_d N \\frac{z - 1}{z - a}

and the loop gain is ``L(z) = C(z) P(z)`` with ``P(z) = c (zI - A_d)^{-1} b_u``. Every
figure is computed on the unit circle ``z = exp(j w dt)`` for ``0 <= w <= pi/dt`` (the
Nyquist frequency). The continuous PID on the continuous plant is another loop: at
dt = 0.05 s its margins can be several times too optimistic.

Two entry points share the frequency response:

* :func:`constraint_metrics` -- the whole GA population at once on one frequency grid
  (vectorised, no python-control), cheap enough to run every generation;
* :func:`sampled_margins` -- one gain set, every crossing located by ``brentq`` and every
  peak by a bounded scalar search: the figures that gains.csv reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.pid import PIDGains

__all__ = ["PlantOnGrid", "SampledMargins", "closed_loop_matrices", "constraint_metrics",
           "frequency_grid", "loop_frequency_response", "plant_on_grid", "sampled_margins",
           "spectral_radius"]

# Log-spaced grid: points per decade and decades below the Nyquist frequency. At 200 points
# per decade a peak of |S| with the sharpness of Ms ~ 4 is sampled within 1e-3 of its top;
# the highest sample is then refined, so that only a second, sharper peak can be missed.
POINTS_PER_DECADE = 200
DECADES = 6
_ZOOM_POINTS = 17
_ZOOM_ROUNDS = 3
_ZOOM_STEPS = np.linspace(0.0, 1.0, _ZOOM_POINTS)[None, :]
_SECANT_ROUNDS = 30
# sampled_margins' grid: crossings closer together than one step (0.2 %) would be missed
_EXACT_POINTS_PER_DECADE = 1000


def frequency_grid(dt: float, points_per_decade: int = POINTS_PER_DECADE,
                   decades: int = DECADES) -> np.ndarray:
    """Log-spaced frequencies [rad/s] from ``10**-decades`` times the Nyquist frequency up to
    and including the Nyquist frequency ``pi / dt``."""
    nyquist = math.pi / dt
    return np.geomspace(nyquist * 10.0**-decades, nyquist, decades * points_per_decade + 1)


def _complex_schur(model: DiscreteLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper-triangular complex form ``(T, b, c)`` of the plant for back substitution."""
    t, z = scipy.linalg.rsf2csf(model.ad, np.eye(model.ad.shape[0]))
    return t, z.conj().T @ model.bu, model.c @ z


@dataclass(frozen=True)
class PlantOnGrid:
    """A loop plant prepared once for :func:`constraint_metrics` (see :func:`plant_on_grid`).

    Everything here depends on the plant alone, not on the gains, so a tuning run builds it
    once and every generation reuses it.
    """

    model: DiscreteLoop
    omega: np.ndarray  # (W,) frequency grid [rad/s]
    schur: tuple[np.ndarray, np.ndarray, np.ndarray]  # :func:`_complex_schur`
    response: np.ndarray  # (W,) P(exp(j w dt)) on the grid


def plant_on_grid(model: DiscreteLoop, omega: np.ndarray | None = None) -> PlantOnGrid:
    """The plant's triangular form and frequency response on ``omega`` (default
    :func:`frequency_grid`), for :func:`constraint_metrics`."""
    omega = frequency_grid(model.dt) if omega is None else np.asarray(omega, dtype=float)
    schur = _complex_schur(model)
    return PlantOnGrid(model=model, omega=omega, schur=schur,
                       response=_plant_response(model, omega, schur))


def _plant_response(model: DiscreteLoop, omega: np.ndarray, schur=None) -> np.ndarray:
    """``P(exp(j w dt))`` for an array of frequencies of any shape.

    Back substitution on the triangular ``(zI - T) x = b``, vectorised over frequencies:
    ``n**2 / 2`` array operations, stable because T is unitarily similar to ``A_d``.
    """
    t, b, c = _complex_schur(model) if schur is None else schur
    z = np.exp(1j * np.asarray(omega, dtype=float) * model.dt)
    n = t.shape[0]
    x = [None] * n
    response = np.zeros(z.shape, dtype=complex)
    for i in range(n - 1, -1, -1):
        acc = np.full(z.shape, b[i], dtype=complex)
        for j in range(i + 1, n):
            acc += t[i, j] * x[j]
        x[i] = acc / (z - t[i, i])
        response += c[i] * x[i]
    return response


def _controller_response(gains: np.ndarray, filter_bandwidth: float, dt: float,
                         omega: np.ndarray) -> np.ndarray:
    """``C(exp(j w dt))``; ``gains`` (P, 3) against ``omega`` (W,) or (P, K)."""
    z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
    if z.ndim == 1:
        z = z[None, :]
    a = math.exp(-filter_bandwidth * dt)
    kp, ki, kd = (gains[:, i:i + 1] for i in range(3))
    derivative = (z - 1.0) / (z - a)
    with np.errstate(divide="ignore", invalid="ignore"):  # z = 1 at w = 0: integrator pole
        response = kp + (ki * dt) * (1.0 / (z - 1.0)) + (kd * filter_bandwidth) * derivative
    if np.any(z == 1.0):  # without integral gain C(1) is finite
        response = np.where((ki == 0.0) & (z == 1.0), kp + 0.0 * derivative, response)
    return response


def _as_gains(gains) -> np.ndarray:
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    if gains.ndim != 2 or gains.shape[1] != 3:
        raise ValueError(f"gains must have shape (P, 3) with rows [kp, ki, kd], got {gains.shape}")
    return gains


def loop_frequency_response(model: DiscreteLoop, gains: np.ndarray, filter_bandwidth: float,
                            omega: np.ndarray) -> np.ndarray:
    """Loop gain ``L(exp(j w dt)) = C P`` of every candidate on one grid.

    Parameters
    ----------
    model : DiscreteLoop
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    filter_bandwidth : float
        Derivative filter N [rad/s].
    omega : (W,) ndarray
        Frequencies [rad/s], at most the Nyquist frequency ``pi / dt`` to be meaningful.

    Returns
    -------
    (P, W) complex ndarray
        The plant's response is computed once for the grid and shared by all candidates.
    """
    gains = _as_gains(gains)
    omega = np.asarray(omega, dtype=float)
    plant = _plant_response(model, omega)
    return _controller_response(gains, filter_bandwidth, model.dt, omega) * plant[None, :]


def closed_loop_matrices(model: DiscreteLoop, gains: np.ndarray,
                         filter_bandwidth: float) -> np.ndarray:
    """State matrices ``(P, n + 2, n + 2)`` of the linear sampled closed loop.

    State ``[x, I, f]`` (plant, integral of the error, derivative filter); with ``e = -c x``
    (zero reference) and ``u = (K_p + K_d N) e + K_i I - K_d N f``. With ``K_i = 0`` the
    integrator no longer reaches ``u``: its eigenvalue 1 belongs to an unobservable state
    and is replaced by 0 so that it does not count against stability.
    """
    gains = _as_gains(gains)
    n = model.ad.shape[0]
    a = math.exp(-filter_bandwidth * model.dt)
    kp, ki, kd = gains.T
    kdn = kd * filter_bandwidth
    b, c = model.bu, model.c
    m = np.zeros((gains.shape[0], n + 2, n + 2))
    m[:, :n, :n] = model.ad[None] - (kp + kdn)[:, None, None] * np.outer(b, c)[None]
    m[:, :n, n] = ki[:, None] * b
    m[:, :n, n + 1] = -kdn[:, None] * b
    m[:, n, :n] = -model.dt * c
    m[:, n, n] = np.where(ki != 0.0, 1.0, 0.0)
    m[:, n + 1, :n] = -(1.0 - a) * c
    m[:, n + 1, n + 1] = a
    return m


def spectral_radius(model: DiscreteLoop, gains: np.ndarray, filter_bandwidth: float) -> np.ndarray:
    """Largest |eigenvalue| ``(P,)`` of each candidate's closed-loop matrix; < 1 is stable."""
    return np.abs(np.linalg.eigvals(closed_loop_matrices(model, gains, filter_bandwidth))).max(-1)


def _loop_at(model, schur, gains, filter_bandwidth, w):
    """L at frequencies ``w`` (P, K), row p with gains ``gains[p]``."""
    return (_controller_response(gains, filter_bandwidth, model.dt, w)
            * _plant_response(model, w, schur))


def _zoom_peaks(model, schur, gains, filter_bandwidth, omega, values):
    """Refine the highest grid sample of |S| and of |T| (``values``: both (P, W)) of every
    row by successive local log-spaced grids, both peaks in one evaluation per round."""
    rows = np.arange(gains.shape[0])[:, None]
    best_index = np.stack([np.nanargmax(v, axis=1) for v in values], axis=1)  # (P, 2)
    best = np.stack([v[rows[:, 0], i] for v, i in zip(values, best_index.T, strict=True)], 1)
    low = omega[np.maximum(best_index - 1, 0)]
    high = omega[np.minimum(best_index + 1, omega.size - 1)]
    k = _ZOOM_POINTS
    for _ in range(_ZOOM_ROUNDS):
        w = low[:, :, None] * (high / low)[:, :, None] ** _ZOOM_STEPS  # (P, 2, K)
        loop = _loop_at(model, schur, gains, filter_bandwidth, w.reshape(len(w), 2 * k))
        sensitivity = 1.0 / (1.0 + loop.reshape(w.shape))
        local = np.stack([np.abs(sensitivity[:, 0]), np.abs(1.0 - sensitivity[:, 1])], 1)
        j = np.nanargmax(local, axis=2)  # (P, 2)
        best = np.fmax(best, np.take_along_axis(local, j[:, :, None], 2)[:, :, 0])
        low = np.take_along_axis(w, np.maximum(j - 1, 0)[:, :, None], 2)[:, :, 0]
        high = np.take_along_axis(w, np.minimum(j + 1, k - 1)[:, :, None], 2)[:, :, 0]
    return best[:, 0], best[:, 1]


def _peak_values(loop: np.ndarray, kind: str) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        sensitivity = np.abs(1.0 / (1.0 + loop))
        if kind == "ms":
            return sensitivity
        return np.where(np.isfinite(loop), np.abs(loop) * sensitivity, 1.0)


def _crossings(model, schur, gains, filter_bandwidth, omega, loop):
    """Every gain crossover (sign change of ``log|L|``) and phase crossover (of ``Im L``)
    between grid points, refined together by the Illinois variant of regula falsi.

    Returns rows, a flag ``is_gain`` and the loop gain at each crossing.
    """
    # the signs on the grid without the logarithm; the residual only where they change
    entries = []
    for is_gain, positive in ((True, np.abs(loop) > 1.0), (False, loop.imag > 0.0)):
        rows, cols = np.nonzero(positive[:, :-1] != positive[:, 1:])
        entries.append((rows, cols, np.full(rows.size, is_gain)))
    rows, cols, is_gain = (np.concatenate(parts) for parts in zip(*entries, strict=True))

    def residual(values):
        with np.errstate(divide="ignore"):
            return np.where(is_gain, np.log(np.abs(values)), values.imag)

    w_low, w_high = omega[cols], omega[cols + 1]
    f_low, f_high = residual(loop[rows, cols]), residual(loop[rows, cols + 1])
    g = gains[rows]
    side = np.zeros(rows.size)
    w = w_low
    for _ in range(_SECANT_ROUNDS):
        if rows.size == 0:
            break
        previous = w
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(f_high != f_low, (w_low * f_high - w_high * f_low) / (f_high - f_low),
                         0.5 * (w_low + w_high))
        w = np.clip(w, w_low, w_high)
        if np.all(np.abs(w - previous) <= 1e-12 * w):
            break
        f = residual(_loop_at(model, schur, g, filter_bandwidth, w[:, None])[:, 0])
        left = np.signbit(f) == np.signbit(f_low)
        # Illinois: halve the retained end's value when the same end is kept twice
        f_high = np.where(left & (side == 1), f_high / 2, f_high)
        f_low = np.where(~left & (side == -1), f_low / 2, f_low)
        w_low, f_low = np.where(left, w, w_low), np.where(left, f, f_low)
        w_high, f_high = np.where(left, w_high, w), np.where(left, f_high, f)
        side = np.where(left, 1, -1)
    values = (_loop_at(model, schur, g, filter_bandwidth, w[:, None])[:, 0] if rows.size
              else np.zeros(0, complex))
    return rows, is_gain, values


def _select(n_rows: int, rows: np.ndarray, key: np.ndarray, values: np.ndarray,
            empty: float) -> np.ndarray:
    """Per row, the value whose key is smallest; ``empty`` for rows without any."""
    out = np.full(n_rows, empty)
    if rows.size:
        order = np.lexsort((key, rows))
        first = np.ones(order.size, dtype=bool)
        first[1:] = rows[order][1:] != rows[order][:-1]
        out[rows[order][first]] = values[order][first]
    return out


def _phase_margin_deg(loop: np.ndarray) -> np.ndarray:
    return np.remainder(np.angle(loop, deg=True), 360.0) - 180.0


def constraint_metrics(model: DiscreteLoop | PlantOnGrid, gains: np.ndarray,
                       filter_bandwidth: float,
                       omega: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Stability and robustness figures of every candidate, for the GA's constraints.

    Parameters
    ----------
    model : DiscreteLoop or PlantOnGrid
        The loop plant, or the plant prepared once on its grid by :func:`plant_on_grid`
        (what a tuning run passes every generation; then ``omega`` must be ``None``).
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    filter_bandwidth : float
        Derivative filter N [rad/s].
    omega : (W,) ndarray, optional
        Frequency grid [rad/s]; :func:`frequency_grid` by default (1201 points, six decades
        up to the Nyquist frequency).

    Returns
    -------
    dict of (P,) ndarrays
        ``spectral_radius`` [-], ``stable`` (bool, spectral radius < 1), ``ms`` = max |S|
        and ``mt`` = max |T| [-], ``gain_margin_db``, ``phase_margin_deg``, with the
        conventions of :func:`sampled_margins` (inf where there is no crossing).

    Notes
    -----
    Every figure is computed for unstable loops too, where it describes no steady state
    (Ms can even be < 1): a constraint on Ms, GM or PM must go with ``stable``.
    The peaks are the highest grid sample refined by local grids (within 1e-6 of the
    peak it brackets; a second peak sharper than Ms ~ 4 can be sampled up to 1e-3 low).
    The crossings are every sign change on the grid refined by regula falsi, so the
    margins are those of :func:`sampled_margins` unless two crossings fall between two
    grid points.
    """
    gains = _as_gains(gains)
    if isinstance(model, PlantOnGrid):
        if omega is not None:
            raise ValueError("omega is the prepared plant's own grid: pass omega=None")
        prepared = model
    else:
        prepared = plant_on_grid(model, omega)
    model, omega, schur = prepared.model, prepared.omega, prepared.schur
    loop = (_controller_response(gains, filter_bandwidth, model.dt, omega)
            * prepared.response)
    radius = spectral_radius(model, gains, filter_bandwidth)
    n_rows = gains.shape[0]
    sensitivity = 1.0 / (1.0 + loop)
    ms, mt = _zoom_peaks(model, schur, gains, filter_bandwidth, omega,
                         (np.abs(sensitivity), np.abs(1.0 - sensitivity)))  # T = 1 - S
    rows, is_gain, values = _crossings(model, schur, gains, filter_bandwidth, omega, loop)
    pm = _phase_margin_deg(values[is_gain])
    phase_margin = _select(n_rows, rows[is_gain], np.abs(pm), pm, math.inf)
    phase = ~is_gain & (values.real <= 0)
    rows, values = rows[phase], values[phase]
    # a crossing at the Nyquist frequency itself, where L is real, is not a sign change
    nyquist = omega[-1] * model.dt >= math.pi * (1 - 1e-12)
    if nyquist:
        end = loop[:, -1].real < 0
        rows = np.concatenate([rows, np.nonzero(end)[0]])
        values = np.concatenate([values, loop[end, -1]])
    with np.errstate(divide="ignore"):
        gm = -20.0 * np.log10(np.abs(values))
    gain_margin = _select(n_rows, rows, np.abs(gm), gm, math.inf)
    return {"spectral_radius": radius, "stable": radius < 1.0, "ms": ms, "mt": mt,
            "gain_margin_db": gain_margin, "phase_margin_deg": phase_margin}


@dataclass(frozen=True)
class SampledMargins:
    """Stability and robustness of one gain set on the sampled loop (see :func:`sampled_margins`).

    Attributes
    ----------
    closed_loop_stable : bool
        Every closed-loop eigenvalue inside the unit circle.
    spectral_radius : float
        Largest |eigenvalue| of the closed-loop matrix [-].
    ms, mt : float
        Peaks of |S| = |1/(1 + L)| and |T| = |L/(1 + L)| up to the Nyquist frequency [-].
    gain_margin_db : float
        Factor on the loop gain that brings the Nyquist plot to -1 at a phase crossover [dB];
        negative when the loop tolerates a gain decrease only. inf without a phase crossover.
    phase_margin_deg : float
        180 deg plus the phase of L at the gain crossover [deg]; inf without a gain crossover.
    delay_margin_s : float
        Smallest extra delay in the loop that makes it unstable [s]; 0 for an unstable loop.
    crossover_rad_s : float
        Gain crossover frequency of the phase margin [rad/s]; nan without one.
    bandwidth_rad_s : float
        First frequency where |T| falls 3 dB below its value at zero frequency [rad/s]; inf
        if it does not before the Nyquist frequency. Like every figure here it is computed
        for unstable loops too, where it describes no steady state.
    phase_crossover_rad_s : float
        Phase crossover frequency of the gain margin [rad/s]; nan without one.
    """

    closed_loop_stable: bool
    spectral_radius: float
    ms: float
    mt: float
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    crossover_rad_s: float
    bandwidth_rad_s: float
    phase_crossover_rad_s: float


def sampled_margins(model: DiscreteLoop, gains: PIDGains,
                    filter_bandwidth: float) -> SampledMargins:
    """Margins, peaks and bandwidth of one gain set on the sampled loop, crossings exact.

    Parameters
    ----------
    model : DiscreteLoop
    gains : PIDGains
    filter_bandwidth : float
        Derivative filter N [rad/s].

    Notes
    -----
    Conventions as python-control's ``stability_margins`` for a discrete-time loop: the
    frequency response is ``L(exp(j w dt))`` for ``0 <= w <= pi/dt``; a phase crossover is
    a frequency where L is real and <= 0 (the Nyquist frequency, where L is always real,
    included), the gain margin is ``1/|L|`` there, and of several the one closest to 1
    (0 dB) is reported; a gain crossover is a frequency > 0 with ``|L| = 1``, the phase
    margin is ``angle(L) mod 360 - 180`` there, and of several the one smallest in absolute
    value is reported, with its frequency as the crossover. The delay margin is the
    smallest ``(phase margin mod 360 deg, in rad) / crossover`` over all gain crossovers: a
    delay of that many seconds, sampled or not, puts a closed-loop pole on the unit circle.
    python-control finds crossings as polynomial roots, which lose digits when the poles
    crowd near z = 1 (small dt); here every sign change on a fine grid (1000 points per
    decade) is refined by ``brentq`` to full precision.
    """
    g = gains.as_array()[None, :]
    schur = _complex_schur(model)
    omega = frequency_grid(model.dt, _EXACT_POINTS_PER_DECADE)

    def loop_at(w: float) -> complex:
        w = np.array([w])
        return complex((_controller_response(g, filter_bandwidth, model.dt, w)[0]
                        * _plant_response(model, w, schur))[0])

    loop = (_controller_response(g, filter_bandwidth, model.dt, omega)[0]
                           * _plant_response(model, omega, schur))
    radius = float(spectral_radius(model, g, filter_bandwidth)[0])
    stable = radius < 1.0

    def roots(residual, values) -> list[float]:
        r = residual(values)
        change = np.nonzero(np.isfinite(r[:-1]) & np.isfinite(r[1:])
                            & (np.signbit(r[:-1]) != np.signbit(r[1:])))[0]
        return [scipy.optimize.brentq(lambda w: residual(np.array([loop_at(w)]))[0],
                                      omega[i], omega[i + 1], xtol=1e-300, rtol=1e-15)
                for i in change]

    with np.errstate(divide="ignore"):
        gain_crossings = roots(lambda v: np.log(np.abs(v)), loop)
    margins = [(_phase_margin_deg(loop_at(w)), w) for w in gain_crossings]
    if margins:
        pm, crossover = min(margins, key=lambda m: abs(m[0]))
        delay = min(math.radians(p % 360.0) / w for p, w in margins) if stable else 0.0
    else:
        pm, crossover, delay = math.inf, math.nan, math.inf

    # Im L at the Nyquist frequency is zero up to rounding: that end is added exactly below
    phase = [(w, loop_at(w)) for w in roots(lambda v: v.imag, loop[:-1])]
    phase.append((omega[-1], complex(loop[-1].real, 0.0)))  # Nyquist: z = -1, L real
    if gains.ki == 0.0:  # L(1) is finite and real only without the integrator
        phase.append((0.0, complex(loop_at(0.0).real, 0.0)))
    phase = [(w, -20.0 * math.log10(abs(v))) for w, v in phase if v.real <= 0 and v != 0]
    gm, phase_crossover = (min(((db, w) for w, db in phase), key=lambda m: abs(m[0]))
                           if phase else (math.inf, math.nan))

    def peak(kind: str) -> float:
        values = _peak_values(loop[None, :], kind)[0]
        top = np.nanmax(values)
        best = top
        inner = (values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])
        candidates = [0, omega.size - 1, *(np.nonzero(inner)[0] + 1)]
        for i in candidates:
            if values[i] < 0.9 * top:
                continue
            low, high = omega[max(i - 1, 0)], omega[min(i + 1, omega.size - 1)]
            found = scipy.optimize.minimize_scalar(
                lambda w: -_peak_values(np.array([[loop_at(w)]]), kind)[0, 0],
                bounds=(low, high), method="bounded", options={"xatol": 1e-12 * high})
            best = max(best, -found.fun)
        return float(best)

    return SampledMargins(
        closed_loop_stable=bool(stable), spectral_radius=radius, ms=peak("ms"), mt=peak("mt"),
        gain_margin_db=float(gm), phase_margin_deg=float(pm), delay_margin_s=float(delay),
        crossover_rad_s=float(crossover), bandwidth_rad_s=_bandwidth(loop_at, omega, loop, gains),
        phase_crossover_rad_s=float(phase_crossover))


def _bandwidth(loop_at, omega, loop, gains: PIDGains) -> float:
    """First frequency where |T| is 3 dB below |T(0)| (python-control ``bandwidth`` on T)."""
    def closed(value: complex) -> float:
        return abs(value / (1.0 + value))

    zero = 1.0 if gains.ki > 0 else closed(loop_at(0.0))
    level = zero * 10.0 ** (-3.0 / 20.0)
    below = np.nonzero(np.abs(loop / (1.0 + loop)) < level)[0]
    if below.size == 0:
        return math.inf
    i = below[0]
    low = omega[i - 1] if i > 0 else 0.0
    return float(scipy.optimize.brentq(
        lambda w: (zero if w == 0.0 else closed(loop_at(w))) - level, low, omega[i],
        xtol=1e-300, rtol=1e-15))
