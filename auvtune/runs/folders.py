"""Run folders and atomic writes: a result is complete on disk or absent, never half-written.

Every folder auvtune creates carries a marker file (:data:`MARKER`) naming its kind;
``--force`` replaces only a folder of the kind the same command writes, so it can never
remove what auvtune did not write, a folder of another command or the working directory.
A folder being created or replaced is locked (an ``fcntl`` lock on a sibling ``.NAME.lock``
holding the owner's pid); its replacement is staged in ``.NAME.staging``
(:mod:`auvtune.runs.staging`). No lock, staging or removed folder is followed through a link.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
import unicodedata
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from auvtune import __version__
from auvtune.errors import ConfigError, ResultsError
from auvtune.files import read_json
from auvtune.runs.inputs import Inputs, refuse_inputs
from auvtune.runs.staging import (
    MARKER,
    cannot_write,
    locked,
    new_staging,
    recover_replaced,
    remove_stale,
    staging_root,
)

__all__ = ["KINDS", "MARKER", "cannot_write", "check_folder_name", "claimed",
           "default_batch_folder", "default_run_folder", "first_collision",
           "folder_key", "is_empty", "locked", "mark", "marker_kind", "move_into_place",
           "refuse_existing", "refuse_special_name", "refuse_working_directory", "run_folder",
           "state_space_frames", "write_csv", "write_json", "write_text"]

# Windows device names (reserved with any extension) and the files auvtune keeps in a batch
# folder: a run folder of either name would be unusable or collide with them
_DEVICES = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(1, 10)),
            *(f"lpt{i}" for i in range(1, 10))}
_BATCH_FILES = {"summary.csv", "batch.json"}
_NAME_CHARACTERS = re.compile(r"[\w.-]+")
MAX_NAME_LENGTH = 100  # leaves room for the staging and lock names within 255 bytes
# file systems count a name's bytes (NAME_MAX = 255): the longest name auvtune derives from a
# folder's is a temporary ``.NAME.XXXXXXXX.tmp`` or ``.NAME.PID.old``, at most 20 bytes more
NAME_MAX_BYTES = 255
MAX_NAME_BYTES = NAME_MAX_BYTES - 20


def default_run_folder(loop: str, seed: int) -> Path:
    """``results/LOOP-YYYYmmdd-HHMMSS-seedN``: a new run's folder when none is given."""
    return Path("results") / f"{loop}-{time.strftime('%Y%m%d-%H%M%S')}-seed{seed}"


def default_batch_folder(batch_file: Path) -> Path:
    """``results/batch-NAME``: a batch's folder when none is given."""
    return Path("results") / f"batch-{Path(batch_file).stem}"


def write_text(path: Path, text: str | Iterable[str]) -> None:
    """Write ``text`` (or its pieces) to ``path`` via a temporary file and an atomic rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.writelines([text] if isinstance(text, str) else text)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:  # name the file (full disk)
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise


def write_csv(path: Path, frame: pd.DataFrame, *, index: bool = False) -> None:
    """Write a tidy CSV atomically (the index only when asked)."""
    write_text(path, frame.to_csv(index=index))


def write_json(path: Path, data: object) -> None:
    """Write JSON (indented, sorted keys) atomically."""
    write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def mark(folder: Path, kind: str) -> None:
    """Write auvtune's marker into ``folder``: a folder ``--force`` may replace later."""
    write_json(Path(folder) / MARKER, {"auvtune": __version__, "kind": kind})


def is_empty(folder: Path) -> bool:
    """True if ``folder`` is a directory holding nothing but, at most, auvtune's marker."""
    folder = Path(folder)
    return folder.is_dir() and not folder.is_symlink() and all(
        entry.name == MARKER for entry in folder.iterdir())


def marker_kind(folder: Path) -> str | None:
    """The kind recorded in ``folder``'s marker (``run``, ``batch``, ...), ``None`` if it
    has no readable one."""
    marker = Path(folder) / MARKER
    if not marker.is_file():  # a named pipe there would block the read
        return None
    try:
        kind = read_json(marker, "marker", limit=1 << 12).get("kind")
    except (ConfigError, AttributeError):  # also anything but a small regular file
        return None
    return kind if isinstance(kind, str) else None


def refuse_special_name(path: Path) -> None:
    """Raise if ``path`` names the current, parent or root folder rather than a new one."""
    path = Path(path)
    if not path.resolve().name or path.name in ("", ".", ".."):  # '', '.', '..' or '/'
        raise ResultsError(f"--out {str(path)!r}: expected a new folder's name such as "
                           "results/run1, not the current, parent or root folder")


