"""auvtune export: the exported C controller reproduces the run's commands, the exported
python-control controller and loop plants reproduce the run's margins, the JSON and YAML
files read back to the same coefficients, and bad inputs get one-line errors.

The reference for the C code is the run's own response.csv, written by the numba kernel
(auvtune/sim/kernel.py), an implementation independent of the generated C; for what no run
records yet (latency, asymmetric limits, back-calculation) it is a plain loop over the
difference equations of docs/deploy.md written out in this file.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import pytest
import scipy.optimize

import auvtune
from auvtune.cli.main import main
from auvtune.errors import ConfigError
from auvtune.loop.ccode import c_files
from auvtune.loop.controller import ControllerCoefficients, controller_state_space
from auvtune.model.vehicle import default_vehicle_path
from auvtune.runs.export import read_controller_file, run_coefficients
from auvtune.runs.finished import read_finished_run
from auvtune.units import strip

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on this machine: "
                                                 "the exported C code cannot be compiled")
C_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
# no sensor noise (response.csv's output is then the measurement the controller saw)
SHORT = ["--horizon", "40", "--dt", "0.05", "--sensor-noise", "0", "--no-plots"]
# one run per case of the acceptance: (loop, options)
CASES = {
    "velocity_current": ["velocity", "--current", "1", "--current-time", "20",
                         "--gains", "60,5,2", "--gains", "20,1,0.5"],
    "velocity_measurement": ["velocity", "--current", "1", "--current-time", "20",
                             "--derivative", "measurement", "--setpoint-weight", "0.5",
                             "--gains", "60,5,2"],
    "velocity_linear": ["velocity", "--current", "1", "--current-time", "20",
                        "--no-saturation", "--gains", "60,5,2"],
    "roll_waves": ["roll", "--wave", "--gains", "78.35,0.249,131.53"],
    "pitch_waves_measurement": ["pitch", "--wave", "--derivative", "measurement",
                                "--gains", "11.789,4.04,23.83"],
}


def _cli(*args: str) -> int:
    try:
        main(list(args))
    except SystemExit as exc:
        return exc.code
    return 0  # pragma: no cover - main always exits


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    folders = {}
    for name, (loop, *options) in CASES.items():
        folders[name] = root / name
        assert _cli("simulate", loop, *options, *SHORT, "--out", str(folders[name])) == 0
    return folders


@pytest.fixture(scope="module")
def joint_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("export_joint")
    folder = root / "joint"
    # ideal sensors (response.csv's outputs are then the measurements the controllers saw)
    text = default_vehicle_path().read_text()
    quiet = re.sub(r"^((?:speed|roll)_noise = \{ value = )[0-9.e-]+", r"\g<1>0.0", text,
                   flags=re.MULTILINE)
    assert all(f"{name}_noise = {{ value = 0.0," in quiet for name in ("speed", "roll"))
    (root / "quiet.toml").write_text(quiet)
    assert _cli("joint", "velocity,roll", "--population", "4", "--generations", "1",
                "--horizon", "20", "--current", "1", "--current-time", "10", "--no-plots",
                "--vehicle", str(root / "quiet.toml"), "--out", str(folder)) == 0
    return folder


def _harness(folder: Path, loop: str) -> Path:
    """Compile the exported files of ``folder`` with a harness that reads lines ``r y`` and
    prints each step's command with 17 significant digits; its first argument, if any, is
    the integral term's initial value (a controller already holding a trim)."""
    (folder / "harness.c").write_text(f"""#include <stdio.h>
#include <stdlib.h>
#include "auvtune_{loop}_pid.h"
int main(int argc, char **argv)
{{
    auvtune_{loop}_pid_state state;
    double r, y;
    auvtune_{loop}_pid_init(&state);
    if (argc > 1) {{
        state.z = strtod(argv[1], NULL);
    }}
    while (scanf("%lf %lf", &r, &y) == 2) {{
        printf("%.17g\\n", auvtune_{loop}_pid_step(&state, r, y));
    }}
    return 0;
}}
""")
    exe = folder / f"harness_{loop}"
    sources = [str(p) for p in folder.glob("auvtune_*_pid.c")]
    subprocess.run([CC, *C_FLAGS, "-I", str(folder), *sources, str(folder / "harness.c"),
                    "-o", str(exe)], check=True, capture_output=True, text=True)
    return exe


