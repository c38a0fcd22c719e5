"""Multi-objective tuning: NSGA-II/III under constrained domination, the front's table, the
chosen point, reproducibility and resume."""

from __future__ import annotations

import json
import random
import shutil

import numpy as np
import pandas as pd
import pytest
from deap import benchmarks, tools

from auvtune.errors import ConfigError
from auvtune.runs.record import write_run
from auvtune.settings import run_settings
from auvtune.tuning.ga import GASettings
from auvtune.tuning.nsga import ConstrainedFitness, run_nsga
from auvtune.tuning.pareto import Pick, choose, knee_index, parse_pick
from auvtune.tuning.tune import tune
from auvtune.units import strip

# Deb, Pratap, Agarwal & Meyarivan (2002), IEEE TEC 6(2), Tables II and III: real-coded
# NSGA-II on ZDT1 (30 variables, population 100, 250 generations, 10 runs)
DEB_CONVERGENCE = 0.033482  # mean distance to 500 uniform points of the true front
DEB_DIVERSITY = 0.390307 + 3 * 0.001876**0.5  # spread Delta: mean + 3 standard deviations


def _zdt1(genes, feasible_from=0.0):
    """ZDT1 through the evaluator's interface; ``f1 >= feasible_from`` as a constraint."""
    values = np.array([benchmarks.zdt1(row) for row in genes])
    excess = np.maximum(0.0, feasible_from - values[:, 0])
    return np.column_stack([excess, values])


def _dtlz2(genes):
    return np.column_stack([np.zeros(len(genes)), [benchmarks.dtlz2(row, 3) for row in genes]])


def _front(result):
    return result.values[(result.rank == 1) & (result.values[:, 0] == 0)][:, 1:]


def _distance_to_zdt1(front, low=0.0):
    """Distance of each point to the analytic front f2 = 1 - sqrt(f1), f1 in [low, 1],
    sampled at 500 uniform values of f1 (Deb 2002's convergence metric)."""
    f1 = np.linspace(low, 1.0, 500)
    true = np.column_stack([f1, 1 - np.sqrt(f1)])
    return np.linalg.norm(front[:, None, :] - true[None], axis=2).min(axis=1)


def test_nsga2_finds_the_zdt1_front():
    # 10 variables, population 40, 100 generations: 4000 evaluations where Deb's runs had
    # 25 000, so his published averages are generous bounds for this run
    result = run_nsga(_zdt1, np.array([[0.0, 1.0]] * 10), 2,
                      GASettings(population=40, generations=100), seed=1)
    front = _front(result)
    assert len(front) == 40
    assert _distance_to_zdt1(front).mean() <= DEB_CONVERGENCE
    ordered = front[np.argsort(front[:, 0])]
    gaps = np.linalg.norm(np.diff(ordered, axis=0), axis=1)
    ends = np.linalg.norm(ordered[0] - [0, 1]) + np.linalg.norm(ordered[-1] - [1, 0])
    spread = (ends + np.abs(gaps - gaps.mean()).sum()) / (ends + gaps.sum())
    assert spread <= DEB_DIVERSITY


def test_infeasible_part_of_the_zdt1_front_is_left_out():
    # f1 >= 0.5: the front is f2 = 1 - sqrt(f1) on [0.5, 1]
    result = run_nsga(lambda g: _zdt1(g, 0.5), np.array([[0.0, 1.0]] * 10), 2,
                      GASettings(population=40, generations=60), seed=2)
    front = _front(result)
    assert np.all(result.values[result.rank == 1, 0] == 0) and len(front) >= 20
    assert front[:, 0].min() >= 0.5 and front[:, 0].min() <= 0.51
    assert _distance_to_zdt1(front, low=0.5).mean() <= DEB_CONVERGENCE


def test_nsga3_finds_the_dtlz2_sphere():
    # DTLZ2 (Deb, Thiele, Laumanns & Zitzler 2002): the front is the unit sphere's octant
    result = run_nsga(_dtlz2, np.array([[0.0, 1.0]] * 7), 3,
                      GASettings(population=40, generations=100), seed=1)
    front = _front(result)
    assert np.abs(np.linalg.norm(front, axis=1) - 1).max() <= 0.02  # 2 % of the front's size
    # every reference direction (spacing ~0.2 for p = 7) reached within a tenth of it:
    # inverted generational distance to the sphere's points on those directions
    directions = tools.uniform_reference_points(3, 7)
    targets = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    assert np.linalg.norm(targets[:, None] - front[None], axis=2).min(axis=1).mean() <= 0.02


