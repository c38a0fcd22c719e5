"""Golden results: one short tuning run per loop must keep its numbers, to a tolerance set by
what differs between CPUs, and its discrete outcomes exactly; the GA row of gains.csv must
carry the GA's own best cost.

The runs are the project's golden runs (``RUN_ARGS``, one list for the three loops; a
change of the command, e.g. a new flag every golden run needs, goes there)::

    auvtune LOOP --idealised --generations 3 --population 12 --seed 5 --no-plots --out DIR

Their results are committed in ``tests/golden/LOOP/``: ``gains.csv`` and ``ga_log.csv`` as
the run wrote them, and ``response.csv`` with every ``RESPONSE_EVERY``-th sample of each
trace (the first included).

Why numbers and not bytes: numpy's OpenBLAS picks a kernel for the CPU, and the kernels
round differently (the order of a dot product's sums). Measured on an AMD EPYC (AVX2),
the golden runs under ``OPENBLAS_CORETYPE`` = Haswell, Zen (both this CPU's default),
Sandybridge and Prescott gave

- the same discrete outcomes everywhere: every string, integer and boolean (sources,
  generations, evaluations, feasible counts, stable and feasible flags, which values are
  missing), and the same rise and settling times (read from the time grid);
- gains kp, ki, kd within 3e-13 relative (the same GA individuals, refined alike);
- every other figure of gains.csv and ga_log.csv within 2.6e-8 relative (roll's itse; the
  costs within 1.3e-8, Ms within 7e-9), but for the steady-state error and the overshoot,
  differences of nearly equal numbers: within 3.9e-8 of their column's largest value, or
  1e-15 absolute (a steady-state error of 1e-14, rounding residue);
- response samples within 2.4e-8 of their trace's largest magnitude for a stable closed
  loop, and within 2.7e-5 (2.8e-4 of a 10.16 N m torque) for the paper's roll gains, whose
  sampled loop is unstable: its growing oscillation amplifies the rounding differences.

The tolerances below are these spreads with a margin of at least 25 (a real change of
results, e.g. one more GA evaluation or another individual, moves them by far more).

Bytes do hold on one machine: the same seed gives identical files for any thread count,
from the command line, a batch or Dask (``tests/test_tuning.py``, ``test_evaluator.py``,
``test_batch.py``, ``test_reliability.py``); ``.ci/run`` runs those tests and these a second
time under another OpenBLAS kernel.

To regenerate on purpose (a change that is meant to alter results)::

    pytest tests/test_golden.py --regenerate-golden

rewrites ``tests/golden/`` from fresh runs; say in the commit message which values changed
and why. Values that change without such a reason are a regression.

Last regenerated (as SHA-256 hashes then) when the GA gained its local refinement after the
last generation (:mod:`auvtune.tuning.refine`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from auvtune.units import strip

LOOPS = ("velocity", "roll", "pitch")
RUN_ARGS = ["--idealised", "--generations", "3", "--population", "12", "--seed", "5", "--no-plots"]
GOLDEN_DIR = Path(__file__).parent / "golden"
RESPONSE_EVERY = 20  # samples (1 s at dt = 0.05 s): 300 per 300 s trace
FILES = ("gains.csv", "ga_log.csv", "response.csv")

GAIN_RTOL = 1e-11  # measured 3e-13
FIGURE_RTOL = 1e-6  # measured 2.6e-8 (of the value; for CANCELLING, of the column's largest)
# differences of nearly equal numbers (y - r at the end, the peak's excess over r): their
# rounding is that of the numbers they come from, the column's largest value sets it
CANCELLING = ("steady_state_error", "overshoot_pct")
FLOOR = 1e-13  # absolute, for values at rounding level (measured 1e-15)
STABLE_TRACE_TOL = 1e-6  # of the trace's largest magnitude; measured 2.4e-8
UNSTABLE_TRACE_TOL = 1e-3  # the same, for a loop gains.csv reports unstable; measured 2.7e-5


def response_subset(response: pd.DataFrame) -> pd.DataFrame:
    """Every ``RESPONSE_EVERY``-th sample of each (source, scenario) trace."""
    index = response.groupby(["source", "scenario"], sort=False).cumcount()
    return response[index % RESPONSE_EVERY == 0].reset_index(drop=True)


def _read(folder: Path, name: str, *, subset: bool = False) -> pd.DataFrame:
    """A run file as written (empty fields missing, no other text read as missing)."""
    frame = pd.read_csv(folder / name, keep_default_na=False, na_values=[""])
    return response_subset(frame) if subset else frame


@pytest.fixture(scope="module")
def golden_runs(tmp_path_factory, request):
    """The three golden runs, through the command line as a user runs them; with
    ``--regenerate-golden`` their results become the committed golden values."""
    from auvtune.cli.main import main

    folders = {}
    for loop in LOOPS:
        folders[loop] = tmp_path_factory.mktemp("golden") / loop
        with pytest.raises(SystemExit) as info:
            main([loop, *RUN_ARGS, "--out", str(folders[loop])])
        assert info.value.code == 0
    if request.config.getoption("--regenerate-golden"):
        for loop, folder in folders.items():
            (GOLDEN_DIR / loop).mkdir(parents=True, exist_ok=True)
            for name in FILES:
                frame = _read(folder, name, subset=name == "response.csv")
                frame.to_csv(GOLDEN_DIR / loop / name, index=False)
    return folders


def _compare(actual: pd.DataFrame, golden: pd.DataFrame, where: str, tolerance) -> None:
    """Discrete columns equal; float columns equal in their missing values and within
    ``tolerance(column, golden values)`` (an array of allowed absolute differences)."""
    assert list(actual.columns) == list(golden.columns), f"{where}: columns"
    assert len(actual) == len(golden), f"{where}: rows"
    for column in golden.columns:
        g, a = golden[column], actual[column]
        if g.dtype.kind != "f" or a.dtype.kind != "f":
            assert a.astype(str).tolist() == g.astype(str).tolist(), f"{where}: {column}"
            continue
        g, a = g.to_numpy(), a.to_numpy()
        assert (np.isnan(a) == np.isnan(g)).all(), f"{where}: {column}'s missing values"
        known = ~np.isnan(g)
        allowed = tolerance(column, g)[known]
        difference = np.abs(a[known] - g[known])
        worst = int(np.argmax(difference - allowed)) if known.any() else 0
        assert (difference <= allowed).all(), (
            f"{where}: {column} differs by {difference[worst]:.3g} (allowed {allowed[worst]:.3g}"
            f", golden {float(g[known][worst])!r}): a change of results (see the module docstring)")


def _figure_tolerance(column: str, golden: np.ndarray) -> np.ndarray:
    if strip(column) in ("kp", "ki", "kd"):
        return GAIN_RTOL * np.abs(golden) + FLOOR
    magnitude = np.abs(golden)
    if column.startswith(CANCELLING) and not np.isnan(golden).all():
        magnitude = np.full_like(golden, np.nanmax(magnitude))
    return FIGURE_RTOL * magnitude + FLOOR


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("name", ["gains.csv", "ga_log.csv"])
def test_golden_run_keeps_its_numbers(golden_runs, loop, name):
    _compare(_read(golden_runs[loop], name), _read(GOLDEN_DIR / loop, name),
             f"{loop}/{name}", _figure_tolerance)


@pytest.mark.parametrize("loop", LOOPS)
def test_golden_run_keeps_its_responses(golden_runs, loop):
    actual = _read(golden_runs[loop], "response.csv", subset=True)
    golden = _read(GOLDEN_DIR / loop, "response.csv")
    gains = _read(GOLDEN_DIR / loop, "gains.csv").set_index("source")
    unstable = set(gains.index[~gains["closed_loop_stable"].astype(bool)])
    traces = golden.groupby(["source", "scenario"], sort=False)

    def tolerance(column: str, values: np.ndarray) -> np.ndarray:
        scale = pd.Series(np.abs(values)).groupby([golden["source"], golden["scenario"]]
                                                   ).transform("max").to_numpy()
        share = np.where(golden["source"].isin(unstable), UNSTABLE_TRACE_TOL, STABLE_TRACE_TOL)
        return share * scale + FLOOR

    assert traces.ngroups >= 3  # the GA, the baseline, the paper (and the open loop)
    _compare(actual, golden, f"{loop}/response.csv", tolerance)


def test_golden_tolerance_catches_a_change():
    """The comparison fails for a change far below any printed digit of a cost but far
    above the kernels' spread (1e-5 relative), and for a flipped discrete outcome."""
    gains = _read(GOLDEN_DIR / "velocity", "gains.csv")
    moved = gains.copy()
    moved.loc[0, "cost_m_s"] *= 1 + 1e-5
    with pytest.raises(AssertionError, match="cost_m_s differs"):
        _compare(moved, gains, "velocity/gains.csv", _figure_tolerance)
    flipped = gains.copy()
    flipped.loc[0, "feasible"] = not flipped.loc[0, "feasible"]
    with pytest.raises(AssertionError, match="feasible"):
        _compare(flipped, gains, "velocity/gains.csv", _figure_tolerance)