def _step(exe: Path, reference: np.ndarray, measurement: np.ndarray,
          integral: float | None = None) -> np.ndarray:
    text = "\n".join(f"{r!r} {y!r}" for r, y in zip(reference.tolist(), measurement.tolist(),
                                                     strict=True))
    start = [] if integral is None else [repr(float(integral))]
    out = subprocess.run([str(exe), *start], input=text, capture_output=True, text=True,
                         check=True)
    return np.array(out.stdout.split(), dtype=float)


def _export(run: Path, out: Path, *args: str) -> Path:
    assert _cli("export", str(run), "--out", str(out), *args) == 0
    return out


def _response(run) -> pd.DataFrame:
    """response.csv with the signals' plain names (the file names them with their units:
    output_m_s, control_N, ...)."""
    frame = pd.read_csv(run / "response.csv").rename(columns=strip)
    signals = ("reference", "output", "control", "disturbance")
    return frame.rename(columns={name: name.split("_")[0] for name in frame.columns
                                 if name.split("_")[0] in signals})


def _traces(response: pd.DataFrame, reference: str, output: str, control: str):
    """Each (source, scenario) trace of the closed loop up to any divergence (NaN)."""
    for (source, scenario), trace in response.groupby(["source", "scenario"], sort=False):
        if source == "open_loop":
            continue
        finite = trace[output].notna().to_numpy()
        stop = int(np.argmin(finite)) if not finite.all() else finite.size
        yield (source, scenario, trace[reference].to_numpy()[:stop],
               trace[output].to_numpy()[:stop], trace[control].to_numpy()[:stop])


def _relative_error(u: np.ndarray, expected: np.ndarray) -> float:
    return float(np.max(np.abs(u - expected)) / np.max(np.abs(expected)))


@needs_cc
@pytest.mark.parametrize("case", sorted(CASES))
def test_exported_c_reproduces_the_runs_commands(runs, case, tmp_path):
    run = runs[case]
    loop = CASES[case][0]
    response = _response(run)
    gains = pd.read_csv(run / "gains.csv").rename(columns=strip)
    checked = 0
    for source in gains["source"]:
        out = _export(run, tmp_path / source, "--source", source)
        exe = _harness(out, loop)
        for traced, _, r, y, u in _traces(response, "reference", "output", "control"):
            if traced != source:
                continue
            assert _relative_error(_step(exe, r, y), u) <= 1e-12, (case, source)
            checked += 1
    assert checked >= 3  # the given gains, the baseline and the paper's, on every scenario


def test_the_cases_cover_saturation_and_no_saturation(runs):
    """The velocity run's 60,5,2 gains saturate the fin's force (127 N, the vehicle file's
    caudal_fin.max_force) after the reference step; the --no-saturation run exceeds it."""
    saturated = _response(runs["velocity_current"])
    user = saturated[saturated["source"] == "user1"]["control"].abs()
    assert (user == 127.0).sum() >= 3  # some samples at the limit: the clamp is exercised
    linear = _response(runs["velocity_linear"])
    assert linear[linear["source"] == "user"]["control"].abs().max() > 127.0


