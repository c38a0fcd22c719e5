"""Time responses of a run: each scenario's output with the actuator command and its limits
underneath, and the first seconds after each step zoomed beside them."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from auvtune.plots.style import (
    REFERENCE,
    blank_figure,
    colour,
    draw_order,
    envelope,
    groups,
    in_view_ticks,
    pixel_columns,
    plain_text,
    save,
)

__all__ = ["ZOOM_S", "response_png", "step_times"]

ZOOM_S = 5.0  # seconds shown after a step: the tuned loops' transients last 2-3 s
# sources an engineer chooses among; the others (the paper's gains, the open loop) are drawn
# underneath and may be clipped so that an unstable limit cycle does not flatten them
_COMPARED = ("paper", "open_loop")
_CLIP = 1.5  # a compared trace beyond this times the tuned traces' span is clipped


def step_times(time: np.ndarray, reference: np.ndarray, disturbance: np.ndarray | None,
               hold: int = 10, start: bool | None = None) -> list[float]:
    """When something steps: the start (``start``; by default if the reference is not zero)
    and every jump of the disturbance that then holds for ``hold`` samples (a current step;
    waves never hold)."""
    start = bool(np.any(reference[:1] != 0.0)) if start is None else start
    steps = [float(time[0])] if start else []
    if disturbance is not None and disturbance.size > hold:
        jumps = np.flatnonzero(np.diff(disturbance) != 0.0) + 1
        for k in jumps[:50]:
            if k + hold <= disturbance.size and np.all(disturbance[k:k + hold] == disturbance[k]):
                steps.append(float(time[k]))
    return steps


def _limits_of(traces: dict, focus: list, extra=()) -> tuple[float, float] | None:
    values = [v for name in focus for v in (np.nanmin(traces[name]), np.nanmax(traces[name]))]
    values = [v for v in (*values, *extra) if np.isfinite(v)]
    if not values:
        return None
    low, high = min(values), max(values)
    pad = 0.12 * (high - low) if high > low else max(abs(high), 1e-9) * 0.1
    return low - pad, high + pad


def _panel(ax, time, traces: dict, *, reference=None, limits=None, bins=None) -> list[str]:
    """Draw one panel's traces (decimated to ``bins`` pixel columns if given), its y-range
    set by the tuned traces; a compared trace that swings far beyond them is drawn faint
    and its range written in the panel. Returns the traces so clipped."""
    names = draw_order(traces)
    tuned = [n for n in names if n not in _COMPARED] or names
    extra = [] if reference is None else [np.nanmin(reference), np.nanmax(reference)]
    window = _limits_of(traces, tuned, extra)
    if limits is not None and window is not None:  # show the limits a command reaches
        window = (min(window[0], limits[0]) if window[0] < 0.5 * limits[0] else window[0],
                  max(window[1], limits[1]) if window[1] > 0.5 * limits[1] else window[1])
    clipped = []
    if window is not None:
        span = window[1] - window[0]
        clipped = [n for n in names if n in _COMPARED
                   and np.nanmax(traces[n]) - np.nanmin(traces[n]) > _CLIP * span]
    for name in names:
        t, y = (time, traces[name]) if bins is None else envelope(time, traces[name], bins)
        compared = name in _COMPARED
        ax.plot(t, y, color=colour(name), lw=0.5 if name in clipped else 0.9 if compared else 1.3,
                alpha=0.18 if name in clipped else 0.75 if compared else 1.0,
                zorder=1 if compared else 2, label=name)
    if reference is not None:
        t, y = (time, reference) if bins is None else envelope(time, reference, bins)
        ax.plot(t, y, color=REFERENCE, ls="--", lw=0.9, zorder=3, label="reference")
    if limits is not None:
        for value in limits:
            ax.axhline(value, color="0.35", ls=":", lw=1.0, zorder=0)
    if clipped:
        ax.set_ylim(*window)
        ax.text(0.01, 0.97, "; ".join(f"{n} off scale ({np.nanmin(traces[n]):.3g} to "
                                      f"{np.nanmax(traces[n]):.3g})" for n in clipped),
                transform=ax.transAxes, fontsize=7, va="top", color=colour(clipped[0]),
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0, "pad": 1})
    ax.yaxis.set_major_locator(in_view_ticks(4))
    ax.xaxis.set_major_locator(in_view_ticks(3 if bins is None else "auto"))  # None: a zoom
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelsize=7)
    return clipped


def _time_labels(axes) -> None:
    """Time tick labels and the "time [s]" label once per column of ``axes`` (rows x columns,
    None where no panel is drawn), under its last panel, when every panel of the column spans
    the same time (the grid lines then align); otherwise under each scenario's last panel.
    Tick labels are most of a figure's text to draw."""
    for column in axes.T:
        shown = [ax for ax in column if ax is not None]
        if not shown:
            continue
        spans = {ax.get_xlim() for ax in shown}
        for ax in shown[:-1]:
            if len(spans) == 1 or ax.get_xlim() == shown[shown.index(ax) + 1].get_xlim():
                ax.tick_params(labelbottom=False)
        shown[-1].set_xlabel("time [s]", fontsize=8)


