"""Joint velocity-roll tuning: the two-loop plant, its kernel, MIMO stability, the GA's
guarantee against sequential tuning, reproducibility, the run folder and bad input.

Independent references: the single-loop kernel (:mod:`auvtune.sim.simulate`) for the joint
kernel with one loop open; python-control's ``c2d``, ``interconnect`` and
``forced_response`` for the joint sampled closed loop built from the PIDs as transfer
functions; a textbook relative gain array.
"""

from __future__ import annotations

import json

import control as ct
import numpy as np
import pytest

from auvtune.loop.discrete import discretise
from auvtune.loop.mimo import (
    build_joint_plant,
    joint_closed_loop_matrices,
    joint_on_grid,
    loop_at_a_time,
    relative_gain_array,
)
from auvtune.runs.joint_run import execute_joint, joint_settings
from auvtune.sim.mimo_simulate import simulate_joint
from auvtune.sim.simulate import simulate_batch
from auvtune.tuning.tune import tune

DT, N = 0.05, 20.0
# a short run: two current levels, one wave record, 30 s, small GAs; the paper's idealised
# loop, which the python-control references below build (the loop as flown: test_joint_flown)
OPTIONS = {"current": "0.5-2", "current_levels": 2, "current_time": 15.0, "horizon": 30.0,
           "dt": DT, "population": 8, "generations": 2, "seed": 3, "idealised": True}
FILES = ("gains.csv", "coupling.csv", "rga.csv", "response.csv", "ga_log.csv")


@pytest.fixture(scope="module")
def joint_run(vehicle, tmp_path_factory):
    folder = tmp_path_factory.mktemp("joint") / "run"
    tuning, report = execute_joint(joint_settings("velocity,roll", OPTIONS), folder, plots=False)
    return folder, tuning, report


def _pid_transfer_function(kp: float, ki: float, kd: float, dt: float) -> ct.TransferFunction:
    """C(z) = Kp + Ki dt / (z - 1) + Kd N (z - 1) / (z - a), a = exp(-N dt): the forward-
    rectangle integral and the exactly sampled derivative filter (auvtune/loop/pid.py's
    docstring), written out as a transfer function; no integral term when Ki = 0."""
    z = ct.tf([1.0, 0.0], [1.0], dt)
    a = np.exp(-N * dt)
    pid = kp + kd * N * (z - 1) / (z - a)
    return pid + ki * dt / (z - 1) if ki != 0.0 else pid


def _closed_loop_with_python_control(vehicle, gains: np.ndarray, dt: float):
    """The joint sampled closed loop from python-control alone: ZOH of the continuous plant,
    each discrete PID as a transfer function, unity feedback of both loops by name."""
    plant = build_joint_plant(vehicle).plant
    sampled = ct.c2d(ct.ss(plant.A, plant.B, plant.C, plant.D), dt, "zoh")
    sampled = ct.ss(sampled.A, sampled.B, sampled.C, sampled.D, dt,
                    inputs=["F", "T", "uc", "K"], outputs=["u", "phi"], name="plant")
    controllers = []
    for i, (error, command) in enumerate((("e_u", "F"), ("e_phi", "T"))):
        pid = _pid_transfer_function(*gains[3 * i:3 * i + 3], dt)
        controllers.append(ct.tf(pid.num, pid.den, dt, inputs=[error], outputs=[command],
                                 name=command))
    junctions = [ct.summing_junction(["r_u", "-u"], "e_u"),
                 ct.summing_junction(["r_phi", "-phi"], "e_phi")]
    return ct.interconnect([sampled, *controllers, *junctions],
                           inplist=["r_u", "r_phi", "uc", "K"], outlist=["u", "phi", "F", "T"])


def test_joint_plant_channels_are_the_single_loops(vehicle):
    joint = build_joint_plant(vehicle)
    for i, loop in enumerate(joint.loops):
        for w in (0.05, 0.7, 5.0):
            assert joint.plant[i, i](1j * w) == pytest.approx(loop.plant[0, 0](1j * w), rel=1e-9)
            assert joint.plant[i, 2 + i](1j * w) == pytest.approx(loop.plant[0, 1](1j * w),
                                                                   rel=1e-9)