@needs_cc
def test_exported_c_reproduces_a_joint_runs_commands(joint_run, tmp_path):
    """Both loops' commands on every scenario. The wave scenarios hold the speed and the
    thrust as deviations from cruise: there the exported velocity controller, its integral
    holding the cruise thrust and fed the absolute speeds, gives the trim plus the run's
    command, clipped at the fin's own range [0, 127] N."""
    from auvtune.loop.mimo import cruise_command
    from auvtune.model.run_vehicle import load_vehicle_for
    from auvtune.runs.finished import read_finished_run
    from auvtune.tuning.joint_search import joint_model

    out = _export(joint_run, tmp_path / "c")
    assert sorted(p.name for p in out.iterdir() if p.suffix in (".c", ".h")) == [
        "auvtune_roll_pid.c", "auvtune_roll_pid.h", "auvtune_velocity_pid.c",
        "auvtune_velocity_pid.h"]
    settings = read_finished_run(joint_run).settings["velocity"]
    vehicle = load_vehicle_for(settings)
    speed = vehicle.environment.cruise_speed
    trim = cruise_command(joint_model(vehicle, settings)[1], speed)
    response = pd.read_csv(joint_run / "response.csv")
    below_trim = 0
    for loop, output, command in (("velocity", "u", "F_a_cmd"), ("roll", "phi", "tau_a_cmd")):
        exe = _harness(out, loop)
        traces = [t for t in _traces(response, f"reference_{output}", output, command)
                  if t[0] == "joint"]
        assert traces
        for _, scenario, r, y, u in traces:
            if loop == "velocity" and scenario.startswith("roll:"):
                below_trim += int(np.count_nonzero(u < 0))
                got = _step(exe, r + speed, y + speed, integral=trim)
                assert _relative_error(got, u + trim) <= 1e-12, scenario
            else:
                assert _relative_error(_step(exe, r, y), u) <= 1e-12, (loop, scenario)
    assert below_trim > 0  # the waves do ask for less than the cruise thrust


def _spec_controller(c: ControllerCoefficients, reference, measurement) -> np.ndarray:
    """docs/deploy.md's difference equations, one sample at a time: the command computed at
    each sample (the run's latency is the vehicle's own, which the code does not add)."""
    z = f = 0.0
    computed = []
    for r, y in zip(reference, measurement, strict=True):
        e = r - y
        e_d = -y if c.derivative == "measurement" else e
        v = c.kp * (c.setpoint_weight * r - y) + z + c.kd * c.filter_bandwidth * (e_d - f)
        u = min(max(v, c.u_min), c.u_max) if c.saturate else v
        if c.antiwindup == "backcalc":
            z += c.dt * (c.ki * e + (u - v) / c.tracking_time)
        elif not ((v > c.u_max and e > 0) or (v < c.u_min and e < 0)):
            z += c.ki * c.dt * e
        decay = math.exp(-c.filter_bandwidth * c.dt)
        f = decay * f + (1 - decay) * e_d
        computed.append(u)
    return np.array(computed)


def _coefficients(**changes) -> ControllerCoefficients:
    values = dict(loop="pitch", command="tau_M", output="theta", command_unit="N*m",
                  output_unit="rad", dt=0.05, kp=11.0, ki=4.0, kd=2.0, filter_bandwidth=20.0,
                  setpoint_weight=0.7, derivative="error", saturate=True, u_min=-0.5,
                  u_max=1.5, antiwindup="clamp", latency_samples=0)
    return ControllerCoefficients(**{**values, **changes})


@needs_cc
@pytest.mark.parametrize("changes", [
    {"latency_samples": 3},
    {"antiwindup": "backcalc", "tracking_time": 0.4, "derivative": "measurement"},
    {"antiwindup": "backcalc", "tracking_time": 0.4, "latency_samples": 1},
])
def test_c_code_follows_the_spec_for_latency_asymmetric_limits_and_backcalc(changes, tmp_path):
    c = _coefficients(**changes)
    for name, text in c_files(c, "test").items():
        (tmp_path / name).write_text(text)
    exe = _harness(tmp_path, "pitch")
    rng = np.random.default_rng(5)
    reference = np.repeat(rng.uniform(-0.3, 0.3, 20), 25)
    measurement = reference + 0.05 * rng.standard_normal(reference.size)
    expected = _spec_controller(c, reference, measurement)
    assert np.any(expected == c.u_max) and np.any(expected == c.u_min)  # both limits met
    assert _relative_error(_step(exe, reference, measurement), expected) <= 1e-12


