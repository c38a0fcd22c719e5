"""The command line's options as shared ``Annotated`` aliases, and a run's options generated
from the settings schema.

A run's options (:func:`with_run_options`) are made from the schema's fields
(:mod:`auvtune.settings.schema`): help text, type and default come from there, so no
default is written in ``cli/``. The common ones are shown in ``--help``; every key is given
with ``--set section.key=value``, and the other fields' flags stay accepted (hidden) for the
scripts that use them. The others (output folder, threads, ``--json``) are the command
line's own switches.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Annotated, Any

import typer

from auvtune import limits
from auvtune.settings.options import command_line_fields, field_info, field_kind

__all__ = ["COMMON", "chosen", "given_options", "option_help", "schema_option",
           "with_run_options"]

# the run options shown in --help (the others through --set, or their hidden flags)
COMMON = ("current", "current_time", "wave", "reference", "gains", "seed", "population",
          "generations", "cost", "horizon", "dt", "objectives", "idealised", "checks",
          "vehicle")


def option_help(info) -> str:
    """A field's help text with its default (the schema's), as ``--help`` shows it."""
    default = info.get_default(call_default_factory=True)
    if default is None or isinstance(default, bool) or default == ():
        return info.description
    return f"{info.description} [default: {default:g}]" if isinstance(default, float) else (
        f"{info.description} [default: {default}]")


def _run_option(name: str, hidden: bool) -> Any:
    path, inverted = command_line_fields()[name]
    info = field_info(path)
    kind = field_kind(info)
    if inverted:
        kind = bool
    cli_type = list[str] if kind is list else kind
    flag = "--" + name.replace("_", "-")
    return Annotated[cli_type | None, typer.Option(
        flag, help=info.description if inverted else option_help(info), hidden=hidden,
        show_default=False, metavar="KP,KI,KD" if kind is list else None)]


def with_run_options(shown: Iterable[str] = COMMON, *, leave_out: Iterable[str] = ()
                     ) -> Callable:
    """Give a command's function every run option of the schema as a keyword parameter
    (``None`` when not given; see :func:`given_options`), after its own parameters; those in
    ``shown`` appear in ``--help``. The function takes them as ``**options``."""
    shown, leave_out = set(shown), set(leave_out)

    def decorate(function: Callable) -> Callable:
        signature = inspect.signature(function)
        own = [p for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
        generated = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                       annotation=_run_option(name, name not in shown))
                     for name in command_line_fields() if name not in leave_out]
        function.__signature__ = signature.replace(parameters=own + generated)
        return function

    return decorate


def given_options(options: dict[str, Any]) -> dict[str, Any]:
    """The run options given on the command line, by name (each not given is ``None``)."""
    names = command_line_fields()
    return {name: value for name, value in options.items()
            if name in names and value is not None and value != [] and value != ()}


def chosen(section, **values):
    """``section``'s settings from the values given on the command line (``None``: not
    given, the schema's default), validated (a bad value is a usage error)."""
    return section.checked(**{k: v for k, v in values.items() if v is not None})


def schema_option(info, *, flag: str | None = None, kind: Any = None) -> Any:
    """``Annotated[kind | None, typer.Option]`` for a field of a command's settings section
    (its help and default from the schema; ``None`` when not given)."""
    kind = kind or field_kind(info)
    decls = (flag,) if flag else ()
    return Annotated[kind | None, typer.Option(*decls, help=option_help(info),
                                               show_default=False)]


# --------------------------------------------------------------------------- the others

Set = Annotated[list[str] | None, typer.Option(
    "--set", metavar="KEY=VALUE",
    help="Any run setting by its config-file key, e.g. scenario.tp=8 or "
         "constraints.max_ms=1.6 (repeatable; every key in docs/options.md).")]
Config = Annotated[Path | None, typer.Option(
    help=f"Run config TOML (at most {limits.MAX_TEXT_FILE_BYTES >> 20} MiB); options given "
         "here override it.")]
Resume = Annotated[Path | None, typer.Option(
    help="Continue the interrupted run in this folder from its checkpoint.")]
RunOut = Annotated[Path | None, typer.Option(
    "--out", help="New run folder (default: results/LOOP-TIME-seedN).")]
NoPlots = Annotated[bool, typer.Option("--no-plots", help="Skip PNG plots.")]
Json = Annotated[bool, typer.Option("--json", help="Print a machine-readable JSON report.")]
Force = Annotated[bool, typer.Option(
    "--force", help="Replace an existing output folder (only one that auvtune wrote).")]
Threads = Annotated[int | None, typer.Option(
    help="Cores for the evaluator (default: all, or NUMBA_NUM_THREADS); results do not "
         "depend on it.")]
Wide = Annotated[bool, typer.Option(
    "--wide", help="Print every column of the result table (default: the key ones, which fit "
                   "100 columns).")]
Vehicle = Annotated[Path | None, typer.Option(
    help=field_info(("vehicle",)).description)]
RunDir = Annotated[Path, typer.Argument(metavar="RUNDIR", help="A finished run folder.")]
FromRun = Annotated[Path | None, typer.Option(
    "--from", help="simulate: a finished run whose settings and gain sets to evaluate again "
                   "(the options given here replace its settings; its gains are user, "
                   "user1, ...).")]
Source = Annotated[str | None, typer.Option(
    help="With --from: only this gain set of the run (ga, baseline, paper, ...).")]
