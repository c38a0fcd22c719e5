"""Execute one tuning run into its folder: checkpoints every generation, resumable, atomic.

Folder life cycle: the folder is locked (:func:`auvtune.runs.folders.locked`) for the whole run
and created with auvtune's marker; an existing folder is refused unless ``force`` (and it
is auvtune's and a tuning run), and then the new run fills a staging folder
``.NAME.staging/PID.new`` beside it (:mod:`auvtune.runs.staging`) that replaces it only once
complete. ``checkpoint.json`` holds the kind of run, its
settings (:class:`auvtune.settings.RunSettings`, dumped), a content hash of its inputs and
the GA state; it is written before the first generation and after each. The result files
are written one by one atomically and ``run.json`` last, then the checkpoint is removed. A
folder with ``run.json`` is complete; one (or a staging folder beside it) with
``checkpoint.json`` is an interrupted run that ``resume`` continues.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from auvtune.errors import AuvtuneError, ConfigError, Interrupted, ResultsError
from auvtune.files import read_bytes
from auvtune.limits import admit
from auvtune.loop.pid import PIDGains
from auvtune.model.run_vehicle import load_vehicle_for
from auvtune.model.vehicle import Vehicle, default_vehicle_path
from auvtune.runs.folders import (
    cannot_write,
    claimed,
    is_empty,
    locked,
    mark,
    move_into_place,
    refuse_working_directory,
    write_json,
)
from auvtune.runs.inputs import Inputs, refuse_inputs
from auvtune.runs.record import write_run
from auvtune.runs.staging import new_staging, remove_stale, staged
from auvtune.settings import RunSettings
from auvtune.settings.records import read_checkpoint
from auvtune.tuning.tune import RunResult, tune

__all__ = ["CHECKPOINT", "changed_inputs", "complete_settings", "execute_run", "fill",
           "find_checkpoint", "input_digest", "is_complete", "new_run",
           "near_bound_notes", "replacing_after_resume", "resumed", "run_inputs"]

CHECKPOINT = "checkpoint.json"
KIND = "tuning"  # the only kind of run that keeps a checkpoint (simulate has nothing to resume)
FOLDER_KIND = "run"  # its folder's marker (a tuning or simulate run; see folders.KINDS)


def is_complete(folder: Path) -> bool:
    """True if ``folder`` holds a finished run."""
    return (Path(folder) / "run.json").is_file()


def run_inputs(run_dir: Path) -> list[tuple[str, Path | str | None]]:
    """What a command analysing the finished run ``run_dir`` reads: the folder and the
    vehicle file its ``run.json`` records (if it can be read; a bad one is refused later)."""
    from auvtune.files import read_json
    from auvtune.settings.records import read_joint_run_record, read_run_record

    read = [("run folder", Path(run_dir))]
    record = Path(run_dir) / "run.json"
    try:
        data = read_json(record, "run record")
        if isinstance(data, dict) and data.get("kind") == "joint":  # both loops' one file
            read.append(("vehicle file", read_joint_run_record(record, data)[1].vehicle))
        else:
            read.append(("vehicle file", read_run_record(record)[1].vehicle))
    except (AuvtuneError, OSError):
        pass
    return read


def complete_settings(settings: RunSettings) -> RunSettings:
    """The settings with the vehicle path made absolute (a run records where it read it)."""
    if settings.vehicle is None:
        return settings
    return settings.model_copy(update={"vehicle": os.path.abspath(settings.vehicle)})


def input_digest(settings: RunSettings,
                 known: dict[str, str] | None = None) -> dict[str, str]:
    """SHA-256 of the vehicle file's content and of the complete settings.

    ``known`` caches vehicle files' hashes by path, for many runs on one vehicle. The file
    is read through the guard of every read (:func:`auvtune.files.read_bytes`): a path
    recorded in a batch or checkpoint that is now a named pipe or ``/dev/zero`` is refused.
    """
    vehicle = str(settings.vehicle or default_vehicle_path())
    known = {} if known is None else known
    if vehicle not in known:
        known[vehicle] = hashlib.sha256(read_bytes(vehicle, "vehicle file")).hexdigest()
    text = json.dumps(settings.dump(), sort_keys=True)
    return {"vehicle_sha256": known[vehicle],
            "settings_sha256": hashlib.sha256(text.encode()).hexdigest()}


def near_bound_notes(result: RunResult) -> list[str]:
    """A note for each tuned gain within 1 % of a bound of its search interval."""
    return [f"{near['source']} {near['gain']} = {near['value']:.4g} is within 1 % of its "
            f"{near['bound']} bound {near['limit']:.4g}; change --bounds to search further"
            for near in result.near_bounds]


def find_checkpoint(folder: Path) -> Path | None:
    """The checkpoint of an interrupted run in ``folder``, or of an interrupted ``--force``
    replacement of it; ``None`` if there is none."""
    folder = Path(folder)
    if (folder / CHECKPOINT).is_file() and not is_complete(folder):
        return folder / CHECKPOINT
    found = [entry for entry in staged(folder, ".new") if (entry / CHECKPOINT).is_file()]
    return found[0] / CHECKPOINT if found else None


def _hint(loop: str, folder: Path) -> str:
    return f"auvtune {loop} --resume {folder}"


def execute_run(
    settings: RunSettings | None,
    folder: Path,
    *,
    force: bool = False,
    resume: bool = False,
    optimise: bool = True,
    command_line: list[str] = (),
    plots: bool = True,
    on_generation: Callable[[dict], None] | None = None,
    loop: str | None = None,
    inputs: Inputs = (),
    verdict: Callable[[RunResult, Vehicle], Any] | None = None,
    on_start: Callable[[RunSettings, int], None] | None = None,
    on_phase: Callable[[str], None] | None = None,
) -> RunResult:
    """Run (or resume) one tuning run into ``folder``.

    Parameters
    ----------
    settings : RunSettings or None
        The run's settings; ``None`` with ``resume`` takes them from the checkpoint.
    folder : Path
    force : bool
        Replace an existing folder (only one auvtune wrote) once the new run is complete.
        With ``resume``: start the run again if its vehicle file or settings changed.
    resume : bool
        Continue the interrupted run in ``folder`` (or in a staged replacement of it) from
        its checkpoint.
    optimise : bool
        Run the GA (a tuning run); false for ``simulate``, which keeps no checkpoint.
    plots : bool
        Write PNG plots (on resume: only if the run was started with them).
    loop : str, optional
        With ``resume``: the loop the caller expects the checkpoint to hold.
    inputs : iterable of (str, path)
        What the command reads besides the vehicle file (a config file, a batch file): a
        folder that is or holds one of them, or the vehicle file, is never replaced.
    verdict : callable, optional
        ``verdict(result, vehicle)``: the verdict on the run's gains (an object with
        ``table`` and ``summary``, :func:`auvtune.analysis.verdict.run_verdict`, or None),
        computed once the run is tuned and written with it (checks.csv, run.json's
        ``verdict``) before run.json completes the folder; kept as ``result.verdict``.
    on_start : callable, optional
        Called once before the GA starts with the run's settings (a resumed run's from its
        checkpoint) and the number of GA generations already done (0 unless resumed), so
        that progress can show the right total; ``on_generation`` then reports each of the
        ``settings.ga.generations + 1`` generations (0 to G) still to run.
    on_phase : callable, optional
        Called with what the run does once its gains are found (``"checking the gains"``,
        ``"writing the results"``), so that progress says why it has not ended.

    Raises
    ------
    ResultsError
        If the folder exists (without ``force`` or ``resume``) or is not auvtune's, holds an
        input, is in use by another process, cannot be written, or there is nothing to
        resume.
    ConfigError
        For bad settings, or a checkpoint of another kind of run.
    Interrupted
        On Ctrl-C; the message says whether a checkpoint was kept.
    """
    folder = Path(folder)
    if resume:
        with resumed(folder) as path:
            return _resume(path, folder, force=force, optimise=optimise, loop=loop, plots=plots,
                           command_line=command_line, on_generation=on_generation,
                           verdict=verdict, on_start=on_start, on_phase=on_phase)
    settings = complete_settings(settings)
    read = [("vehicle file", settings.vehicle), *inputs]
    inputs = _prepare(settings)  # the vehicle, before anything is created
    with new_run(folder, force=force, inputs=read, kind=FOLDER_KIND) as (staging, created):
        return _fill(settings, inputs, staging, folder, state=None, optimise=optimise,
                     created=created, plots=plots, command_line=command_line,
                     on_generation=on_generation, created_run=True, verdict=verdict,
                     on_start=on_start, on_phase=on_phase)


@contextmanager
def new_run(folder: Path, *, force: bool, inputs: Inputs, kind: str
            ) -> Iterator[tuple[Path, bool]]:
    """Hold ``folder``'s lock for a new run of ``kind``; yield the folder to fill (``folder``
    itself, or a staging folder when it replaces one) and whether it was created."""
    with claimed(folder, force=force, inputs=inputs, kind=kind):
        replacing = folder.exists() and not is_empty(folder)
        created = replacing or not folder.exists()
        try:
            # a replaced folder stays intact until the new run is complete
            staging = new_staging(folder) if replacing else folder
            staging.mkdir(exist_ok=True)
            mark(staging, kind)
        except OSError as exc:
            raise cannot_write(exc, folder) from None
        yield staging, created


@contextmanager
def resumed(folder: Path) -> Iterator[Path]:
    """Hold ``folder``'s lock to resume it; yield its checkpoint (see :func:`find_checkpoint`).

    Raises
    ------
    ResultsError
        If there is nothing to resume.
    """
    if not folder.parent.is_dir():
        raise ResultsError(f"{folder} has no {CHECKPOINT}: nothing to resume")
    with locked(folder):
        path = find_checkpoint(folder)
        if path is None:
            if is_complete(folder):
                raise ResultsError(f"{folder} holds a finished run: nothing to resume")
            raise ResultsError(f"{folder} has no {CHECKPOINT}: nothing to resume")
        yield path


def replacing_after_resume(path: Path, folder: Path, vehicle, kind: str) -> Path:
    """The staging folder of the checkpoint ``path`` of ``folder``, marked as ``kind``;
    refuse if finishing it would replace an input or the working directory."""
    staging = path.parent
    if staging != folder:  # finishing a --force replacement replaces the folder
        refuse_working_directory(folder)
        refuse_inputs(folder, [("vehicle file", vehicle)])
    try:
        mark(staging, kind)
    except OSError as exc:
        raise cannot_write(exc, staging) from None
    return staging


def _resume(path: Path, folder: Path, *, force: bool, optimise: bool, loop: str | None,
            plots: bool, command_line: list[str], on_generation, verdict=None,
            on_start=None, on_phase=None) -> RunResult:
    saved, settings = read_checkpoint(path)
    state = saved.get("ga")
    recorded = settings.loop
    if saved.get("kind") != KIND or not optimise:
        raise ConfigError(f"{folder} holds an interrupted {recorded} tuning run, which "
                          f"simulate cannot continue: resume it with '{_hint(recorded, folder)}'")
    if loop is not None and recorded != loop:
        raise ConfigError(f"{folder} holds a {recorded} run, not {loop}: resume it "
                          f"with '{_hint(recorded, folder)}'")
    admit(settings.estimate(optimise))  # this machine may have less memory than the first
    inputs = _prepare(settings)
    if changed_inputs(folder, saved["inputs"], input_digest(settings), settings, force=force):
        state = None
    staging = replacing_after_resume(path, folder, settings.vehicle, FOLDER_KIND)
    return _fill(settings, inputs, staging, folder, state=state or None, optimise=True,
                 created=False, plots=plots and saved["plots"],
                 command_line=command_line, on_generation=on_generation, created_run=False,
                 verdict=verdict, on_start=on_start, on_phase=on_phase)


def changed_inputs(folder: Path, recorded: dict, digest: dict, settings: RunSettings, *,
                   force: bool) -> bool:
    """Whether the inputs hashed in ``recorded`` changed (now ``digest``): refused unless
    ``force``, which starts the run again from its first generation.

    Raises
    ------
    ResultsError
        If they changed and ``force`` is false.
    """
    if recorded == digest:
        return False
    if recorded.get("vehicle_sha256") != digest.get("vehicle_sha256"):
        what = f"its vehicle file {settings.vehicle or default_vehicle_path()}"
    else:
        what = "its settings"
    if not force:
        raise ResultsError(f"{folder}: {what} changed since the run started: pass --force "
                           "to start it again from the first generation")
    return True


def _prepare(settings: RunSettings) -> tuple:
    """The vehicle and the user's gains of validated settings."""
    return load_vehicle_for(settings), [PIDGains(*gains) for gains in settings.gains]