@needs_cc
def test_state_space_with_latency_is_the_c_code_delayed_without_saturation(tmp_path):
    """python-control's view holds the run's latency (to close the loop as simulated); the
    C step returns the command at once, the vehicle's own pipeline being that delay."""
    c = _coefficients(latency_samples=2, saturate=False)
    for name, text in c_files(c, "test").items():
        (tmp_path / name).write_text(text)
    rng = np.random.default_rng(1)
    r, y = rng.standard_normal(200), rng.standard_normal(200)
    from_c = _step(_harness(tmp_path, "pitch"), r, y)
    system = controller_state_space(c)
    assert system.dt == c.dt and system.nstates == 4
    from_python_control = np.ravel(ct.forced_response(system, U=np.vstack([r, y])).outputs)
    assert np.allclose(from_c[:-2], from_python_control[2:], rtol=0,
                       atol=1e-12 * np.abs(from_c).max())
    assert np.all(from_python_control[:2] == 0.0)  # zeros before the first command arrives


@needs_cc
def test_exported_inner_loop_is_the_models_feedback(runs, tmp_path, vehicle):
    """N v - K x with K and N from the model's inner loop, the LQR a tuning run uses by
    default (auvtune/model/caudal.py)."""
    from auvtune.model.caudal import inner_feedback

    out = _export(runs["velocity_current"], tmp_path / "c", "--source", "user1")
    (out / "inner.c").write_text("""#include <stdio.h>
#include "auvtune_velocity_pid.h"
int main(void)
{
    double x[7], v[2], a[2];
    int i;
    while (1) {
        for (i = 0; i < 7; ++i) { if (scanf("%lf", &x[i]) != 1) return 0; }
        if (scanf("%lf %lf", &v[0], &v[1]) != 2) return 0;
        auvtune_velocity_inner(x, v[0], v[1], a);
        printf("%.17g %.17g\\n", a[0], a[1]);
    }
}
""")
    exe = out / "inner"
    subprocess.run([CC, *C_FLAGS, "-I", str(out), str(out / "auvtune_velocity_pid.c"),
                    str(out / "inner.c"), "-o", str(exe)], check=True)
    rng = np.random.default_rng(2)
    rows = rng.standard_normal((10, 9))
    text = "\n".join(" ".join(repr(v) for v in row) for row in rows.tolist())
    got = np.array(subprocess.run([str(exe)], input=text, capture_output=True, text=True,
                                  check=True).stdout.split(), dtype=float).reshape(10, 2)
    placement = inner_feedback(vehicle, "lqr")
    expected = rows[:, 7:] @ placement.reference_gain.T - rows[:, :7] @ placement.gain.T
    assert np.allclose(got, expected, rtol=1e-13, atol=1e-13 * np.abs(expected).max())


def _discrete_plant(folder: Path, loop: str) -> ct.StateSpace:
    m = {k: pd.read_csv(folder / f"{loop}_plant_discrete_{k}.csv", index_col=0).to_numpy()
         for k in "ABCD"}
    dt = json.loads((folder / "loop_plants.json").read_text())["dt_s"]
    return ct.ss(m["A"], m["B"][:, :1], m["C"], m["D"][:, :1], dt)


def _peak_sensitivity(loop_gain: ct.StateSpace) -> float:
    """max |1 / (1 + L)| up to the Nyquist frequency: a dense grid, then a bounded search
    around its largest point."""
    dt = loop_gain.dt
    omega = np.geomspace(1e-4, math.pi / dt, 100_000)
    s = np.abs(1 / (1 + loop_gain(np.exp(1j * omega * dt))))
    i = int(np.argmax(s))
    low, high = omega[max(i - 1, 0)], omega[min(i + 1, omega.size - 1)]
    best = scipy.optimize.minimize_scalar(
        lambda w: -abs(1 / (1 + loop_gain(np.exp(1j * w * dt)))), bounds=(low, high),
        method="bounded", options={"xatol": 1e-12})
    return max(float(s[i]), -float(best.fun))


