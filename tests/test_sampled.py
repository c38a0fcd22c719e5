"""Analysis of the sampled loop against python-control and against matrices built here.

The references never use auvtune.loop.sampled: the plant is python-control's ``c2d`` (zero-order
hold) of the full loop plant, not the simulator's reduced Schur form, and the PID is either
:func:`auvtune.loop.pid.discrete_pid` or the difference equations written out below.
"""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np
import pytest
import scipy.optimize

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains, discrete_pid
from auvtune.loop.plants import LOOPS, PAPER_GAINS, build_loop
from auvtune.loop.sampled import (
    constraint_metrics,
    loop_frequency_response,
    sampled_margins,
    spectral_radius,
)
from auvtune.units import strip

DT = 0.05  # [s], the default sample time
FILTER = 20.0  # [rad/s], the default derivative filter


@pytest.fixture(scope="module")
def loops(vehicle):
    return {name: build_loop(vehicle, name) for name in LOOPS}


@pytest.fixture(scope="module")
def baselines(loops):
    return {name: imc_baseline(loop) for name, loop in loops.items()}


def _c2d_plant(loop) -> ct.StateSpace:
    """The full (non-minimal) command-to-output plant, discretised by python-control."""
    plant = loop.plant
    return ct.c2d(ct.ss(plant.A, plant.B[:, [0]], plant.C, 0), DT, "zoh")


def _closed_loop_matrix(plant: ct.StateSpace, gains: PIDGains, dt: float = DT,
                       bandwidth: float = FILTER) -> np.ndarray:
    """State [x, I, f] of x+ = A x + B u, e = -C x, I+ = I + dt e, f+ = a f + (1 - a) e and
    u = kp e + ki I + kd N (e - f): the loop the simulator steps (auvtune.loop.pid)."""
    a = math.exp(-bandwidth * dt)
    kdn = gains.kd * bandwidth
    A, B, C = plant.A, plant.B, plant.C
    n = A.shape[0]
    # u = -(kp + kdn) C x + ki I - kdn f
    u_row = np.hstack([-(gains.kp + kdn) * C, [[gains.ki, -kdn]]])
    top = np.hstack([A, np.zeros((n, 2))]) + B @ u_row
    integral = np.hstack([-dt * C, [[1.0, 0.0]]])
    filt = np.hstack([-(1 - a) * C, [[0.0, a]]])
    return np.vstack([top, integral, filt])


def _gain_table(loops, baselines) -> list[tuple[str, PIDGains]]:
    """Baseline, paper and scaled variants on every loop (stable and unstable)."""
    table = []
    for name, loop in loops.items():
        base = baselines[name]
        paper = loop.paper_gains(True)
        for gains in (base, paper):
            table.append((name, gains))
            for factor in (0.3, 2.0):
                table.append((name, PIDGains(*(gains.as_array() * factor))))
    return table


def test_paper_roll_gains_sampled_loop_is_unstable(loops):
    """Eq. 62's roll gains: the sampled closed loop has a pole outside the unit circle."""
    loop = loops["roll"]
    gains = PAPER_GAINS[("roll", True)]
    eigenvalues = np.linalg.eigvals(_closed_loop_matrix(_c2d_plant(loop), gains))
    expected = np.abs(eigenvalues).max()
    assert expected == pytest.approx(1.062, abs=5e-4)  # Eq. 62's roll loop at dt 0.05 s
    radius = spectral_radius(discretise(loop, DT), gains.as_array()[None, :], FILTER)
    assert radius[0] == pytest.approx(expected, rel=1e-9)


def test_loop_frequency_response_matches_python_control(loops, baselines):
    omega = np.geomspace(1e-3, math.pi / DT, 50)
    z = np.exp(1j * omega * DT)
    for name, loop in loops.items():
        table = [g for n, g in _gain_table(loops, baselines) if n == name]
        response = loop_frequency_response(discretise(loop, DT),
                                           np.array([g.as_array() for g in table]), FILTER, omega)
        plant = _c2d_plant(loop)
        for row, gains in zip(response, table, strict=True):
            expected = ct.series(discrete_pid(gains, FILTER, DT), plant)(z)
            np.testing.assert_allclose(row, expected, rtol=1e-8, err_msg=name)