def test_kernel_with_one_loop_open_is_the_single_loop_kernel(joint_run):
    _, tuning, _ = joint_run
    problem = tuning.problem
    for i, single in enumerate(problem.singles):
        gains = np.zeros((2, 6))
        gains[:, 3 * i:3 * i + 3] = [[30.0, 5.0, 8.0], [200.0, 20.0, 60.0]]
        result = simulate_joint(problem.model, gains, problem.scenarios, filter_bandwidth=N)
        reference = simulate_batch(discretise(single.loop, DT), gains[:, 3 * i:3 * i + 3],
                                   single.scenarios, filter_bandwidth=N)
        own = problem.scenarios.owner == i
        for name in ("itae", "iae", "control_tv"):
            np.testing.assert_allclose(result.costs[name][:, own, i], reference.costs[name],
                                       rtol=1e-8)


def test_linear_kernel_matches_python_control_closed_loop(vehicle, joint_run):
    _, tuning, _ = joint_run
    problem = tuning.problem
    gains = tuning.gains["sequential"]
    result = simulate_joint(problem.model, gains, problem.scenarios, filter_bandwidth=N,
                            saturate=False, record=True)
    closed = _closed_loop_with_python_control(vehicle, gains, DT)
    scenarios = problem.scenarios
    for s in (0, len(scenarios.names) - 1):  # a current step and a wave record
        inputs = np.vstack([scenarios.reference[s], scenarios.disturbance[s]])
        response = ct.forced_response(closed, T=scenarios.time, U=inputs)
        scale = np.abs(response.outputs).max(axis=1, keepdims=True)
        np.testing.assert_allclose(result.outputs[0, s] / scale[:2], response.outputs[:2] /
                                   scale[:2], atol=1e-8)
        np.testing.assert_allclose(result.controls[0, s] / scale[2:], response.outputs[2:] /
                                   scale[2:], atol=1e-8)


@pytest.mark.parametrize("without_integral", [False, True])
def test_joint_tuning_is_mimo_stable_and_matches_python_control(vehicle, joint_run,
                                                                 without_integral):
    _, tuning, report = joint_run
    gains = tuning.gains["joint"].copy()
    if without_integral:  # the PD pair: an integrator that reaches no command
        gains[[1, 4]] = 0.0
    closed = _closed_loop_with_python_control(vehicle, gains, DT)
    expected = np.linalg.eigvals(closed.A)
    ours = np.linalg.eigvals(joint_closed_loop_matrices(tuning.problem.model, gains, N)[0])
    assert np.abs(expected).max() < 1.0
    # ours keeps an integrator with Ki = 0 as an eigenvalue 0; python-control has none
    integrators = int(np.count_nonzero(gains[[1, 4]] == 0.0))
    assert ours.size == expected.size + integrators
    match = np.abs(expected[:, None] - ours[None, :])
    assert match.min(axis=1).max() < 1e-6  # each of python-control's is one of ours
    extra = ours[match.min(axis=0) > 1e-6]
    assert extra.size == integrators and np.all(np.abs(extra) < 1e-12)
    assert np.abs(ours).max() == pytest.approx(np.abs(expected).max(), abs=1e-9)
    rows = report.gains[report.gains["source"] == "joint"]
    assert rows["mimo_stable"].all() and rows["feasible"].all()


def test_sensitivity_with_the_other_loop_closed_matches_python_control(vehicle, joint_run):
    _, tuning, _ = joint_run
    gains = tuning.gains["joint"]
    omega = np.array([0.05, 0.5, 2.0, 10.0, 40.0])
    ours = 1.0 / (1.0 + loop_at_a_time(joint_on_grid(tuning.problem.model, omega), gains[None],
                                       N)["loop_gain"][0])
    closed = _closed_loop_with_python_control(vehicle, gains, DT)
    z = np.exp(1j * omega * DT)
    for i in range(2):
        # r_i -> y_i with both loops closed is L_i / (1 + L_i) (loop j closed makes the
        # plant loop i sees), so S_i = 1 - T_ii
        t_ii = np.array([closed(zk)[i, i] for zk in z])
        np.testing.assert_allclose(ours[i], 1.0 - t_ii, rtol=1e-7)


def test_relative_gain_array_textbook():
    # G = [[1, 2], [3, 4]]: lambda_11 = 1 / (1 - g12 g21 / (g11 g22)) = 1 / (1 - 6/4) = -2
    rga = relative_gain_array(np.array([[1.0, 2.0], [3.0, 4.0]]))
    np.testing.assert_allclose(rga, [[-2.0, 3.0], [3.0, -2.0]])


