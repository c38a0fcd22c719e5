"""The velocity and roll loops closed together on the nonlinear 6-DOF model (the joint
verdict's replay under ``--checks full``).

Independent references: a plain per-sample loop written out here, each scenario's start
(rest, or the cruise trim of :func:`auvtune.model.nonlinear.trim`), both PIDs from their
definitions (forward-rectangle integral, the derivative filter ``N s / (s + N)`` by Tustin's
rule or step-invariant, whichever the run uses, the command
range and anti-windup, one sample of latency), the plant integrated between samples by
scipy's DOP853 at a tolerance far below the kernel's RK4 error on the scalar right-hand side
(:func:`auvtune.model.nonlinear.derivatives`); and each single nonlinear loop
(:func:`auvtune.sim.nonlinear.simulate_nonlinear_batch`), which the joint loop must become
when the other loop's gains are zero.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from auvtune.model import inner_feedback
from auvtune.model.nonlinear import derivatives, nonlinear_model, trim
from auvtune.runs.joint_run import joint_settings
from auvtune.sim.nonlinear import (
    controller_options,
    nonlinear_scenarios,
    simulate_nonlinear_batch,
)
from auvtune.sim.nonlinear_joint import joint_nonlinear_scenarios, simulate_nonlinear_joint
from auvtune.tuning.joint_search import joint_problem

OPTIONS = {"current": "0.5-3", "current_levels": 2, "current_time": 10.0, "horizon": 20.0,
           "population": 4, "generations": 1, "seed": 5}
# both loops closed: a velocity PID that clips the thrust at 0 N on the 3 m/s current from
# astern, a roll PID that the waves and the velocity steps both excite
BOTH = np.array([400.0, 60.0, 40.0, 40.0, 300.0, 20.0])


def _nonlinear_setup(vehicle, problem):
    """The joint problem's nonlinear model, loops and nonlinear scenarios."""
    settings = problem.settings
    model = nonlinear_model(vehicle, inner_feedback(vehicle, settings.velocity.inner_loop))
    loops = tuple(single.loop for single in problem.singles)
    scenarios = joint_nonlinear_scenarios(model, problem.scenarios, loops,
                                          (settings.velocity, settings.roll),
                                          (-vehicle.hull.X_u, 1.0))
    return problem, model, loops, scenarios


@pytest.fixture(scope="module")
def setup(vehicle):
    return _nonlinear_setup(vehicle, joint_problem(vehicle, joint_settings("velocity,roll",
                                                                           OPTIONS)))


def _rates(_, state, model, inputs, current, external):
    return derivatives(model, state, inputs, current, external)


def _reference(model, scenarios, loops, settings, gains, s):
    """Both PIDs and the plant, one sample at a time, for gains ``(6,)`` on scenario ``s``:
    the histories of both outputs ``(2, T)`` and both ITAEs (rectangle rule at the samples,
    as the kernel sums them)."""
    joint = scenarios.joint
    dt = float(joint.time[1] - joint.time[0])
    n = settings.filter_bandwidth
    if settings.discretisation == "tustin":  # N s / (s + N), s = c (z - 1) / (z + 1)
        c = 2.0 / dt
        decay, g = (c - n) / (c + n), c * n / (c + n)
    else:  # step-invariant (zero-order hold on the filter's input)
        assert settings.discretisation == "step-invariant"
        decay, g = math.exp(-n * dt), n
    latency = int(settings.latency)
    ranges = []
    for loop in loops:
        limit = controller_options(settings, loop)["limit"]
        ranges.append((-limit, limit) if np.ndim(limit) == 0 else tuple(limit))
    commands, outputs = (0, 1), (0, 9)  # F_a_cmd, tau_a_cmd; u, phi
    if joint.owner[s] == 0:  # a current step: from rest, both PIDs at zero
        x, inputs = np.zeros(19), np.zeros(6)
    else:  # the waves: at the cruise trim, each PID holding its trim command and output
        x, inputs = trim(model)
    bias = [inputs[commands[j]] for j in range(2)]
    operating = [x[outputs[j]] for j in range(2)]
    pending = [[min(max(bias[j], ranges[j][0]), ranges[j][1]) for j in range(2)]
               for _ in range(latency + 1)]
    integral, filt, itae = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    history = np.zeros((2, joint.time.size))
    for k in range(joint.time.size):
        for j in range(2):
            kp, ki, kd = gains[3 * j:3 * j + 3]
            y = x[outputs[j]]
            r_abs = joint.reference[s, j, k] + operating[j]
            itae[j] += k * dt * abs(r_abs - y) * dt
            history[j, k] = y
            noise = joint.noise[s, j, k] if joint.noise is not None else 0.0
            e_m = (r_abs - operating[j]) - (y - operating[j] + noise)
            term = integral[j] if settings.antiwindup == "backcalc" else ki * integral[j]
            v = bias[j] + kp * e_m + term + kd * g * (e_m - filt[j])
            low, high = ranges[j]
            u = min(max(v, low), high)
            if settings.antiwindup == "backcalc":
                integral[j] += dt * (ki * e_m + (u - v) / settings.tracking_time)
            elif not ((v > high and e_m > 0) or (v < low and e_m < 0)):
                integral[j] += e_m * dt
            filt[j] = decay * filt[j] + (1 - decay) * e_m
            pending[k % (latency + 1)][j] = u
            inputs[commands[j]] = pending[(k + 1) % (latency + 1)][j]
        current = np.array([scenarios.current[s, k], 0.0, 0.0])
        external = np.zeros(6)
        external[scenarios.wave_index[s]] = scenarios.wave[s, k]
        x = solve_ivp(_rates, (0.0, dt), x, method="DOP853", rtol=1e-10, atol=1e-12,
                      args=(model, inputs.copy(), current, external)).y[:, -1]
    return history, itae