@plain_text
def response_png(response: pd.DataFrame, path: Path, title: str, output_label: str, *,
                 command_label: str | None = None,
                 limits: tuple[float, float] | Mapping[str, tuple[float, float]] | None = None,
                 zoom_s: float = ZOOM_S,
                 start_step: bool | None = None) -> None:
    """Time responses, one row of panels per scenario, one colour per gain source.

    Per scenario: the output against the reference over the whole horizon, and below it the
    actuator command with its limits ``(u_min, u_max)`` (when ``response`` has a ``control``
    column; ``limits`` may map each scenario to its own); beside them, the ``zoom_s``
    seconds after each step (the start, a current step; ``start_step``: whether the start is
    a step, by default if the reference is not zero). Long traces are drawn from their
    :func:`envelope` at the figure's resolution (the CSV keeps every sample). The paper's
    gains and the open loop are drawn underneath; if their swing is far larger than the
    tuned gains' they are clipped (and the panel says so), so that an unstable limit cycle
    does not hide the others.
    """
    time = response["time_s"].to_numpy()
    with_command = "control" in response
    data = {name: response[name].to_numpy() for name in
            ("reference", "output", "control", "disturbance") if name in response}
    # what a scenario gives its loop: the reference and every disturbance column (a joint
    # frame also carries the other loop's, and its outputs, which tell its scenarios apart)
    given = {name: response[name].to_numpy() for name in response.columns
             if name not in ("time_s", "source", "scenario", "output", "control")}
    sources, source_names = pd.factorize(response["source"].to_numpy())
    panels = groups(response["scenario"].to_numpy())
    events = []
    for _, rows in panels:
        first = rows[groups(sources[rows])[0][1]]
        events.append(step_times(time[first], data["reference"][first],
                                 data["disturbance"][first] if "disturbance" in data else None,
                                 start=start_step))
    zooms = max(len(e) for e in events)
    per = 2 if with_command else 1
    height = sum((2.2, 1.3)[:per]) * len(panels) + 1.2
    fig = blank_figure((9 + 2.6 * zooms, height))
    grid = fig.add_gridspec(per * len(panels), 1 + zooms, width_ratios=[3.4] + [1] * zooms,
                            height_ratios=[2.2, 1.3][:per] * len(panels))
    # only the panels drawn get axes: an axes costs its ticks even hidden
    axes = np.full((per * len(panels), 1 + zooms), None, dtype=object)
    notes, shown = set(), {}
    for index, ((scenario, rows), steps) in enumerate(zip(panels, events, strict=True)):
        lines = {source_names[code]: rows[picks] for code, picks in groups(sources[rows])}
        first = next(iter(lines.values()))
        t = time[first]
        row = per * index
        for col in range(1 + min(zooms, len(steps))):
            if col == 0:
                mask, bins = slice(None), pixel_columns(fig, grid[row, 0])
            else:
                start = steps[col - 1]
                mask = (t >= start - 0.05 * zoom_s) & (t <= start + zoom_s)
                bins = None
                # a zoom the scenario above already shows (the reference step before a
                # later current step) is drawn once: fewer axes, less to read and to draw.
                # The same gains under the same reference and disturbances until the zoom's
                # end respond alike; only the sensor noise's realisation differs.
                until = t <= start + zoom_s
                key = (start, *(values[first][until].tobytes() for values in given.values()))
                if shown.get(col) == key:
                    continue
                shown[col] = key
            top = axes[row, col] = fig.add_subplot(grid[row, col])
            bottom = None
            if with_command:
                bottom = axes[row + 1, col] = fig.add_subplot(grid[row + 1, col])
            outputs = {name: data["output"][r][mask] for name, r in lines.items()}
            notes.update(_panel(top, t[mask], outputs,
                                reference=data["reference"][first][mask], bins=bins))
            if bottom is not None:
                commands = {name: data["control"][r][mask] for name, r in lines.items()
                            if name != "open_loop"}
                if commands:
                    own = limits.get(scenario) if isinstance(limits, Mapping) else limits
                    notes.update(_panel(bottom, t[mask], commands, limits=own, bins=bins))
            if col == 0:
                top.set_title(scenario, fontsize=9, loc="left", y=1.0)
                top.set_ylabel(output_label, fontsize=8)
                if bottom is not None:
                    bottom.set_ylabel(command_label or "command", fontsize=8)
            else:
                top.set_title(f"{zoom_s:g} s after the step at {steps[col - 1]:g} s",
                              fontsize=8, y=1.0)
    _time_labels(axes)
    from matplotlib.lines import Line2D

    labels = draw_order(source_names)
    handles = [Line2D([], [], color=colour(name), lw=1.3) for name in labels]
    handles.append(Line2D([], [], color=REFERENCE, ls="--", lw=0.9))
    labels.append("reference")
    if limits is not None and with_command:
        handles.append(Line2D([], [], color="0.35", ls=":"))
        labels.append("actuator limits")
    # fixed margins [in]: tight_layout would draw the figure once more only to measure it
    height = fig.get_figheight()
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.06, 1 - 0.3 / height),
               ncol=min(len(labels), 7), fontsize=8, frameon=False)
    clipped = (f" ({', '.join(sorted(notes))}: off scale where noted, drawn faint)"
               if notes else "")
    fig.suptitle(title + clipped, x=0.01, y=1 - 0.08 / height, ha="left", va="top",
                 fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.99, top=1 - 0.95 / height, bottom=0.45 / height,
                        hspace=0.45, wspace=0.18)
    save(fig, path)
