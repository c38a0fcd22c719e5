"""Golden results: one short tuning run per loop must keep its numbers, to a tolerance set by
what differs between CPUs, and its discrete outcomes exactly; the GA row of gains.csv must
carry the GA's own best cost.

There are two sets of golden runs, each a ``Variant``: the paper's loop (``IDEALISED``,
``RUN_ARGS``, one list for the three loops; a change of the command, e.g. a new flag every
golden run needs, goes there)::

    auvtune LOOP --idealised --generations 3 --population 12 --seed 5 --no-plots --out DIR

and the same GA on the loop as flown (``FLOWN``, the default problem: ``FLOWN_RUN_ARGS``
after each loop's scenario as README.md runs it, ``FLOWN_SCENARIOS``)::

    auvtune velocity --current 0.1-4 --generations 3 --population 12 --seed 5 --no-plots ...
    auvtune roll --wave ...
    auvtune pitch --wave ...

which adds the thrust range [0, 127] N (the 3.02 and 4 m/s currents hold the command at
0 N, and the sensor noise at 2.05 m/s), a sample of latency, the vehicle file's seeded sensor
noise, the LQR inner loop, back-calculation, the filtered derivative, the quadratic surge
drag, the verdict's Mt and PM levels as constraints, and the verdict, ``checks.csv``; roll's
baseline and paper gains are unstable there, held in a limit cycle by the 10.16 N m torque
limit.

Their results are committed in ``tests/golden/LOOP/`` (idealised) and
``tests/golden/flown/LOOP/``: ``gains.csv``, ``ga_log.csv`` (and ``checks.csv``, flown) as
the run wrote them, and ``response.csv`` with every ``RESPONSE_EVERY``-th sample of each
trace (the first included); flown, also ``validate.csv``, ``auvtune validate`` of the run
(its gain sets replayed on the nonlinear 6-DOF model).

Why numbers and not bytes: numpy's OpenBLAS picks a kernel for the CPU, and the kernels
round differently (the order of a dot product's sums). Measured on an AMD EPYC (AVX2),
the golden runs under ``OPENBLAS_CORETYPE`` = Haswell, Zen (both this CPU's default),
Sandybridge and Prescott gave, for both variants,

- the same discrete outcomes everywhere: every string, integer and boolean (sources,
  generations, evaluations, feasible counts, stable and feasible flags, which values are
  missing or infinite; the verdict's statuses, units and details, whose numbers are printed
  to 3 digits), and the same rise, settling and saturation times (read from the time grid);

and, idealised,

- gains kp, ki, kd within 3e-13 relative (the same GA individuals, refined alike);
- every other figure of gains.csv and ga_log.csv within 2.6e-8 relative (roll's itse; the
  costs within 1.3e-8, Ms within 7e-9), but for the steady-state error and the overshoot,
  differences of nearly equal numbers: within 3.9e-8 of their column's largest value, or
  1e-15 absolute (a steady-state error of 1e-14, rounding residue);
- response samples within 2.4e-8 of their trace's largest magnitude for a stable closed
  loop, and within 2.7e-5 (2.8e-4 of a 10.16 N m torque) for the paper's roll gains, whose
  sampled loop is unstable: its growing oscillation amplifies the rounding differences;

and, as flown, far less: the LQR inner loop, not pole placement, makes the difference (the
idealised runs with ``--inner lqr`` alone spread 4e-11 at most),

- gains within 3.0e-13 relative (velocity's kp);
- every other figure within 2.8e-12 relative (Ms of roll's unstable baseline; velocity's
  and pitch's within 3e-13), the steady-state error and the overshoot within 1.5e-11 of their
  column's largest value (roll's baseline);
- the verdict's values (checks.csv: value, warn, fail) within 2.8e-12 relative (the same Ms);
- response samples within 7.2e-13 of their trace's largest magnitude for a stable closed
  loop (the saturating velocity traces within 2.6e-13), and within 5.8e-11 (every sample:
  6.3e-11) for roll's unstable baseline and paper loops.

The tolerances below are these spreads with a margin of at least 25 (a real change of
results, e.g. one more GA evaluation or another individual, moves them by far more).

Bytes do hold on one machine: the same seed gives identical files for any thread count,
from the command line, a batch or Dask (``tests/test_tuning.py``, ``test_evaluator.py``,
``test_batch.py``, ``test_reliability.py``); ``.ci/run`` runs those tests and these a second
time under another OpenBLAS kernel.

To regenerate on purpose (a change that is meant to alter results)::

    pytest tests/test_golden.py --regenerate-golden

rewrites ``tests/golden/`` from fresh runs (``-k flown``, ``-k velocity`` etc. only the
golden runs those tests use); say in the commit message which values changed and why.
Values that change without such a reason are a regression.

Idealised goldens last regenerated (as SHA-256 hashes then) when the GA gained its local
refinement after the last generation (:mod:`auvtune.tuning.refine`); the flown ones were
first written with the verdict's Mt/PM constraints and the quadratic surge drag, and
regenerated when ``saturation_time_s`` began to count the fin's lower limit (0 N thrust)
as well as its upper one (velocity's gains.csv: that column alone changed).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from auvtune.units import strip

LOOPS = ("velocity", "roll", "pitch")
RUN_ARGS = ["--idealised", "--generations", "3", "--population", "12", "--seed", "5", "--no-plots"]
FLOWN_RUN_ARGS = ["--generations", "3", "--population", "12", "--seed", "5", "--no-plots"]
# README.md's runs: the paper's current steps (five, two beyond what the fin can hold), waves
FLOWN_SCENARIOS = {"velocity": ["--current", "0.1-4"], "roll": ["--wave"], "pitch": ["--wave"]}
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


@dataclass(frozen=True)
class Variant:
    """One set of golden runs: the command of each loop, where its results are kept, which
    files are compared, and the tolerances (relative, as the module docstring says)."""

    name: str
    args: dict[str, list[str]]  # the command after the loop's name, per loop
    folder: Path
    files: tuple[str, ...]
    gain_rtol: float
    figure_rtol: float
    cancelling_rtol: float  # of the column's largest value
    stable_trace_rtol: float  # of the trace's largest magnitude
    unstable_trace_rtol: float
    check_rtol: float | None = None  # checks.csv's values and thresholds (None: not compared)


IDEALISED = Variant("idealised", {loop: RUN_ARGS for loop in LOOPS}, GOLDEN_DIR, FILES,
                    GAIN_RTOL, FIGURE_RTOL, FIGURE_RTOL, STABLE_TRACE_TOL, UNSTABLE_TRACE_TOL)
FLOWN = Variant(
    "flown", {loop: [*FLOWN_SCENARIOS[loop], *FLOWN_RUN_ARGS] for loop in LOOPS},
    GOLDEN_DIR / "flown", (*FILES, "checks.csv"),
    gain_rtol=1e-11,  # measured 3.0e-13
    figure_rtol=1e-10,  # measured 2.8e-12
    cancelling_rtol=5e-10,  # measured 1.5e-11
    stable_trace_rtol=3e-11,  # measured 7.2e-13
    unstable_trace_rtol=2e-9,  # measured 6.3e-11
    check_rtol=1e-10)  # measured 2.8e-12
VARIANTS = (IDEALISED, FLOWN)
RUNS = [pytest.param(variant, loop, id=f"{variant.name}-{loop}")
        for variant in VARIANTS for loop in LOOPS]


def response_subset(response: pd.DataFrame) -> pd.DataFrame:
    """Every ``RESPONSE_EVERY``-th sample of each (source, scenario) trace."""
    index = response.groupby(["source", "scenario"], sort=False).cumcount()
    return response[index % RESPONSE_EVERY == 0].reset_index(drop=True)


def _read(folder: Path, name: str, *, subset: bool = False) -> pd.DataFrame:
    """A run file as written (empty fields missing, no other text read as missing)."""
    frame = pd.read_csv(folder / name, keep_default_na=False, na_values=[""])
    return response_subset(frame) if subset else frame


def _write_golden(variant: Variant, loop: str, folder: Path) -> None:
    """The run's files (response.csv's subset) as the variant's golden values, each file
    written under a temporary name and renamed."""
    target = variant.folder / loop
    target.mkdir(parents=True, exist_ok=True)
    for name in variant.files:
        frame = _read(folder, name, subset=name == "response.csv")
        partial = target / f".{name}.{os.getpid()}.tmp"
        frame.to_csv(partial, index=False)
        partial.replace(target / name)


@pytest.fixture(scope="module")
def golden_run(tmp_path_factory, request):
    """``golden_run(variant, loop)``: the folder of that golden run, run once per module
    through the command line as a user runs it; with ``--regenerate-golden`` its results
    become the committed golden values."""
    from auvtune.cli.main import main

    folders: dict[tuple[str, str], Path] = {}

    def run(variant: Variant, loop: str) -> Path:
        key = (variant.name, loop)
        if key not in folders:
            folder = tmp_path_factory.mktemp(f"golden-{variant.name}") / loop
            with pytest.raises(SystemExit) as info:
                main([loop, *variant.args[loop], "--out", str(folder)])
            assert info.value.code == 0
            if request.config.getoption("--regenerate-golden"):
                _write_golden(variant, loop, folder)
            folders[key] = folder
        return folders[key]

    return run


def _compare(actual: pd.DataFrame, golden: pd.DataFrame, where: str, tolerance) -> None:
    """Discrete columns equal; float columns equal in their missing and infinite values and
    within ``tolerance(column, golden values)`` (an array of allowed absolute differences)."""
    assert list(actual.columns) == list(golden.columns), f"{where}: columns"
    assert len(actual) == len(golden), f"{where}: rows"
    for column in golden.columns:
        g, a = golden[column], actual[column]
        if g.dtype.kind != "f" or a.dtype.kind != "f":
            assert a.astype(str).tolist() == g.astype(str).tolist(), f"{where}: {column}"
            continue
        g, a = g.to_numpy(), a.to_numpy()
        assert (np.isnan(a) == np.isnan(g)).all(), f"{where}: {column}'s missing values"
        assert (np.isinf(a) == np.isinf(g)).all() and (a[np.isinf(g)] == g[np.isinf(g)]).all(), (
            f"{where}: {column}'s infinite values")
        known = np.isfinite(g)
        allowed = tolerance(column, g)[known]
        difference = np.abs(a[known] - g[known])
        worst = int(np.argmax(difference - allowed)) if known.any() else 0
        assert (difference <= allowed).all(), (
            f"{where}: {column} differs by {difference[worst]:.3g} (allowed {allowed[worst]:.3g}"
            f", golden {float(g[known][worst])!r}): a change of results (see the module docstring)")


def _figure_tolerance(variant: Variant, column: str, golden: np.ndarray) -> np.ndarray:
    if strip(column) in ("kp", "ki", "kd"):
        return variant.gain_rtol * np.abs(golden) + FLOOR
    magnitude, rtol = np.abs(golden), variant.figure_rtol
    if column.startswith(CANCELLING) and np.isfinite(golden).any():
        magnitude = np.full_like(golden, np.max(magnitude[np.isfinite(golden)]))
        rtol = variant.cancelling_rtol
    return rtol * magnitude + FLOOR


def _check_tolerance(variant: Variant, column: str, golden: np.ndarray) -> np.ndarray:
    return variant.check_rtol * np.abs(golden) + FLOOR


@pytest.mark.parametrize(("variant", "loop"), RUNS)
@pytest.mark.parametrize("name", ["gains.csv", "ga_log.csv"])
def test_golden_run_keeps_its_numbers(golden_run, variant, loop, name):
    _compare(_read(golden_run(variant, loop), name), _read(variant.folder / loop, name),
             f"{variant.name}/{loop}/{name}", functools.partial(_figure_tolerance, variant))


@pytest.mark.parametrize("loop", LOOPS)
def test_flown_golden_run_keeps_its_verdict(golden_run, loop):
    """checks.csv: every status, unit and detail exactly, the values and thresholds within
    the kernels' spread."""
    _compare(_read(golden_run(FLOWN, loop), "checks.csv"), _read(FLOWN.folder / loop,
             "checks.csv"), f"flown/{loop}/checks.csv", functools.partial(_check_tolerance, FLOWN))


