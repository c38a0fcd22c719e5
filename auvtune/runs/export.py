"""``auvtune export``: a finished run's controller as C99 code, JSON or YAML, and as a
python-control ``StateSpace`` (:func:`load_controller`).

All three are generated from the same :class:`~auvtune.loop.controller.ControllerCoefficients`
of each loop, built from the run's recorded settings and its vehicle file exactly as the run
built its loop (:func:`run_coefficients`). The files carry the run's provenance: the
auvtune version, the SHA-256 of the vehicle file and of the settings, the seed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import control as ct

from auvtune import __version__
from auvtune.errors import ConfigError
from auvtune.files import read_json, read_text
from auvtune.loop.ccode import c_files
from auvtune.loop.controller import (
    CAUDAL_STATE_UNITS,
    PARAMETER_UNITS,
    ControllerCoefficients,
    InnerLoop,
    controller_coefficients,
    controller_state_space,
)
from auvtune.model.caudal import inner_feedback
from auvtune.model.run_vehicle import load_vehicle_for
from auvtune.runs.finished import FinishedRun, read_finished_run
from auvtune.runs.folders import refuse_existing, run_folder, write_text
from auvtune.tuning.problem import run_loop

__all__ = ["EXPORT_FORMATS", "RECORD_FORMAT", "ExportedController", "controller_record",
           "export_run", "load_controller", "read_controller_file", "run_coefficients"]

EXPORT_FORMATS = ("c", "json", "yaml")
RECORD_FORMAT = "auvtune-controller/1"
_FILE_NAMES = {"json": "controller.json", "yaml": "controller.yaml"}


@dataclass(frozen=True)
class ExportedController:
    """One loop's exported controller for python-control.

    ``state_space``: the linear part, a discrete ``StateSpace`` (``dt`` set; inputs ``r``,
    ``y``; output ``u``); ``u_min``/``u_max``: the actuator limits [command unit], applied
    only if ``saturate``; ``coefficients``: every number of the controller.
    """

    state_space: ct.StateSpace
    u_min: float
    u_max: float
    saturate: bool
    coefficients: ControllerCoefficients


def run_coefficients(run: FinishedRun, source: str) -> dict[str, ControllerCoefficients]:
    """Each loop's controller coefficients for the gain set ``source`` of ``run``.

    Raises
    ------
    ConfigError
        For an unknown source, or a vehicle file that no longer loads.
    """
    name = run.source(source)
    first = next(iter(run.settings.values()))
    vehicle = load_vehicle_for(first)
    coefficients = {}
    for loop_name, settings in run.settings.items():  # a joint run's: as its kernel steps
        placement = (inner_feedback(vehicle, settings.inner_loop) if set(run.loops) - {"pitch"}
                     else None)
        loop = run_loop(vehicle, settings, placement)  # the command's range as flown
        coefficients[loop_name] = controller_coefficients(
            loop, run.gains[name][loop_name], settings.controller, settings.scenario.dt,
            placement, latency=settings.latency, antiwindup=settings.antiwindup,
            discretisation=settings.discretisation)
    return coefficients


def provenance(run: FinishedRun, source: str) -> dict:
    """Where the controller comes from: versions, input hashes, seed, run and source."""
    first = next(iter(run.settings.values()))
    versions = run.record.get("versions")
    run_version = versions.get("auvtune") if isinstance(versions, dict) else None
    return {"auvtune_version": __version__, "run_auvtune_version": str(run_version),
            "run": str(run.folder), "run_kind": run.kind, "source": run.source(source),
            "seed": first.seed, **run.digest()}


def _units(c: ControllerCoefficients) -> dict[str, str]:
    """Each parameter's unit in the loop's own units (``u``: command, ``y``: output)."""
    u, y = c.command_unit, c.output_unit
    table = {"u": u, "y": y, "u/y": f"{u}/({y})", "u/(y*s)": f"{u}/({y}*s)",
             "u*s/y": f"{u}*s/({y})"}
    return {key: table.get(unit, unit) for key, unit in PARAMETER_UNITS.items()}


def controller_record(coefficients: dict[str, ControllerCoefficients], origin: dict) -> dict:
    """The JSON/YAML record: every loop's parameters with units, and the provenance."""
    loops = {}
    for name, c in coefficients.items():
        units = _units(c)
        inner = None
        if c.inner is not None:
            inner = {"method": c.inner.method, "states": list(c.inner.states),
                     "state_units": list(CAUDAL_STATE_UNITS),
                     "commands": list(c.inner.commands), "actuators": list(c.inner.actuators),
                     "K": {"value": [list(r) for r in c.inner.gain],
                           "unit": "N (row 0) or N*m (row 1) per unit of each state"},
                     "N": {"value": [list(r) for r in c.inner.reference_gain],
                           "unit": "actuator per command: N/N, N/(N*m); N*m/N, N*m/(N*m)"}}
        loops[name] = {
            "command": c.command, "output": c.output, "command_unit": c.command_unit,
            "output_unit": c.output_unit,
            "parameters": {key: {"value": getattr(c, key), "unit": units[key]}
                           for key in PARAMETER_UNITS},
            "derived": {"kdn": {"value": c.kdn, "unit": units["kp"]},
                        "decay": {"value": c.decay, "unit": "-"}},
            "inner": inner}
    return {"format": RECORD_FORMAT, "provenance": origin, "loops": loops}


