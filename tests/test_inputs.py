"""Untrusted input is refused at once: one line on stderr, the documented exit code, and
nothing written. One table per group of input checks: size limits,
files, vehicle numerics, parsing, batch validation.

Every case runs the CLI in-process inside ``tmp_path``, with ``--out`` inside it, and
compares the tree before and after (the refusal must come before anything is created).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from auvtune.errors import ConfigError, ResultsError
from auvtune.files import read_text
from auvtune.limits import BYTES_PER_RESPONSE_ROW, MAX_TEXT_FILE_BYTES, PROCESS_BYTES
from auvtune.model.vehicle import default_vehicle_path
from auvtune.runs.config import load_run_config, merged, validated
from auvtune.runs.execute import input_digest
from auvtune.settings import RunSettings, run_settings
from auvtune.settings.fields import parse_current
from auvtune.units import strip


def _tree(root: Path) -> list[tuple[str, int]]:
    return sorted((str(p.relative_to(root)), p.stat().st_size if p.is_file() else -1)
                  for p in root.rglob("*"))


@pytest.fixture
def refused(run_cli, tmp_path, monkeypatch):
    """``refused(args, code, message)``: the command fails with exactly ``message``."""
    monkeypatch.chdir(tmp_path)  # a default results/ folder would land here too

    def check(args: list[str], code: int, message: str) -> None:
        before = _tree(tmp_path)
        got, out, err = run_cli(*[a.format(tmp=tmp_path) for a in args])
        assert "Traceback" not in out + err
        assert err == "error: " + message.format(tmp=tmp_path) + "\n"
        assert got == code
        assert _tree(tmp_path) == before, "a refused command wrote or deleted files"

    return check


def _write(path: Path, content: str | bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- size limits

SIZE_CASES = [
    # horizon / dt = 2e7 steps: refused before the 4.5 minutes it used to run
    (["velocity", "--horizon", "1e6"],
     "--horizon 1e+06 s at --dt 0.05 s is 20,000,000 steps, above the limit of 1,000,000 (the "
     "recorded responses alone would need about 36 GB of memory): shorten --horizon or raise "
     "--dt"),
    (["velocity", "--dt", "1e-300", "--horizon", "1"],
     "--horizon 1 s at --dt 1e-300 s is 1e+300 steps, above the limit of 1,000,000 (the "
     "recorded responses alone would need about 1.8e+294 GB of memory): shorten --horizon or "
     "raise --dt"),
    (["velocity", "--population", "20000"],
     "--population 20000 is above the limit of 10,000 (see README, Limits)"),
    (["velocity", "--generations", "1000000000"],
     "--generations 1000000000 is above the limit of 10,000 (see README, Limits)"),
    (["velocity", "--current", "0.1-4", "--current-levels", "5000"],
     "--current-levels 5000 is above the limit of 1,000 (see README, Limits)"),
    (["roll", "--wave", "--wave-realisations", "1000000"],
     "--wave-realisations 1000000 is above the limit of 1,000 (see README, Limits)"),
    (["velocity", "--current", "0.1-4", "--current-levels", "100", "--wave",
      "--wave-realisations", "20"],
     "--current-levels x --wave-realisations = 2,000 scenarios, above the limit of 1,000 (see "
     "README, Limits)"),
    (["robust", "{tmp}/none", "--samples", "1000000"],
     "--samples 1000000 is above the limit of 100,000 (see README, Limits)"),
]


@pytest.mark.parametrize("args, message", SIZE_CASES, ids=lambda v: str(v)[:40])
def test_size_limits(refused, args, message):
    refused([*args, "--out", "{tmp}/out"], 2, message)  # a command-line value: usage


def _need(steps: int, scenarios: int, traces: int, population: int = 40) -> float:
    # each row of the response table 450 bytes at its peak (auvtune.limits, measured on
    # whole runs: README, Limits); plus the process's libraries, the reference and
    # disturbance signals and the population's per-scenario rows
    return (PROCESS_BYTES + steps * scenarios * traces * BYTES_PER_RESPONSE_ROW
            + 2 * scenarios * steps * 8 + population * scenarios * 100)


def test_memory_admission_uses_the_memory_the_machine_has(refused, monkeypatch):
    import auvtune.limits

    # an 18.5 GB run (1e6 steps x 10 current levels x the GA, baseline, paper and
    # open-loop traces) on a machine with 12 GB available is refused before it allocates
    need = _need(1_000_000, 10, 4)
    assert BYTES_PER_RESPONSE_ROW == 450 and 18.4e9 < need < 18.6e9
    monkeypatch.setattr(auvtune.limits, "available_memory", lambda: 12e9)
    args = ["velocity", "--horizon", "50000", "--current", "0.1-4", "--current-levels", "10",
            "--current-time", "10", "--out", "{tmp}/out"]
    refused(args, 1, f"run too large: 1,000,000 steps x 10 scenarios x 4 recorded traces "
                     f"need about {need / 1e9:.3g} GB of memory, more than the 12 GB available "
                     "on this machine: lower --horizon, raise --dt or use fewer "
                     "--current-levels/--wave-realisations")
    # where the machine does not say, the fixed limit of 24 GB
    monkeypatch.setattr(auvtune.limits, "available_memory", lambda: None)
    need = _need(1_000_000, 30, 4)
    assert 24e9 < need < 60e9
    args[6] = "30"
    refused(args, 1, f"run too large: 1,000,000 steps x 30 scenarios x 4 recorded traces "
                     f"need about {need / 1e9:.3g} GB of memory, above the limit of 24 GB (this "
                     "machine's available memory is unknown): lower --horizon, raise --dt or "
                     "use fewer --current-levels/--wave-realisations")


def test_memory_admission_admits_what_fits():
    from auvtune.limits import admit, estimate_run

    estimate = estimate_run(steps=1_000_000, scenarios=30, gain_sets=3, population=40,
                            generations=15)
    assert estimate.memory_bytes == _need(1_000_000, 30, 4)
    admit(estimate, available=estimate.memory_bytes)  # a machine with 60 GB free runs it
    short = estimate.memory_bytes - 1e8
    with pytest.raises(ConfigError, match=f"more than the {short / 1e9:.3g} GB available on "
                       "this machine: "):
        admit(estimate, available=short)


def test_the_library_and_joint_runs_are_admitted_too(monkeypatch):
    import auvtune
    import auvtune.limits
    from auvtune.runs.joint_run import joint_settings

    # the default run needs about 0.35 GB (the interpreter's libraries alone)
    monkeypatch.setattr(auvtune.limits, "available_memory", lambda: 1e8)
    for call in (lambda: auvtune.tune("pitch", scenario={"wave": True}),
                 lambda: auvtune.simulate("velocity", [[1.0, 1.0, 1.0]]),
                 lambda: joint_settings("velocity,roll")):
        with pytest.raises(ConfigError, match=r"more than the 100 MB available on this "):
            call()


@pytest.mark.skipif(not os.path.exists("/proc/meminfo"), reason="no /proc/meminfo here")
def test_available_memory_is_read_from_the_kernel():
    from auvtune.limits import available_memory

    # /proc/meminfo read here independently: available memory is at most the total
    fields = dict(line.split(":", 1) for line in Path("/proc/meminfo").read_text().splitlines())
    total = int(fields["MemTotal"].split()[0]) * 1024
    assert 0 < available_memory() <= total


def test_batch_matrix_is_counted_before_it_is_expanded(refused, tmp_path):
    seeds = ", ".join(str(i) for i in range(5001))
    _write(tmp_path / "big.toml", f'[[matrix]]\nloop = ["velocity", "pitch"]\nseed = [{seeds}]\n')
    refused(["batch", "{tmp}/big.toml", "--out", "{tmp}/out"], 1,
            "batch file {tmp}/big.toml: key 'matrix.0': 10,002 runs, above the limit of 10,000 "
            "(see README, Limits)")


def test_large_runs_print_their_estimate(run_cli, tmp_path, monkeypatch):
    import auvtune.runs.execute

    def stop(*args, **kwargs):
        raise ResultsError("stopped")  # the estimate is printed before the run starts

    monkeypatch.setattr(auvtune.runs.execute, "execute_run", stop)
    code, out, _ = run_cli("velocity", "--horizon", "20000", "--out", str(tmp_path / "out"))
    assert code == 1
    assert "note: a large run, about " in out and "of memory and " in out
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- files

VEHICLE_TEXT = default_vehicle_path().read_text(encoding="utf-8")
DEEP_TOML = "a = " + "[" * 50_000 + "]" * 50_000 + "\n"
DEEP_JSON = "[" * 50_000 + "]" * 50_000


def _checkpoint(**ga_changes) -> str:
    # rows as auvtune.tuning.ga writes them: three genes, then (violation, cost)
    ga = {"generation": 0, "population": [[0.5, 0.1, 0.5, 0.0, 2.5]] * 40,
          "hall_of_fame": [[0.5, 0.1, 0.5, 0.0, 2.5]] * 2,
          "log": [{"generation": 0, "evaluations": 40, "best": 2.5, "mean": 2.5, "std": 0.0,
                   "worst": 2.5, "feasible": 40, "best_violation": 0.0}],
          "evaluations": 40, "random_state": [3, [1] * 624 + [624], None]}
    ga.update(ga_changes)
    settings = RunSettings(loop="velocity")
    # NaN as the writer's json.dumps would spell it
    return json.dumps({"kind": "tuning", "settings": settings.dump(),
                       "inputs": input_digest(settings), "plots": False, "ga": ga})


FILE_CASES = [
    # (file written, content, command, message)
    ("v.toml", VEHICLE_TEXT.replace("# Every entry", "# caf\xe9: every entry").encode("latin-1"),
     ["analyze", "--vehicle", "{tmp}/v.toml"],
     "vehicle file {tmp}/v.toml: line 3: byte 0xe9 is not UTF-8: save the file as UTF-8"),
    ("v.toml", VEHICLE_TEXT.encode("utf-16"), ["analyze", "--vehicle", "{tmp}/v.toml"],
     "vehicle file {tmp}/v.toml: is UTF-16 encoded: save it as UTF-8"),
    ("v.toml", b"\x7fELF\x02\x01\x01\x00\x00\x00", ["analyze", "--vehicle", "{tmp}/v.toml"],
     "vehicle file {tmp}/v.toml: contains NUL bytes: not a text file"),
    ("v.toml", b"# padding\n" * 200_000, ["analyze", "--vehicle", "{tmp}/v.toml"],
     "vehicle file {tmp}/v.toml: larger than the limit of 1 MiB (see README, Limits)"),
    ("v.toml", DEEP_TOML, ["analyze", "--vehicle", "{tmp}/v.toml"],
     "vehicle file {tmp}/v.toml: nested too deeply"),
    ("dir/x", "", ["analyze", "--vehicle", "{tmp}/dir"],
     "vehicle file {tmp}/dir: is a directory, expected a file"),
    ("c.toml", "# \xff\n[ga]\n".encode("latin-1"),
     ["velocity", "--config", "{tmp}/c.toml"],
     "config file {tmp}/c.toml: line 1: byte 0xff is not UTF-8: save the file as UTF-8"),
    ("c.toml", DEEP_TOML, ["velocity", "--config", "{tmp}/c.toml"],
     "config file {tmp}/c.toml: nested too deeply"),
    ("b.toml", b"\xff\xfe[\x00", ["batch", "{tmp}/b.toml"],
     "batch file {tmp}/b.toml: is UTF-16 encoded: save it as UTF-8"),
    ("b.toml", b"x" * (2 << 20), ["batch", "{tmp}/b.toml"],
     "batch file {tmp}/b.toml: larger than the limit of 1 MiB (see README, Limits)"),
    ("run/checkpoint.json", DEEP_JSON, ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: nested too deeply"),
    ("run/checkpoint.json", "[1, 2]", ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: got [1, 2], expected a JSON object with the run's "
     "'settings'"),
    ("run/checkpoint.json", "{\"options\": ", ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: not valid JSON (Expecting value: line 1 column 13 "
     "(char 12))"),
    ("run/checkpoint.json",
     _checkpoint(population=[[0.5, 0.1, 0.5, 0.0, float("nan")]] * 40),
     ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: key 'ga.population.0.4': expected a number, "
     "got NaN"),
    ("run/checkpoint.json", _checkpoint(population=[]), ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: key 'ga.population': List should have at least 1 "
     "item after validation, not 0"),
    ("run/checkpoint.json", _checkpoint(random_state=[3, [2**32] * 624 + [624], None]),
     ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: key 'ga.random_state.1.0': Input should be less "
     "than 4294967296"),
    # an all-zero state passed the check, and the resumed GA stalled
    ("run/checkpoint.json", _checkpoint(random_state=[3, [0] * 624 + [624], None]),
     ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: key 'ga.random_state': the Mersenne Twister "
     "state is all zero, which no generator reaches (every draw would be 0)"),
    ("run/checkpoint.json", _checkpoint(population=[[0.5, 0.1, 0.5, 0.0, 2.5]] * 39),
     ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: Value error, population holds 39 individuals, "
     "settings.ga.population is 40"),
    ("run/checkpoint.json", json.dumps({"options": {"loop": "velocity"}}),
     ["velocity", "--resume", "{tmp}/run"],
     "checkpoint {tmp}/run/checkpoint.json: written by auvtune 0.1 (flat 'options', before "
     "the settings schema): run it again with this release"),
]


@pytest.mark.parametrize("name, content, args, message", FILE_CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(FILE_CASES)])
def test_bad_files(refused, tmp_path, name, content, args, message):
    _write(tmp_path / name, content)
    out = [] if "--resume" in args else ["--out", "{tmp}/out"]
    if args[0] == "analyze":
        out = []
    refused([*args, *out], 1, message)


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero on this system")
def test_dev_zero_is_refused_before_it_is_read(refused, tmp_path):
    # an endless device is not a regular file (tests/test_special_files.py)
    refused(["analyze", "--vehicle", "/dev/zero"], 1,
            "vehicle file /dev/zero: is a character device, expected a regular file")
    # a regular file: at most MAX_TEXT_FILE_BYTES + 1 bytes are read
    big = _write(tmp_path / "big.txt", b"x" * 64)
    with pytest.raises(ConfigError, match="larger than the limit of 0 kB"):
        read_text(big, "file", limit=16)
    assert MAX_TEXT_FILE_BYTES == 1 << 20


def _finished_run(folder: Path, gains: str, settings: dict | None = None) -> None:
    record = {"settings": settings if settings is not None else
              RunSettings(loop="velocity").dump()}
    _write(folder / "run.json", json.dumps(record))
    _write(folder / "gains.csv", gains)


GAINS_HEADER = "loop,source,kp,ki,kd,cost,itae\n"
RESULT_CASES = [
    (GAINS_HEADER, None,
     "gains table {tmp}/run/gains.csv: no rows"),
    ("loop,source,kp\nvelocity,ga,1\n", None,
     "gains table {tmp}/run/gains.csv: missing column 'ki'"),
    (GAINS_HEADER + "velocity,ga,nan,1,1,1,1\n", None,
     "gains table {tmp}/run/gains.csv: row 1, column 'kp': expected a finite number in [0, "
     "1e+12], got nan"),
    (GAINS_HEADER + "velocity,ga,1,1,1,oops,1\n", None,
     "gains table {tmp}/run/gains.csv: row 1, column 'cost': expected a finite number, got "
     "'oops'"),
    ("\xe9".encode("latin-1"), None,
     "gains table {tmp}/run/gains.csv: line 1: byte 0xe9 is not UTF-8: save the file as UTF-8"),
    (GAINS_HEADER + "velocity,ga,1,1,1,1,1\n", {"loop": "velocity", "scenario": {"dt": "0.1"}},
     "run record {tmp}/run/run.json: key 'settings.scenario.dt': Input should be a valid "
     "number"),
]


@pytest.mark.parametrize("gains, options, message", RESULT_CASES)
def test_bad_run_folders_for_robust(refused, tmp_path, gains, options, message):
    _finished_run(tmp_path / "run", gains, options)
    refused(["robust", "{tmp}/run", "--samples", "2", "--out", "{tmp}/out"], 1, message)


def test_every_run_option_is_a_settings_field_and_settings_round_trip():
    import typer

    from auvtune.cli.main import app
    from auvtune.settings.options import command_line_fields

    command = typer.main.get_command(app).commands["velocity"]
    # not run settings (--from and --source name a finished run to simulate again)
    own = {"config", "resume", "set_", "out", "force", "no_plots", "threads", "wide",
           "from_run", "source"}
    assert {param.name for param in command.params} - own == set(command_line_fields())
    settings = RunSettings(loop="pitch", ga={"bounds": "0:123.456789,0:1e-7,0:0.1"},
                           gains=["1.1,2.2,3.3"], scenario={"current": None, "wave": True})
    assert RunSettings.model_validate(json.loads(json.dumps(settings.dump()))) == settings


# --------------------------------------------------------------------------- vehicle numerics

NUMERIC_CASES = [
    ("hull.X_u", "-1e300",
     "vehicle coefficient hull.X_u = -1e+300 kg/s is 5.4e+296 times its scale 1850 kg/s (from "
     "the hull length, cruise speed and water density): outside 1e-9..1e9 times, where the "
     "model is numerically meaningful"),
    ("caudal_fin.max_force", "1e-300",
     "vehicle coefficient caudal_fin.max_force = 1e-300 N is 2.1e-304 times its scale 4756 N "
     "(from the hull length, cruise speed and water density): outside 1e-9..1e9 times, where "
     "the model is numerically meaningful"),
    ("caudal_fin.thrust_gain", "1e300",
     "vehicle coefficient caudal_fin.thrust_gain = 1e+300 N/m is 2.5e+296 times its scale "
     "3963 N/m (from the hull length, cruise speed and water density): outside 1e-9..1e9 "
     "times, where the model is numerically meaningful"),
    # physical ranges of the schema catch these first (docs/model.md, Enforced ranges)
    ("environment.cruise_speed", "1e300",
     "override environment.cruise_speed: must lie in [0, 100] m/s (see docs/model.md, "
     "Enforced ranges), got 1e+300"),
    ("hull.mass", "1e300",
     "override hull.mass: must lie in [0, 1e+08] kg (see docs/model.md, Enforced ranges), got "
     "1e+300"),
    ("hull.z_gb", "6e8",
     "override hull.z_gb: must be within +-hull.length = 1.2 m (the centres of gravity and "
     "buoyancy lie inside the hull), got 6e+08"),
]


@pytest.mark.parametrize("key, value, message", NUMERIC_CASES)
def test_vehicle_values_that_break_the_numerics(refused, tmp_path, key, value, message):
    _write(tmp_path / "c.toml", f'[vehicle_overrides]\n"{key}" = {value}\n')
    refused(["velocity", "--config", "{tmp}/c.toml", "--out", "{tmp}/out"], 1, message)


def test_a_pole_too_fast_to_discretise_is_a_model_error(vehicle):
    # within 1e9 of its scale, but Z_q = 1.1e12 kg*m/s (m U is about 11) puts a pole of the
    # heave-pitch plant at about +7e9 1/s: e^(A dt) overflows, so the builder refuses it
    from auvtune.errors import ModelError
    from auvtune.model import pectoral_fin

    fast = vehicle.with_overrides({"hull.Z_q": 1.11e12})
    with pytest.raises(ModelError, match=r"^pectoral heave-pitch model has a pole at .* 1/s, "
                       r"faster than 1e\+06 1/s \(a time constant under 1 us\): check the "
                       r"\[hull\] and \[environment\] coefficients of the vehicle file$"):
        pectoral_fin(fast)
    assert np.all(np.isfinite(pectoral_fin(vehicle).A))


def test_model_error_from_a_vehicle_file_names_the_key(refused, tmp_path):
    text = VEHICLE_TEXT.replace('X_u = { value = -10.171,', 'X_u = { value = -1e300,')
    assert text != VEHICLE_TEXT
    _write(tmp_path / "v.toml", text)
    refused(["analyze", "--vehicle", "{tmp}/v.toml"], 1, NUMERIC_CASES[0][2])


# --------------------------------------------------------------------------- parsing

PARSE_CASES = [
    (["velocity", "--seed", "-1"], "--seed must be an integer in [0, 2**63 - 1], got -1"),
    (["simulate", "velocity", "--gains", "1e308,1,1"],
     "--gains '1e308,1,1': each gain must be at most 1e+12"),
    (["simulate", "velocity", "--gains", "1,-1,2"],
     "--gains '1,-1,2': gain ki must be a finite number >= 0, got -1.0"),
    (["velocity", "--reference", "1e308"],
     "--reference 1e+308 m/s: must be within +-100 m/s (beyond any underwater vehicle)"),
    (["pitch", "--reference", "2"],
     "--reference 2 rad: must be within +-pi/2 rad (the loop is linearised about level flight)"),
    (["velocity", "--current", "1e308"],
     "--current '1e308': speeds must be at most 20 m/s (the strongest tidal currents reach "
     "about 11 m/s)"),
    (["velocity", "--current", "-1-4"], "--current '-1-4': speeds must be >= 0 m/s (a range is "
     "LOW-HIGH)"),
    (["velocity", "--current", "1--4"], "--current '1--4': speeds must be >= 0 m/s (a range is "
     "LOW-HIGH)"),
    (["velocity", "--current", "1e-3-4-5"], "--current '1e-3-4-5': expected a speed in m/s "
     "such as 2 or a range LOW-HIGH such as 0.1-4"),
    # wave options are checked without --wave too
    (["velocity", "--wave-damping", "-1"], "--wave-damping must be > 0, got -1"),
    (["velocity", "--omega0", "nan"], "--omega0 must be > 0 rad/s, got nan"),
    (["roll", "--wave", "--wave-form", "paper", "--omega0", "100"],
     "--omega0 100 rad/s: must be below the Nyquist frequency pi/dt = 62.83 rad/s"),
    (["velocity", "--bounds", ""],
     "--bounds '': expected LOW:HIGH for kp,ki,kd such as 0:100,0:20,0:50"),
    (["velocity", "--bounds", "0:inf,0:1,0:1"], "--bounds '0:inf,0:1,0:1': need 0 <= LOW < "
     "HIGH, finite"),
    (["velocity", "--horizon", "nan"], "--horizon must be > 0 s, got nan"),
    (["velocity", "--current-time", "nan"], "--current-time must be >= 0 s, got nan"),
    (["velocity", "--effort-weight", "inf"], "--effort-weight must be >= 0, got inf"),
    (["velocity", "--filter", "nan"], "--filter must be > 0 rad/s, got nan"),
    (["stress", "--speed", "1e308"],
     "--speed must be at most 100 m/s (see README, Limits), got 1e+308"),
    (["stress", "--depth", "1e308"],
     "--depth must be at most 11000 m (see README, Limits), got 1e+308"),
    (["analyze", "--poles", "nan,-1,-2,-3,-4,-5,-6"],
     "--poles 'nan,-1,-2,-3,-4,-5,-6': expected finite poles within 1e9 1/s"),
    (["analyze", "--poles", ""],  # used to run with the vehicle file's poles
     "--poles '': expected comma-separated numbers such as -40,-20+20j,-20-20j"),
    # a fraction, or a percentage with its sign: 50 is neither 50 % nor accepted
    (["velocity", "--robust-samples", "2", "--spread", "50"],
     "--spread '50': expected a fraction in (0, 1) such as 0.05, or a percentage such as 5% "
     "(50 without % is a fraction: write 50% for 50 per cent)"),
    (["simulate", "velocity", "--gains", "1,1,1", "--filter", "1e308"],
     "--filter must be at most 1e+06 rad/s, got 1e+308"),
]


@pytest.mark.parametrize("args, message", PARSE_CASES, ids=lambda v: str(v)[:40])
def test_bad_options(refused, args, message):
    out = [] if args[0] in ("stress", "analyze") else ["--out", "{tmp}/out"]
    refused([*args, *out], 2, message)


@pytest.mark.parametrize("text, expected", [
    ("1e-3-4", (0.001, 4.0)), ("1e-3-4e0", (0.001, 4.0)), ("1E-1-2.5e+0", (0.1, 2.5)),
    (".5-4", (0.5, 4.0)), ("2", (2.0,)),
])
def test_currents_in_scientific_notation(text, expected):
    levels = parse_current(text, 5)
    want = np.linspace(expected[0], expected[-1], 5) if len(expected) == 2 else expected
    np.testing.assert_allclose(levels, want, rtol=0, atol=0)


def test_config_bounds_keep_full_precision(tmp_path):
    path = _write(tmp_path / "c.toml",
                  "[ga]\nbounds = [[0, 123.456789], [0.000123456789, 20], [0, 50.5]]\n")
    settings = validated({**load_run_config(path), "loop": "velocity"})
    assert settings.bounds == ((0.0, 123.456789), (0.000123456789, 20.0), (0.0, 50.5))
    assert json.loads(json.dumps(settings.dump()))["ga"]["bounds"][0][1] == 123.456789


CONFIG_CASES = [
    ("[scenario]\nhorizon = nan\n",
     "config file {tmp}/c.toml: key 'scenario.horizon': must be > 0 s, got nan"),
    ("[ga]\nbounds = [[0, 1], [2, 1], [0, 1]]\n",
     "config file {tmp}/c.toml: key 'ga.bounds': [[0, 1], [2, 1], [0, 1]]: need 0 <= LOW < "
     "HIGH, finite"),
    ("[ga]\nbounds = [[0, 1, 2], [0, 1], [0, 1]]\n",
     "config file {tmp}/c.toml: key 'ga.bounds': [[0, 1, 2], [0, 1], [0, 1]]: expected three "
     "[LOW, HIGH] pairs for kp, ki, kd such as [[0, 100], [0, 20], [0, 50]]"),
    ("[ga]\nbounds = [[-1, 1], [0, 1], [0, 1]]\n",
     "config file {tmp}/c.toml: key 'ga.bounds': [[-1, 1], [0, 1], [0, 1]]: need 0 <= LOW < "
     "HIGH, finite"),
    ("[ga]\nbounds = [[0, inf], [0, 1], [0, 1]]\n",
     "config file {tmp}/c.toml: key 'ga.bounds': [[0, inf], [0, 1], [0, 1]]: need 0 <= LOW < "
     "HIGH, finite"),
    ('gains = ["nan,1,2"]\n',
     "config file {tmp}/c.toml: key 'gains': 'nan,1,2': gain kp must be a finite number >= 0, "
     "got nan"),
    ("gains = [[1, 2, -3]]\n",
     "config file {tmp}/c.toml: key 'gains': [1, 2, -3]: gain kd must be a finite number >= 0, "
     "got -3.0"),
]


@pytest.mark.parametrize("text, message", CONFIG_CASES)
def test_bad_config_values(refused, tmp_path, text, message):
    _write(tmp_path / "c.toml", text)
    refused(["velocity", "--config", "{tmp}/c.toml", "--out", "{tmp}/out"], 1, message)


# --------------------------------------------------------------------------- batches

BATCH_CASES = [
    ("run = 5\n", "batch file {tmp}/b.toml: key 'run': expected tables [[run]]"),
    ("matrix = 5\n", "batch file {tmp}/b.toml: key 'matrix': expected tables [[matrix]]"),
    ("defaults = 5\n", "batch file {tmp}/b.toml: key 'defaults': expected a table [defaults]"),
    ("run = [5]\n", "batch file {tmp}/b.toml: key 'run.0': expected a table"),
    ('[[run]]\nname = "r"\nloop = "roll"\nscenario = { current = "1" }\n',
     "batch file {tmp}/b.toml: run 'r': --current applies to the velocity loop: a current makes "
     "no rotation"),
    ('[[run]]\nname = "r"\nloop = "pitch"\nscenario = { reference = 0.0 }\n',
     "batch file {tmp}/b.toml: run 'r': nothing to tune: give --wave or a non-zero --reference"),
    ('[[matrix]]\nloop = ["pitch"]\n[defaults.scenario]\nreference = 0.0\n',
     "batch file {tmp}/b.toml: run 'pitch-none-seed0': nothing to tune: give --wave or a "
     "non-zero --reference"),
    ('[defaults.ga]\nbounds = [[0, 1], [0, 1]]\n[[matrix]]\nloop = ["pitch"]\n',
     "batch file {tmp}/b.toml: key 'defaults.ga.bounds': [[0, 1], [0, 1]]: expected three "
     "[LOW, HIGH] pairs for kp, ki, kd such as [[0, 100], [0, 20], [0, 50]]"),
    ('[[run]]\nloop = "velocity"\nga = { bounds = [[0, 1], [0, nan], [0, 1]] }\n',
     "batch file {tmp}/b.toml: key 'run.0.ga.bounds': [[0, 1], [0, nan], [0, 1]]: need 0 <= "
     "LOW < HIGH, finite"),
    # gain sets are checked with the rest, before the batch folder exists
    ('[[run]]\nloop = "velocity"\ngains = ["nan,1,2"]\n',
     "batch file {tmp}/b.toml: key 'run.0.gains': 'nan,1,2': gain kp must be a finite number "
     ">= 0, got nan"),
    ('[defaults]\ngains = ["-1,1,2"]\n[[matrix]]\nloop = ["velocity"]\n',
     "batch file {tmp}/b.toml: key 'defaults.gains': '-1,1,2': gain kp must be a finite number "
     ">= 0, got -1.0"),
('[[run]]\nloop = "velocity"\nvehicle_overrides = { "caudal_fin.max_force" = 1e-300 }\n',
     "batch file {tmp}/b.toml: run 'velocity-none-seed0': vehicle coefficient "
     "caudal_fin.max_force = 1e-300 N is 2.1e-304 times its scale 4756 N (from the hull "
     "length, cruise speed and water density): outside 1e-9..1e9 times, where the model is "
     "numerically meaningful"),
]


@pytest.mark.parametrize("text, message", BATCH_CASES, ids=lambda v: str(v)[:30])
def test_bad_batches_do_not_start(refused, tmp_path, text, message):
    _write(tmp_path / "b.toml", text)
    refused(["batch", "{tmp}/b.toml", "--out", "{tmp}/out"], 1, message)


def test_every_float_option_is_finite_in_the_schema():
    # the same check as the CLI's, for values arriving through a checkpoint
    with pytest.raises(ConfigError, match="--horizon must be > 0 s, got nan"):
        run_settings(loop="velocity", scenario={"horizon": math.nan})


def test_help_states_the_limits(run_cli):
    _, out, _ = run_cli("velocity", "--help")
    text = " ".join(out.split())
    for limit in ("at most 1,000,000 steps", "above the machine's available memory is refused",
                  "GA population size (4 to 10,000)", "GA generations (1 to 10,000)",
                  "at most 20 m/s", "at most 1 MiB"):
        assert limit in text, limit
    _, out, _ = run_cli("batch", "--help")
    assert "at most 10,000 runs" in " ".join(out.split())


# --------------------------------------------------------------------------- merged options
# the options of the constrained GA, the 2-DOF PID, the inner-loop choice and the sea-state
# waves, through each way in: the command line, a run config, a batch, a vehicle file and
# a finished run's record

NEW_OPTION_CASES = [
    (["--max-ms", "0.5"], 2, "--max-ms must be > 1, got 0.5"),  # Ms = max|S| >= 1 always
    (["--max-mt", "nan"], 2, "--max-mt must be > 1, got nan"),
    (["--min-gm", "-inf"], 2, "--min-gm must be > 0 dB, got -inf"),
    (["--min-pm", "180"], 2, "--min-pm must be below 180 deg, got 180"),
    (["--max-recovery", "0"], 2, "--max-recovery must be > 0 s, got 0"),
    (["--max-recovery", "5"], 2,
     "--max-recovery needs a current step (--current): recovery is measured from it"),
    (["--setpoint-weight", "5"], 2, "--setpoint-weight must be in [0, 1], got 5"),
    (["--derivative", "foo"], 2, "--derivative 'foo': expected one of error, measurement"),
    (["--inner", "foo"], 2, "--inner 'foo': expected one of placement, lqr, none"),
    (["--sensor-noise", "-1"], 2, "--sensor-noise must be >= 0 (m/s or rad), got -1"),
    (["--sensor-noise", "1e308"], 2, "--sensor-noise must be at most 100 (m/s or rad), got "
     "1e+308"),
    (["--effort-weight", "1e308"], 2,
     "--effort-weight must be at most 1e+06 (larger overflow the cost), got 1e+308"),
    (["--spectrum", "foo"], 2, "--spectrum 'foo': expected one of pm, jonswap"),
    (["--wave-form", "fossen"], 2,
     "--wave-form 'fossen': expected one of sea-state, paper, eq46"),
    (["--gamma", "0"], 2, "--gamma must be >= 1, got 0"),
    # a peak enhancement of 1e-300 made every cost 0
    (["--gamma", "1e-300"], 2, "--gamma must be >= 1, got 1e-300"),
    (["--hs", "-1"], 2, "--hs must be > 0 m, got -1"),
    (["--tp", "nan"], 2, "--tp must be > 0 s, got nan"),
    (["--depth", "-5"], 2, "--depth must be >= 0 m, got -5"),
    # beyond these the spectrum overflowed into a traceback (hs, tp, gamma) or a wave
    # record of no sea
    (["--wave", "--hs", "1e308"], 2, "--hs must be at most 30 m (above any sea state), got "
     "1e+308"),
    (["--wave", "--tp", "1e308"], 2, "--tp must be at most 30 s (longer than any swell), got "
     "1e+308"),
    (["--wave", "--spectrum", "jonswap", "--gamma", "1e308"], 2,
     "--gamma must be at most 7 (DNV-RP-C205's range is 1 to 7), got 1e+308"),
    (["--wave", "--depth", "1e308"], 2,
     "--depth must be at most 11000 m (the deepest ocean), got 1e+308"),
    (["--wave", "--wave-form", "paper", "--wave-damping", "1e308"], 2,
     "--wave-damping must be at most 10 (the wave filter is a resonance), got 1e+308"),
    (["--wave", "--wave-form", "paper", "--wave-intensity", "1e308"], 2,
     "--wave-intensity must be at most 1e+06 (larger overflow the wave record), got 1e+308"),
    # a peak at 628 rad/s, above the Nyquist frequency of dt = 0.05 s (62.8 rad/s)
    (["--wave", "--tp", "0.01"], 2, "--tp 0.01 s: the peak frequency 2 pi/tp must be below "
     "the Nyquist frequency pi/dt, so tp above 2 dt = 0.1 s"),
    (["--max-ms", "abc"], 2, "Invalid value for '--max-ms': Input should be a valid number, "
     "unable to parse string as a number (see 'auvtune --help')"),
]


@pytest.mark.parametrize("args, code, message", NEW_OPTION_CASES, ids=lambda v: str(v)[:40])
def test_bad_merged_options(refused, args, code, message):
    refused(["roll", *args, "--out", "{tmp}/out"], code, message)


@pytest.mark.parametrize("out", ["", ".", ".."])
def test_out_is_a_new_folder_not_the_current_one(refused, out):
    # '' is the current folder; staging beside it used to fail with a traceback
    refused(["reproduce", "--out", out], 1, f"--out {out or '.'!r}: expected a new folder's "
            "name such as results/run1, not the current, parent or root folder")


NEW_CONFIG_CASES = [
    ("[constraints]\nmax_ms = 0.5\n", "key 'constraints.max_ms': must be > 1, got 0.5"),
    ("[constraints]\nmin_pm = 400\n",
     "key 'constraints.min_pm': must be below 180 deg, got 400"),
    ("[constraints]\nenabled = 1\n", "key 'constraints.enabled': Input should be a valid "
     "boolean"),
    ("[controller]\nderivative = \"foo\"\n",
     "key 'controller.derivative': 'foo': expected one of error, measurement"),
    ("[controller]\nsetpoint_weight = 5\n",
     "key 'controller.setpoint_weight': must be in [0, 1], got 5"),
    ("inner = \"foo\"\n", "key 'inner': 'foo': expected one of placement, lqr, none"),
    ("[scenario]\nwave_form = \"fossen\"\n",
     "key 'scenario.wave_form': 'fossen': expected one of sea-state, paper, eq46"),
    ("[scenario]\ngamma = 0\n", "key 'scenario.gamma': must be >= 1, got 0"),
    ("[scenario]\ndepth = -5\n", "key 'scenario.depth': must be >= 0 m, got -5"),
    ("[ga]\nthreads = 2\n", "key 'ga.threads': unknown key"),
    ("[scenario]\nhorizn = 2\n", "key 'scenario.horizn': unknown key; did you mean "
     "'scenario.horizon'?"),
    ("horizon = 2\n", "key 'horizon': unknown key; did you mean 'scenario.horizon'?"),
]


@pytest.mark.parametrize("text, message", NEW_CONFIG_CASES, ids=lambda v: str(v)[:30])
def test_bad_merged_config_keys(refused, tmp_path, text, message):
    _write(tmp_path / "c.toml", text)
    code = 2 if "unknown key" in message else 1  # an unknown key is a usage error
    refused(["velocity", "--config", "{tmp}/c.toml", "--out", "{tmp}/out"], code,
            "config file {tmp}/c.toml: " + message)


@pytest.mark.parametrize("text, message", [
    ('[[run]]\nloop = "velocity"\n[run.constraints]\nmax_ms = 0.5\n',
     "key 'run.0.constraints.max_ms': must be > 1, got 0.5"),
    ('[defaults.controller]\nderivative = "foo"\n[[matrix]]\nloop = ["velocity"]\n',
     "key 'defaults.controller.derivative': 'foo': expected one of error, measurement"),
    ('[defaults.scenario]\nhs = 1e308\n[[matrix]]\nloop = ["roll"]\n',
     "key 'defaults.scenario.hs': must be at most 30 m (above any sea state), got 1e+308"),
], ids=["run", "defaults", "matrix"])
def test_bad_merged_batch_keys(refused, tmp_path, text, message):
    _write(tmp_path / "b.toml", text)
    refused(["batch", "{tmp}/b.toml", "--out", "{tmp}/out"], 1, "batch file {tmp}/b.toml: "
            + message)


VEHICLE_ENTRY_CASES = [
    ('inner = { value = "placement"', 'inner = { value = "foo"',
     "key 'caudal_fin.inner': expected one of placement, lqr, none, got 'foo'"),
    ("munk = { value = false", "munk = { value = 3", "key 'hull.munk': expected true or false, "
     "got 3"),
    ("ring_spacing = { value = 0.0", "ring_spacing = { value = -1",
     "key 'hull.ring_spacing': must be >= 0 m, got -1"),
    ("X_u_abs_u = { value = -3.95758", "X_u_abs_u = { value = 5",
     "key 'hull.X_u_abs_u': must be <= 0 kg/m (SNAME sign convention), got 5"),
    # pole-placement targets are checked on loading, where the file and key are known
    ("[-2.0, 0.0], [-1.0, 0.0]]", "[-2.0, 0.0], [1.0, 0.0]]",
     "key 'caudal_fin.poles': pole placement targets must have negative real parts, got 1 1/s"),
    ("[-3.0, 0.0], [-2.0, 0.0], [-1.0, 0.0]]", "[-1.0, 0.0], [-1.0, 0.0], [-1.0, 0.0]]",
     "key 'caudal_fin.poles': pole -1 1/s is repeated 3 times: placement allows a pole at most "
     "2 times (the fin's inputs), so move the copies apart"),
    ("[-2.0, 0.0], [-1.0, 0.0]]", "[-2.0, 0.0]]",
     "key 'caudal_fin.poles': pole placement needs 7 poles, got 6 (one per state of the "
     "caudal fin model)"),
    ("[-20.0, 20.0], [-20.0, -20.0]", "[-20.0, 20.0], [-20.0, -21.0]",
     "key 'caudal_fin.poles': complex pole placement targets must come in conjugate pairs"),
]


@pytest.mark.parametrize("old, new, message", VEHICLE_ENTRY_CASES, ids=lambda v: str(v)[:20])
def test_bad_optional_vehicle_entries(refused, tmp_path, old, new, message):
    text = VEHICLE_TEXT.replace(old, new)
    assert text != VEHICLE_TEXT
    _write(tmp_path / "v.toml", text)
    refused(["analyze", "--vehicle", "{tmp}/v.toml"], 1, "vehicle file {tmp}/v.toml: " + message)


def test_quadratic_drag_is_on_the_vehicles_scale(refused, tmp_path):
    # rho/2 L^2 = 1025/2 x 1.185^2 = 720 kg/m is the scale of a force per speed squared
    # (Fossen 2021, Sec. 8.1); -1e308 used to pass into the nonlinear model
    _write(tmp_path / "c.toml", '[vehicle_overrides]\n"hull.X_u_abs_u" = -1e308\n')
    refused(["velocity", "--config", "{tmp}/c.toml", "--out", "{tmp}/out"], 1,
            "vehicle coefficient hull.X_u_abs_u = -1e+308 kg/m is 1.4e+305 times its scale "
            "720 kg/m (from the hull length, cruise speed and water density): outside "
            "1e-9..1e9 times, where the model is numerically meaningful")


RECORD_CASES = [
    ({"inner": "foo"}, GAINS_HEADER + "velocity,ga,1,1,1,1,1\n",
     "run record {tmp}/run/run.json: key 'settings.inner': 'foo': expected one of placement, "
     "lqr, none"),
    ({"controller": {"derivative": "foo"}}, GAINS_HEADER + "velocity,ga,1,1,1,1,1\n",
     "run record {tmp}/run/run.json: key 'settings.controller.derivative': 'foo': expected one "
     "of error, measurement"),
    ({"controller": {"setpoint_weight": 5}}, GAINS_HEADER + "velocity,ga,1,1,1,1,1\n",
     "run record {tmp}/run/run.json: key 'settings.controller.setpoint_weight': must be in "
     "[0, 1], got 5"),
    ({}, GAINS_HEADER + "velocity,ga,1e308,1,1,1,1\n",
     "gains table {tmp}/run/gains.csv: row 1, column 'kp': expected a finite number in [0, "
     "1e+12], got 1e+308"),
]


@pytest.mark.parametrize("command", ["robust", "validate"])
@pytest.mark.parametrize("changes, gains, message", RECORD_CASES, ids=lambda v: str(v)[:20])
def test_bad_records_of_merged_options(refused, tmp_path, command, changes, gains, message):
    _finished_run(tmp_path / "run", gains, merged(RunSettings(loop="velocity").dump(), changes))
    extra = ["--samples", "2"] if command == "robust" else []
    refused([command, "{tmp}/run", *extra, "--out", "{tmp}/out"], 1, message)


def test_run_record_in_latin_1_is_refused(refused, tmp_path):
    _write(tmp_path / "run" / "run.json", '{"settings": "caf\xe9"}'.encode("latin-1"))
    _write(tmp_path / "run" / "gains.csv", GAINS_HEADER + "velocity,ga,1,1,1,1,1\n")
    refused(["validate", "{tmp}/run", "--out", "{tmp}/out"], 1,
            "run record {tmp}/run/run.json: line 1: byte 0xe9 is not UTF-8: save the file as "
            "UTF-8")


# --------------------------------------------------------------------------- round two
# Issues 23 and 24: the second hostile-input round. Every refusal is one exact line, the
# documented exit code and an unchanged tree (the `refused` fixture); what is accepted
# completes without a traceback and prints what it was given.

BIG = "9" * 401  # an integer beyond the float range (about 1.8e308)
HUGE = "9" * 5000  # beyond Python's 4300-digit limit on converting an integer's text

ROUND_TWO_OPTION_CASES = [
    # a value just past a limit is shown as given (%g wrote 20, 30, 10, 1e+06)
    (["velocity", "--current", "20.0000001"],
     "--current '20.0000001': speeds must be at most 20 m/s (the strongest tidal currents "
     "reach about 11 m/s)"),
    (["velocity", "--horizon", "300", "--dt", "30.0000001"],
     "--dt must be > 0 s and at most horizon/10, got 30.0000001"),
    (["roll", "--wave", "--wave-form", "paper", "--wave-damping", "10.0000001"],
     "--wave-damping must be at most 10 (the wave filter is a resonance), got 10.0000001"),
    (["velocity", "--filter", "1000000.0000001"],
     "--filter must be at most 1e+06 rad/s, got 1000000.0000001"),
    (["stress", "--depth", "11000.0000001"],
     "--depth must be at most 11000 m (see README, Limits), got 11000.0000001"),
    # cross-field: nothing to tune (every cost 0), as roll and pitch already refused
    (["velocity", "--reference", "0"],
     "nothing to tune: give --current, --wave or a non-zero --reference"),
    (["roll", "--reference", "0"], "nothing to tune: give --wave or a non-zero --reference"),
    # the genes' log scale from 1e-300 to 1e12 overflowed into a LinAlgError mid-GA
    (["velocity", "--bounds", "1e-300:1e12,0:1,0:1"],
     "--bounds '1e-300:1e12,0:1,0:1': HIGH / LOW overflows (the GA searches between them on "
     "a log scale): raise LOW, or give 0 to search from zero"),
    # the lock's path of the current or root folder raised a ValueError
    (["velocity", "--resume", ""], "--resume '.': expected the folder of an interrupted run "
     "such as results/run1, not the current, parent or root folder"),
    (["velocity", "--resume", "/"], "--resume '/': expected the folder of an interrupted run "
     "such as results/run1, not the current, parent or root folder"),
]


@pytest.mark.parametrize("args, message", ROUND_TWO_OPTION_CASES, ids=lambda v: str(v)[:40])
def test_round_two_options(refused, args, message):
    out = [] if args[0] == "stress" or "--resume" in args else ["--out", "{tmp}/out"]
    refused([*args, *out], 2, message)


ROUND_TWO_CONFIG_CASES = [
    # integers beyond a float (OverflowError) and beyond Python's digit limit (ValueError)
    (f'[vehicle_overrides]\n"hull.mass" = {BIG}\n',
     f"config file {{tmp}}/c.toml: key 'vehicle_overrides.hull.mass': {BIG}: expected a "
     "finite number (or true/false for a switch)"),
    (f"[ga]\nbounds = [[0, {BIG}], [0, 1], [0, 1]]\n",
     f"config file {{tmp}}/c.toml: key 'ga.bounds': [[0, {BIG}], [0, 1], [0, 1]]: need 0 <= "
     "LOW < HIGH, finite"),
    (f"[scenario]\ncurrent = {BIG}\n",
     f"config file {{tmp}}/c.toml: key 'scenario.current': {BIG}: speeds must be finite and "
     ">= 0 m/s"),
    (f"gains = [[{BIG}, 1, 1]]\n",
     f"config file {{tmp}}/c.toml: key 'gains': [{BIG}, 1, 1]: gain kp must be a finite "
     "number >= 0, got inf"),
    (f"seed = {HUGE}\n",
     "config file {tmp}/c.toml: not valid TOML (an integer of more than 4300 digits)"),
    # the config's loop is the command's, for simulate too (it ran velocity silently)
    ('loop = "roll"\n',
     "config file {tmp}/c.toml: loop 'roll' does not match 'auvtune simulate velocity'"),
]


@pytest.mark.parametrize("text, message", ROUND_TWO_CONFIG_CASES, ids=lambda v: str(v)[:30])
def test_round_two_config_files(refused, tmp_path, text, message):
    _write(tmp_path / "c.toml", text)
    refused(["simulate", "velocity", "--gains", "1,1,1", "--config", "{tmp}/c.toml", "--out",
             "{tmp}/out"], 1, message)


ROUND_TWO_VEHICLE_CASES = [
    ("mass = { value = 56.549,", f"mass = {{ value = {BIG},",
     "vehicle file {tmp}/v.toml: key 'hull.mass': expected a finite number, got an integer "
     "beyond the range of a float (about 1.8e308)"),
    ("[[-40.0, 0.0], [-20.0, 20.0]", f"[[-{BIG}, 0], [-20.0, 20.0]",
     "vehicle file {tmp}/v.toml: key 'caudal_fin.poles': poles must be finite"),
    # validate clipped the thrust at 200 N
    ("min_thrust = { value = 0.0,", "min_thrust = { value = 200.0,",
     "vehicle file {tmp}/v.toml: key 'caudal_fin.min_thrust': must be below "
     "caudal_fin.max_thrust = 100 N (the fin's thrust range), got 200"),
]


@pytest.mark.parametrize("old, new, message", ROUND_TWO_VEHICLE_CASES, ids=lambda v: v[:20])
def test_round_two_vehicle_files(refused, tmp_path, old, new, message):
    assert VEHICLE_TEXT.count(old) == 1
    _write(tmp_path / "v.toml", VEHICLE_TEXT.replace(old, new))
    refused(["analyze", "--vehicle", "{tmp}/v.toml"], 1, message)


def test_an_override_making_the_thrust_range_empty(refused, tmp_path):
    _write(tmp_path / "c.toml", '[vehicle_overrides]\n"caudal_fin.min_thrust" = 100\n')
    refused(["velocity", "--config", "{tmp}/c.toml", "--out", "{tmp}/out"], 1,
            "override caudal_fin.min_thrust: must be below caudal_fin.max_thrust = 100 N (the "
            "fin's thrust range), got 100")


@pytest.mark.parametrize("command", ["robust", "validate"])
def test_a_run_record_whose_loop_differs_from_its_gains(refused, tmp_path, command):
    # run.json's loop edited to pitch: velocity gains were evaluated on the pitch loop
    _finished_run(tmp_path / "run", GAINS_HEADER + "velocity,ga,1,1,1,1,1\n",
                  RunSettings(loop="pitch", scenario={"wave": True}).dump())
    extra = ["--samples", "2"] if command == "robust" else []
    refused([command, "{tmp}/run", *extra, "--out", "{tmp}/out"], 1,
            "gains table {tmp}/run/gains.csv: row 1 holds 'velocity' gains, but run.json "
            "records a pitch run: the run folder's files disagree")


def _recorded_batch(tmp_path: Path, name: str) -> None:
    """A batch folder whose batch.json records a run ``name`` the batch file lacks."""
    _write(tmp_path / "b.toml", '[[run]]\nname = "a"\nloop = "velocity"\n')
    run = {"name": name, "disturbance": "none",
           "settings": RunSettings(loop="velocity").dump()}
    _write(tmp_path / "out" / "batch.json", json.dumps({"runs": [run], "inputs": {}}))
    _write(tmp_path / "out" / ".auvtune", json.dumps({"auvtune": "0", "kind": "batch"}))


@pytest.mark.parametrize("name, problem", [
    ("a\nb", "it contains a control character"), ("CON", "it is a reserved file name"),
    ("..", "it starts with '.'")])
def test_recorded_run_names_are_checked_on_resume(refused, tmp_path, name, problem):
    # the names recorded in batch.json skipped the check: folders 'a\nb' and 'CON' appeared
    _recorded_batch(tmp_path, name)
    refused(["batch", "{tmp}/b.toml", "--out", "{tmp}/out", "--resume", "--force"], 1,
            f"{{tmp}}/out/batch.json: recorded run name {name!r} is not a safe folder name "
            f"({problem}): choose another --out")


def test_batch_names_are_counted_in_bytes(refused, tmp_path):
    # 84 CJK characters pass the 100-character check, but are 252 bytes in UTF-8: with
    # '.NAME.XXXXXXXX.tmp' the name exceeds NAME_MAX = 255 bytes
    name = "\u6f22" * 84
    _write(tmp_path / "b.toml", f'[[run]]\nname = "{name}"\nloop = "velocity"\n')
    refused(["batch", "{tmp}/b.toml", "--out", "{tmp}/out"], 1,
            f"batch file {{tmp}}/b.toml: key 'run.0.name': {name!r} is not a safe folder name "
            "(it is 252 bytes long in UTF-8, above 235: auvtune's lock and staging names add "
            "up to 20 bytes within the file system's 255); use letters, digits, '-', '_' and "
            "'.'")
    from auvtune.runs.folders import MAX_NAME_BYTES, check_folder_name

    assert len(b"." + ("\u6f22" * 78).encode() + b".XXXXXXXX.tmp") <= 255
    assert check_folder_name("\u6f22" * 78) is None and MAX_NAME_BYTES == 235


# --------------------------------------------------------------------------- what is printed
# Text from a user or a file is printed as written: no rich markup ('[red]x' was printed as
# 'x', '[/]x' raised MarkupError after the results were written), no emoji codes, control
# characters and escape sequences escaped (ESC [2J clears the terminal).

ESCAPE = "\x1b[2J"


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A quick velocity run whose gains.csv also holds sources named with mathtext, markup
    and an escape sequence (as a hand-edited or hostile file may)."""
    import io

    import pandas as pd

    from auvtune.cli.main import main

    folder = tmp_path_factory.mktemp("printed") / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["velocity", "--population", "4", "--generations", "1", "--horizon", "60",
              "--no-plots", "--out", str(folder)])
    assert exit_.value.code == 0
    table = pd.read_csv(folder / "gains.csv").rename(columns=strip)
    extra = table[table["source"] == "paper"].copy()
    extra["source"] = "$\\undefined$"
    hostile = table[table["source"] == "baseline"].copy()
    hostile["source"] = f"[/]{ESCAPE}"
    text = io.StringIO()
    pd.concat([table, extra, hostile]).to_csv(text, index=False)
    (folder / "gains.csv").write_text(text.getvalue(), encoding="utf-8")
    return folder