def _fill(settings: RunSettings, inputs: tuple, staging: Path, folder: Path, *, state,
          optimise: bool, created: bool, plots: bool, command_line, on_generation,
          created_run: bool, verdict=None, on_start=None, on_phase=None) -> RunResult:
    """Tune into ``staging`` (with ``folder``'s lock held), then move it into place.

    ``created`` says that the staging folder is new, ``created_run`` that the run is (not
    resumed): only then is a failure allowed to remove what it wrote.
    """
    vehicle, user_gains = inputs
    saved = {"kind": KIND, "settings": settings.dump(), "inputs": input_digest(settings),
             "plots": plots}

    if on_start is not None:  # progress: the total, and how much a resumed run has done
        on_start(settings, 0 if state is None else int(state["generation"]) + 1)

    def work(checkpoint: Callable[[dict], None]) -> RunResult:
        result = tune(vehicle, settings, user_gains=user_gains, optimise=optimise,
                      on_generation=on_generation, checkpoint=checkpoint if optimise else None,
                      resume=state)
        phase = on_phase or (lambda name: None)
        if verdict is not None:
            phase("checking the gains")
        result.verdict = verdict(result, vehicle) if verdict is not None else None
        phase("writing the results")
        vehicle_path = str(settings.vehicle or default_vehicle_path())
        write_run(result, staging, command_line=list(command_line), vehicle_path=vehicle_path,
                  plots=plots)
        return result

    return fill(staging, folder, work, saved=saved if optimise else None,
                first=state is None, created=created, created_run=created_run,
                hint=_hint(settings.loop, folder))


