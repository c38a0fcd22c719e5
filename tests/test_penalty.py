"""The divergence penalty's ordering (auvtune.sim.cost): a diverged run costs more than any
bounded one, also with an effort weight on a loop without saturation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from auvtune.sim.cost import COSTS, cost_bound, effort_term, integral_costs, penalised
from auvtune.units import strip

BOUND, HORIZON, STEPS, LIMIT, WEIGHT = 87.0, 20.0, 400, 1.0, 100.0


@pytest.mark.parametrize("cost", COSTS)
def test_every_bounded_run_costs_less_than_every_diverged_one(cost):
    """Bounded runs at the error bound all the time (|e| = E, the costliest bounded error)
    with a command varying up to 1e12 times the saturated maximum, against runs diverging at
    any time up to the end."""
    cap = 2 * LIMIT * STEPS
    tv = np.concatenate([[0.0, cap, 2 * cap], np.logspace(-3, 12, 40) * cap])
    time = np.arange(STEPS) * (HORIZON / STEPS)
    at_the_bound = float(integral_costs(np.full(STEPS, BOUND), time)[cost])
    assert at_the_bound <= cost_bound(cost, BOUND, HORIZON)
    bounded = at_the_bound + effort_term(tv, WEIGHT, cap)
    late = np.linspace(0.0, HORIZON, 41)
    diverged = penalised(np.full(late.size, np.nan), np.ones(late.size, bool), late, cost,
                         BOUND, HORIZON, extra_bound=2 * WEIGHT * cap)
    assert np.isfinite(diverged).all()
    assert diverged.min() > bounded.max()
    assert np.all(np.diff(diverged) < 0)  # diverging later is better
    # the effort still ranks chatter: more variation, more cost
    assert np.all(np.diff(effort_term(np.sort(tv), WEIGHT, cap)) >= 0)
    assert np.all(np.diff(effort_term(np.sort(tv), WEIGHT, cap)[3:]) > 0)


def test_effort_below_the_saturated_maximum_is_weight_times_variation():
    tv = np.array([0.0, 3.5, 800.0])
    assert effort_term(tv, 2.5, 800.0) == pytest.approx(2.5 * tv, rel=1e-15)


@pytest.mark.parametrize("saturation", [[], ["--no-saturation"]])
def test_cli_diverged_gains_cost_more_than_chattering_bounded_ones(run_cli, tmp_path,
                                                                  saturation):
    """Pitch: the paper's gains stay bounded but, without saturation, their command varies
    by about 4e3 N m over 20 s (the saturated maximum is 2 * 1 * 400 = 800); 1e5,0,0 and
    30,0,60 diverge there. With --effort-weight 100 the bounded run used to cost more than
    the diverged ones."""
    out = tmp_path / "run"
    code, _, err = run_cli("simulate", "pitch", "--idealised", *saturation,
                           "--effort-weight", str(WEIGHT),
                           "--gains", "1e5,0,0", "--gains", "30,0,60", "--horizon", "20",
                           "--filter", "200", "--no-plots", "--out", str(out))
    assert code == 0, err
    table = pd.read_csv(out / "gains.csv").rename(columns=strip)
    bounded, diverged = table[~table["diverged"]], table[table["diverged"]]
    assert len(bounded) >= 2
    if saturation:
        assert len(diverged) == 2
        assert bounded["control_tv"].max() > 2 * LIMIT * STEPS  # the effort term bends
        assert diverged["cost"].min() > bounded["cost"].max()
        # and a diverged run reports no step characteristics (auvtune.sim.metrics)
        step = ["overshoot_pct", "rise_time_s", "settling_time_s"]
        assert diverged[step].isna().all().all() and bounded["overshoot_pct"].notna().all()
    else:  # saturated: nothing diverges, and every cost is itae + weight * TV exactly
        assert diverged.empty
        assert table["cost"].to_numpy() == pytest.approx(
            (table["itae"] + WEIGHT * table["control_tv"]).to_numpy(), rel=1e-12)


def test_negative_effort_weight_is_refused(run_cli, tmp_path):
    code, _, err = run_cli("simulate", "pitch", "--effort-weight", "-1", "--gains", "1,1,1",
                           "--out", str(tmp_path / "never"))
    assert code == 2 and err.strip() == "error: --effort-weight must be >= 0, got -1"
    assert not (tmp_path / "never").exists()
