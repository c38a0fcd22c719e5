"""What a command reads, and so the folders ``--force`` must never replace.

A command's inputs are named pairs ``(what, path)``, e.g. ``("vehicle file", "boat.toml")``
or ``("run folder", "results/v1")``. Replacing a folder removes everything in it, so a
folder that is an input, or holds one, is refused before anything is written.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from auvtune.errors import ResultsError

__all__ = ["Inputs", "refuse_inputs"]

# What a command reads: (what it is, its path), e.g. ("vehicle file", Path("boat.toml"))
Inputs = Iterable[tuple[str, str | os.PathLike | None]]


def _locations(item: str | os.PathLike) -> set[Path]:
    """Where ``item`` is on disk: its resolved path and, for a symbolic link, the link
    itself (removing either loses it)."""
    absolute = Path(os.path.abspath(item))
    return {absolute.resolve(), absolute.parent.resolve() / absolute.name}


def refuse_inputs(path: Path, inputs: Inputs) -> None:
    """Raise if replacing the folder ``path`` would remove one of a command's inputs.

    Parameters
    ----------
    path : Path
        An existing folder that is about to be replaced (removed, then renamed over).
    inputs : iterable of (str, path)
        What the command reads and its path; ``None`` paths are skipped.

    Raises
    ------
    ResultsError
        If ``path`` is an input or holds one (a vehicle or config file inside it, a run
        folder inside it, ...).
    """
    target = Path(path).resolve()
    for what, item in inputs:
        if item is None:
            continue
        for where in _locations(item):
            if where == target or target in where.parents:
                verb = "is" if where == target else "holds"
                raise ResultsError(f"--force would replace {path}, which {verb} the {what} "
                                   f"{item} this command reads: choose another --out")


