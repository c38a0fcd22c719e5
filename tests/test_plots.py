"""Plots leave a library user's matplotlib alone: no backend switch, no pyplot figures."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from auvtune.plots import convergence_png, response_png


def test_plots_keep_the_users_backend_and_figures(tmp_path):
    before = matplotlib.get_backend()
    matplotlib.use("svg")  # a user's choice that is not Agg, which the plots used to force
    try:
        user_figure = plt.figure()
        log = pd.DataFrame({"generation": [0, 1, 2], "best": [3.0, 2.0, 1.0],
                            "mean": [4.0, 3.0, 2.5]})
        convergence_png(log, tmp_path / "convergence.png", "title", "ITAE")
        time = np.linspace(0.0, 10.0, 101)
        response = pd.DataFrame({"time_s": time, "scenario": "step", "source": "ga",
                                 "reference": 1.0, "output": 1 - np.exp(-time)})
        response_png(response, tmp_path / "response.png", "title", "u [m/s]")
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == [user_figure.number]
        for name in ("convergence.png", "response.png"):
            assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        plt.close("all")
        matplotlib.use(before)


# --------------------------------------------------------------------------- readable figures


def _saved_figures(draw, *args, **kwargs) -> list:
    """The figures that ``draw(*args, **kwargs)`` saves."""
    import matplotlib.figure

    drawn = []
    original = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **k):
        drawn.append(fig)
        return original(fig, *a, **k)

    matplotlib.figure.Figure.savefig = keep
    try:
        draw(*args, **kwargs)
    finally:
        matplotlib.figure.Figure.savefig = original
    return drawn


def test_each_source_has_one_colour_in_every_figure():
    from auvtune.plots.style import colour

    names = ["ga", "baseline", "paper", "user", "user2", "open_loop", "sequential"]
    assert len({colour(n) for n in names}) == len(names)
    assert colour("user") == colour("user1")  # the first user set, however it is named
    assert colour("joint") == colour("ga")  # the tuned gains of a joint run


def test_steps_are_found_where_the_reference_or_a_current_steps():
    from auvtune.plots.response import step_times

    time = np.arange(0.0, 300.0, 0.05)
    current = np.where(time >= 150.0, 2.0, 0.0)
    assert step_times(time, np.full(time.size, 2.57), current) == [0.0, 150.0]
    waves = np.random.default_rng(0).normal(size=time.size)  # never holds: no step
    assert step_times(time, np.zeros(time.size), waves) == []


def test_an_unstable_limit_cycle_does_not_hide_the_tuned_traces():
    from auvtune.plots.response import _panel
    from auvtune.plots.style import figure

    time = np.arange(0.0, 60.0, 0.05)
    tuned = 0.005 * np.sin(0.7 * time)
    cycle = 0.5 * np.sign(np.sin(3.0 * time))  # the paper's roll gains: a saturated cycle
    fig, ax = figure(1, 1, (6, 3))
    clipped = _panel(ax, time, {"paper": cycle, "ga": tuned, "baseline": 0.8 * tuned},
                     reference=np.zeros(time.size))
    assert clipped == ["paper"]
    low, high = ax.get_ylim()
    assert -0.01 < low < -0.005 and 0.005 < high < 0.01  # the tuned traces fill the panel
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert lines["ga"].get_zorder() > lines["paper"].get_zorder()
    assert lines["paper"].get_alpha() < 0.5


def test_diverged_vehicles_are_their_own_category():
    from auvtune.plots.results import _outcomes

    part = pd.DataFrame({"stable": [True, True, False, False, False],
                         "ms": [1.5, 2.5, np.nan, np.nan, np.nan],
                         "diverged": [False, False, False, True, True]})
    # Ms <= 2, stable with Ms > 2, unstable but bounded (a limit cycle), diverged
    assert _outcomes(part) == [1, 1, 1, 2]


def test_a_run_draws_its_loop_and_command(run_cli, tmp_path):
    out = tmp_path / "run"
    code, _, err = run_cli("pitch", "--wave", "--population", "8", "--generations", "1",
                           "--horizon", "20", "--out", str(out))
    assert code == 0, err
    for name in ("response.png", "loop.png", "convergence.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_discretisation_figure_draws_each_rule_against_the_continuous_term(tmp_path):
    """docs/model.md's figure: one gain and one phase line per discretisation; the
    step-invariant gain is N dt / (1 - exp(-N dt)) = 1.582 (3.98 dB) at low frequency."""
    import math

    import pytest

    from auvtune.loop.sampled_pid import DISCRETISATIONS
    from auvtune.plots import discretisation_png

    drawn = _saved_figures(discretisation_png, tmp_path / "d.png", 0.05, 20.0)
    assert (tmp_path / "d.png").stat().st_size > 10_000
    gain, phase = drawn[0].axes
    labels = [line.get_label() for line in gain.get_lines()
              if not line.get_label().startswith("_")]
    assert labels == list(DISCRETISATIONS)
    step = next(line for line in gain.get_lines() if line.get_label() == "step-invariant")
    assert step.get_ydata()[0] == pytest.approx(20 * math.log10(1 / (1 - math.exp(-1))), abs=1e-4)


def test_log_axes_are_labelled_in_plain_numbers():
    """No figure parses mathtext, so matplotlib's default log labels would print as
    ``$\\mathdefault{10^{-2}}$``: decades are labelled 0.01, 0.1, 1, 10."""
    from auvtune.plots.style import decades, figure

    fig, ax = figure(1, 1, (4, 3))
    ax.semilogx([0.01, 10.0], [0.0, 1.0])
    decades(ax.xaxis)
    fig.canvas.draw()
    shown = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert {"0.01", "0.1", "1", "10"} <= set(shown)
    assert not any("$" in text for text in shown)


def test_time_is_labelled_once_per_column_and_a_zoom_shared_by_scenarios_drawn_once(tmp_path):
    time = np.arange(0.0, 40.0, 0.05)
    frames = []
    for current in (0.5, 1.0):
        for source in ("ga", "baseline"):
            noise = 0.01 * np.random.default_rng(len(frames)).standard_normal(time.size)
            frames.append(pd.DataFrame({
                "time_s": time, "scenario": f"current {current}", "source": source,
                "reference": 1.0, "output": 1 - np.exp(-time) + current * (time >= 20) + noise,
                "control": np.exp(-time) + noise, "disturbance": current * (time >= 20)}))
    drawn = _saved_figures(response_png, pd.concat(frames), tmp_path / "r.png", "t", "u [m/s]",
                           command_label="F [N]", limits=(-2.0, 2.0))
    columns = {}  # 2 scenarios x (output, command) rows; the whole time, the start, 20 s
    for ax in drawn[0].axes:
        columns.setdefault(ax.get_subplotspec().colspan.start, []).append(ax)
    # the start's zoom once: both scenarios hold the same reference and no current until 20 s
    # (their sensor noise differs); the step at 20 s is each scenario's own
    assert {col: len(panels) for col, panels in columns.items()} == {0: 4, 1: 2, 2: 4}
    for panels in columns.values():
        labelled = [ax for ax in panels if any(t.get_text() for t in ax.get_xticklabels())]
        assert labelled == [panels[-1]]
        assert [ax.get_xlabel() for ax in panels] == [""] * (len(panels) - 1) + ["time [s]"]


def test_a_zoom_is_merged_only_where_every_disturbance_agrees(tmp_path):
    """Two wave realisations with the same reference and the same ``disturbance`` column but
    a different other disturbance (a joint frame's ``K_wave``) respond differently from the
    start: each keeps its own start zoom."""
    time = np.arange(0.0, 40.0, 0.05)
    frames = []
    for phase in (0.0, 1.0):
        wave = np.sin(time + phase)
        frames.append(pd.DataFrame({
            "time_s": time, "scenario": f"waves {phase}", "source": "ga", "reference": 1.0,
            "output": 1 - np.exp(-time) + 0.1 * wave, "control": np.exp(-time),
            "disturbance": 0.0, "K_wave": wave}))
    drawn = _saved_figures(response_png, pd.concat(frames), tmp_path / "r.png", "t", "u [m/s]",
                           command_label="F [N]", limits=(-2.0, 2.0))
    columns = {}
    for ax in drawn[0].axes:
        columns.setdefault(ax.get_subplotspec().colspan.start, []).append(ax)
    assert len(columns[1]) == 4  # both scenarios' start zoom, output and command


def test_the_figures_show_the_loop_as_flown(run_cli, tmp_path, monkeypatch):
    """loop.png's Ms and margins are gains.csv's (the sampled loop with the run's latency,
    one sample as flown), and response.png's command limits are the fin's thrust range as
    flown, [0, 127] N (it cannot reverse), not the paper's symmetric +-127 N."""
    import auvtune.plots

    seen = {}
    draw_loop, draw_response = auvtune.plots.loop_png, auvtune.plots.response_png

    def loop_png(model, gain_sets, margins, *args, **kwargs):
        seen["margins"] = margins
        draw_loop(model, gain_sets, margins, *args, **kwargs)

    def response_png(*args, **kwargs):
        seen["limits"] = kwargs["limits"]
        draw_response(*args, **kwargs)

    monkeypatch.setattr(auvtune.plots, "loop_png", loop_png)
    monkeypatch.setattr(auvtune.plots, "response_png", response_png)
    out = tmp_path / "run"
    code, _, err = run_cli("velocity", "--current", "0.5-3", "--current-levels", "2",
                           "--current-time", "10", "--population", "8", "--generations", "1",
                           "--horizon", "20", "--out", str(out))
    assert code == 0, err
    assert seen["limits"] == (0.0, 127.0)
    gains = pd.read_csv(out / "gains.csv")
    assert len(seen["margins"]) == len(gains)
    for row in gains.to_dict("records"):
        margins = seen["margins"][row["source"]]
        for field, column in (("ms", "ms"), ("gain_margin_db", "gain_margin_db"),
                              ("phase_margin_deg", "phase_margin_deg"),
                              ("delay_margin_s", "delay_margin_s")):
            assert getattr(margins, field) == pytest.approx(row[column], rel=1e-9), field
