"""What every command shares: the console, number formatting, the evaluator's threads and
the vehicle.

Everything printed may hold text from a user or a file (a path, a vehicle name, a gains.csv
source): the console takes no markup or emoji codes (``[red]x`` prints as written, ``[/]x``
cannot fail) and shows control characters and escape sequences escaped
(:func:`auvtune.errors.plain`), so no input can restyle or rewrite the terminal. Styles are
given as ``style=``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from rich.console import Console

from auvtune.errors import UsageError, plain

__all__ = ["check_threads", "console_for", "fmt", "plain", "progress_bar", "set_threads",
           "vehicle_from"]

class _PlainConsole(Console):
    """A console that escapes what it prints (:func:`auvtune.errors.plain`), tables and
    captions included."""

    def render_str(self, text: str, **kwargs):
        return super().render_str(plain(text, lines=True), **kwargs)


def console_for() -> Console:
    """The console on standard output, printing text as written (no markup, no emoji codes,
    control characters escaped); wide tables stay readable in a file or a pipe."""
    width = None if sys.stdout.isatty() else 180
    return _PlainConsole(file=sys.stdout, highlight=False, soft_wrap=True, width=width,
                         markup=False, emoji=False)


def check_threads(threads: int | None) -> None:
    """Refuse ``--threads`` below 1 before numba is loaded (:func:`set_threads` checks the
    upper bound, the cores numba may use)."""
    if threads is not None and threads < 1:
        raise UsageError(f"--threads must be between 1 and the cores (or NUMBA_NUM_THREADS), "
                          f"got {threads}")


@contextmanager
def progress_bar(description: str, console: Console | None = None,
                 total: int | None = None) -> Iterator[Callable[..., None]]:
    """A rich progress bar for long work; yields ``report(done, total, info="")``, the
    callback the core's ``on_progress`` takes (``done`` of ``total`` steps, ``info`` what
    is being done). The bar appears at the first report, so that a command refused before
    its work starts prints nothing but its error."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from auvtune.errors import plain

    # text, not markup: the info names gain sets and scenarios from files ("[/]x" is a name)
    progress = Progress(TextColumn("{task.description}", style="bold", markup=False),
                        BarColumn(), TextColumn("{task.completed}/{task.total}"),
                        TextColumn("{task.fields[info]}", markup=False), TimeElapsedColumn(),
                        console=console or console_for())
    task = progress.add_task(plain(description), total=total, info="")

    def report(done: int, total: int, info: str = "") -> None:
        if not progress.live.is_started:
            progress.start()
        progress.update(task, completed=done, total=total, info=plain(info))

    try:
        yield report
    finally:
        if progress.live.is_started:
            progress.stop()


def set_threads(threads: int | None) -> None:
    """The evaluator's threads; more than the cores numba may use is a usage error."""
    from auvtune.errors import ConfigError
    from auvtune.sim.simulate import set_threads as set_evaluator_threads

    try:
        set_evaluator_threads(threads)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


def vehicle_from(path: Path | None):
    from auvtune.model.vehicle import load_vehicle

    return load_vehicle(path)


def fmt(value, digits: int = 4) -> str:
    """A number for a table: ``—`` for none, ``a+bj`` for a complex one."""
    if value is None:
        return "—"
    if isinstance(value, complex):
        if abs(value.imag) < 1e-12:
            return f"{value.real:.{digits}g}"
        return f"{value.real:.{digits}g}{value.imag:+.{digits}g}j"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)