@pytest.mark.parametrize("case", ["velocity_current", "roll_waves", "pitch_waves_measurement"])
def test_state_space_closed_with_the_exported_plant_gives_the_runs_margins(runs, case,
                                                                           tmp_path):
    run = runs[case]
    loop = CASES[case][0]
    # the runs' inner loop (a tuning run's default, the LQR); their latency is the exported
    # controller's delay line, the plant is the zero-order-hold plant alone
    assert _cli("model", "--out", str(tmp_path / "model"), "--dt", "0.05", "--inner",
                "lqr") == 0
    plant = _discrete_plant(tmp_path / "model", loop)
    gains = pd.read_csv(run / "gains.csv").rename(columns=strip)
    for row in gains.to_dict("records"):
        pid = auvtune.controller(run, row["source"])
        assert pid.state_space.dt == 0.05 and pid.saturate
        loop_gain = -pid.state_space[0, 1] * plant  # negative feedback of the measurement
        assert _peak_sensitivity(loop_gain) == pytest.approx(row["ms"], rel=1e-6)
        gm, pm, *_ = ct.stability_margins(loop_gain, method="frd")
        assert 20 * math.log10(gm) == pytest.approx(row["gain_margin_db"], rel=1e-5)
        assert pm == pytest.approx(row["phase_margin_deg"], rel=1e-5)


@pytest.mark.parametrize("fmt", ["json", "yaml"])
@pytest.mark.parametrize("case", ["velocity_current", "pitch_waves_measurement"])
def test_json_and_yaml_read_back_to_the_same_coefficients(runs, case, fmt, tmp_path):
    out = _export(runs[case], tmp_path / fmt, "--format", fmt, "--source", "baseline")
    coefficients, origin = read_controller_file(out / f"controller.{fmt}")
    expected = run_coefficients(read_finished_run(runs[case]), "baseline")
    assert coefficients == expected
    assert (coefficients[CASES[case][0]].inner is None) == (case.startswith("pitch"))
    assert origin["seed"] == 0 and origin["source"] == "baseline"
    assert len(origin["vehicle_sha256"]) == 64 and len(origin["settings_sha256"]) == 64


def test_a_joint_runs_files_hold_both_loops(joint_run, tmp_path):
    out = _export(joint_run, tmp_path / "json", "--format", "json")
    coefficients, origin = read_controller_file(out / "controller.json")
    assert sorted(coefficients) == ["roll", "velocity"] and origin["source"] == "joint"
    table = pd.read_csv(joint_run / "gains.csv").set_index(["loop", "source"])
    for loop, c in coefficients.items():
        assert (c.kp, c.ki, c.kd) == tuple(table.loc[(loop, "joint"), ["kp", "ki", "kd"]])
    with pytest.raises(ConfigError, match="joint run: choose its loop"):
        auvtune.controller(joint_run)
    assert auvtune.controller(joint_run, loop="roll").coefficients == coefficients["roll"]


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["loops"]["velocity"]["parameters"]["kp"].update(unit="N"), "unit 'N'"),
    (lambda d: d["loops"]["velocity"]["parameters"].pop("dt"), "missing key 'dt'"),
    (lambda d: d["loops"]["velocity"]["parameters"]["latency_samples"].update(value="1"),
     "expected int"),
    (lambda d: d["loops"]["velocity"]["parameters"]["u_min"].update(value=500.0),
     "must be below u_max"),
    (lambda d: d["loops"]["velocity"]["inner"]["K"].update(value=[[1.0]]), "2 x 7 matrix"),
    (lambda d: d.update(format="other"), "key 'format'"),
])
def test_a_hostile_controller_file_is_refused_in_one_line(runs, tmp_path, edit, message):
    out = _export(runs["velocity_current"], tmp_path / "json", "--format", "json",
                  "--source", "user1")
    data = json.loads((out / "controller.json").read_text())
    edit(data)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=message) as caught:
        read_controller_file(bad)
    assert "\n" not in str(caught.value)


