"""Run folders and atomic writes: a result is complete on disk or absent, never half-written."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from auvtune.errors import ResultsError

__all__ = ["move_into_place", "refuse_existing", "run_folder", "state_space_frames",
           "write_csv", "write_json", "write_text"]


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_csv(path: Path, frame: pd.DataFrame, *, index: bool = False) -> None:
    """Write a tidy CSV atomically (the index only when asked)."""
    write_text(path, frame.to_csv(index=index))


def write_json(path: Path, data: object) -> None:
    """Write JSON (indented, sorted keys) atomically."""
    write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def refuse_existing(path: Path, *, force: bool = False) -> None:
    """Raise unless ``path`` is new or ``force`` allows replacing it.

    Raises
    ------
    ResultsError
        If ``path`` exists and ``force`` is false.
    """
    if Path(path).exists() and not force:
        raise ResultsError(f"{path} already exists: choose another --out or pass --force")


def move_into_place(staging: Path, path: Path) -> None:
    """Rename a complete ``staging`` folder to ``path``, replacing an existing one last."""
    if path.exists():
        old = path.with_name(f".{path.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
        os.replace(staging, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, path)


@contextmanager
def run_folder(path: Path, *, force: bool = False) -> Iterator[Path]:
    """Fill a run folder in a staging directory, then move it into place in one rename.

    Parameters
    ----------
    path : Path
        Final folder. It must not exist unless ``force``; then it is replaced only once the
        new folder is complete.
    force : bool
        Replace an existing folder.

    Yields
    ------
    Path
        The staging folder to write into.

    Raises
    ------
    ResultsError
        If ``path`` exists and ``force`` is false, or it cannot be created.
    """
    path = Path(path)
    refuse_existing(path, force=force)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
        staging.chmod(0o755)  # mkdtemp creates 0700
    except OSError as exc:
        raise ResultsError(f"cannot create {path}: {exc.strerror}") from None
    try:
        yield staging
        move_into_place(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def state_space_frames(system) -> dict[str, pd.DataFrame]:
    """A, B, C, D of a named ``StateSpace`` as DataFrames labelled by signal names."""
    states, inputs, outputs = system.state_labels, system.input_labels, system.output_labels
    frames = {
        "A": pd.DataFrame(system.A, index=states, columns=states),
        "B": pd.DataFrame(system.B, index=states, columns=inputs),
        "C": pd.DataFrame(system.C, index=outputs, columns=states),
        "D": pd.DataFrame(system.D, index=outputs, columns=inputs),
    }
    for name, frame in frames.items():
        frame.index.name = "state" if name in "AB" else "output"
    return frames


def csv_text(frame: pd.DataFrame) -> str:
    """``frame.to_csv(index=False)``, the same bytes, several times faster on long tables.

    For float, integer and string columns (floats as ``repr``, NaN as an empty field,
    strings quoted as the csv module's minimal quoting does), which is what response
    tables hold; each distinct value is formatted once.
    """
    def quote(text: str) -> str:
        if any(mark in text for mark in ',"\n\r'):
            return '"' + text.replace('"', '""') + '"'
        return text

    columns = []
    for name in frame.columns:
        values = frame[name].to_numpy()
        if values.dtype == np.float64:  # distinct bit patterns, so -0.0 stays "-0.0"
            unique, inverse = np.unique(values.view(np.int64), return_inverse=True)
            distinct = np.array(["" if np.isnan(v) else repr(v)
                                 for v in unique.view(np.float64).tolist()], dtype=object)
            text = distinct[inverse].tolist()
        elif values.dtype.kind in "iu":
            text = [str(v) for v in values.tolist()]
        elif values.dtype.kind == "O" and all(isinstance(v, str) for v in pd.unique(values)):
            quoted = {v: quote(v) for v in pd.unique(values)}
            text = [quoted[v] for v in values.tolist()]
        else:
            raise TypeError(f"csv_text: column {name!r} of dtype {values.dtype} is not "
                            "float64, integer or string")
        columns.append(text)
    header = ",".join(quote(str(name)) for name in frame.columns)
    return "\n".join([header, *map(",".join, zip(*columns, strict=True))]) + "\n"