# what each kind of folder holds, as a refusal names it (the kinds of :func:`mark`)
KINDS = {"run": "a tuning run", "joint": "a joint run", "batch": "a batch",
         "robust": "a robustness analysis", "validate": "a validation",
         "reproduce": "a reproduction report", "model": "a model export",
         "plots": "Bode plots", "results": "results"}


def _named(kind: str | None) -> str:
    if kind is None:
        return "an auvtune folder of unknown kind"
    return KINDS.get(kind, f"an auvtune folder of kind {kind!r}")


def refuse_working_directory(path: Path) -> None:
    """Raise if ``path`` is the working directory or one of its parents (``--out ../F``
    run from inside ``F``): replacing it would remove the folder the command runs in."""
    cwd = Path.cwd().resolve()
    target = Path(path).resolve()
    if target == cwd or target in cwd.parents:
        verb = "is" if target == cwd else "holds"
        raise ResultsError(f"{path} {verb} the working directory {cwd}: auvtune never "
                           "replaces it; run the command from outside it or choose another "
                           "--out")


def refuse_existing(path: Path, *, force: bool = False, inputs: Inputs = (),
                    kind: str | None = None) -> None:
    """Raise unless ``path`` is new (or empty), or ``force`` may replace it.

    ``force`` replaces only a folder that auvtune created (it holds :data:`MARKER`) of
    ``kind`` (the kind the command writes; ``None``: any), that neither is nor holds any
    of ``inputs`` (see :func:`refuse_inputs`) nor the working directory.

    Raises
    ------
    ResultsError
        If ``path`` exists and ``force`` is false, or it is not a folder auvtune wrote, is
        of another kind, holds an input or the working directory.
    """
    path = Path(path)
    refuse_special_name(path)
    if not (path.exists() or path.is_symlink()):
        return
    refuse_working_directory(path)
    if is_empty(path):
        return
    if not force:
        raise ResultsError(f"{path} already exists: choose another --out or pass --force")
    if path.is_symlink() or not (path / MARKER).is_file():
        raise ResultsError(f"{path} was not written by auvtune (no {MARKER} marker): --force "
                           "replaces only auvtune's folders; remove it yourself or choose "
                           "another --out")
    refuse_inputs(path, inputs)
    found = marker_kind(path)
    if kind is not None and found != kind:
        raise ResultsError(f"{path} holds {_named(found)}, not {_named(kind)}: --force "
                           "replaces only a folder of the kind this command writes; choose "
                           "another --out")


@contextmanager
def claimed(path: Path, *, force: bool = False, inputs: Inputs = (),
            kind: str | None = None) -> Iterator[None]:
    """Hold the lock of a folder to create or replace, once it is sure that it may be.

    With the lock held, a folder that a replacement killed between its two renames had
    moved aside is put back first, then what killed writers staged is removed
    (:mod:`auvtune.runs.staging`).

    Raises
    ------
    ResultsError
        As :func:`refuse_existing` and :func:`locked` do.
    """
    path = Path(path)
    inputs = list(inputs)
    refuse_existing(path, force=force, inputs=inputs, kind=kind)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise cannot_write(exc, path) from None
    with locked(path):
        try:
            recover_replaced(path)
        except OSError as exc:
            raise cannot_write(exc, path) from None
        # again, now no one else writes
        refuse_existing(path, force=force, inputs=inputs, kind=kind)
        remove_stale(path)
        yield


def move_into_place(staging: Path, path: Path, *, old: Path | None = None) -> None:
    """Rename a complete ``staging`` folder to ``path``, replacing an existing one last.

    The caller holds :func:`locked` on ``path`` and has checked with
    :func:`refuse_existing` that an existing ``path`` is auvtune's. The replaced folder is
    renamed to ``old`` (default ``.NAME.staging/PID.old``), then removed.
    """
    if os.path.lexists(path):
        old = old or staging_root(path) / f"{os.getpid()}.old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
        os.replace(staging, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, path)


@contextmanager
def run_folder(path: Path, *, force: bool = False, kind: str = "results",
               inputs: Inputs = ()) -> Iterator[Path]:
    """Fill a new folder in a staging directory, then move it into place in one rename.

    Parameters
    ----------
    path : Path
        Final folder. It must not exist unless ``force``; then it is replaced only once the
        new folder is complete, and only if auvtune wrote it.
    force : bool
        Replace an existing folder.
    kind : str
        What the folder holds, recorded in its marker.
    inputs : iterable of (str, path)
        What the command reads (see :func:`refuse_inputs`): a folder that is or holds one
        is never replaced.

    Yields
    ------
    Path
        The staging folder to write into.

    Raises
    ------
    ResultsError
        If ``path`` exists and may not be replaced, is in use, or cannot be written.
    """
    path = Path(path)
    with claimed(path, force=force, inputs=inputs, kind=kind):
        try:
            staging = new_staging(path)
        except OSError as exc:
            raise cannot_write(exc, path) from None
        try:
            mark(staging, kind)
            yield staging
            move_into_place(staging, path)
        except OSError as exc:
            shutil.rmtree(staging, ignore_errors=True)
            remove_stale(path)
            raise cannot_write(exc, path) from None
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            remove_stale(path)
            raise
        remove_stale(path)


