"""Golden results: one short tuning run per loop must keep its bytes, and the GA row of
gains.csv must carry the GA's own best cost.

The runs are the project's golden runs::

    auvtune LOOP --generations 3 --population 12 --seed 5 --no-plots --out DIR

To regenerate on purpose (a change that is meant to alter results): run the command above
for each loop, ``sha256sum DIR/gains.csv DIR/ga_log.csv DIR/response.csv``, paste the
hashes below, and say in the commit message which columns changed and why. A hash that
changes without such a reason is a regression.

Last regenerated when step metrics moved to python-control's ``step_info``: only
``overshoot_pct`` and ``settling_time_s`` of gains.csv changed, in their last digits
(overshoot computed as ``100 (peak - r) / r`` instead of ``100 (peak / r - 1)``; the
settling time read from the time grid, ``t[k + 1]``, instead of ``t[k] + dt``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pandas as pd
import pytest

GOLDEN = {
    "velocity": {
        "gains.csv": "c3f9b54f9d9b76a3983d72c71f01664f59234101c599c1ec473cf6c891b9bd6d",
        "ga_log.csv": "9bcdc3972dd6ede43b30ac44fd1e90dc159a21e00e6028c157e21369917dfd58",
        "response.csv": "438da6c0d83b35982c1b7159df1a34ab6ea553bdf2abf77d63d0edabc0ba8ad6",
    },
    "roll": {
        "gains.csv": "b4d3d6219d08dcb747d71ff2dbb674757f174c10498a3714d9ebcd5157bee5cd",
        "ga_log.csv": "40a1ab39e00818cdbd49ff1053e5c51e3d1933e883455c88720ef293ab911ec4",
        "response.csv": "00ffb774d892a059772ce6dbb1b224d792047c3a9ca82d1f345c05236ad7d2e5",
    },
    "pitch": {
        "gains.csv": "e8f306d9aff0d442e528d869d13d8df113b381d53fe17fca53215b4b0ef36335",
        "ga_log.csv": "1383c75e55fe7ea4942345ebbb3fe1d5aad1ef76e99cbeda59bd7a3a5fd0014d",
        "response.csv": "3cae675176612aa4521aa2bfc4e286be9a8fb95b5e0ad1d807b3621506221145",
    },
}


@pytest.fixture(scope="module")
def golden_runs(tmp_path_factory):
    """The three golden runs, through the command line as a user runs them."""
    from auvtune.cli.main import main

    folders = {}
    for loop in GOLDEN:
        folders[loop] = tmp_path_factory.mktemp("golden") / loop
        with pytest.raises(SystemExit) as info:
            main([loop, "--generations", "3", "--population", "12", "--seed", "5",
                  "--no-plots", "--out", str(folders[loop])])
        assert info.value.code == 0
    return folders


@pytest.mark.parametrize("loop", list(GOLDEN))
def test_golden_run_keeps_its_bytes(golden_runs, loop):
    for name, digest in GOLDEN[loop].items():
        actual = hashlib.sha256((golden_runs[loop] / name).read_bytes()).hexdigest()
        assert actual == digest, f"{loop}/{name} changed (see the module docstring)"


@pytest.mark.parametrize("loop", list(GOLDEN))
def test_ga_row_cost_is_the_best_fitness_of_the_ga_log(golden_runs, loop):
    """The GA's best individual, re-evaluated for gains.csv, costs what the GA found."""
    gains = pd.read_csv(golden_runs[loop] / "gains.csv").set_index("source")
    log = pd.read_csv(golden_runs[loop] / "ga_log.csv")
    assert gains.loc["ga", "feasible"]
    assert gains.loc["ga", "cost"] == log["best"].iloc[-1]
    assert log["best"].iloc[-1] == log["best"].min()  # elitism: the last best is the best


# The run folder's columns as README.md's Results table documents them, written out here
# (not taken from the constants the code builds its frames from).
DOCUMENTED_COLUMNS = {
    "gains.csv": "loop, source, kp, ki, kd, cost, cost_name, itae, iae, ise, itse, control_tv, "
                 "overshoot_pct, rise_time_s, settling_time_s, steady_state_error, "
                 "peak_control, saturation_time_s, closed_loop_stable, spectral_radius, ms, "
                 "mt, gain_margin_db, phase_margin_deg, delay_margin_s, crossover_rad_s, "
                 "diverged, recovery_time_s, control_rms, feasible, violation, seed",
    "response.csv": "time_s, source, scenario, reference, output, control, disturbance",
    "ga_log.csv": "generation, evaluations, best, mean, std, worst, feasible, best_violation",
}


@pytest.mark.parametrize("name", list(DOCUMENTED_COLUMNS))
def test_run_files_have_the_columns_the_readme_documents(golden_runs, name):
    columns = DOCUMENTED_COLUMNS[name].split(", ")
    for loop in GOLDEN:
        header = (golden_runs[loop] / name).read_text(encoding="utf-8").splitlines()[0]
        assert header.split(",") == columns
    # the README's Results table lists the same (gains.csv's source values in brackets)
    readme = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")
    documented = readme.replace("source (ga, baseline, paper, user)", "source")
    assert f"`{DOCUMENTED_COLUMNS[name]}`" in documented
