"""What every figure shares: one colour per gain source, new figures, and the decimation
of long traces to the figure's pixel columns."""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd

__all__ = ["DPI", "REFERENCE", "blank_figure", "colour", "decades", "draw_order", "envelope",
           "figure", "groups", "in_view_ticks", "pixel_columns", "plain_text", "save"]

DPI = 110
# zlib's level for the PNG files: 3 writes a large figure in about half the CPU time of the
# default 6, for files about 6 % larger (the same pixels)
PNG_COMPRESSION = 3

# One colour per source in every figure (responses, validation, robustness, loops, Pareto):
# the tuned gains in strong colours, the comparisons muted, the reference black.
_COLOURS = {
    "ga": "#1f5fbf", "joint": "#1f5fbf", "ga_nominal": "#17a2b8",
    "sequential": "#e07b00", "baseline": "#2a9d2a", "paper": "#c43c3c",
    "open_loop": "#8c8c8c",
}
_USER = ("#8e44ad", "#b5651d", "#d63384", "#5c6bc0")  # user, user2, ...
_OTHER = ("#6d4c41", "#00897b", "#7cb342", "#f4511e")
REFERENCE = "#000000"
# drawn first (underneath) to last (on top): an unstable paper loop's limit cycle must not
# hide the tuned traces
_DEPTH = {"open_loop": 0, "paper": 1, "baseline": 2, "sequential": 3, "ga_nominal": 4}


def colour(source: str) -> str:
    """The colour of a gain source (``ga``, ``baseline``, ``paper``, ``user``, ``user2``...),
    the same in every figure."""
    if source in _COLOURS:
        return _COLOURS[source]
    if source.startswith("user"):
        digits = source[4:]
        return _USER[(int(digits) - 1 if digits.isdigit() else 0) % len(_USER)]
    return _OTHER[sum(map(ord, source)) % len(_OTHER)]


def draw_order(sources) -> list:
    """Sources in drawing order: comparisons underneath, the tuned gains on top."""
    return sorted(sources, key=lambda s: _DEPTH.get(str(s), 5))


def blank_figure(figsize: tuple[float, float]):
    """A new figure without axes, not registered with pyplot."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def figure(rows: int, cols: int, figsize: tuple[float, float], **subplots):
    """A new figure (not registered with pyplot) and its ``(rows, cols)`` axes."""
    fig = blank_figure(figsize)
    return fig, fig.subplots(rows, cols, **subplots)


def decades(axis) -> None:
    """A logarithmic ``axis`` ticked at the decades only, labelled in plain numbers (0.01,
    0.1, 1): matplotlib's default labels are mathtext, which no figure parses, and its minor
    ticks cost more to draw than the plot."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    axis.set_major_locator(_in_view(LogLocator)(10, numticks=8))
    axis.set_minor_locator(NullLocator())
    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))


def in_view_ticks(nbins="auto"):
    """A tick locator like matplotlib's ``MaxNLocator(nbins)`` (``"auto"``: its default
    ``AutoLocator``) that returns only the ticks inside the axis' view. Matplotlib creates a
    tick (two lines, a grid line, two labels: about a millisecond of CPU) for every location
    its locator returns, one step beyond each end included, and draws only those in view."""
    from matplotlib.ticker import MaxNLocator

    # AutoLocator's steps, MaxNLocator's own default otherwise
    return _in_view(MaxNLocator)(nbins, steps=[1, 2, 2.5, 5, 10] if nbins == "auto" else None)


@functools.cache
def _in_view(locator: type) -> type:
    """A subclass of the tick locator class ``locator`` whose ticks are those in view."""

    class InView(locator):
        def __call__(self):
            low, high = sorted(self.axis.get_view_interval())
            slack = 1e-10 * (high - low)  # as matplotlib's own test of which ticks to draw
            return [loc for loc in super().__call__() if low - slack <= loc <= high + slack]

    return InView