def test_bad_inputs_get_one_line_errors(runs, joint_run, run_cli, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    target = tmp_path / "out"
    for args, message in [  # 2: a command-line usage error, 1: a run folder's
        (["export", str(empty), "--out", str(target)], "holds no finished run"),
        (["export", str(runs["roll_waves"]), "--source", "nope", "--out", str(target)],
         "no such gain set; expected one of baseline, paper, user"),
        (["export", str(runs["roll_waves"]), "--format", "pdf", "--out", str(target)],
         "--format 'pdf'"),
        (["simulate", "velocity", "--from", str(empty), "--out", str(target)],
         "holds no finished run"),
        (["simulate", "velocity", "--from", str(joint_run), "--out", str(target)],
         "a joint run"),
        (["simulate", "pitch", "--from", str(runs["roll_waves"]), "--out", str(target)],
         "a roll run, not a pitch run"),
        (["simulate", "roll", "--from", str(runs["roll_waves"]), "--gains", "1,1,1",
          "--out", str(target)], "not both"),
        (["roll", "--from", str(runs["roll_waves"]), "--out", str(target)],
         "auvtune simulate roll --from"),
    ]:
        code, out, err = run_cli(*args)
        usage = message in ("--format 'pdf'", "not both", "auvtune simulate roll --from")
        assert code == (2 if usage else 1), (args, err)
        assert err.startswith("error: ") and err.count("\n") == 1, (args, err)
        assert message in err, (args, err)
        assert not target.exists()


def test_export_writes_only_into_out_and_force_follows_the_rules(runs, run_cli, tmp_path):
    run = runs["pitch_waves_measurement"]
    before = sorted(p.name for p in run.iterdir())
    out = tmp_path / "deploy"
    assert run_cli("export", str(run), "--out", str(out), "--source", "user")[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deploy"]  # no lock, no staging
    assert sorted(p.name for p in out.iterdir()) == [".auvtune", "auvtune_pitch_pid.c",
                                                     "auvtune_pitch_pid.h"]
    assert sorted(p.name for p in run.iterdir()) == before
    code, _, err = run_cli("export", str(run), "--out", str(out), "--format", "json",
                           "--source", "paper")
    assert code == 1 and "already exists" in err
    assert run_cli("export", str(run), "--out", str(out), "--format", "json", "--source",
                   "paper", "--force")[0] == 0
    assert sorted(p.name for p in out.iterdir()) == [".auvtune", "controller.json"]
    code, _, err = run_cli("export", str(run), "--out", str(run), "--force", "--source", "user")
    assert code == 1 and "which is the run folder" in err
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    code, _, err = run_cli("export", str(run), "--out", str(foreign), "--force", "--source",
                           "user")
    assert code == 1 and "not written by auvtune" in err
    assert (foreign / "notes.txt").read_text() == "keep"
    # the default folder is RUNDIR/export
    assert run_cli("export", str(run), "--format", "yaml", "--source", "user")[0] == 0
    assert (run / "export" / "controller.yaml").is_file()
    shutil.rmtree(run / "export")


def test_simulate_from_a_run_evaluates_its_gains_on_new_scenarios(runs, run_cli, tmp_path):
    run = runs["velocity_current"]
    folder = tmp_path / "again"
    code, out, err = run_cli("simulate", "velocity", "--from", str(run), "--current", "2",
                             "--out", str(folder), "--no-plots")
    assert code == 0, err
    assert "note: user1 is user1 of" in out and "note: user2 is user2 of" in out
    old = pd.read_csv(run / "gains.csv").rename(columns=strip).set_index("source")
    new = pd.read_csv(folder / "gains.csv").rename(columns=strip).set_index("source")
    assert list(new.index) == ["baseline", "paper", "user1", "user2"]
    for mine, theirs in (("user1", "user1"), ("user2", "user2")):
        assert tuple(new.loc[mine, ["kp", "ki", "kd"]]) == tuple(old.loc[theirs,
                                                                         ["kp", "ki", "kd"]])
    record = json.loads((folder / "run.json").read_text())
    assert record["settings"]["scenario"]["current"] == "2"
    assert record["settings"]["scenario"]["horizon"] == 40.0  # the run's, not the default
    only = tmp_path / "only"
    assert run_cli("simulate", "velocity", "--from", str(run), "--source", "user2",
                   "--out", str(only), "--no-plots")[0] == 0
    assert list(pd.read_csv(only / "gains.csv")["source"]) == ["baseline", "paper", "user"]
