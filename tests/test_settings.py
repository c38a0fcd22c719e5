"""The settings schema is the one source of a run's options: the command line shows its help
texts and defaults, the three ways in (flags, config file, Python) give the same settings,
later sources win, and floats survive every round trip exactly."""

from __future__ import annotations

import json

import pytest
import typer

from auvtune.cli.main import app
from auvtune.runs.config import load_run_config, resolve_run, validated
from auvtune.settings import RunSettings
from auvtune.settings.options import command_line_fields, field_info

COMMAND = typer.main.get_command(app).commands["roll"]
PARAMS = {param.name: param for param in COMMAND.params}


@pytest.mark.parametrize("name", sorted(command_line_fields()))
def test_the_command_line_shows_the_schemas_help_and_default(name):
    """Every run option's help and default are the schema's field's: the option itself
    defaults to None (not given), so the schema's default is the only one."""
    path, inverted = command_line_fields()[name]
    info = field_info(path)
    param = PARAMS[name]
    assert param.help.startswith(info.description) and info.description
    assert param.default is None
    default = info.get_default(call_default_factory=True)
    if not inverted and default is not None and not isinstance(default, bool) and default != ():
        shown = f"{default:g}" if isinstance(default, float) else str(default)
        assert param.help.endswith(f"[default: {shown}]")


def _commands(group):
    for command in group.commands.values():
        if getattr(command, "commands", None):
            yield from _commands(command)
        else:
            yield command


@pytest.mark.parametrize("command", list(_commands(typer.main.get_command(app))),
                         ids=lambda command: command.name)
def test_no_default_value_is_written_in_the_command_line(command):
    """Every option of every command defaults to "not given" (None, an empty list or an off
    switch): its value comes from a settings section of the schema, or it is the command
    line's own switch (``--force``, ``--json``)."""
    for param in command.params:
        if param.param_type_name != "option" or param.name == "help":
            continue
        off_switch = getattr(param, "is_flag", False) and param.default is False
        assert param.default in (None, ()) or off_switch, (param.name, param.default)


def test_flags_config_file_and_python_give_the_same_settings(tmp_path):
    given = {"current": "0.5-2", "current_levels": 3, "horizon": 200.0, "population": 8,
             "bounds": "0:100,0:20.5,0:50", "no_saturation": True, "filter": 15.0,
             "max_ms": 1.8, "no_constraints": False, "wave": False, "seed": 9}
    from_flags = resolve_run("velocity", given=given)
    config = tmp_path / "run.toml"
    config.write_text('seed = 9\n[scenario]\ncurrent = "0.5-2"\ncurrent_levels = 3\n'
                      'horizon = 200.0\n[ga]\npopulation = 8\n'
                      'bounds = [[0, 100], [0, 20.5], [0, 50]]\n'
                      '[controller]\nsaturate = false\nfilter_bandwidth = 15.0\n'
                      '[constraints]\nmax_ms = 1.8\n', encoding="utf-8")
    from_file = resolve_run("velocity", config=config)
    from_python = RunSettings(loop="velocity", seed=9,
                              scenario={"current": "0.5-2", "current_levels": 3,
                                        "horizon": 200.0},
                              ga={"population": 8, "bounds": [[0, 100], [0, 20.5], [0, 50]]},
                              controller={"saturate": False, "filter_bandwidth": 15.0},
                              constraints={"max_ms": 1.8})
    assert from_flags == from_file == from_python
    assert from_flags.scenario.currents == (0.5, 1.25, 2.0)


def test_the_command_line_wins_over_the_file_and_the_file_over_the_defaults(tmp_path):
    config = tmp_path / "run.toml"
    config.write_text("seed = 4\n[ga]\npopulation = 6\ngenerations = 3\n", encoding="utf-8")
    settings = resolve_run("pitch", config=config, given={"generations": 1, "wave": True})
    assert (settings.seed, settings.ga.population, settings.ga.generations) == (4, 6, 1)
    assert settings.scenario.horizon == field_info(("scenario", "horizon")).default


@pytest.mark.parametrize("value", [0.1 + 0.2, 1e-300, 123.456789012345678, 2 / 3])
def test_floats_round_trip_exactly(tmp_path, value):
    settings = validated({"loop": "velocity", "scenario": {"current_time": value},
                          "ga": {"bounds": [[0.0, value * 1e3], [0.0, 1.0], [0.0, 1.0]]}})
    again = RunSettings.model_validate(json.loads(json.dumps(settings.dump())))
    assert again == settings and again.scenario.current_time == value
    config = tmp_path / "run.toml"  # TOML keeps the shortest repr, as JSON does
    config.write_text(f"[scenario]\ncurrent_time = {value!r}\n", encoding="utf-8")
    assert load_run_config(config)["scenario"]["current_time"] == value