def plain_text(draw):
    """Decorate a figure function so that no text it creates is read as mathtext (text from
    files: a gains.csv source, a vehicle name; ``$\\undefined$`` is a label, not a parse
    error). No figure of auvtune's uses mathtext."""

    @functools.wraps(draw)
    def drawn(*args, **kwargs):
        import matplotlib

        args = [_plain_labels(value) for value in args]
        kwargs = {key: _plain_labels(value) for key, value in kwargs.items()}
        with matplotlib.rc_context({"text.parse_math": False}):
            return draw(*args, **kwargs)

    return drawn


def _plain_labels(value):
    """Text that becomes a label, escaped (:func:`auvtune.errors.plain`: fonts have no glyph
    for a control character): a string, a table's ``source`` and ``scenario`` columns, the
    keys of a mapping by gain set."""
    from auvtune.errors import plain

    if isinstance(value, str):
        return plain(value, lines=True)
    if isinstance(value, pd.DataFrame):
        for column in ("source", "scenario"):
            if column in value.columns:  # the distinct labels only: a table can be long
                names = {name: plain(str(name), lines=True) for name in value[column].unique()}
                if any(str(name) != text for name, text in names.items()):
                    value = value.assign(**{column: value[column].map(names)})
        return value
    if isinstance(value, dict) and all(isinstance(key, str) for key in value):
        return {plain(key, lines=True): item for key, item in value.items()}
    return value


def save(fig, path) -> None:
    """Write ``fig`` as PNG, every text drawn as written: text from files (a gains.csv source,
    a vehicle name) is never read as mathtext (``$\\undefined$`` is a label, not a parse
    error) and its control characters are escaped (:func:`auvtune.errors.plain`; fonts have
    no glyph for them). No figure of auvtune's uses mathtext."""
    from matplotlib.text import Text

    from auvtune.errors import plain

    for text in fig.findobj(Text):
        text.set_parse_math(False)
        text.set_text(plain(text.get_text(), lines=True))
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESSION})


def envelope(time: np.ndarray, values: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """A trace decimated to ``bins`` columns of pixels, keeping each column's extremes.

    Each of ``bins`` equal runs of samples is replaced by its first sample, its minimum and
    its maximum (in time order), so that the drawn line covers the same pixels as the full
    trace: peaks and oscillations stay visible. Traces of at most ``3 bins`` samples are
    returned unchanged.
    """
    time, values = np.asarray(time), np.asarray(values, dtype=float)
    if values.size <= 3 * bins:
        return time, values
    width = -(-values.size // bins)  # samples per column
    columns = -(-values.size // width)
    padded = np.full(columns * width, np.nan)
    padded[: values.size] = values
    padded = padded.reshape(columns, width)
    finite = np.isfinite(padded)
    start = np.arange(columns)[:, None] * width
    picks = start + np.column_stack([
        np.zeros(columns, dtype=int),
        np.argmin(np.where(finite, padded, np.inf), axis=1),
        np.argmax(np.where(finite, padded, -np.inf), axis=1),
    ])
    picks = np.unique(np.append(np.minimum(picks, values.size - 1), values.size - 1))
    return time[picks], values[picks]


def pixel_columns(fig, place) -> int:
    """The width in pixels at :data:`DPI` of an axes or of a grid cell (``SubplotSpec``) of
    ``fig``."""
    box = place.get_position(fig) if hasattr(place, "get_gridspec") else place.get_position()
    return max(1, int(box.width * fig.get_figwidth() * DPI))


def groups(labels: np.ndarray) -> list[tuple[object, np.ndarray]]:
    """``(label, row indices)`` per distinct label, in order of first appearance (one
    hashing pass: a response table has 10^5 rows of labels)."""
    codes, names = pd.factorize(labels)
    order = np.argsort(codes, kind="stable")
    return list(zip(names, np.split(order, np.cumsum(np.bincount(codes))[:-1]), strict=True))
