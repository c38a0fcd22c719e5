"""A finished run read back from its folder: its settings, gain sets and vehicle, for the
commands that reuse them (``auvtune export``, ``auvtune simulate LOOP --from``).

Everything is read as untrusted input: ``run.json`` through the settings schema, each loop's
gains as :class:`~auvtune.loop.pid.PIDGains` (finite, >= 0); a folder without a finished
run, a record of another kind or an unknown gain source is a one-line error.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from auvtune.errors import ConfigError, ResultsError
from auvtune.files import read_gains, read_json, read_text
from auvtune.limits import MAX_CSV_FILE_BYTES
from auvtune.loop.pid import PIDGains
from auvtune.model.vehicle import default_vehicle_path
from auvtune.runs.execute import is_complete
from auvtune.settings import RunSettings
from auvtune.settings.records import read_joint_run_record, read_run_record

__all__ = ["FinishedRun", "read_finished_run", "rerun_settings"]


@dataclass(frozen=True)
class FinishedRun:
    """A finished run's folder, read back.

    Attributes
    ----------
    folder : Path
    kind : {"single", "joint"}
    settings : dict of str to RunSettings
        Per loop: one loop for a single-loop run, ``velocity`` and ``roll`` for a joint one.
    gains : dict of str to dict of str to PIDGains
        Per source (``ga``, ``baseline``, ... or ``joint``, ``sequential``, ...) per loop.
    record : dict
        ``run.json`` as written.
    """

    folder: Path
    kind: str
    settings: dict[str, RunSettings]
    gains: dict[str, dict[str, PIDGains]]
    record: dict

    @property
    def loops(self) -> list[str]:
        return list(self.settings)

    def source(self, name: str) -> str:
        """The gain source ``name`` as this run names it (``ga`` is a joint run's ``joint``).

        Raises
        ------
        ConfigError
            If the run has no such source (the message lists those it has).
        """
        wanted = "joint" if self.kind == "joint" and name == "ga" else name
        if wanted not in self.gains:
            raise ConfigError(f"--source {name!r}: {self.folder} has no such gain set; "
                              f"expected one of {', '.join(self.gains)}")
        return wanted

    def digest(self) -> dict[str, str]:
        """SHA-256 of the vehicle file as it is now and of the run's settings (the run's
        ``settings`` of ``run.json``, JSON with sorted keys)."""
        first = next(iter(self.settings.values()))
        vehicle = Path(first.vehicle or default_vehicle_path())
        try:
            vehicle_hash = hashlib.sha256(vehicle.read_bytes()).hexdigest()
        except OSError as exc:
            raise ConfigError(f"vehicle file {vehicle} of the run: cannot read it "
                              f"({exc.strerror or exc})") from None
        dumped = {loop: s.dump() for loop, s in self.settings.items()}
        text = json.dumps(dumped if self.kind == "joint" else dumped[self.loops[0]],
                          sort_keys=True)
        return {"vehicle_file": str(vehicle), "vehicle_sha256": vehicle_hash,
                "settings_sha256": hashlib.sha256(text.encode()).hexdigest()}


def _joint_gains(path: Path) -> pd.DataFrame:
    """A joint run's gains.csv: rows of loop, source, kp, ki, kd."""
    where = f"gains table {path}"
    try:
        frame = pd.read_csv(io.StringIO(read_text(path, "gains table",
                                                   limit=MAX_CSV_FILE_BYTES)))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise ConfigError(f"{where}: not a valid CSV table ({str(exc).strip()[:80]})") from None
    missing = [c for c in ("loop", "source", "kp", "ki", "kd") if c not in frame.columns]
    if missing:
        raise ConfigError(f"{where}: missing column '{missing[0]}'")
    for column in ("kp", "ki", "kd"):
        frame[column] = pd.to_numeric(frame[column], errors="coerce")
    return frame


def read_finished_run(run_dir: str | Path) -> FinishedRun:
    """Read a finished single-loop or joint run's settings and gain sets.

    Raises
    ------
    ResultsError
        If ``run_dir`` holds no finished run (no ``run.json``).
    ConfigError
        For a record or gains table that does not match what auvtune writes.
    """
    folder = Path(run_dir)
    if not folder.is_dir():
        raise ResultsError(f"{folder} is not a run folder (no such folder)")
    if not is_complete(folder):
        raise ResultsError(f"{folder} holds no finished run (run.json is missing)")
    data = read_json(folder / "run.json", "run record")
    if isinstance(data, dict) and data.get("kind") == "joint":
        kind = "joint"
        data, velocity, roll = read_joint_run_record(folder / "run.json", data)
        settings = {"velocity": velocity, "roll": roll}
        table = _joint_gains(folder / "gains.csv")
    else:
        kind = "single"
        data, single = read_run_record(folder / "run.json")
        settings = {single.loop: single}
        table = read_gains(folder / "gains.csv")
    gains: dict[str, dict[str, PIDGains]] = {}
    where = f"gains table {folder / 'gains.csv'}"
    for row in table.itertuples(index=False):
        loop, source = str(row.loop), str(row.source)
        if loop not in settings:
            raise ConfigError(f"{where}: loop {loop!r} is not the run's "
                              f"({', '.join(settings)})")
        try:
            gains.setdefault(source, {})[loop] = PIDGains(float(row.kp), float(row.ki),
                                                          float(row.kd))
        except ConfigError as exc:
            raise ConfigError(f"{where}: source {source!r}: {exc}") from None
    incomplete = [s for s, per_loop in gains.items() if set(per_loop) != set(settings)]
    if incomplete:
        raise ConfigError(f"{where}: source {incomplete[0]!r} lacks a loop's gains")
    return FinishedRun(folder=folder, kind=kind, settings=settings, gains=gains,
                       record=data if isinstance(data, dict) else {})


def rerun_settings(run_dir: str | Path, loop: str,
                   source: str | None = None) -> tuple[dict, list[str]]:
    """A finished single-loop run's settings for ``auvtune simulate LOOP --from``, with its
    gain sets (``source``, or every one but ``baseline`` and ``paper``, which ``simulate``
    evaluates anyway) as the gains to evaluate; and those gain sets' names in the run.

    Raises
    ------
    ResultsError
        For a folder without a finished run.
    ConfigError
        For a joint run, a run of another loop, or an unknown source.
    """
    run = read_finished_run(run_dir)
    if run.kind == "joint":
        raise ConfigError(f"--from {run.folder}: a joint run (auvtune joint), not a "
                          f"single-loop {loop} run; 'auvtune export' exports its gains")
    if run.loops != [loop]:
        raise ConfigError(f"--from {run.folder}: a {run.loops[0]} run, not a {loop} run")
    names = ([run.source(source)] if source is not None
             else [s for s in run.gains if s not in ("baseline", "paper")])
    if not names:
        raise ConfigError(f"--from {run.folder}: the run has only the baseline and paper "
                          "gains, which simulate evaluates anyway; give --gains or --source")
    base = run.settings[loop].dump()
    base["gains"] = [list(run.gains[name][loop].as_array()) for name in names]
    return base, names
