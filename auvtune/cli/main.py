"""auvtune's command line: thin typer wrappers over the core. Only the command line prints
or exits; its commands live in :mod:`auvtune.cli.analysis`, :mod:`auvtune.cli.tuning` and
:mod:`auvtune.cli.results`, their shared options in :mod:`auvtune.cli.options`."""

from __future__ import annotations

import os
import sys
import warnings
from typing import Annotated

import typer

from auvtune import __version__
from auvtune.cli import analysis, results, tuning
from auvtune.cli.export import export
from auvtune.cli.joint import joint
from auvtune.cli.show import plain
from auvtune.errors import AuvtuneError, ConfigError, Interrupted, UsageError
from auvtune.settings import LOOPS

__all__ = ["app", "main"]

_SETTINGS = dict(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                 rich_markup_mode=None)
app = typer.Typer(
    name="auvtune",
    help="Tune PID loops of a biomimetic AUV with a genetic algorithm; analyse its model.",
    **_SETTINGS,
)


def _version(value: bool) -> None:
    if value:
        print(f"auvtune {__version__}")
        raise typer.Exit()


@app.callback()
def _options(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="Print auvtune's version and exit.")] = False) -> None:
    """Tune PID loops of a biomimetic AUV with a genetic algorithm; analyse its model."""


# an unknown loop is an unknown command (exit 2), with click's "Did you mean ...?"
simulate = typer.Typer(help=tuning.SIMULATE_HELP, **_SETTINGS)

app.command()(analysis.analyze)
app.command()(analysis.model)
app.command()(analysis.stress)
for _loop in LOOPS:
    app.command(name=_loop, help=tuning.TUNE_HELP[_loop] + tuning.TUNE_DETAIL)(
        tuning.tune_command)
    simulate.command(name=_loop, help=f"Evaluate given gains on the {_loop} loop's scenarios, "
                                      "without the GA.")(tuning.tune_command)
app.add_typer(simulate, name="simulate")
app.command()(results.batch)
app.command()(results.robust)
app.command()(results.validate)
app.command()(results.reproduce)
app.command(name="joint")(joint)
app.command(name="export")(export)

# typer re-exports click's BadParameter; its base is the UsageError that option parsing raises
# (click's own class or the copy newer typer releases vendor).
_USAGE_ERROR = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
_INTERRUPTED = 130  # the shell's code for a process ended by SIGINT


def _error(message: str) -> None:
    print(f"error: {plain(message)}", file=sys.stderr)


def _warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one escaped line: it may quote a vehicle file's text (warnings.showwarning)."""
    print(f"warning: {plain(str(message))} ({category.__name__})", file=sys.stderr)


def _check_numba_threads(environ) -> None:
    """NUMBA_NUM_THREADS as numba will read it on import (``int(value)``, at least 1).

    numba raises a bare ValueError (a traceback) for a value < 1 and, for one that is not an
    integer, warns over several lines and runs on all cores; checked here before any command
    imports it.

    Raises
    ------
    ConfigError
        If the variable is set to anything but a positive integer.
    """
    value = environ.get("NUMBA_NUM_THREADS")
    if value is None:
        return
    try:
        threads = int(value)
    except ValueError:
        threads = 0
    if threads < 1:
        raise ConfigError(f"environment variable NUMBA_NUM_THREADS={value!r}: expected a "
                          "positive integer (the threads numba may use), or leave it unset")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app and turns known errors into one line and an exit code.

    Exit codes: 0 success, 1 an auvtune error (a bad file or vehicle, an existing output, a
    failed run), 2 a usage error (a bad command-line value, ``--set`` or settings key),
    130 interrupted.
    """
    # idle evaluator threads sleep instead of spinning between GA generations (CPU time)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    with warnings.catch_warnings():
        warnings.showwarning = _warning
        _main(argv)


def _main(argv: list[str] | None) -> None:
    try:
        _check_numba_threads(os.environ)
        command = typer.main.get_command(app)
        code = command.main(args=argv, prog_name="auvtune", standalone_mode=False)
    except _USAGE_ERROR as exc:
        message = exc.format_message().strip().replace("\n", " ")
        _error(f"{message} (see 'auvtune --help')")
        sys.exit(2)
    except (KeyboardInterrupt, typer.Abort):
        code = _INTERRUPTED
    except Interrupted as exc:
        _error(str(exc))
        sys.exit(_INTERRUPTED)
    except UsageError as exc:  # a command-line value or a settings key
        _error(str(exc))
        sys.exit(2)
    except AuvtuneError as exc:
        _error(str(exc))
        sys.exit(1)
    except MemoryError:  # the size check lets through what the machine may still lack
        _error("out of memory: this run needs more than the machine has free; shorten "
               "--horizon, or use fewer scenarios or candidates (results are written only "
               "when complete)")
        sys.exit(1)
    if code == _INTERRUPTED:  # typer turns a KeyboardInterrupt into this code, silently
        _error("interrupted")
    sys.exit(code if isinstance(code, int) else 0)