@pytest.mark.parametrize(("substeps", "output_tol", "itae_tol"),
                         [(None, 3e-3, 1e-3), (12, 1e-4, 1e-5)], ids=["default", "fine"])
def test_both_loops_closed_match_an_independent_integration(setup, substeps, output_tol,
                                                             itae_tol):
    """Each scenario (a current step that clips the thrust at 0 N, one that does not, the
    waves), the roll that the velocity steps cause included: both outputs within
    ``output_tol`` of their scale (the speed reference, the peak roll), both ITAEs within
    ``itae_tol`` relative. What remains is the kernel's RK4 error, and it shrinks with the
    step: at the default 3 steps per sample (h |lambda| <= 0.7 on the fin's fastest pole)
    measured 1.5e-3 of the peak roll in the waves and 1e-4 in the ITAEs; at 12 steps
    4.8e-5 and 2.3e-6."""
    problem, model, loops, scenarios = setup
    settings = problem.settings.velocity
    assert settings.latency >= 1 and problem.scenarios.noise is not None  # as flown
    rows = simulate_nonlinear_joint(model, BOTH, scenarios, loops, settings, record=True,
                                    substeps=substeps)
    outputs = rows.histories[0][0]  # (S, 2, T)
    for s in range(len(problem.scenarios.names)):
        history, itae = _reference(model, scenarios, loops, settings, BOTH, s)
        for j in range(2):
            scale = max(abs(problem.scenarios.reference[s, j, 0] + scenarios.operating[s, j]),
                        float(np.max(np.abs(history[j] - scenarios.operating[s, j]))))
            np.testing.assert_allclose(outputs[s, j], history[j], rtol=0,
                                       atol=output_tol * scale)
            assert rows.costs["itae"][0, s, j] == pytest.approx(itae[j], rel=itae_tol)
    assert not rows.diverged.any()
    velocity_rows = problem.scenarios.owner == 0
    assert np.max(np.abs(outputs[velocity_rows, 1])) > np.radians(5)  # the coupling acts