def test_markup_in_an_output_path_is_printed_as_written(run_cli, tmp_path):
    for name in ("[red]x", "[/]x", ":smile:x"):
        code, out, err = run_cli("velocity", "--population", "4", "--generations", "1",
                                 "--horizon", "60", "--no-plots", "--out",
                                 str(tmp_path / name))
        assert (code, err) == (0, ""), err
        assert out.endswith(f"results in {tmp_path / name}\n")
    code, out, err = run_cli("model", "--out", str(tmp_path / "[/]m"))
    assert (code, err) == (0, "") and out.rstrip().endswith(f"to {tmp_path / '[/]m'}")
    code, out, err = run_cli("analyze", "--plots", str(tmp_path / "[/]p"))
    assert (code, err) == (0, "") and f"Bode plots written to {tmp_path / '[/]p'}" in out


@pytest.mark.parametrize("command", ["robust", "validate"])
def test_sources_from_a_gains_table_are_printed_and_drawn_as_written(run_cli, tmp_path,
                                                                    finished_run, command):
    # a source '$\undefined$' raised matplotlib's ParseFatalException while drawing the
    # legend; '[/]' a MarkupError; ESC [2J cleared the terminal
    out_dir = tmp_path / "[/]out"
    extra = ["--samples", "3"] if command == "robust" else []
    code, out, err = run_cli(command, str(finished_run), *extra, "--out", str(out_dir))
    assert (code, err) == (0, ""), err
    assert "\x1b" not in out and "[/]\\x1b[2J" in out and "$\\undefined$" in out
    assert out.rstrip().endswith(f"results in {out_dir}")
    assert (out_dir / f"{command}.png").is_file()