@pytest.mark.parametrize("loop", LOOPS)
def test_ga_row_cost_is_the_best_fitness_of_the_ga_log(golden_runs, loop):
    """The GA's best individual, re-evaluated for gains.csv, costs what the GA found."""
    gains = pd.read_csv(golden_runs[loop] / "gains.csv").rename(columns=strip).set_index("source")
    log = pd.read_csv(golden_runs[loop] / "ga_log.csv").rename(columns=strip)
    assert gains.loc["ga", "feasible"]
    assert gains.loc["ga", "cost"] == log["best"].iloc[-1]
    assert log["best"].iloc[-1] == log["best"].min()  # elitism: the last best is the best


# The run folder's columns as README.md's Results table documents them for the velocity loop,
# written out here (not taken from the constants the code builds its frames from), and what
# becomes of each unit in the roll and pitch loops (paper Sec. 6: the speed [m/s] on the
# caudal force [N] against a current [m/s]; the angles [rad] on moments [N m] against wave
# moments [N m]; gains: command per output, per output-second, times a second; the integral
# costs of the error: ITAE output s^2, IAE output s, ISE output^2 s, ITSE output^2 s^2).
DOCUMENTED_COLUMNS = {
    "gains.csv": "loop, source, kp_N_s_per_m, ki_N_per_m, kd_N_s2_per_m, cost_m_s, cost_name, "
                 "itae_m_s, iae_m, ise_m2_per_s, itse_m2, control_tv_N, overshoot_pct, "
                 "rise_time_s, settling_time_s, steady_state_error_m_per_s, peak_control_N, "
                 "saturation_time_s, closed_loop_stable, spectral_radius, ms, mt, "
                 "gain_margin_db, phase_margin_deg, delay_margin_s, crossover_rad_s, diverged, "
                 "recovery_time_s, control_rms_N, feasible, violation, seed",
    "response.csv": "time_s, source, scenario, reference_m_per_s, output_m_per_s, control_N, "
                    "disturbance_m_per_s",
    "ga_log.csv": "generation, evaluations, best_m_s, mean_m_s, std_m_s, worst_m_s, feasible, "
                  "best_violation",
}
_ANGLE = {"kp_N_s_per_m": "kp_N_m_per_rad", "ki_N_per_m": "ki_N_m_per_rad_s",
          "kd_N_s2_per_m": "kd_N_m_s_per_rad", "iae_m": "iae_rad_s", "ise_m2_per_s": "ise_rad2_s",
          "itse_m2": "itse_rad2_s2", "reference_m_per_s": "reference_rad",
          "output_m_per_s": "output_rad", "steady_state_error_m_per_s": "steady_state_error_rad",
          "disturbance_m_per_s": "disturbance_N_m",
          **{f"{name}_m_s": f"{name}_rad_s2" for name in ("cost", "itae", "best", "mean", "std",
                                                         "worst")},
          **{f"{name}_N": f"{name}_N_m" for name in ("control_tv", "peak_control", "control",
                                                    "control_rms")}}
UNITS = {"velocity": {}, "roll": _ANGLE, "pitch": _ANGLE}


@pytest.mark.parametrize("name", list(DOCUMENTED_COLUMNS))
def test_run_files_have_the_columns_the_readme_documents(golden_runs, name):
    for loop in LOOPS:
        columns = DOCUMENTED_COLUMNS[name].split(", ")
        columns = [UNITS[loop].get(c, c) for c in columns]
        header = (golden_runs[loop] / name).read_text(encoding="utf-8").splitlines()[0]
        assert header.split(",") == columns
    # the README's Results table lists the same (gains.csv's source values in brackets)
    readme = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")
    documented = readme.replace("source (ga, baseline, paper, user)", "source")
    assert f"`{DOCUMENTED_COLUMNS[name]}`" in documented
