"""Stability analysis and stress assessment against reference values."""

from __future__ import annotations

import numpy as np
import pytest

from auvtune.analysis.stability import analyze, controllability_rank, lyapunov_certificate
from auvtune.analysis.stress import assess_stress
from auvtune.errors import ConfigError


@pytest.fixture(scope="module")
def report(vehicle):
    return analyze(vehicle)


def test_report_keys(report):
    data = report.to_dict()
    for name in ("caudal", "hull", "dorsal", "pectoral", "coupled", "coupled_stabilised"):
        entry = data["systems"][name]
        for key in ("n_states", "inputs", "outputs", "poles", "asymptotically_stable",
                    "controllability_rank", "margins"):
            assert key in entry
    assert data["systems"]["caudal"]["controllability_rank"] == 7  # paper Eq. 50
    assert set(data["systems"]["caudal"]["pole_placement"]) >= {"gain", "closed_loop_poles"}
    assert data["systems"]["coupled_stabilised"]["lyapunov"]["p_min_eigenvalue"] > 0


def test_open_loop_caudal_is_not_asymptotically_stable(report):
    # two eigenvalues at the origin (docs/model.md, Caudal fin); the paper calls the fin unstable
    assert not report.systems["caudal"].asymptotically_stable
    assert not report.systems["coupled"].lyapunov.hurwitz
    assert report.systems["coupled"].lyapunov.p_min_eigenvalue is None


def test_lyapunov_solution_is_positive_definite(report):
    lyap = report.systems["coupled_stabilised"].lyapunov
    assert lyap.hurwitz and lyap.p_min_eigenvalue > 0
    assert lyap.residual < 1e-6 * lyap.p_max_eigenvalue


def test_lyapunov_known_solution():
    # A = -I: A^T P + P A = -I gives P = I / 2 exactly
    cert = lyapunov_certificate(-np.eye(3))
    assert cert.p_min_eigenvalue == pytest.approx(0.5)
    assert not lyapunov_certificate(np.array([[0.0, 1.0], [-1.0, 0.0]])).hurwitz


def test_controllability_rank_detects_uncontrollable_modes():
    # two identical decoupled modes driven by one input: rank 1 (PBH), not 2
    a = -np.eye(2)
    b = np.array([[1.0], [1.0]])
    assert controllability_rank(a, b) == 1
    assert controllability_rank(np.diag([-1.0, -2.0]), b) == 2


def test_margin_of_a_known_loop():
    import control as ct

    from auvtune.analysis.stability import channel_margins

    # L(s) = 1 / (s (s + 1)^2): phase crossover at 1 rad/s, |L| = 1/2 there -> GM = 6.02 dB
    system = ct.ss(ct.tf([1.0], [1.0, 2.0, 1.0, 0.0]))
    (margin,) = channel_margins(system)
    assert margin.gain_margin_db == pytest.approx(20 * np.log10(2.0), abs=1e-3)
    assert margin.phase_crossover_rad_s == pytest.approx(1.0, abs=1e-4)


def test_pressures_match_paper(vehicle):
    # paper Eq. 57: 1000 * 9.81 * 40 = 0.392 MPa; Eq. 58: 0.5 * 1000 * 2.57^2 = 3.302 kPa
    report = assess_stress(vehicle)
    assert report.static_pressure_pa == pytest.approx(392400.0)
    assert report.dynamic_pressure_pa == pytest.approx(3302.45)
    # hull: thin-walled cylinder hoop stress p r / t (Roark's Formulas for Stress and Strain,
    # thin-walled pressure vessels) with p = 0.3924 + 0.0033 = 0.39570 MPa, r = 0.15 m,
    # t = 3 mm: 0.39570 * 0.15 / 0.003 = 19.785 MPa
    assert report.part_stress_mpa["hull"] == pytest.approx(19.785, rel=1e-4)
    # hoop stress alone passes; buckling of the thin unstiffened shell does not (test_stress)
    assert report.modes["hull_hoop_yield"].safe and not report.within_allowable


def test_hull_hoop_stress(vehicle):
    """Thin-walled cylinder under external pressure (Roark's Formulas for Stress and Strain,
    thin-walled pressure vessels: hoop stress p r / t, twice the axial p r / (2 t)), by hand
    for the shipped hull (D = 0.30 m, t = 3 mm) at 100 m, at rest: p = 1000 * 9.81 * 100 =
    0.981 MPa, hoop 0.981 * 0.15 / 0.003 = 49.05 MPa. Against the aluminium allowable of
    240 MPa: safety factor 240 / 49.05 = 4.893; yield at p = 240 * 0.003 / 0.15 = 4.8 MPa,
    i.e. 4.8e6 / 9810 = 489.30 m."""
    report = assess_stress(vehicle, depth=100.0, speed=0.0)
    hoop = report.modes["hull_hoop_yield"]
    assert report.part_stress_mpa["hull"] == pytest.approx(49.05, rel=1e-9)
    assert hoop.safety_factor == pytest.approx(4.893, rel=1e-4)
    assert hoop.failure_depth_m == pytest.approx(489.30, abs=0.01)


def test_head_current_raises_dynamic_pressure(vehicle):
    still = assess_stress(vehicle, current=0.0)
    moving = assess_stress(vehicle, current=-1.0)  # negative: a head current
    assert moving.dynamic_pressure_pa == pytest.approx(0.5 * 1000 * 3.57**2)
    assert moving.total_mpa > still.total_mpa


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"depth": -1.0}, "--depth must be >= 0 m, got -1"),
        ({"speed": -2.0}, "--speed must be >= 0 m/s, got -2"),
        ({"depth": float("nan")}, "--depth must be >= 0 m, got nan"),
        ({"material": "wood"}, "--material 'wood': expected one of aluminium, titanium"),
        ({"material": "titanum"}, "--material 'titanum': expected one of aluminium, titanium; "
                                  "did you mean 'titanium'?"),
        ({"current": 30.0}, "--current must be in [-20, 20] m/s, got 30"),
    ],
)
def test_bad_stress_input(vehicle, kwargs, message):
    with pytest.raises(ConfigError) as info:
        assess_stress(vehicle, **kwargs)
    assert str(info.value) == message