def test_a_record_from_before_the_flown_loop_reads_as_the_paper_loop(tmp_path):
    """run.json written before ``idealised`` existed holds a run of the paper's loop, so
    robust and validate must replay it so, not with today's defaults."""
    import json

    from auvtune.settings import run_settings
    from auvtune.settings.records import read_run_record

    data = {"settings": run_settings(loop="pitch").dump()}
    del data["settings"]["idealised"]
    path = tmp_path / "run.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    _, settings = read_run_record(path)
    assert settings.idealised and settings.latency == 0 and settings.antiwindup == "clamp"
    data["settings"]["idealised"] = False
    path.write_text(json.dumps(data), encoding="utf-8")
    assert not read_run_record(path)[1].idealised


def test_a_record_from_before_the_surge_drag_replays_its_linear_drag(tmp_path):
    """run.json of a flown velocity run written before ``surge_drag`` and
    ``constraints.verdict_margins`` existed was tuned on the linear drag with Ms alone:
    validate, robust and simulate --from must replay it so; a record with the keys keeps
    them."""
    import json

    from auvtune.settings import run_settings
    from auvtune.settings.records import read_run_record

    data = {"settings": run_settings(loop="velocity").dump()}
    del data["settings"]["surge_drag"]
    del data["settings"]["constraints"]["verdict_margins"]
    path = tmp_path / "run.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    _, settings = read_run_record(path)
    assert not settings.idealised and settings.surge_drag == "linear"
    assert not settings.quadratic_drag and not settings.constraints.verdict_margins
    data["settings"]["surge_drag"] = "quadratic"
    data["settings"]["constraints"]["verdict_margins"] = True
    path.write_text(json.dumps(data), encoding="utf-8")
    _, settings = read_run_record(path)
    assert settings.quadratic_drag and settings.constraints.verdict_margins


# --------------------------------------------------------------------------- --set KEY=VALUE


def _text(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):  # bounds pairs
        return ",".join(f"{low!r}:{high!r}" for low, high in value)
    return "none" if value is None else repr(value) if isinstance(value, float) else str(value)


@pytest.mark.parametrize("name", sorted(command_line_fields()))
def test_every_setting_is_given_by_its_key(name):
    """``--set KEY=VALUE`` reaches every field: the schema's default written as text comes
    back as the default (the right type: strict fields refuse a wrong one)."""
    from auvtune.settings.options import assignments

    path, _ = command_line_fields()[name]
    default = field_info(path).get_default(call_default_factory=True)
    if default == () or (default is None and name == "inner"):
        return  # a list key (gains), and inner's "none" is a choice: below
    settings = resolve_run("roll", sets=[f"{'.'.join(path)}={_text(default)}"])
    value = settings.model_dump(by_alias=True)
    for part in path:
        value = value[part]
    assert value == default
    assert assignments([f"{'.'.join(path)}={_text(default)}"])  # one key set


@pytest.mark.parametrize("flags, sets", [
    ({"horizon": 120.0, "tp": 9.5, "wave": True}, ["scenario.horizon=120", "scenario.tp=9.5",
                                                   "scenario.wave=true"]),
    ({"latency": 0, "no_saturation": True}, ["controller.latency_samples=0",
                                             "controller.saturate=false"]),
    ({"max_ms": None, "min_gm": 6.0}, ["constraints.max_ms=none", "constraints.min_gm=6"]),
    ({"bounds": "0:100,0:20,0:50", "spread": "20%", "robust_samples": 3},
     ["ga.bounds=0:100,0:20,0:50", "robust.spread=20%", "robust.samples=3"]),
    ({"gains": ["1,2,3", "4,5,6"], "inner": "none", "wave_form": "paper"},
     ["gains=1,2,3", "gains=4,5,6", "inner=none", "scenario.wave_form=paper"]),
])
def test_set_gives_what_the_flags_give(flags, sets):
    assert resolve_run("roll", sets=sets) == resolve_run("roll", given=flags)


def test_set_wins_over_flags_and_config(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("[scenario]\nhorizon = 200.0\n", encoding="utf-8")
    settings = resolve_run("roll", config=config, given={"horizon": 150.0},
                           sets=["scenario.horizon=120"])
    assert settings.scenario.horizon == 120.0


@pytest.mark.parametrize("args, message", [
    (["--set", "scenario.horizn=5"],
     "--set scenario.horizn: unknown key; did you mean 'scenario.horizon'?"),
    (["--set", "horizon=5"], "--set horizon: unknown key; did you mean 'scenario.horizon'?"),
    (["--set", "scenario.horizon=-1"], "--set scenario.horizon=-1: must be > 0 s, got -1"),
    (["--set", "scenario.tp=abc"], "--set scenario.tp=abc: expected a number, got 'abc'"),
    (["--set", "controller.saturate=maybe"],
     "--set controller.saturate=maybe: expected true or false, got 'maybe'"),
    (["--set", "controller.derivative=measurment"],
     "--set controller.derivative=measurment: 'measurment': expected one of error, "
     "measurement; did you mean 'measurement'?"),
    (["--set", "horizon"], "--set 'horizon': expected KEY=VALUE such as "
                           "scenario.horizon=100 (the keys of a run config file)"),
])
def test_a_bad_set_is_a_usage_error(run_cli, tmp_path, args, message):
    code, out, err = run_cli("roll", *args, "--out", str(tmp_path / "run"))
    assert (code, err) == (2, f"error: {message}\n")
    assert not (tmp_path / "run").exists()
