"""``auvtune export RUNDIR``: the thin command over :mod:`auvtune.runs.export`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvtune.cli import options as o
from auvtune.cli.show import console_for
from auvtune.settings.options import ExportSettings

_EXPORT = ExportSettings.model_fields

__all__ = ["export"]


def export(
    run_dir: o.RunDir,
    source: o.schema_option(_EXPORT["source"]) = None,
    fmt: o.schema_option(_EXPORT["format"], flag="--format") = None,
    out: Annotated[Path | None, typer.Option(
        help="New folder for the files (default: RUNDIR/export).")] = None,
    force: o.Force = False,
) -> None:
    """Export the controller a run simulated, for the vehicle's computer.

    The C code steps exactly the simulated difference equations (derivative filter,
    integrator, anti-windup, limits, setpoint weight, derivative mode, latency) and holds
    the caudal fin's inner loop where the run has one; see docs/deploy.md."""
    chosen = o.chosen(ExportSettings, source=source, format=fmt)
    from auvtune.runs.export import export_run

    folder = out or run_dir / "export"
    files = export_run(run_dir, folder, source=chosen.source, fmt=chosen.format, force=force)
    console_for().print(f"wrote {', '.join(files)} to {folder}")