@pytest.mark.parametrize("loop", [0, 1], ids=["velocity", "roll"])
def test_with_the_other_loops_gains_zero_each_loop_is_its_single_nonlinear_loop(vehicle, setup,
                                                                               loop):
    """The other PID then commands its zero (the rest or trim value the single loop holds):
    on its own scenarios each loop's costs and histories equal the single nonlinear loop's
    to 1e-12 (the same operations; the roll trim's angle may differ from 0 by rounding)."""
    problem, model, loops, scenarios = setup
    settings = (problem.settings.velocity, problem.settings.roll)[loop]
    gains = np.zeros(6)
    gains[3 * loop:3 * loop + 3] = BOTH[3 * loop:3 * loop + 3]
    joint = simulate_nonlinear_joint(model, gains, scenarios, loops, problem.settings.velocity,
                                     record=True)
    own = problem.scenarios.owner == loop
    single_scenarios = nonlinear_scenarios(
        loops[loop], settings, model.cruise_speed, (-vehicle.hull.X_u, 1.0)[loop],
        noise_std=float(problem.scenarios.noise_std[loop]))
    single = simulate_nonlinear_batch(model, loops[loop].name, gains[3 * loop:3 * loop + 3],
                                      single_scenarios, record=True,
                                      **controller_options(settings, loops[loop]))
    for name, values in single.result.costs.items():
        np.testing.assert_allclose(joint.costs[name][0, own, loop], values[0], rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_allclose(joint.histories[0][0, own, loop] - scenarios.operating[own, loop,
                                                                                       None],
                               single.result.outputs[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(joint.histories[1][0, own, loop], single.result.controls[0],
                               rtol=1e-12, atol=1e-12)


def test_the_full_joint_verdict_judges_each_loop_on_the_nonlinear_model(vehicle):
    """``--checks full``: for each loop of each gain set, the worst nonlinear / linear ITAE
    over its own scenarios the actuator can hold (the 3 m/s current from astern, which needs
    reverse thrust, is a physical limit and left out) is the ratio of the two kernels'
    costs (each integrates its histories as the verdict's table does, to 1e-9); the fast
    verdict has no such check."""
    from auvtune.analysis.joint_verdict import joint_verdict
    from auvtune.tuning.joint_report import joint_report
    from auvtune.tuning.joint_search import STAGES, JointTuning

    gains = {"joint": BOTH, "sequential": np.array([60.0, 20.0, 5.0, 20.0, 40.0, 5.0])}
    tables = {}
    for level in ("fast", "full"):
        problem = joint_problem(vehicle, joint_settings("velocity,roll",
                                                        {**OPTIONS, "checks": level}))
        tuning = JointTuning(problem=problem, gains=gains, logs={s: [] for s in STAGES},
                             evaluations={s: 0 for s in STAGES},
                             seconds={s: 0.0 for s in STAGES})
        tables[level] = joint_verdict(tuning, joint_report(tuning)).table
    assert not tables["fast"]["group"].str.startswith("nonlinear").any()
    table = tables["full"]
    assert table.query("source == 'all'")["check"].tolist() == ["velocity: current 3 m/s at 10 s"]
    holdable = [not name.startswith("velocity: current 3 ") for name in problem.scenarios.names]
    _, model, loops, scenarios = _nonlinear_setup(vehicle, problem)
    settings = problem.settings
    matrix = np.array(list(gains.values()))
    nonlinear = simulate_nonlinear_joint(model, matrix, scenarios, loops,
                                         settings.velocity).costs["itae"]
    linear = problem.evaluate(matrix)[0].costs["itae"]
    for k, source in enumerate(gains):
        for i, loop in enumerate(("velocity", "roll")):
            own = (problem.scenarios.owner == i) & np.array(holdable)
            expected = np.max(nonlinear[k, own, i] / linear[k, own, i])
            row = table[(table["source"] == f"{source} {loop}")
                        & (table["group"] == "nonlinear, both loops")
                        & (table["check"] == "ITAE ratio")]
            assert len(row) == 1
            assert row["value"].iloc[0] == pytest.approx(expected, rel=1e-9)
            assert row["status"].iloc[0] == ("FAIL" if expected > 2 else "WARN"
                                             if expected > 1.1 else "PASS")


def test_validate_replays_a_joint_run_with_both_loops_closed(vehicle, tmp_path, run_cli):
    """``auvtune validate`` on a joint run's folder: one row per gain set, loop and scenario
    of that loop, the nonlinear ITAE that of the joint nonlinear kernel (to 1e-9: both
    integrate the same histories), a figure per loop, the same bytes twice; scenario
    overrides refused with exit 2 and nothing written."""
    run = tmp_path / "joint"
    code, _, err = run_cli("joint", "velocity,roll", "--population", "4", "--generations", "1",
                           "--horizon", "20", "--current", "0.5-3", "--current-levels", "2",
                           "--current-time", "10", "--seed", "5", "--no-plots", "--out",
                           str(run))
    assert code == 0, err
    code, out, err = run_cli("validate", str(run), "--out", str(tmp_path / "v1"))
    assert code == 0, err
    assert "velocity and roll loops closed together" in out
    assert sorted(p.name for p in (tmp_path / "v1").iterdir() if not p.name.startswith(".")) \
        == ["response_nonlinear.csv", "validate.csv", "validate_roll.png",
            "validate_velocity.png"]
    assert run_cli("validate", str(run), "--out", str(tmp_path / "v2"))[0] == 0
    assert (tmp_path / "v1" / "validate.csv").read_bytes() == \
        (tmp_path / "v2" / "validate.csv").read_bytes()
    table = pd.read_csv(tmp_path / "v1" / "validate.csv")
    gains = pd.read_csv(run / "gains.csv")
    sources = list(dict.fromkeys(gains["source"]))
    assert len(table) == len(sources) * 3  # two current steps for velocity, one wave record
    problem = joint_problem(vehicle, joint_settings("velocity,roll", OPTIONS))
    _, model, loops, scenarios = _nonlinear_setup(vehicle, problem)
    matrix = np.array([gains[gains["source"] == s].sort_values("loop", ascending=False)
                       [["kp", "ki", "kd"]].to_numpy().ravel() for s in sources])
    itae = simulate_nonlinear_joint(model, matrix, scenarios, loops,
                                    problem.settings.velocity).costs["itae"]
    for k, source in enumerate(sources):
        for s, name in enumerate(problem.scenarios.names):
            i = int(problem.scenarios.owner[s])
            row = table[(table["source"] == source) & (table["scenario"] == name)]
            assert row["loop"].tolist() == [("velocity", "roll")[i]]
            assert row["nonlinear_itae"].iloc[0] == pytest.approx(itae[k, s, i], rel=1e-9)
    code, _, err = run_cli("validate", str(run), "--current", "2", "--out",
                           str(tmp_path / "v3"))
    assert code == 2 and "apply to single-loop runs" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "v3").exists()
    # a bad value in the record: one line naming the file and the key, exit 1
    record = json.loads((run / "run.json").read_text())
    record["settings"]["roll"]["scenario"]["dt"] = "x"
    (run / "run.json").write_text(json.dumps(record))
    code, _, err = run_cli("validate", str(run), "--out", str(tmp_path / "v4"))
    assert (code, err) == (1, f"error: run record {run / 'run.json'}: key "
                              "'settings.roll.scenario.dt': Input should be a valid number\n")
    assert not (tmp_path / "v4").exists()
    # another loop's settings where velocity's belong: named before its options are checked
    record["settings"]["roll"]["scenario"]["dt"] = 0.05
    record["settings"]["velocity"]["loop"] = "pitch"
    (run / "run.json").write_text(json.dumps(record))
    code, _, err = run_cli("validate", str(run), "--out", str(tmp_path / "v5"))
    assert (code, err) == (1, f"error: run record {run / 'run.json'}: key "
                              "'settings.velocity.loop': got 'pitch', expected 'velocity'\n")
    # a loop's settings missing
    record["settings"]["velocity"] = "x"
    (run / "run.json").write_text(json.dumps(record))
    code, _, err = run_cli("validate", str(run), "--out", str(tmp_path / "v5"))
    assert (code, err) == (1, f"error: run record {run / 'run.json'}: key 'settings': "
                              "expected the velocity and roll loops' settings\n")
    # not a JSON object at all
    (run / "run.json").write_text("[1, 2]")
    code, _, err = run_cli("validate", str(run), "--out", str(tmp_path / "v5"))
    assert (code, err) == (1, f"error: run record {run / 'run.json'}: got [1, 2], expected a "
                              "JSON object with the run's 'settings'\n")
    assert not (tmp_path / "v5").exists()


def test_a_row_diverges_when_either_loop_leaves_its_bound(vehicle, setup):
    """Roll's divergence bound lowered to 0.02 rad, which the roll the velocity steps cause
    exceeds (above 5 deg): on those rows only the roll loop is flagged, the histories are
    NaN from the step it left on, every error is held at its bound from then (the velocity
    ITAE grows by t * bound * dt per sample), and validate's table says that the roll loop
    left its bound on the velocity loop's rows."""
    import dataclasses

    from auvtune.analysis.validate_joint import compare_joint

    problem, model, loops, scenarios = setup
    joint = problem.scenarios
    bounds = np.array([joint.error_bound[0], 0.02])
    tight = dataclasses.replace(scenarios, joint=dataclasses.replace(joint, error_bound=bounds))
    rows = simulate_nonlinear_joint(model, BOTH, tight, loops, problem.settings.velocity,
                                    record=True)
    dt = float(joint.time[1] - joint.time[0])
    velocity_rows = np.flatnonzero(joint.owner == 0)
    for s in velocity_rows:
        assert rows.diverged[0, s].tolist() == [False, True]
        k = int(round(rows.divergence_time[0, s] / dt))
        assert 0 < k < joint.time.size
        outputs = rows.histories[0][0, s]
        assert np.isfinite(outputs[:, :k]).all() and np.isnan(outputs[:, k:]).all()
        held = float(np.sum(joint.time[k:] * bounds[0] * dt))  # the velocity error at its bound
        assert rows.costs["itae"][0, s, 0] > held
    table, _ = compare_joint(dataclasses.replace(problem, scenarios=tight.joint), vehicle,
                             {"joint": BOTH})
    for s in velocity_rows:
        row = table[table["scenario"] == joint.names[s]].iloc[0]
        assert row["loop"] == "velocity" and row["nonlinear_diverged"]
        assert row["disagreement"].endswith("the roll loop's error left its bound, both loops "
                                            "closed")