def _banner(origin: dict, loop: str) -> str:
    return "\n".join([f"auvtune {origin['auvtune_version']}: the {loop} loop's sampled "
                      "controller, generated by auvtune export; do not edit.",
                      *(f"{key}: {value}" for key, value in origin.items()
                        if key != "auvtune_version")])


def export_files(coefficients: dict[str, ControllerCoefficients], origin: dict,
                 fmt: str) -> dict[str, str]:
    """File name to text of the export in ``fmt`` (``c``, ``json`` or ``yaml``)."""
    if fmt == "c":
        files = {}
        for loop, c in coefficients.items():
            files.update(c_files(c, _banner(origin, loop)))
        return files
    record = controller_record(coefficients, origin)
    if fmt == "json":
        return {_FILE_NAMES[fmt]: json.dumps(record, indent=2, allow_nan=False) + "\n"}
    if fmt == "yaml":
        import yaml

        return {_FILE_NAMES[fmt]: yaml.safe_dump(record, sort_keys=False)}
    raise ConfigError(f"--format {fmt!r}: expected one of {', '.join(EXPORT_FORMATS)}")


def export_run(run_dir: str | Path, out: str | Path, *, source: str = "ga", fmt: str = "c",
               force: bool = False) -> list[str]:
    """Write the controller of the gain set ``source`` of a finished run into the new folder
    ``out`` (atomically; ``--force`` replaces only a folder auvtune wrote that holds none
    of the inputs); return the files' names.

    Raises
    ------
    ResultsError
        For a folder without a finished run, or an ``out`` that may not be written.
    ConfigError
        For a bad source or format, or a run record that does not read back.
    """
    if fmt not in EXPORT_FORMATS:
        raise ConfigError(f"--format {fmt!r}: expected one of {', '.join(EXPORT_FORMATS)}")
    run = read_finished_run(run_dir)
    run.source(source)  # a bad source before an existing --out
    first = next(iter(run.settings.values()))
    inputs = [("run folder", Path(run_dir)), ("vehicle file", first.vehicle)]
    refuse_existing(Path(out), force=force, inputs=inputs)  # before any work
    files = export_files(run_coefficients(run, source), provenance(run, source), fmt)
    with run_folder(Path(out), force=force, kind="export", inputs=inputs) as staging:
        for name, text in files.items():  # fixed names: nothing lands outside out
            write_text(staging / name, text)
    return list(files)


def load_controller(run_dir: str | Path, source: str = "ga",
                    loop: str | None = None) -> ExportedController:
    """A finished run's controller as python-control sees it (``auvtune.controller``).

    ``loop`` chooses the loop of a joint run (``velocity`` or ``roll``); a single-loop run's
    by default.

    Raises
    ------
    ConfigError
        For an unknown source or loop, or a joint run without ``loop``.
    """
    run = read_finished_run(run_dir)
    if loop is None and run.kind == "joint":
        raise ConfigError(f"{run.folder} is a joint run: choose its loop (velocity or roll)")
    loop = loop or run.loops[0]
    if loop not in run.loops:
        raise ConfigError(f"loop {loop!r}: {run.folder} holds the {', '.join(run.loops)} "
                          "loop(s)")
    c = run_coefficients(run, source)[loop]
    return ExportedController(controller_state_space(c), c.u_min, c.u_max, c.saturate, c)