def fill(staging: Path, folder: Path, work: Callable, *, saved: dict | None, first: bool,
         created: bool, created_run: bool, hint: str):
    """Run ``work(checkpoint)`` into ``staging`` (with ``folder``'s lock held), then move
    it into place; return what ``work`` returns.

    ``checkpoint(state)`` writes ``saved`` with ``"ga": state`` (``saved`` ``None``: a run
    that keeps no checkpoint); ``first``: write ``saved`` alone before anything, so that a
    run killed before its first generation resumes. ``created`` says that the staging
    folder is new, ``created_run`` that the run is (not resumed): only then is a failure
    allowed to remove what it wrote. ``hint`` is the command that resumes it.
    """
    generations_saved = []

    def checkpoint(ga_state: dict) -> None:
        write_json(staging / CHECKPOINT, {**saved, "ga": ga_state})
        generations_saved.append(ga_state)

    try:
        if saved is not None and first:
            write_json(staging / CHECKPOINT, saved)
        result = work(checkpoint)
        if staging != folder:
            move_into_place(staging, folder)
    except BaseException as exc:
        # keep a folder only if it holds a checkpoint to resume from; a run refused before
        # its first generation (bad scenario) keeps nothing
        refused = created_run and not isinstance(exc, KeyboardInterrupt | OSError)
        kept = (staging / CHECKPOINT).is_file() and not (refused and not generations_saved)
        if not kept:
            _discard(staging, created)
            remove_stale(folder, keep_resumable=True)  # an emptied .NAME.staging
        what = (f"the checkpoint is kept; continue with '{hint}'" if kept
                else "nothing was kept")
        if isinstance(exc, KeyboardInterrupt):
            raise Interrupted(f"interrupted: {what}") from None
        if isinstance(exc, OSError):
            raise cannot_write(exc, staging, what) from None
        raise
    # the checkpoint goes only once the complete run is in place
    (folder / CHECKPOINT).unlink(missing_ok=True)
    remove_stale(folder)
    return result


def _discard(staging: Path, created: bool) -> None:
    """Remove what a failed run wrote: the folder if it created it, else its content."""
    if created:
        shutil.rmtree(staging, ignore_errors=True)
        return
    for entry in staging.iterdir():
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