def test_spectral_radius_matches_closed_loop_matrix_built_here(loops, baselines):
    for name, loop in loops.items():
        table = [g for n, g in _gain_table(loops, baselines) if n == name and g.ki > 0]
        plant = _c2d_plant(loop)
        radius = spectral_radius(discretise(loop, DT), np.array([g.as_array() for g in table]),
                                 FILTER)
        open_loop = np.linalg.eigvals(plant.A)
        for r, gains in zip(radius, table, strict=True):
            closed = np.linalg.eigvals(_closed_loop_matrix(plant, gains))
            expected = np.abs(closed).max()
            # the full plant's uncontrollable or unobservable modes stay where they are
            # under feedback; the simulator's minimal plant does not have them
            hidden = closed[np.abs(closed[:, None] - open_loop[None, :]).min(1) < 1e-9]
            if not math.isclose(r, expected, rel_tol=1e-9):
                assert r < expected
                assert expected == pytest.approx(np.abs(hidden).max(initial=0), rel=1e-12)


def test_integrator_without_gain_does_not_count_against_stability(loops):
    """Ki = 0: the integral state no longer reaches u; a PD loop can be stable."""
    model = discretise(loops["pitch"], DT)
    radius = spectral_radius(model, np.array([[5.0, 0.0, 2.0]]), FILTER)
    assert radius[0] < 1


def test_constraint_metrics_shapes_and_stability(loops, baselines):
    model = discretise(loops["roll"], DT)
    gains = np.array([baselines["roll"].as_array(),
                      PAPER_GAINS[("roll", True)].as_array()])
    metrics = constraint_metrics(model, gains, FILTER)
    assert set(metrics) == {"spectral_radius", "stable", "ms", "mt", "gain_margin_db",
                            "phase_margin_deg", "delay_margin_s"}
    assert all(v.shape == (2,) for v in metrics.values())
    assert metrics["stable"].tolist() == [True, False]
    assert np.all(metrics["ms"] >= 1)




def _margin_table(loops, baselines) -> list[tuple[str, PIDGains]]:
    """Four gain sets per loop: the baseline, the paper's, twice the baseline, and a
    GA-like set at the corners of the default bounds where the GA's gains used to lie
    (velocity: Ki high, Kd ~ 0; roll: Ki high; pitch: Kp and Kd high, Ki ~ 0)."""
    table = []
    corner = {"velocity": (0.5, 1.0, 0.0), "roll": (0.5, 1.0, 0.5), "pitch": (1.0, 0.0, 1.0)}
    for name, loop in loops.items():
        base, paper = baselines[name], loop.paper_gains(True)
        # the default upper bounds before the log-scaled genes: 4x the larger gain
        upper = 4.0 * np.maximum(np.maximum(base.as_array(), paper.as_array()), 1e-3)
        table += [(name, base), (name, paper), (name, PIDGains(*(2 * base.as_array()))),
                  (name, PIDGains(*(np.array(corner[name]) * upper + [0, 1e-3, 1e-3])))]
    return table


def _peak(system: ct.StateSpace) -> float:
    """max |G| up to the Nyquist frequency from python-control's frequency response: a
    coarse grid, then a fine one across the highest sample's two intervals."""
    coarse = np.geomspace(math.pi / DT * 1e-6, math.pi / DT, 601)
    magnitude = np.abs(system.frequency_response(coarse).complex)
    i = int(np.argmax(magnitude))
    fine = np.geomspace(coarse[max(i - 1, 0)], coarse[min(i + 1, coarse.size - 1)], 401)
    return max(magnitude[i], np.abs(system.frequency_response(fine).complex).max())