@pytest.mark.parametrize(("variant", "loop"), RUNS)
def test_golden_run_keeps_its_responses(golden_run, variant, loop):
    actual = _read(golden_run(variant, loop), "response.csv", subset=True)
    golden = _read(variant.folder / loop, "response.csv")
    gains = _read(variant.folder / loop, "gains.csv").set_index("source")
    unstable = set(gains.index[~gains["closed_loop_stable"].astype(bool)])
    traces = golden.groupby(["source", "scenario"], sort=False)

    def tolerance(column: str, values: np.ndarray) -> np.ndarray:
        scale = pd.Series(np.abs(values)).groupby([golden["source"], golden["scenario"]]
                                                   ).transform("max").to_numpy()
        share = np.where(golden["source"].isin(unstable), variant.unstable_trace_rtol,
                         variant.stable_trace_rtol)
        return share * scale + FLOOR

    assert traces.ngroups >= 3  # the GA, the baseline, the paper (and the open loop)
    _compare(actual, golden, f"{variant.name}/{loop}/response.csv", tolerance)


# validate.csv of each flown golden run (``auvtune validate RUN``: every gain set replayed
# on the nonlinear 6-DOF model, the compiled kernel of auvtune.sim.nonlinear): measured
# between the four kernels, its discrete columns (causes, divergence) are equal; its figures
# within 2.9e-12 relative (roll's min_thrust_demand), or 5e-16 absolute (pitch's roll, a
# rounding residue); its differences of nearly equal numbers (diff_*, max_output_diff, the
# overshoots) within 6.9e-10 of the row's largest of the difference and the two values it
# is the difference of (roll's max_output_diff, for the unstable baseline's limit cycle;
# velocity's within 5.9e-11)
VALIDATE_RTOL = 1e-10
VALIDATE_CANCELLING_RTOL = 2e-8