def check_folder_name(name: object) -> str | None:
    """Why ``name`` cannot be a run folder inside a batch folder, or ``None`` if it can.

    A safe name is one path component of letters, digits, ``-``, ``_`` and ``.``, not
    starting with ``.`` (auvtune's hidden staging and lock files), not a Windows device name
    or a file auvtune writes in a batch folder, at most :data:`MAX_NAME_LENGTH` characters
    and :data:`MAX_NAME_BYTES` bytes in UTF-8.
    """
    if not isinstance(name, str):
        return "expected a string"
    if not name:
        return "it is empty"
    if "/" in name or "\\" in name:
        return "it contains a path separator"
    if any(unicodedata.category(char) in ("Cc", "Cf", "Zl", "Zp") for char in name):
        return "it contains a control character"
    if not _NAME_CHARACTERS.fullmatch(name):
        return "it contains a character other than letters, digits, '-', '_' and '.'"
    if name.startswith("."):
        return "it starts with '.'"
    if len(name) > MAX_NAME_LENGTH:
        return f"it is longer than {MAX_NAME_LENGTH} characters"
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        return (f"it is {len(name.encode('utf-8'))} bytes long in UTF-8, above {MAX_NAME_BYTES}: "
                f"auvtune's lock and staging names add up to {NAME_MAX_BYTES - MAX_NAME_BYTES} "
                f"bytes within the file system's {NAME_MAX_BYTES}")
    key = folder_key(name)
    if key in _BATCH_FILES or key.split(".")[0] in _DEVICES:
        return "it is a reserved file name"
    return None


def folder_key(name: str) -> str:
    """``name`` as file systems may compare it: Unicode-compatibility normalised and
    case-folded, without trailing dots (which Windows drops)."""
    return unicodedata.normalize("NFKC", unicodedata.normalize("NFKC", name).casefold()
                                 ).rstrip(".")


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


def first_collision(names: list[str]) -> tuple[str, str] | None:
    """The first two of ``names`` that would name one folder (see :func:`folder_key`), in
    one pass."""
    seen: dict[str, str] = {}
    for name in names:
        key = folder_key(name)
        if key in seen:
            return seen[key], name
        seen[key] = name
    return None
def _all_strings(factorised: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether a column's ``pd.factorize`` holds only strings (missing values get code -1)."""
    codes, unique = factorised
    return bool((codes >= 0).all()) and all(isinstance(v, str) for v in unique)


CSV_CHUNK_ROWS = 16_384  # rows formatted at once: the per-value strings of a chunk only


def _quote(text: str) -> str:
    if any(mark in text for mark in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def csv_text(frame: pd.DataFrame) -> str:
    """``frame.to_csv(index=False)``, the same bytes, several times faster on long tables."""
    return "".join(csv_chunks(frame))


def csv_chunks(frame: pd.DataFrame) -> Iterator[str]:
    """:func:`csv_text` in pieces, the header then :data:`CSV_CHUNK_ROWS` rows at a time: float
    (``repr``, each distinct value once; NaN empty), integer and string columns (quoted as the
    csv module's minimal quoting does). Given to :func:`write_text`, one piece is held."""
    yield ",".join(_quote(str(name)) for name in frame.columns) + "\n"
    for start in range(0, len(frame), CSV_CHUNK_ROWS):
        yield _csv_rows(frame.iloc[start:start + CSV_CHUNK_ROWS])


def _csv_rows(frame: pd.DataFrame) -> str:
    quote = _quote
    columns = []
    for name in frame.columns:
        values = frame[name].to_numpy()
        if values.dtype == np.float64:  # distinct bit patterns, so -0.0 stays "-0.0"
            codes, unique = pd.factorize(values.view(np.int64))  # hashing, no sort
            floats = unique.view(np.float64)
            distinct = np.array(list(map(repr, floats.tolist())), dtype=object)
            distinct[np.isnan(floats)] = ""
            text = distinct[codes].tolist()
        elif values.dtype.kind in "iu":
            text = [str(v) for v in values.tolist()]
        elif values.dtype.kind == "O" and _all_strings(codes := pd.factorize(values)):
            text = np.array([quote(v) for v in codes[1]], dtype=object)[codes[0]].tolist()
        else:
            raise TypeError(f"csv_text: column {name!r} of dtype {values.dtype} is not "
                            "float64, integer or string")
        columns.append(text)
    return "\n".join(map(",".join, zip(*columns, strict=True))) + "\n"