def test_a_vehicle_name_with_an_escape_sequence_is_printed_escaped(run_cli, tmp_path):
    # a vehicle name holding ESC [2J is printed escaped
    text = VEHICLE_TEXT.replace('name = "baauv"', 'name = "\\u001b[2Jevil [bold]x"')
    assert text != VEHICLE_TEXT
    _write(tmp_path / "v.toml", text)
    code, out, err = run_cli("analyze", "--vehicle", str(tmp_path / "v.toml"))
    assert (code, err) == (0, "")
    assert "\x1b" not in out
    assert out.splitlines()[0] == "Stability analysis: \\x1b[2Jevil [bold]x"


def test_errors_and_warnings_are_one_escaped_line(run_cli, tmp_path, monkeypatch):
    import warnings

    import auvtune.analysis.stress

    name = tmp_path / f"a{ESCAPE}\u202eb.toml"  # ESC [2J and a right-to-left override
    code, _, err = run_cli("analyze", "--vehicle", str(name))
    assert (code, err) == (1, f"error: vehicle file {tmp_path}/a\\x1b[2J\\u202eb.toml: not "
                              "found\n")
    real = auvtune.analysis.stress.assess_stress

    def warns(*args, **kwargs):  # a library warning quoting a vehicle file's text
        warnings.warn(f"odd value in {ESCAPE}file\nsecond line", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(auvtune.analysis.stress, "assess_stress", warns)
    code, out, err = run_cli("stress", "--json")
    assert code == 0 and json.loads(out)
    assert err == "warning: odd value in \\x1b[2Jfile\\nsecond line (UserWarning)\n"


def test_plain_escapes_control_and_format_characters():
    from auvtune.errors import plain

    # independent of the implementation: ESC is U+001B, CSI U+009B, RLO U+202E, LS U+2028
    assert plain("a\x1b[2Jb\x9b1m\u202e\u2028\x7f") == "a\\x1b[2Jb\\x9b1m\\u202e\\u2028\\x7f"
    assert plain("line 1\n\tline 2", lines=True) == "line 1\n\tline 2"
    assert plain("line 1\nline 2") == "line 1\\nline 2"
    assert plain("caf\xe9 \u6f22 [red]x") == "caf\xe9 \u6f22 [red]x"  # printable: unchanged


# --------------------------------------------------------------------------- degenerate runs

@pytest.mark.parametrize("args", [
    # brentq's 'Failed to converge' in the bandwidth, after the GA, left a checkpoint that
    # failed again on resume
    ["velocity", "--horizon", "1e-300", "--dt", "1e-301"],
    ["velocity", "--bounds", "0:1e-300,0:1e-300,0:1e-300"],
    ["simulate", "velocity", "--gains", "1e-310,1e-310,1e-310"],
], ids=["dt-1e-301", "bounds-1e-300", "subnormal-gains"])
def test_degenerate_values_complete_the_run(run_cli, tmp_path, args):
    ga = [] if args[0] == "simulate" else ["--population", "4", "--generations", "1"]
    code, out, err = run_cli(*args, *ga, "--no-plots", "--out", str(tmp_path / "run"))
    assert code == 0 and "Traceback" not in err and "error" not in err, err
    assert (tmp_path / "run" / "run.json").is_file()
    assert not (tmp_path / "run" / "checkpoint.json").exists()


def test_a_failing_margin_analysis_does_not_lose_the_run(run_cli, tmp_path, monkeypatch):
    import pandas as pd

    import auvtune.tuning.tune

    def fails(*args, **kwargs):
        raise RuntimeError("Failed to converge after 100 iterations.")

    monkeypatch.setattr(auvtune.tuning.tune, "sampled_margins", fails)
    code, out, err = run_cli("velocity", "--population", "4", "--generations", "1",
                             "--horizon", "60", "--no-plots", "--out", str(tmp_path / "run"))
    assert (code, err) == (0, "")
    assert ("note: the sampled-loop margins of the ga gains could not be computed (Failed to "
            "converge after 100 iterations.); they are NaN in gains.csv") in out
    gains = pd.read_csv(tmp_path / "run" / "gains.csv").rename(columns=strip)
    assert gains["ms"].isna().all() and not gains["closed_loop_stable"].any()
    assert gains["cost"].notna().all()  # the simulated results are kept


def test_a_batch_silences_distributed_while_it_uses_the_cluster():
    import logging

    from auvtune.runs.cluster import quiet_logs

    # a lost scheduler made distributed.client log 32 lines of traceback before the error
    client = logging.getLogger("distributed.client")
    client.setLevel(logging.WARNING)
    levels = quiet_logs()
    try:
        assert client.getEffectiveLevel() == logging.CRITICAL
        assert logging.getLogger("distributed").getEffectiveLevel() == logging.CRITICAL
        assert logging.getLogger("auvtune").getEffectiveLevel() != logging.CRITICAL
    finally:
        for logger, level in levels.items():
            logger.setLevel(level)
    assert client.level == logging.WARNING


def test_numbers_in_messages_read_back_as_given():
    from auvtune.errors import exact

    rng = np.random.default_rng(7)
    values = [20.0000001, 1.0000001, 0.1 + 0.2, 1e-301, 5e-324, 1.7976931348623157e308,
              *rng.standard_normal(50) * 10.0 ** rng.integers(-300, 300, 50)]
    for value in values:
        assert float(exact(value)) == value, value  # round-trips, unlike %g
    assert [exact(v) for v in (1.0, -1.0, 1e300, 0.05, 1e6)] == ["1", "-1", "1e+300", "0.05",
                                                                 "1e+06"]  # %g where exact
    assert exact(float("nan")) == "nan" and exact(float("-inf")) == "-inf"
    assert exact(10**400) == "an integer of 401 digits"