@pytest.fixture(scope="module")
def margin_cases(loops, baselines):
    """python-control's figures of the sampled loop: c2d plant in series with discrete_pid;
    margins from stability_margins on the frequency response on a dense grid up to Nyquist
    (its polynomial method loses digits when the poles crowd near z = 1 at small dt), and
    the peaks of |S| and |T| from frequency_response."""
    omega = np.geomspace(math.pi / DT * 1e-6, math.pi / DT, 1501)
    cases = []
    for name, gains in _margin_table(loops, baselines):
        loop_gain = ct.series(discrete_pid(gains, FILTER, DT), _c2d_plant(loops[name]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gm, pm, sm, wpc, wgc, _ = ct.stability_margins(ct.frd(loop_gain, omega, smooth=True))
        closed = ct.feedback(loop_gain, 1)
        cases.append((name, gains, closed, {
            "gm": gm, "pm": pm, "ms_margin": 1 / sm, "wgc": wgc, "wpc": wpc,
            "ms": _peak(ct.feedback(1, loop_gain)), "mt": _peak(closed),
            "stable": bool(np.abs(closed.poles()).max() < 1)}))
    return cases


def test_sampled_margins_match_python_control(loops, margin_cases):
    finite = 0
    for name, gains, _, expected in margin_cases:
        got = sampled_margins(discretise(loops[name], DT), gains, FILTER)
        where = (name, gains)
        assert got.closed_loop_stable == expected["stable"], where
        assert got.ms == pytest.approx(expected["ms"], rel=1e-6), where
        assert got.ms == pytest.approx(expected["ms_margin"], rel=1e-6), where
        assert got.mt == pytest.approx(expected["mt"], rel=1e-6), where
        assert 10 ** (got.gain_margin_db / 20) == pytest.approx(expected["gm"], rel=1e-6), where
        assert got.phase_margin_deg == pytest.approx(expected["pm"], rel=1e-6), where
        assert got.crossover_rad_s == pytest.approx(expected["wgc"], rel=1e-6, nan_ok=True)
        assert got.phase_crossover_rad_s == pytest.approx(expected["wpc"], rel=1e-6, nan_ok=True)
        finite += got.closed_loop_stable and math.isfinite(got.gain_margin_db) and math.isfinite(
            got.phase_margin_deg)
    assert len(margin_cases) >= 10 and finite >= 5


def test_bandwidth_is_where_t_first_drops_3_db(loops, margin_cases):
    """python-control's ``bandwidth`` fails on these discrete loops (its default grid starts
    past the drop), so the definition is checked on python-control's |T| directly."""
    for name, gains, closed, expected in margin_cases:
        got = sampled_margins(discretise(loops[name], DT), gains, FILTER)
        if not (expected["stable"] and math.isfinite(got.bandwidth_rad_s)):
            continue
        level = abs(closed.frequency_response(1e-9).complex) * 10 ** (-3 / 20)
        at = abs(closed.frequency_response(got.bandwidth_rad_s).complex)
        assert at == pytest.approx(level, rel=1e-9), (name, gains)
        below = np.geomspace(got.bandwidth_rad_s * 1e-6, got.bandwidth_rad_s * 0.999, 200)
        assert np.all(np.abs(closed.frequency_response(below).complex) > level), (name, gains)


def test_delay_margin_is_the_first_destabilising_delay(loops, baselines):
    """A delay of k samples (z^-k in the loop) keeps the loop stable below the delay margin
    and destabilises it above (closed-loop poles from python-control)."""
    for name in ("roll", "pitch"):
        loop = loops[name]
        gains = baselines[name]
        got = sampled_margins(discretise(loop, DT), gains, FILTER)
        loop_gain = ct.series(discrete_pid(gains, FILTER, DT), _c2d_plant(loop))
        k = math.floor(got.delay_margin_s / DT)
        radius = []
        for delay in (k, k + 1):
            delayed = ct.series(ct.tf([1], [1] + [0] * delay, DT), loop_gain)
            radius.append(np.abs(ct.feedback(delayed, 1).poles()).max())
        assert radius[0] < 1 < radius[1], (name, got.delay_margin_s)


def test_constraint_metrics_agree_with_sampled_margins(loops, baselines):
    for name, loop in loops.items():
        table = [g for n, g in _gain_table(loops, baselines) if n == name]
        model = discretise(loop, DT)
        metrics = constraint_metrics(model, np.array([g.as_array() for g in table]), FILTER)
        for i, gains in enumerate(table):
            exact = sampled_margins(model, gains, FILTER)
            where = (name, gains)
            # the vectorised peak search refines the highest grid sample: 1e-3 is its
            # guaranteed tolerance (a sharper second peak may be sampled low); here it is
            # much closer
            assert metrics["ms"][i] == pytest.approx(exact.ms, rel=1e-3), where
            assert metrics["mt"][i] == pytest.approx(exact.mt, rel=1e-3), where
            assert metrics["gain_margin_db"][i] == pytest.approx(exact.gain_margin_db, rel=1e-6)
            assert metrics["phase_margin_deg"][i] == pytest.approx(exact.phase_margin_deg,
                                                                   rel=1e-6)
            assert metrics["stable"][i] == exact.closed_loop_stable, where
            assert metrics["spectral_radius"][i] == exact.spectral_radius, where


def test_gains_csv_and_robust_report_the_sampled_loop(run_cli, tmp_path, loops):
    """Eq. 62's roll gains, held bounded by saturation in the simulation (not diverged), are
    reported unstable, with the sampled loop's figures, in gains.csv and by robust."""
    import json

    import pandas as pd

    out = tmp_path / "sim"
    code, _, err = run_cli("simulate", "roll", "--idealised", "--wave", "--gains", "1,0,0",
                           "--horizon", "40",
                           "--out", str(out), "--no-plots")
    assert code == 0, err
    table = pd.read_csv(out / "gains.csv").rename(columns=strip).set_index("source")
    paper = table.loc["paper"]
    assert not paper["closed_loop_stable"] and not paper["diverged"]
    exact = sampled_margins(discretise(loops["roll"], DT), PAPER_GAINS[("roll", True)], FILTER)
    for column in ("spectral_radius", "ms", "mt", "gain_margin_db", "phase_margin_deg",
                   "delay_margin_s", "crossover_rad_s"):
        assert paper[column] == pytest.approx(getattr(exact, column), rel=1e-12), column
    assert table.loc["baseline", "closed_loop_stable"]
    code, _, err = run_cli("robust", str(out), "--samples", "4", "--spread", "1%")
    assert code == 0, err
    summary = json.loads((out / "robust" / "summary.json").read_text())["sources"]
    assert summary["paper"]["stable_fraction"] == 0.0 and summary["paper"]["ms_median"] is None
    assert summary["baseline"]["nominal_stable"]


def test_analyze_reports_the_paper_gains_on_the_sampled_loops(run_cli, loops):
    import json

    code, out, err = run_cli("analyze", "--json")
    assert code == 0, err
    entries = json.loads(out)["paper_loops"]
    assert [(e["loop"], e["equation"]) for e in entries] == [
        ("velocity", "Eq. 60"), ("velocity", "Eq. 61"), ("roll", "Eq. 62"), ("pitch", "Eq. 63")]
    roll = entries[2]
    assert roll["dt"] == DT and roll["filter_bandwidth"] == FILTER
    assert roll["margins"]["closed_loop_stable"] is False
    plant = _c2d_plant(loops["roll"])
    expected = np.abs(np.linalg.eigvals(_closed_loop_matrix(plant, PIDGains(*roll["gains"]))))
    assert roll["margins"]["spectral_radius"] == pytest.approx(expected.max(), rel=1e-9)


def test_constraint_metrics_match_python_control(loops, margin_cases):
    """The population's figures (compiled grid pass, crossings by regula falsi, peaks by
    golden section) against python-control's, as sampled_margins is checked above."""
    for name in LOOPS:
        cases = [(gains, expected) for n, gains, _, expected in margin_cases if n == name]
        metrics = constraint_metrics(discretise(loops[name], DT),
                                     np.array([g.as_array() for g, _ in cases]), FILTER)
        for i, (gains, expected) in enumerate(cases):
            where = (name, gains)
            assert metrics["stable"][i] == expected["stable"], where
            assert metrics["ms"][i] == pytest.approx(expected["ms"], rel=1e-6), where
            assert metrics["mt"][i] == pytest.approx(expected["mt"], rel=1e-6), where
            assert 10 ** (metrics["gain_margin_db"][i] / 20) == pytest.approx(expected["gm"],
                                                                              rel=1e-6), where
            assert metrics["phase_margin_deg"][i] == pytest.approx(expected["pm"], rel=1e-6)


def test_constraint_metrics_of_a_spread_population_equal_sampled_margins(loops, baselines):
    """30 gain sets per loop over three decades around the baseline (stable and unstable):
    the vectorised figures equal the one-gain-set analysis (brentq crossings on a 5x finer
    grid, bounded scalar peak search) to 1e-9."""
    rng = np.random.default_rng(3)
    for name, loop in loops.items():
        model = discretise(loop, DT)
        table = baselines[name].as_array() * 10.0 ** rng.uniform(-1.5, 1.5, (30, 3))
        metrics = constraint_metrics(model, table, FILTER)
        for i, row in enumerate(table):
            exact = sampled_margins(model, PIDGains(*row), FILTER)
            for key in ("ms", "mt", "gain_margin_db", "phase_margin_deg"):
                assert metrics[key][i] == pytest.approx(getattr(exact, key), rel=1e-9), (name, key)


def test_constraint_metrics_compute_only_what_is_asked(loops, baselines):
    """figures: the others are NaN; stable_only: an unstable loop gets its spectral radius
    only. What is computed equals the full computation."""
    model = discretise(loops["roll"], DT)
    gains = np.array([baselines["roll"].as_array(), PAPER_GAINS[("roll", True)].as_array()])
    full = constraint_metrics(model, gains, FILTER)
    assert full["stable"].tolist() == [True, False]
    part = constraint_metrics(model, gains, FILTER, figures=("ms",), stable_only=True)
    assert part["ms"][0] == full["ms"][0] and np.isnan(part["ms"][1])
    for key in ("mt", "gain_margin_db", "phase_margin_deg"):
        assert np.isnan(part[key]).all()
    np.testing.assert_array_equal(part["spectral_radius"], full["spectral_radius"])
    with pytest.raises(ValueError, match="omega must be increasing frequencies > 0"):
        constraint_metrics(model, gains, FILTER, omega=np.array([0.0, 1.0, 2.0]))


def test_constraint_metrics_of_a_row_do_not_depend_on_its_population(loops, baselines):
    """The scan runs rows in parallel threads: each row's figures are those it gets alone."""
    rng = np.random.default_rng(5)
    for name, loop in loops.items():
        model = discretise(loop, DT)
        gains = baselines[name].as_array() * 10.0 ** rng.uniform(-1, 1, size=(24, 3))
        together = constraint_metrics(model, gains, FILTER)
        for i in range(0, 24, 5):
            alone = constraint_metrics(model, gains[i:i + 1], FILTER)
            for key, values in together.items():
                np.testing.assert_array_equal(values[i:i + 1], alone[key], err_msg=(name, key))


@pytest.mark.parametrize("gains", [PIDGains(0.0, 0.0, 0.0), PIDGains(1e-320, 0.0, 0.0)])
def test_a_flat_sensitivity_is_refined_at_genuine_peaks_only(loops, monkeypatch, gains):
    """L = 0 gives S = 1 and T = 0 at every frequency, so Ms = 1 and Mt = 0 (by definition);
    with kp = 1e-320, |L| is far below the rounding of 1 + L, so the same to every digit.
    A flat |S| has no peak worth refining: a few bounded searches at most, not one per grid
    point (thousands, which took half a minute a gain set)."""
    searches = []
    search = scipy.optimize.minimize_scalar

    def counted(*args, **kwargs):
        searches.append(1)
        assert len(searches) <= 10, "a flat |S| or |T| is refined point by point"
        return search(*args, **kwargs)

    monkeypatch.setattr(scipy.optimize, "minimize_scalar", counted)
    got = sampled_margins(discretise(loops["velocity"], DT), gains, FILTER)
    assert got.ms == 1.0
    assert got.mt == pytest.approx(0.0, abs=1e-300)
    # no gain crossover; |L| < 1e-300 wherever L is real and negative, so GM > 6000 dB
    assert got.phase_margin_deg == math.inf and got.gain_margin_db > 6000.0