def test_joint_no_worse_than_sequential_and_sequential_is_each_loop_alone(vehicle, joint_run):
    _, tuning, report = joint_run
    coupling = report.coupling.set_index("source")
    assert coupling.loc["joint", "joint_cost"] <= coupling.loc["sequential", "joint_cost"]
    settings = joint_settings("velocity,roll", OPTIONS)
    for i, loop_settings in enumerate((settings.velocity, settings.roll)):
        alone = tune(vehicle, loop_settings).gain_sets["ga"].as_array()  # idealised
        np.testing.assert_array_equal(tuning.gains["sequential"][3 * i:3 * i + 3], alone)
    # the same GA for each stage: its generations, then the local refinement's row
    sizes = {name: len(log) for name, log in tuning.logs.items()}
    assert sizes == {"velocity": OPTIONS["generations"] + 2, "roll": OPTIONS["generations"] + 2,
                     "joint": OPTIONS["generations"] + 2}


# a second joint run; test_cli_writes_the_same_run also runs the same seed again and
# compares every file's bytes with the fixture's
@pytest.mark.slow
def test_same_seed_same_bytes(joint_run, tmp_path):
    folder, _, _ = joint_run
    execute_joint(joint_settings("velocity,roll", OPTIONS), tmp_path / "again", plots=False)
    for name in FILES:
        assert (tmp_path / "again" / name).read_bytes() == (folder / name).read_bytes(), name


def test_run_folder_contents(joint_run):
    folder, tuning, report = joint_run
    assert (folder / ".auvtune").is_file()
    gains = report.gains
    assert set(zip(gains["loop"], gains["source"], strict=True)) >= {
        ("velocity", "joint"), ("roll", "joint"), ("velocity", "sequential"),
        ("roll", "sequential")}
    header = (folder / "response.csv").read_text().splitlines()[0].split(",")
    assert {"u", "phi", "F_a_cmd", "tau_a_cmd"} <= set(header)
    run = json.loads((folder / "run.json").read_text())
    assert run["seed"] == OPTIONS["seed"] and run["kind"] == "joint"
    assert run["settings"]["velocity"]["scenario"]["horizon"] == OPTIONS["horizon"]
    assert "numpy" in run["versions"]
    assert report.rga.iloc[0]["frequency"] == "dc"
    # the joint plant has no DC interaction (the fin's reference gain decouples it)
    assert report.rga.iloc[0]["lambda_11_abs"] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("loops, message", [
    ("velocity,pitch", "pitch is driven by the pectoral fins"),
    ("foo", "unknown loop 'foo'"),
    ("velocity,rol", "did you mean 'roll'?"),
])
def test_bad_loops_one_line_error(run_cli, tmp_path, loops, message):
    code, out, err = run_cli("joint", loops, "--out", str(tmp_path / "x"))
    assert code == 2  # a command-line value: a usage error
    assert message in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_existing_folder_needs_force(run_cli, joint_run, tmp_path):
    folder, _, _ = joint_run
    code, _, err = run_cli("joint", "velocity,roll", "--out", str(folder), "--no-plots")
    assert code == 1 and "already exists" in err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    code, _, err = run_cli("joint", "velocity,roll", "--out", str(foreign), "--force")
    assert code == 1 and "not written by auvtune" in err
    assert (foreign / "keep.txt").read_text() == "mine"


def test_cli_writes_the_same_run(run_cli, joint_run, tmp_path):
    folder, _, _ = joint_run
    flags = [item for key, value in OPTIONS.items()
             for item in ((f"--{key.replace('_', '-')}",) if value is True
                          else (f"--{key.replace('_', '-')}", str(value)))]
    code, out, err = run_cli("joint", "velocity,roll", *flags, "--no-plots", "--out",
                             str(tmp_path / "cli"))
    assert code == 0, err
    assert "peak roll from the velocity steps" in out and "RGA lambda_11 at dc" in out
    for name in FILES:
        assert (tmp_path / "cli" / name).read_bytes() == (folder / name).read_bytes(), name


def test_robust_refuses_a_joint_run_by_name(run_cli, joint_run, tmp_path):
    """(``validate`` replays a joint run with both loops closed: tests/test_joint_nonlinear.py.)"""
    folder, _, _ = joint_run
    out = tmp_path / "out"
    code, _, err = run_cli("robust", str(folder), "--out", str(out))
    assert (code, err) == (1, f"error: run record {folder}/run.json: a joint run (auvtune "
                              "joint): robust accepts single-loop runs only "
                              "(auvtune velocity, roll, pitch)\n")
    assert not out.exists()