def test_constrained_domination_follows_debs_rules():
    def fitness(violation, values):
        out = ConstrainedFitness(values)
        out.violation = violation
        return out

    feasible_worse = fitness(0.0, (10.0, 10.0))
    assert feasible_worse.dominates(fitness(0.1, (1.0, 1.0)))  # feasible beats infeasible
    assert fitness(0.1, (9.0, 9.0)).dominates(fitness(0.2, (1.0, 1.0)))  # smaller violation
    assert not fitness(0.1, (1.0, 1.0)).dominates(fitness(0.1, (2.0, 2.0)))  # tie: neither
    assert fitness(0.0, (1.0, 2.0)).dominates(fitness(0.0, (1.0, 3.0)))  # Pareto
    assert not fitness(0.0, (1.0, 3.0)).dominates(fitness(0.0, (2.0, 2.0)))
    assert fitness(0.0, (1.0, 1.0)) != fitness(0.3, (1.0, 1.0))


@pytest.mark.parametrize("objectives, evaluate, size", [(2, _zdt1, 10), (3, _dtlz2, 7)])
def test_resume_from_any_generation_gives_the_same_front(objectives, evaluate, size):
    bounds = np.array([[0.0, 1.0]] * size)
    settings = GASettings(population=12, generations=6)
    states = []
    # NSGA-III's niching would draw from the legacy global generator: it must not
    before = random.getstate(), np.random.get_state()[1].copy()  # noqa: NPY002
    whole = run_nsga(evaluate, bounds, objectives, settings, seed=3,
                     checkpoint=lambda s: states.append(json.dumps(s)))
    assert random.getstate() == before[0]  # the global generators are not drawn from
    assert np.array_equal(np.random.get_state()[1], before[1])  # noqa: NPY002
    for generation in (0, 3):
        resumed = run_nsga(evaluate, bounds, objectives, settings, seed=3,
                           resume=json.loads(states[generation]))
        assert np.array_equal(resumed.genes, whole.genes)
        assert np.array_equal(resumed.values, whole.values)
        assert np.array_equal(resumed.crowding, whole.crowding)
        assert resumed.log == whole.log


def test_knee_of_the_zdt1_front_is_where_its_slope_is_minus_one():
    # normalised front f2 = 1 - sqrt(f1): farthest from f1 + f2 = 1 where
    # d/df1 (sqrt(f1) - f1) = 0, i.e. f1 = 1/4
    f1 = np.linspace(0.0, 1.0, 401)
    front = np.column_stack([3.0 * f1, 100.0 * (1 - np.sqrt(f1))])  # scales do not matter
    assert f1[knee_index(front)] == pytest.approx(0.25)


def test_knee_of_a_convex_three_objective_front_is_its_centre():
    # f = 1 - z, z on the unit sphere's octant: a front bulging towards the ideal point;
    # the extremes (0,1,1), (1,0,1), (1,1,0) span f1 + f2 + f3 = 2, farthest from the
    # symmetric point 1 - (1,1,1)/sqrt(3)
    directions = tools.uniform_reference_points(3, 12)
    front = 1 - directions / np.linalg.norm(directions, axis=1, keepdims=True)
    assert front[knee_index(front)] == pytest.approx(np.full(3, 1 - 3**-0.5))


def test_knee_of_a_concave_front_is_an_end():
    # the quarter circle bulges away from the ideal point: no point lies between the
    # line through its ends and the ideal point, so the knee is an end (distance 0)
    angle = np.linspace(0, np.pi / 2, 91)
    front = np.column_stack([np.cos(angle), np.sin(angle)])
    assert knee_index(front) in (0, 90)


def test_pick_by_bounds_then_the_first_objective():
    front = np.array([[1.0, 9.0, 1.9], [2.0, 5.0, 1.5], [3.0, 4.0, 1.2], [4.0, 1.0, 1.1]])
    names = ("itae", "effort", "ms")
    assert choose(front, names, parse_pick("ms<=1.5", names)) == (1, None)
    assert choose(front, names, parse_pick("ms<1.5, effort>1", names)) == (2, None)
    index, note = choose(front, names, parse_pick("ms<=1.0", names))
    assert index == knee_index(front) and "no point of the front meets --pick ms<=1" in note
    assert parse_pick("knee", names) == Pick()


@pytest.mark.parametrize("text, message", [
    ("itae", "expected two or three of"),
    ("itae,itae", "an objective is named twice"),
    ("itae,speed", "unknown objective 'speed'"),
    ("itae,effort,ms,iae", "expected two or three of"),
])
def test_bad_objectives(text, message):
    with pytest.raises(ConfigError, match=f"--objectives {text!r}: {message}"):
        run_settings({"loop": "velocity", "ga": {"objectives": text}})


