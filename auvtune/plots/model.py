"""Figures of the model and of the paper's readings: Bode plots of subsystems and the surge
speed under each reading of the caudal fin's inner loop."""

from __future__ import annotations

from pathlib import Path

import control as ct
import numpy as np

from auvtune.plots.style import decades, figure, plain_text, save

__all__ = ["bode_png", "discretisation_png", "readings_png"]

_UNITS = {
    "F_a": "N", "tau_a": "N·m", "F_a_cmd": "N", "tau_a_cmd": "N·m", "tau_X": "N",
    "tau_K": "N·m", "tau_Y": "N", "tau_N": "N·m", "tau_Z": "N", "tau_M": "N·m",
    "u": "m/s", "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s",
    "phi": "rad", "theta": "rad",
}


@plain_text
def bode_png(
    system: ct.StateSpace,
    channels: list[tuple[str, str]],
    path: Path,
    title: str,
    omega: np.ndarray | None = None,
) -> None:
    """Bode magnitude and phase of the given (input, output) channels, one column each."""
    omega = np.logspace(-3, 3, 600) if omega is None else omega
    fig, axes = figure(2, len(channels), (3.4 * len(channels), 5.5), squeeze=False)
    for col, (inp, out) in enumerate(channels):
        j = system.input_labels.index(inp)
        i = system.output_labels.index(out)
        channel = ct.ss(system.A, system.B[:, [j]], system.C[[i], :], system.D[[i], [j]])
        response = channel(1j * omega)
        mag = 20 * np.log10(np.maximum(np.abs(response).ravel(), 1e-300))
        phase = np.degrees(np.unwrap(np.angle(response).ravel()))
        axes[0, col].semilogx(omega, mag)
        axes[0, col].set_title(f"{inp} → {out}", fontsize=9)
        unit = f"dB ({_UNITS.get(out, '-')}/{_UNITS.get(inp, '-')})"
        axes[0, col].set_ylabel(f"magnitude [{unit}]" if col == 0 else unit, fontsize=8)
        axes[1, col].semilogx(omega, phase)
        axes[1, col].set_xlabel("frequency [rad/s]", fontsize=8)
        if col == 0:
            axes[1, col].set_ylabel("phase [deg]", fontsize=8)
        for ax in axes[:, col]:
            decades(ax.xaxis)
            ax.grid(True, which="both", alpha=0.3)
            ax.tick_params(labelsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    save(fig, path)


@plain_text
def readings_png(readings: dict, path: Path) -> None:
    """Surge speed under Eq. 60 (top) and Eq. 61 (bottom), one column per inner-loop reading.

    ``readings`` maps a reading to a pair ``(eq60, eq61)``; each is ``(scenarios, outputs)``,
    the run's :class:`auvtune.sim.simulate.Scenarios` and the surge speed [m/s] of each
    scenario (:func:`auvtune.analysis.readings.paper_outputs`).
    """
    fig, axes = figure(2, len(readings), (4.2 * len(readings), 6.4), squeeze=False,
                        sharex=True)
    for col, (inner, result) in enumerate(readings.items()):
        for row, ((scenarios, outputs), label) in enumerate(
                zip(result, ("Eq. 60, no disturbance", "Eq. 61, current 0.1-4 m/s at 150 s"),
                    strict=True)):
            ax = axes[row, col]
            for name, output in zip(scenarios.names, outputs, strict=True):
                ax.plot(scenarios.time, output, lw=1, label=name.split(" at ")[0])
            ax.axhline(scenarios.reference[0, 0], color="k", lw=0.6, ls="--")
            ax.set_ylim(-0.5, 4.5)
            ax.set_title(f"inner = {inner}: {label}", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=7)
            if col == 0:
                ax.set_ylabel("u [m/s]", fontsize=8)
            if row == 1:
                ax.set_xlabel("time [s]", fontsize=8)
    axes[1, 0].legend(fontsize=6)
    fig.tight_layout()
    save(fig, path)


@plain_text
def discretisation_png(path: Path, dt: float, filter_bandwidth: float,
                       omega: np.ndarray | None = None) -> None:
    """The derivative term of each discretisation against the continuous one: the gain
    ratio [dB] and phase difference [deg] of ``D(e^(j w dt)) / D_c(j w)``, ``D_c(s) =
    s/(1 + s/N)``, over ``omega`` [rad/s] (default 0.01 rad/s to the Nyquist frequency)."""
    from auvtune.loop.sampled_pid import DISCRETISATIONS, SampledPID

    nyquist = np.pi / dt
    omega = np.geomspace(1e-2, 0.95 * nyquist, 400) if omega is None else omega
    continuous = 1j * omega / (1.0 + 1j * omega / filter_bandwidth)
    fig, (gain, phase) = figure(2, 1, (7.5, 5.2), sharex=True)
    for name in DISCRETISATIONS:
        pid = SampledPID(filter_bandwidth, dt, name)
        ratio = pid.derivative_factor(np.exp(1j * omega * dt)) / continuous
        gain.semilogx(omega, 20 * np.log10(np.abs(ratio)), label=name)
        phase.semilogx(omega, np.degrees(np.angle(ratio)), label=name)
    from matplotlib.ticker import LogFormatter

    phase.xaxis.set_major_formatter(LogFormatter(10))  # plain numbers: no mathtext here
    for ax in (gain, phase):
        ax.axvspan(0.15, 10.5, color="0.9", zorder=0)  # the tuned loops' crossovers
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.grid(True, which="both", alpha=0.3)
    gain.set_ylabel("gain vs continuous [dB]")
    phase.set_ylabel("phase vs continuous [deg]")
    phase.set_xlabel("frequency [rad/s]")
    gain.legend(fontsize=8, loc="lower left")
    gain.set_title(f"derivative term K_d N s/(s + N), N = {filter_bandwidth:g} rad/s, "
                   f"dt = {dt:g} s (shaded: the loops' crossovers)", fontsize=9)
    fig.tight_layout()
    save(fig, path)
