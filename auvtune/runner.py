"""Execute one tuning run into its folder: checkpoints every generation, resumable, atomic.

Folder life cycle: created empty (an existing folder is refused unless ``force``, and then
replaced only once the new run is complete); ``checkpoint.json`` holds the options and the
GA state after each generation; the result files are written one by one atomically and
``run.json`` last, then the checkpoint is removed. A folder with ``run.json`` is complete;
one with only ``checkpoint.json`` is an interrupted run that ``resume`` continues.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvtune.config import DEFAULT_OPTIONS, run_settings
from auvtune.errors import ConfigError, ResultsError
from auvtune.files import read_checkpoint
from auvtune.pid import parse_gains
from auvtune.results import move_into_place, refuse_existing, write_json
from auvtune.run import RunResult, tune, write_run
from auvtune.vehicle import Vehicle, default_vehicle_path, load_vehicle

__all__ = ["CHECKPOINT", "is_complete", "load_vehicle_for", "execute_run"]

CHECKPOINT = "checkpoint.json"


def is_complete(folder: Path) -> bool:
    """True if ``folder`` holds a finished run."""
    return (Path(folder) / "run.json").is_file()


def load_vehicle_for(options: dict[str, Any]) -> Vehicle:
    """The options' vehicle file with their single-coefficient overrides applied."""
    return load_vehicle(options.get("vehicle")).with_overrides(
        options.get("vehicle_overrides") or {})


def execute_run(
    options: dict[str, Any] | None,
    folder: Path,
    *,
    force: bool = False,
    resume: bool = False,
    optimise: bool = True,
    command_line: list[str] = (),
    plots: bool = True,
    on_generation: Callable[[dict], None] | None = None,
    loop: str | None = None,
) -> RunResult:
    """Run (or resume) one tuning run into ``folder``.

    Parameters
    ----------
    options : dict or None
        Complete options (:data:`auvtune.config.DEFAULT_OPTIONS` keys); ``None`` with
        ``resume`` takes them from the checkpoint.
    folder : Path
    force : bool
        Replace an existing folder once the new run is complete.
    resume : bool
        Continue the interrupted run in ``folder`` from its checkpoint.
    loop : str, optional
        With ``resume``: the loop the caller expects the checkpoint to hold.

    Raises
    ------
    ResultsError
        If the folder exists (without ``force`` or ``resume``), or there is nothing to resume.
    ConfigError
        For bad options.
    """
    folder = Path(folder)
    state = None
    replacing = False
    if resume:
        if is_complete(folder):
            raise ResultsError(f"{folder} holds a finished run: nothing to resume")
        path = folder / CHECKPOINT
        if not path.is_file():
            raise ResultsError(f"{folder} has no {CHECKPOINT}: nothing to resume")
        saved = read_checkpoint(path)
        options, state = saved["options"], saved["ga"]
        if loop is not None and options["loop"] != loop:
            raise ConfigError(f"{folder} holds a {options['loop']} run, not {loop}: resume it "
                              f"with 'auvtune {options['loop']} --resume {folder}'")
    else:
        refuse_existing(folder, force=force)
        replacing = folder.exists()
    options = {**DEFAULT_OPTIONS, **(options or {})}
    settings = run_settings(options)
    vehicle = load_vehicle_for(options)
    user_gains = [parse_gains(text) for text in options.get("gains") or []]
    # a replaced folder stays intact until the new run is complete
    staging = folder.with_name(f".{folder.name}.new") if replacing else folder
    if replacing:
        shutil.rmtree(staging, ignore_errors=True)
    try:
        staging.mkdir(parents=True, exist_ok=resume)
    except OSError as exc:
        raise ResultsError(f"cannot create {staging}: {exc.strerror}") from None

    def checkpoint(ga_state: dict) -> None:
        write_json(staging / CHECKPOINT, {"options": options, "ga": ga_state})

    try:
        result = tune(vehicle, settings, user_gains=user_gains, optimise=optimise,
                      on_generation=on_generation, checkpoint=checkpoint if optimise else None,
                      resume=state)
        vehicle_path = str(options.get("vehicle") or default_vehicle_path())
        write_run(result, staging, command_line=list(command_line), vehicle_path=vehicle_path,
                  options=options, plots=plots)
    except BaseException:
        # keep a folder only if it holds a checkpoint to resume from
        if not resume and not (staging / CHECKPOINT).exists():
            shutil.rmtree(staging, ignore_errors=True)
        raise
    (staging / CHECKPOINT).unlink(missing_ok=True)
    if replacing:
        move_into_place(staging, folder)
    return result