def _validate_tolerance(golden: pd.DataFrame, column: str, values: np.ndarray) -> np.ndarray:
    if "diff" not in column and "overshoot" not in column:
        return VALIDATE_RTOL * np.abs(values) + FLOOR
    base = column.removeprefix("diff_")
    related = golden[[c for c in (column, f"linear_{base}", f"nonlinear_{base}")
                      if c in golden]].to_numpy(dtype=float)
    scale = np.max(np.where(np.isfinite(related), np.abs(related), 0.0), axis=1)
    return VALIDATE_CANCELLING_RTOL * scale + FLOOR


@pytest.fixture(scope="module")
def validated(golden_run, tmp_path_factory, request):
    """``validated(loop)``: validate.csv of the flown golden run of ``loop``, replayed once
    per module through the command line; ``--regenerate-golden`` commits it."""
    from auvtune.cli.main import main

    tables: dict[str, pd.DataFrame] = {}

    def run(loop: str) -> pd.DataFrame:
        if loop not in tables:
            out = tmp_path_factory.mktemp("golden-validate") / loop
            with pytest.raises(SystemExit) as info:
                main(["validate", str(golden_run(FLOWN, loop)), "--out", str(out)])
            assert info.value.code == 0
            if request.config.getoption("--regenerate-golden"):
                partial = FLOWN.folder / loop / f".validate.csv.{os.getpid()}.tmp"
                _read(out, "validate.csv").to_csv(partial, index=False)
                partial.replace(FLOWN.folder / loop / "validate.csv")
            tables[loop] = _read(out, "validate.csv")
        return tables[loop]

    return run