# --------------------------------------------------------------------------- reading back


def _need(mapping, key: str, kind, where: str):
    """``mapping[key]``, checked to be of ``kind`` (a type or a tuple; a float is finite
    and may be written as an integer)."""
    if not isinstance(mapping, dict) or key not in mapping:
        raise ConfigError(f"{where}: missing key '{key}'")
    value = mapping[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(value, bool):
        good = bool in kinds
    elif float in kinds and isinstance(value, int | float):
        value = float(value)
        good = math.isfinite(value)
    else:
        good = isinstance(value, kinds)
    if not good:
        names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        raise ConfigError(f"{where}: key '{key}': expected {names}, got {value!r:.40}")
    return value


def _matrix(entry, key: str, shape: tuple[int, int], where: str) -> tuple:
    value = _need(_need(entry, key, dict, where), "value", list, f"{where}.{key}")
    rows = []
    if len(value) == shape[0]:
        for row in value:
            if isinstance(row, list) and len(row) == shape[1]:
                rows.append(tuple(_need({"v": x}, "v", float, f"{where}.{key}") for x in row))
    if len(rows) != shape[0]:
        raise ConfigError(f"{where}: key '{key}': expected a {shape[0]} x {shape[1]} matrix")
    return tuple(rows)


_KINDS = {"derivative": str, "saturate": bool, "antiwindup": str, "tracking_time":
          (float, type(None)), "latency_samples": int, "discretisation": str}
# parameters a file written before they existed may lack, and the value it then meant
_OPTIONAL = {"discretisation": "step-invariant"}


def read_controller_file(path: str | Path) -> tuple[dict[str, ControllerCoefficients], dict]:
    """Each loop's coefficients and the provenance of an exported ``controller.json`` or
    ``controller.yaml`` (untrusted: every key and unit is checked).

    Raises
    ------
    ConfigError
        For an unreadable file, or one that does not match what ``auvtune export`` writes.
    """
    path = Path(path)
    where = f"controller file {path}"
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(read_text(path, "controller file"))
        except yaml.YAMLError as exc:
            raise ConfigError(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from None
    else:
        data = read_json(path, "controller file")
    if _need(data, "format", str, where) != RECORD_FORMAT:
        raise ConfigError(f"{where}: key 'format': expected {RECORD_FORMAT!r}")
    origin = _need(data, "provenance", dict, where)
    loops = _need(data, "loops", dict, where)
    if not loops:
        raise ConfigError(f"{where}: key 'loops': no loop")
    coefficients = {}
    for name, entry in loops.items():
        here = f"{where}: loops.{name}"
        names = {k: _need(entry, k, str, here) for k in ("command", "output", "command_unit",
                                                         "output_unit")}
        parameters = _need(entry, "parameters", dict, here)
        values = {}
        expected = _units(ControllerCoefficients(
            loop=str(name), **names, dt=1.0, kp=0.0, ki=0.0, kd=0.0, filter_bandwidth=1.0,
            setpoint_weight=1.0, derivative="error", saturate=False, u_min=-1.0, u_max=1.0))
        for key in PARAMETER_UNITS:
            if key in _OPTIONAL and isinstance(parameters, dict) and key not in parameters:
                values[key] = _OPTIONAL[key]
                continue
            item = _need(parameters, key, dict, f"{here}.parameters")
            values[key] = _need(item, "value", _KINDS.get(key, float),
                                f"{here}.parameters.{key}")
            if _need(item, "unit", str, f"{here}.parameters.{key}") != expected[key]:
                raise ConfigError(f"{here}.parameters.{key}: unit {item['unit']!r}, expected "
                                  f"{expected[key]!r}")
        inner = entry.get("inner") if isinstance(entry, dict) else None
        if inner is not None:
            inner = InnerLoop(method=_need(inner, "method", str, f"{here}.inner"),
                              gain=_matrix(inner, "K", (2, 7), f"{here}.inner"),
                              reference_gain=_matrix(inner, "N", (2, 2), f"{here}.inner"))
        try:
            coefficients[str(name)] = ControllerCoefficients(loop=str(name), **names, **values,
                                                             inner=inner)
        except ConfigError as exc:
            raise ConfigError(f"{here}: {exc}") from None
    return coefficients, origin
