"""The GA's screening of a whole population on the sampled loop: stability, Ms, Mt, gain
and phase margin of every candidate at once (:func:`constraint_metrics`).

The loop is that of :mod:`auvtune.loop.frequency`. Everything that depends on the plant
alone (its triangular form and its response on the grid) is prepared once per run
(:func:`plant_on_grid`). Per generation:

1. the stability of every candidate: the Routh-Hurwitz test of its characteristic
   polynomial (:mod:`auvtune.loop.stability`) certifies a stable loop in well under a
   microsecond; the spectral radius of the others (and of all, unless
   ``radius_of_stable=False``) comes from the batched eigenvalues of their closed-loop
   matrices;
2. on the grid, the loop gain of every candidate as one weighted sum,
   ``L = K_p P + K_i B_i + K_d B_d`` with the candidate-independent responses
   ``B_i = dt P/(z - 1)`` and ``B_d = g (z - 1) P/(z - a)``
   (:meth:`auvtune.loop.frequency.SampledLoop.basis`);
3. one compiled pass (numba) per candidate over the grid that keeps the highest sample of
   |S| (and of |T|) and refines every sign change of ``log|L|`` (gain crossover) and of
   ``Im L`` (phase crossover) where it finds it, by the Illinois variant of regula falsi;
   then the peaks, by a golden-section search across the two intervals around the highest
   sample. The plant is evaluated at every new frequency by back substitution on its
   triangular form.

Only the figures that a run's constraints use need be asked for (``figures``), the
margins of candidates that are unstable, which the feasibility rules rank by their spectral
radius alone, can be skipped (``stable_only``), and so can the spectral radius of the
candidates certified stable (``radius_of_stable=False``), which the feasibility rules never
read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.frequency import (
    SampledLoop,
    as_gains,
    complex_schur,
    frequency_grid,
    plant_response,
    spectral_radius,
)
from auvtune.loop.sampled_pid import as_sampled_pid, controller_at
from auvtune.loop.stability import StabilityTest, stability_test

__all__ = ["FIGURES", "PlantOnGrid", "constraint_metrics", "plant_on_grid"]

FIGURES = ("ms", "mt", "gain_margin_db", "phase_margin_deg", "delay_margin_s")
# the peak's bracket (two grid intervals, 2.3 %) shrinks by 0.618 an evaluation: to 3e-6 of
# its width, where the peak value is exact to ~1e-10 even for Ms ~ 10
_GOLDEN_EVALUATIONS = 28
_SECANT_ROUNDS = 30
_SECANT_TOLERANCE = 1e-12  # relative change of the frequency at which a crossing is final


@dataclass(frozen=True)
class PlantOnGrid:
    """A loop plant prepared once for :func:`constraint_metrics` (see :func:`plant_on_grid`).

    Everything here depends on the plant alone, not on the gains, so a tuning run builds it
    once and every generation reuses it.
    """

    model: DiscreteLoop
    omega: np.ndarray  # (W,) frequency grid [rad/s]
    schur: tuple[np.ndarray, np.ndarray, np.ndarray]  # auvtune.loop.frequency.complex_schur
    response: np.ndarray  # (W,) P(exp(j w dt)) on the grid
    # (6, W) real and imaginary parts of P, B_i, B_d by filter bandwidth (see basis)
    _bases: dict = field(default_factory=dict, compare=False, repr=False)
    _tests: dict = field(default_factory=dict, compare=False, repr=False)

    def stability(self, filter_bandwidth: float) -> StabilityTest:
        """The polynomial stability test of :mod:`auvtune.loop.stability`, made once per
        bandwidth."""
        if filter_bandwidth not in self._tests:
            self._tests[filter_bandwidth] = stability_test(self.model, filter_bandwidth)
        return self._tests[filter_bandwidth]

    def basis(self, filter_bandwidth: float) -> np.ndarray:
        """Real and imaginary parts ``(6, W)`` of the responses that the gains weight on the
        grid, ``L = kp P + ki B_i + kd B_d`` (module docstring); made once per bandwidth."""
        if filter_bandwidth not in self._bases:
            self._bases[filter_bandwidth] = SampledLoop.of(self.model, filter_bandwidth).basis(
                self.omega, self.response)
        return self._bases[filter_bandwidth]


def plant_on_grid(model: DiscreteLoop, omega: np.ndarray | None = None) -> PlantOnGrid:
    """The plant's triangular form and frequency response on ``omega`` (default
    :func:`auvtune.loop.frequency.frequency_grid`), for :func:`constraint_metrics`."""
    omega = frequency_grid(model.dt) if omega is None else np.asarray(omega, dtype=float)
    if omega.ndim != 1 or omega.size < 2 or not np.all(np.diff(omega) > 0) or omega[0] <= 0:
        raise ValueError("omega must be increasing frequencies > 0 [rad/s] (the integrator's "
                         "pole is at 0)")
    schur = complex_schur(model)
    t, b, c = schur
    schur = (np.ascontiguousarray(t, dtype=complex), np.asarray(b, dtype=complex),
             np.asarray(c, dtype=complex))
    return PlantOnGrid(model=model, omega=omega, schur=schur,
                       response=plant_response(model, omega, schur))


@njit(cache=True)
def _loop_at(t, b, c, x, w, dt, a, bandwidth, kp, ki, kd):  # pragma: no cover - numba
    """L(exp(j w dt)) of one gain set at one frequency w > 0 (``x``: workspace of size n;
    ``a``, ``bandwidth``: the SampledPID's ``decay`` and ``derivative_gain``), the plant by
    the back substitution of :func:`auvtune.loop.frequency.plant_response`, compiled,
    point by point."""
    z = complex(math.cos(w * dt), math.sin(w * dt))
    n = t.shape[0]
    plant = 0j
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc += t[i, j] * x[j]
        x[i] = acc / (z - t[i, i])
        plant += c[i] * x[i]
    return controller_at(z, dt, a, bandwidth, kp, ki, kd) * plant


@njit(cache=True)
def _peak_value(loop, kind):  # pragma: no cover - numba
    """|S| (kind 0) or |T| (kind 1) at loop gain ``loop``; |T| = 1 where L is infinite."""
    if kind == 0:
        return 1.0 / abs(1.0 + loop)
    if not (math.isfinite(loop.real) and math.isfinite(loop.imag)):
        return 1.0
    return abs(loop) / abs(1.0 + loop)


@njit(cache=True)
def _residual(loop, is_gain):  # pragma: no cover - numba
    if is_gain:
        magnitude = abs(loop)
        return math.log(magnitude) if magnitude > 0.0 else -math.inf
    return loop.imag


@njit(cache=True)
def _refine(t, b, c, x, dt, a, bandwidth, kp, ki, kd, is_gain, lo, hi, flo,
            fhi):  # pragma: no cover - numba
    """One crossing in ``[lo, hi]`` (residuals ``flo``, ``fhi`` at its ends) by the Illinois
    variant of regula falsi; returns L at the crossing and its frequency."""
    w, side = lo, 0
    for _ in range(_SECANT_ROUNDS):
        previous = w
        w = (lo * fhi - hi * flo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        w = min(max(w, lo), hi) if w == w else 0.5 * (lo + hi)  # w != w: NaN
        if abs(w - previous) <= _SECANT_TOLERANCE * w:
            break
        f = _residual(_loop_at(t, b, c, x, w, dt, a, bandwidth, kp, ki, kd), is_gain)
        if (math.copysign(1.0, f) < 0.0) == (math.copysign(1.0, flo) < 0.0):  # signbits
            if side == 1:  # Illinois: the same end kept twice, halve its value
                fhi /= 2.0
            lo, flo, side = w, f, 1
        else:
            if side == -1:
                flo /= 2.0
            hi, fhi, side = w, f, -1
    return _loop_at(t, b, c, x, w, dt, a, bandwidth, kp, ki, kd), w


@njit(cache=True)
def _golden_peak(t, b, c, x, dt, a, bandwidth, kp, ki, kd, kind, lo,
                 hi):  # pragma: no cover - numba
    """The largest |S| (kind 0) or |T| (kind 1) met by a golden-section search for the peak
    between ``log w = lo`` and ``hi`` (:data:`_GOLDEN_EVALUATIONS` evaluations)."""
    ratio = 0.5 * (math.sqrt(5.0) - 1.0)
    left, right = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    f_left = _peak_value(_loop_at(t, b, c, x, math.exp(left), dt, a, bandwidth, kp, ki, kd),
                         kind)
    f_right = _peak_value(_loop_at(t, b, c, x, math.exp(right), dt, a, bandwidth, kp, ki, kd),
                          kind)
    best = max(f_left, f_right)
    for _ in range(_GOLDEN_EVALUATIONS - 2):
        if f_left >= f_right:  # the peak is left of `right`
            hi, right, f_right = right, left, f_left
            left = hi - ratio * (hi - lo)
            f_left = _peak_value(
                _loop_at(t, b, c, x, math.exp(left), dt, a, bandwidth, kp, ki, kd), kind)
            best = max(best, f_left)
        else:
            lo, left, f_left = left, right, f_right
            right = lo + ratio * (hi - lo)
            f_right = _peak_value(
                _loop_at(t, b, c, x, math.exp(right), dt, a, bandwidth, kp, ki, kd), kind)
            best = max(best, f_right)
    return best


@njit(cache=True)
def _scan(t, b, c, omega, basis, nyquist, gains, dt, a, bandwidth, kinds, margins, peaks,
          gain_margin, phase_margin, delay_margin):  # pragma: no cover - numba
    """Every row's peaks (``kinds``: 0 |S|, 1 |T|) and, with ``margins``, its gain margin [dB],
    phase margin [deg] and delay margin [s] (the least ``(PM mod 360, in rad) / w`` over the
    gain crossovers, as :func:`auvtune.loop.sampled.sampled_margins`): one pass over the
    grid in real arithmetic (``basis``: real and imaginary parts of P, B_i, B_d), each
    crossing refined where the grid brackets it, then the highest samples zoomed."""
    x = np.empty(t.shape[0], dtype=np.complex128)
    width = omega.size
    want_mt = False
    for q in range(kinds.size):
        want_mt = want_mt or kinds[q] == 1
    pr, pi, ir, ii, dr, di = basis[0], basis[1], basis[2], basis[3], basis[4], basis[5]
    for r in range(gains.shape[0]):
        kp, ki, kd = gains[r, 0], gains[r, 1], gains[r, 2]
        least_return, ms_at = math.inf, -1  # min |1 + L|^2: the peak of |S|
        most_ratio, mt_at = -1.0, -1  # max |L|^2 / |1 + L|^2: the peak of |T|
        best_pm, best_gm, best_dm = math.inf, math.inf, math.inf
        re_prev, im_prev = 0.0, 0.0
        for k in range(width):
            re = kp * pr[k] + ki * ir[k] + kd * dr[k]
            im = kp * pi[k] + ki * ii[k] + kd * di[k]
            square = re * re + im * im
            distance = (1.0 + re) * (1.0 + re) + im * im
            if distance < least_return:  # NaN never wins, as with nanargmax
                least_return, ms_at = distance, k
            if want_mt and square / distance > most_ratio:
                most_ratio, mt_at = square / distance, k
            if margins and k > 0:
                previous = complex(re_prev, im_prev)
                loop = complex(re, im)
                if (re_prev * re_prev + im_prev * im_prev > 1.0) != (square > 1.0):
                    cross, at = _refine(t, b, c, x, dt, a, bandwidth, kp, ki, kd, True,
                                        omega[k - 1], omega[k], _residual(previous, True),
                                        _residual(loop, True))
                    pm = (math.degrees(math.atan2(cross.imag, cross.real)) % 360.0) - 180.0
                    if abs(pm) < abs(best_pm):
                        best_pm = pm
                    best_dm = min(best_dm, math.radians(pm % 360.0) / at)
                if (im_prev > 0.0) != (im > 0.0):
                    cross, _ = _refine(t, b, c, x, dt, a, bandwidth, kp, ki, kd, False,
                                       omega[k - 1], omega[k], im_prev, im)
                    if cross.real <= 0.0:
                        gm = -20.0 * math.log10(abs(cross)) if cross != 0 else -math.inf
                        if abs(gm) < abs(best_gm):
                            best_gm = gm
            re_prev, im_prev = re, im
        if margins and nyquist and re_prev < 0.0:  # L is real at the Nyquist frequency
            gm = -20.0 * math.log10(abs(re_prev))
            if abs(gm) < abs(best_gm):
                best_gm = gm
        gain_margin[r], phase_margin[r], delay_margin[r] = best_gm, best_pm, best_dm
        for q in range(kinds.size):
            kind = kinds[q]
            at = ms_at if kind == 0 else mt_at
            if at < 0:
                peaks[r, q] = math.nan
                continue
            peaks[r, q] = 1.0 / math.sqrt(least_return) if kind == 0 else math.sqrt(most_ratio)
            peaks[r, q] = max(peaks[r, q], _golden_peak(
                t, b, c, x, dt, a, bandwidth, kp, ki, kd, kind,
                math.log(omega[max(at - 1, 0)]), math.log(omega[min(at + 1, width - 1)])))


def constraint_metrics(model: DiscreteLoop | PlantOnGrid, gains: np.ndarray,
                       filter_bandwidth: float, omega: np.ndarray | None = None, *,
                       figures: tuple[str, ...] = FIGURES,
                       stable_only: bool = False,
                       radius_of_stable: bool = True) -> dict[str, np.ndarray]:
    """Stability and robustness figures of every candidate, for the GA's constraints.

    Parameters
    ----------
    model : DiscreteLoop or PlantOnGrid
        The loop plant, or the plant prepared once on its grid by :func:`plant_on_grid`
        (what a tuning run passes every generation; then ``omega`` must be ``None``).
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    filter_bandwidth : float or SampledPID
        Derivative filter N [rad/s] (step-invariant), or the controller's discretisation.
    omega : (W,) ndarray, optional
        Frequency grid [rad/s]; :func:`auvtune.loop.frequency.frequency_grid` by default
        (1201 points, six decades up to the Nyquist frequency).
    figures : tuple of str
        Which of :data:`FIGURES` to compute; the others are NaN.
    stable_only : bool
        Leave every figure NaN for candidates whose sampled loop is unstable.
    radius_of_stable : bool
        False: the spectral radius is NaN for the candidates that the polynomial test of
        :mod:`auvtune.loop.stability` certifies stable (``stable`` is True for them), and
        eigenvalues are computed only for the others.

    Returns
    -------
    dict of (P,) ndarrays
        ``spectral_radius`` [-], ``stable`` (bool, spectral radius < 1), ``ms`` = max |S|
        and ``mt`` = max |T| [-], ``gain_margin_db``, ``phase_margin_deg``,
        ``delay_margin_s`` (the additional delay the loop tolerates, on top of any latency
        in ``model``), with the conventions of
        :func:`auvtune.loop.sampled.sampled_margins` (inf where there is no crossing).

    Notes
    -----
    Every figure is computed for unstable loops too (unless ``stable_only``), where it
    describes no steady state (Ms can even be < 1): a constraint on Ms, GM or PM must go
    with ``stable``. The peaks are the highest grid sample refined by a golden-section
    search across its two grid intervals (exact to ~1e-10 for the peak it brackets; a second
    peak sharper than Ms ~ 4 that the grid samples lower can be missed, up to 1e-3 low).
    The crossings are every sign change on the grid refined by regula falsi, so the margins
    are those of :func:`auvtune.loop.sampled.sampled_margins` unless two
    crossings fall between two grid points.
    """
    gains = as_gains(gains)
    unknown = set(figures) - set(FIGURES)
    if unknown:
        raise ValueError(f"unknown figures {sorted(unknown)}: expected some of {FIGURES}")
    if isinstance(model, PlantOnGrid):
        if omega is not None:
            raise ValueError("omega is the prepared plant's own grid: pass omega=None")
        prepared = model
    else:
        prepared = plant_on_grid(model, omega)
    model, omega = prepared.model, prepared.omega
    if radius_of_stable:
        radius = spectral_radius(model, gains, filter_bandwidth)
        stable = radius < 1.0
    else:
        stable = prepared.stability(filter_bandwidth).certified(gains)
        radius = np.full(gains.shape[0], np.nan)
        if not stable.all():
            radius[~stable] = spectral_radius(model, gains[~stable], filter_bandwidth)
            stable[~stable] = radius[~stable] < 1.0
    out = {"spectral_radius": radius, "stable": stable,
           **{name: np.full(gains.shape[0], np.nan) for name in FIGURES}}
    rows = np.flatnonzero(out["stable"]) if stable_only else np.arange(gains.shape[0])
    kinds = [kind for kind, name in enumerate(("ms", "mt")) if name in figures]
    margins = any(name in figures for name in FIGURES[2:])
    if rows.size == 0 or not (kinds or margins):
        return out
    pid = as_sampled_pid(filter_bandwidth, model.dt)
    peaks = np.empty((rows.size, len(kinds)))
    gm, pm, dm = np.empty(rows.size), np.empty(rows.size), np.empty(rows.size)
    t, b, c = prepared.schur
    nyquist = bool(omega[-1] * model.dt >= math.pi * (1 - 1e-12))
    _scan(t, b, c, omega, prepared.basis(filter_bandwidth), nyquist,
          np.ascontiguousarray(gains[rows]), model.dt, pid.decay, pid.derivative_gain,
          np.array(kinds, dtype=np.int64), margins, peaks, gm, pm, dm)
    for column, kind in enumerate(kinds):
        out[("ms", "mt")[kind]][rows] = peaks[:, column]
    for name, values in (("gain_margin_db", gm), ("phase_margin_deg", pm),
                         ("delay_margin_s", dm)):
        if name in figures:
            out[name][rows] = values
    return out