@pytest.mark.parametrize("loop", LOOPS)
def test_flown_golden_run_keeps_its_nonlinear_replay(validated, loop):
    """The nonlinear kernel's results on the golden gains: each cause and flag exactly, the
    figures within the kernels' spread."""
    actual = validated(loop)
    golden = _read(FLOWN.folder / loop, "validate.csv")
    assert len(golden) >= 3 * (5 if loop == "velocity" else 1)  # every source x scenario
    _compare(actual, golden, f"flown/{loop}/validate.csv",
             functools.partial(_validate_tolerance, golden))


def test_golden_tolerance_catches_a_change():
    """The comparison fails for a change far below any printed digit of a cost but far
    above the kernels' spread (1e-5 relative idealised, 1e-9 as flown), and for a flipped
    discrete outcome (a feasible flag, a check's status)."""
    for variant, change in ((IDEALISED, 1e-5), (FLOWN, 1e-9)):
        gains = _read(variant.folder / "velocity", "gains.csv")
        tolerance = functools.partial(_figure_tolerance, variant)
        moved = gains.copy()
        moved.loc[0, "cost_m_s"] *= 1 + change
        with pytest.raises(AssertionError, match="cost_m_s differs"):
            _compare(moved, gains, "velocity/gains.csv", tolerance)
        flipped = gains.copy()
        flipped.loc[0, "feasible"] = not flipped.loc[0, "feasible"]
        with pytest.raises(AssertionError, match="feasible"):
            _compare(flipped, gains, "velocity/gains.csv", tolerance)
    checks = _read(FLOWN.folder / "velocity", "checks.csv")
    tolerance = functools.partial(_check_tolerance, FLOWN)
    moved = checks.copy()
    moved.loc[moved["check"] == "Ms", "value"] *= 1 + 1e-9
    with pytest.raises(AssertionError, match="value differs"):
        _compare(moved, checks, "velocity/checks.csv", tolerance)
    warned = checks.copy()
    warned.loc[warned["status"] == "WARN", "status"] = "PASS"
    with pytest.raises(AssertionError, match="status"):
        _compare(warned, checks, "velocity/checks.csv", tolerance)
    replay = _read(FLOWN.folder / "velocity", "validate.csv")
    tolerance = functools.partial(_validate_tolerance, replay)
    for column, change in (("nonlinear_itae", 1e-9), ("diff_itae", 1e-4)):
        moved = replay.copy()  # the GA's diff_itae at 0.1 m/s: -0.044 of ITAE 48
        moved.loc[0, column] *= 1 + change
        with pytest.raises(AssertionError, match=f"{column} differs"):
            _compare(moved, replay, "velocity/validate.csv", tolerance)


@pytest.mark.parametrize(("variant", "loop"), RUNS)
def test_ga_row_cost_is_the_best_fitness_of_the_ga_log(golden_run, variant, loop):
    """The GA's best individual, re-evaluated for gains.csv, costs what the GA found."""
    folder = golden_run(variant, loop)
    gains = pd.read_csv(folder / "gains.csv").rename(columns=strip).set_index("source")
    log = pd.read_csv(folder / "ga_log.csv").rename(columns=strip)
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
def test_run_files_have_the_columns_the_readme_documents(golden_run, name):
    for variant in VARIANTS:
        for loop in LOOPS:
            columns = [UNITS[loop].get(c, c) for c in DOCUMENTED_COLUMNS[name].split(", ")]
            header = (golden_run(variant, loop) / name).read_text(encoding="utf-8")
            assert header.splitlines()[0].split(",") == columns, f"{variant.name}/{loop}"
    # the README's Results table lists the same (gains.csv's source values in brackets)
    readme = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")
    documented = readme.replace("source (ga, baseline, paper, user)", "source")
    assert f"`{DOCUMENTED_COLUMNS[name]}`" in documented
