"""The tuned loop in frequency: Nyquist and Bode plots of the sampled loop gain
``L(exp(j w dt))``, with each gain set's Ms circle and its gain and phase margins marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.frequency import frequency_grid, loop_frequency_response
from auvtune.loop.pid import PIDGains
from auvtune.loop.sampled import SampledMargins
from auvtune.plots.style import (
    blank_figure,
    colour,
    decades,
    draw_order,
    in_view_ticks,
    plain_text,
    save,
)

__all__ = ["loop_png"]


def _label(source: str, m: SampledMargins) -> str:
    if not m.closed_loop_stable:
        return f"{source}: unstable (radius {m.spectral_radius:.3f})"
    gm = f"{m.gain_margin_db:.1f} dB" if np.isfinite(m.gain_margin_db) else "inf"
    pm = f"{m.phase_margin_deg:.0f}°" if np.isfinite(m.phase_margin_deg) else "inf"
    return f"{source}: Ms {m.ms:.2f}, GM {gm}, PM {pm}"


@plain_text
def loop_png(model: DiscreteLoop, gain_sets: dict[str, PIDGains],
             margins: dict[str, SampledMargins], filter_bandwidth: float, path: Path,
             title: str) -> None:
    """Nyquist plot near -1 (left) and Bode plot (right) of each gain set's sampled loop.

    Each gain set's circle of radius 1/Ms around -1 is the closest its Nyquist curve comes
    to -1; the Bode plot marks the gain crossover with the phase margin and the phase
    crossover with the gain margin (``margins``: :func:`auvtune.loop.sampled.sampled_margins`
    of each set, the figures gains.csv reports).

    Parameters
    ----------
    model : DiscreteLoop
        The loop as the simulator steps it (zero-order hold at ``model.dt``).
    gain_sets : dict of PIDGains
        By source (``ga``, ``baseline``, ``paper``, ``user``...).
    margins : dict of SampledMargins
        The same sources' margins.
    filter_bandwidth : float
        Derivative filter N [rad/s].
    path : Path
    title : str
    """
    sources = draw_order(gain_sets)
    omega = frequency_grid(model.dt, points_per_decade=120, decades=5)
    gains = np.array([gain_sets[s].as_array() for s in sources])
    response = loop_frequency_response(model, gains, filter_bandwidth, omega)
    fig = blank_figure((13, 5.2))
    grid = fig.add_gridspec(2, 2, width_ratios=[1, 1.35])
    nyquist = fig.add_subplot(grid[:, 0])
    magnitude = fig.add_subplot(grid[0, 1])
    phase = fig.add_subplot(grid[1, 1], sharex=magnitude)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    nyquist.plot(circle.real, circle.imag, color="0.8", lw=0.8)
    nyquist.plot([-1], [0], "kx", ms=8, mew=2, zorder=5)
    for k, source in enumerate(sources):
        m, shade, loop = margins[source], colour(source), response[k]
        nyquist.plot(loop.real, loop.imag, color=shade, lw=1.3, label=_label(source, m))
        if m.closed_loop_stable and np.isfinite(m.ms) and m.ms > 0:
            ring = -1 + circle / m.ms
            nyquist.plot(ring.real, ring.imag, color=shade, ls="--", lw=0.9)
        db = 20 * np.log10(np.maximum(np.abs(loop), 1e-300))
        # in [-360, 0), where the -180 deg crossings are; the line is broken at the wraps
        degrees = np.mod(np.degrees(np.angle(loop)), 360.0) - 360.0
        degrees[1:][np.abs(np.diff(degrees)) > 180.0] = np.nan
        magnitude.semilogx(omega, db, color=shade, lw=1.2)
        phase.semilogx(omega, degrees, color=shade, lw=1.2)
        if np.isfinite(m.crossover_rad_s) and np.isfinite(m.phase_margin_deg):
            phase.plot([m.crossover_rad_s] * 2, [-180, -180 + m.phase_margin_deg], color=shade,
                       lw=2.5, solid_capstyle="butt")
            magnitude.plot([m.crossover_rad_s], [0], "o", color=shade, ms=5)
        if np.isfinite(m.phase_crossover_rad_s) and np.isfinite(m.gain_margin_db):
            magnitude.plot([m.phase_crossover_rad_s] * 2, [0, -m.gain_margin_db], color=shade,
                           lw=2.5, solid_capstyle="butt")
            phase.plot([m.phase_crossover_rad_s], [-180], "o", color=shade, ms=5)
    nyquist.xaxis.set_major_locator(in_view_ticks())
    nyquist.set_xlim(-3.0, 1.0)
    nyquist.set_ylim(-2.0, 2.0)
    nyquist.set_aspect("equal")
    nyquist.set_xlabel("Re L")
    nyquist.set_ylabel("Im L")
    nyquist.set_title("Nyquist near -1 (dashed: radius 1/Ms around -1)", fontsize=9, y=1.0)
    nyquist.legend(fontsize=7, loc="lower left")
    magnitude.axhline(0, color="k", lw=0.8)
    magnitude.set_ylabel("|L| [dB]")
    magnitude.set_ylim(-40, 60)
    magnitude.set_title("Bode (bars: gain margin at the phase crossover, phase margin at "
                        "the gain crossover)", fontsize=9, y=1.0)
    phase.axhline(-180, color="k", lw=0.8)
    phase.set_ylabel("phase of L [deg]")
    phase.set_xlabel(f"frequency [rad/s] (up to the Nyquist frequency pi/dt = "
                     f"{np.pi / model.dt:.3g} rad/s)")
    phase.set_ylim(-360, 0)
    for ax in (magnitude, phase):
        decades(ax.xaxis)
    magnitude.tick_params(labelbottom=False)  # the phase plot below has the same frequencies
    for ax in (nyquist, magnitude, phase):
        ax.yaxis.set_major_locator(in_view_ticks())
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.98, top=0.9, bottom=0.1, hspace=0.3, wspace=0.18)
    save(fig, path)