@pytest.mark.parametrize("text, message", [
    ("ms=1.6", "expected knee, or bounds"),
    ("noise<=1", "'noise' is not an objective of the run"),
    ("ms<=x", "'x' is not a number"),
    ("ms<=inf", "must be finite"),
])
def test_bad_pick(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_pick(text, ("itae", "ms"))


# --------------------------------------------------------------------------- tuning runs

# one short velocity run with a current step, through the command line; the tests below
# compare every other way of running it with this one
SMALL = ["--current", "0.1-4", "--current-levels", "2", "--horizon", "200",
         "--current-time", "100", "--population", "12", "--generations", "3", "--seed", "4",
         "--objectives", "itae,effort"]
SMALL_OPTIONS = {"loop": "velocity", "seed": 4,
                 "scenario": {"current": "0.1-4", "current_levels": 2, "horizon": 200.0,
                              "current_time": 100.0},
                 "ga": {"population": 12, "generations": 3, "objectives": "itae,effort"}}
RESULTS = ("pareto.csv", "gains.csv", "ga_log.csv", "response.csv")


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    from auvtune.cli.main import main

    folder = tmp_path_factory.mktemp("cli") / "whole"
    with pytest.raises(SystemExit) as info:
        main(["velocity", *SMALL, "--out", str(folder)])
    assert info.value.code == 0
    return folder


def _same_results(folder, reference):
    for name in RESULTS:
        assert (folder / name).read_bytes() == (reference / name).read_bytes(), name


def _dominates(a, b):
    return np.all(a <= b) and np.any(a < b)


def test_written_front_is_feasible_and_non_dominated(cli_run):
    table = pd.read_csv(cli_run / "pareto.csv").rename(columns=strip)
    assert list(table.columns) == ["kp", "ki", "kd", "itae", "effort", "feasible",
                                   "violation", "rank", "crowding_distance", "chosen"]
    front = table[table["rank"] == 1]
    assert front["feasible"].all() and (front["violation"] == 0).all()
    points = front[["itae", "effort"]].to_numpy()
    others = table[table["feasible"]][["itae", "effort"]].to_numpy()
    assert not any(_dominates(b, a) for a in points for b in others)
    # the chosen point is the run's ga row, evaluated again by the single-objective path
    chosen = table[table["chosen"]]
    gains = pd.read_csv(cli_run / "gains.csv").rename(columns=strip)
    ga = gains[gains["source"] == "ga"].iloc[0]
    assert len(chosen) == 1 and bool(chosen["rank"].iloc[0] == 1)
    assert chosen[["kp", "ki", "kd"]].to_numpy()[0] == pytest.approx(
        ga[["kp", "ki", "kd"]].to_numpy(dtype=float), rel=1e-12)
    assert chosen["itae"].iloc[0] == pytest.approx(ga["itae"], rel=1e-12)
    assert chosen["effort"].iloc[0] == pytest.approx(ga["control_tv"], rel=1e-12)


def test_cli_writes_the_picture_and_the_log(cli_run):
    assert {"pareto.png", "convergence.png", "run.json"} <= {p.name for p in cli_run.iterdir()}
    log = pd.read_csv(cli_run / "ga_log.csv").rename(columns=strip)
    assert list(log.columns)[-1] == "front_size" and len(log) == 4
    recorded = json.loads((cli_run / "run.json").read_text(encoding="utf-8"))
    assert recorded["settings"]["ga"]["objectives"] == ["itae", "effort"]


def test_same_seed_gives_identical_pareto_csv(vehicle, cli_run, tmp_path):
    settings = run_settings(SMALL_OPTIONS)
    write_run(tune(vehicle, settings), tmp_path, command_line=[], vehicle_path="v",
              plots=False)
    _same_results(tmp_path, cli_run)


def test_objectives_the_scenarios_cannot_measure_are_refused():
    with pytest.raises(ConfigError, match="--objectives noise needs sensor noise"):
        run_settings(SMALL_OPTIONS, ga={"population": 12, "objectives": "itae,noise"})
    with pytest.raises(ConfigError, match="recovery needs a current step"):
        run_settings({"loop": "pitch", "ga": {"objectives": ["itae", "recovery"]}})


def test_cli_resume_after_ctrl_c_gives_the_same_front(run_cli, cli_run, tmp_path, monkeypatch):
    import auvtune.runs.execute as runner

    real = runner.tune

    def interrupted(*args, on_generation=None, **kwargs):
        def hook(entry):
            if entry["generation"] == 2:
                raise KeyboardInterrupt

        monkeypatch.setattr(runner, "tune", real)  # only the first run is interrupted
        return real(*args, on_generation=hook, **kwargs)

    monkeypatch.setattr(runner, "tune", interrupted)
    out = tmp_path / "run"
    assert run_cli("velocity", *SMALL, "--out", str(out))[0] == 130
    saved = json.loads((out / "checkpoint.json").read_text())
    assert saved["ga"]["generation"] == 1 and len(saved["ga"]["population"][0]) == 6
    # a checkpoint whose rows do not match its objectives is refused, not resumed
    shutil.copytree(out, tmp_path / "edited")
    saved["settings"]["ga"]["objectives"] = None
    (tmp_path / "edited" / "checkpoint.json").write_text(json.dumps(saved))
    code, _, err = run_cli("velocity", "--resume", str(tmp_path / "edited"))
    assert code == 1 and "an individual has 6 numbers, expected 5 for 1 objective(s)" in err
    code, _, err = run_cli("velocity", "--resume", str(out))
    assert code == 0, err
    _same_results(out, cli_run)


def test_config_file_objectives_and_a_pick_by_bound(run_cli, tmp_path):
    config = tmp_path / "run.toml"
    config.write_text('[ga]\nobjectives = ["itae", "effort"]\npopulation = 12\n'
                      'generations = 2\n[scenario]\nhorizon = 60.0\n', encoding="utf-8")
    code, out, err = run_cli("velocity", "--config", str(config), "--no-plots",
                             "--out", str(tmp_path / "knee"))
    assert code == 0 and "ga: the front's knee" in out, err
    knee = pd.read_csv(tmp_path / "knee" / "pareto.csv").rename(columns=strip)
    front = knee[knee["rank"] == 1]
    bound = float(front["effort"].median())
    code, out, err = run_cli("velocity", "--config", str(config), "--no-plots",
                             "--pick", f"effort<={bound!r}", "--out", str(tmp_path / "bound"))
    assert code == 0, err
    table = pd.read_csv(tmp_path / "bound" / "pareto.csv").rename(columns=strip)
    # the pick does not change the search: the same front, another chosen row
    pd.testing.assert_frame_equal(table.drop(columns="chosen"), knee.drop(columns="chosen"))
    chosen = table[table["chosen"]].iloc[0]
    assert chosen["itae"] == front[front["effort"] <= bound]["itae"].min()


@pytest.mark.parametrize("args, message", [
    (["--objectives", "itae,effort", "--population", "10"],
     "--population must be a multiple of 4 with --objectives"),
    (["--objectives", "itae"], "--objectives 'itae': expected two or three of"),
    (["--objectives", "itae,effort", "--pick", "ms<=2"], "'ms' is not an objective of the run"),
    (["--objectives", "itae,noise"], "--objectives noise needs sensor noise"),
])
def test_bad_multi_objective_options_write_nothing(run_cli, tmp_path, args, message):
    code, _, err = run_cli("velocity", *args, "--out", str(tmp_path / "run"))
    assert code == 2 and err.startswith("error: ") and message in err
    assert not (tmp_path / "run").exists()


@pytest.mark.slow  # a Dask cluster
def test_batch_on_dask_gives_the_same_front(cli_run, tmp_path):
    from distributed import LocalCluster

    from auvtune.runs.batch import run_batch
    from auvtune.runs.config import load_batch

    batch = tmp_path / "b.toml"
    batch.write_text('[defaults]\nseed = 4\n[defaults.scenario]\ncurrent = "0.1-4"\n'
                     'current_levels = 2\nhorizon = 200.0\ncurrent_time = 100.0\n'
                     '[defaults.ga]\npopulation = 12\ngenerations = 3\n'
                     'objectives = "itae,effort"\n[[run]]\nname = "a"\nloop = "velocity"\n'
                     '[[run]]\nname = "b"\nloop = "velocity"\n', encoding="utf-8")
    # two worker threads of this process: two runs lend DEAP their generators at once
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                      dashboard_address=None) as cluster:
        summary = run_batch(load_batch(batch), tmp_path / "dask",
                            scheduler=cluster.scheduler_address)
    assert (summary["status"] == "ok").all(), summary["error"].tolist()
    for name in "ab":
        _same_results(tmp_path / "dask" / name, cli_run)
    ga = pd.read_csv(cli_run / "gains.csv").rename(columns=strip).iloc[0]  # the summary's ga row is the pick
    assert summary.iloc[0][["kp", "ki", "kd"]].to_numpy(dtype=float) == pytest.approx(
        ga[["kp", "ki", "kd"]].to_numpy(dtype=float), rel=1e-12)


def test_a_pick_without_objectives_is_refused(run_cli, tmp_path):
    code, _, err = run_cli("velocity", "--pick", "ms<=1.6", "--out", str(tmp_path / "run"))
    assert (code, err) == (2, "error: --pick 'ms<=1.6' chooses from a Pareto front: it needs "
                              "--objectives\n")
    assert not (tmp_path / "run").exists()
