"""Waves from a sea state: spectra, the fitted filter, its noise convention, and the loads."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from auvtune.loop.plants import build_loop
from auvtune.settings import ScenarioSettings
from auvtune.sim.disturbances import filter_fit, wave_realisation
from auvtune.sim.seastate import energetic_band, filter_spectrum, fit_wave_filter, wave_spectrum

HS, TP = 4.1, 2 * math.pi / 0.7302  # Table 3's height as Hs, its omega0 as the peak


def _pm_peak(hs, tp):
    """S_PM(w_p) = 5/16 Hs^2 w_p^4 w_p^-5 e^(-5/4) = 5/16 Hs^2 / w_p e^(-1.25)."""
    return 5 / 16 * hs**2 / (2 * math.pi / tp) * math.exp(-1.25)


@pytest.mark.parametrize("spectrum, peak_factor", [
    ("pm", 1.0),
    ("jonswap", (1 - 0.287 * math.log(3.3)) * 3.3),  # DNV-RP-C205 JONSWAP at w = w_p
])
def test_fit_matches_the_spectrum_peak_and_is_least_squares(spectrum, peak_factor):
    fit = fit_wave_filter(HS, TP, spectrum)
    assert fit.omega0 == pytest.approx(0.7302, rel=1e-9)
    assert fit.sigma**2 == pytest.approx(_pm_peak(HS, TP) * peak_factor, rel=1e-9)
    # P(w0) = sigma^2: the filter's peak is the spectrum's
    assert filter_spectrum(np.array([fit.omega0]), fit)[0] == pytest.approx(fit.sigma**2)
    omega = np.linspace(0.01, 3.0, 500)  # Fossen's band (MSS ExLinspec.m)
    target = wave_spectrum(omega, HS, TP, spectrum)

    def misfit(damping):
        return np.sum((filter_spectrum(omega, fit._replace(damping_ratio=damping)) - target)**2)

    assert misfit(fit.damping_ratio) < min(misfit(fit.damping_ratio * 0.95),
                                           misfit(fit.damping_ratio * 1.05))


def test_fitted_damping_of_the_table3_sea():
    """A 4.1 m sea: lambda about 0.26 (Pierson-Moskowitz, broad) and 0.10 (JONSWAP, peaked)
    fitted over 0-3 rad/s as Fossen's MSS toolbox does; about 0.28 for PM on the energetic
    band S >= 0.1 max S, which leaves out the flanks the filter overestimates."""
    assert fit_wave_filter(HS, TP, "pm").damping_ratio == pytest.approx(0.257, abs=0.005)
    assert fit_wave_filter(HS, TP, "jonswap").damping_ratio == pytest.approx(0.10, abs=0.01)
    energetic = fit_wave_filter(HS, TP, "pm", band="energetic").damping_ratio
    assert energetic == pytest.approx(0.28, abs=0.01)
    with pytest.raises(ValueError, match="band"):
        fit_wave_filter(HS, TP, "pm", band="wide")


@pytest.mark.parametrize("spectrum", ["pm", "jonswap"])
def test_spectra_hold_the_significant_height(spectrum):
    """m0 = int S dw = Hs^2 / 16 (JONSWAP's normalisation is good to about 1 %)."""
    omega = np.linspace(0.05, 20.0, 40000)
    m0 = scipy.integrate.trapezoid(wave_spectrum(omega, HS, TP, spectrum), omega)
    assert m0 == pytest.approx(HS**2 / 16, rel=0.015)


@pytest.mark.parametrize("spectrum", ["pm", "jonswap"])
def test_filter_output_psd_equals_the_fitted_spectrum(spectrum):
    """Welch estimate (one-sided per Hz, / 2 pi -> per rad/s) of a long seeded record against
    the fitted P(w) = |h(jw)|^2, bin by bin over the energetic band, within 10 %."""
    spec = ScenarioSettings(wave=True, wave_form="sea-state", spectrum=spectrum)
    fit = filter_fit(spec)
    dt = 0.1
    time = np.arange(1_000_000) * dt
    record = wave_realisation(spec, time, np.random.default_rng(7))
    freq, psd = scipy.signal.welch(record, fs=1 / dt, nperseg=2048)
    omega = 2 * np.pi * freq
    low, high = energetic_band(HS, TP, spectrum)
    band = (omega >= low) & (omega <= high)
    ratio = psd[band] / (2 * np.pi) / filter_spectrum(omega[band], fit)
    assert band.sum() >= 10
    assert np.all(np.abs(ratio - 1) < 0.10), ratio
    # the record's variance is the filter's: int P dw
    dense = np.linspace(1e-4, 30, 300_000)
    assert record.var() == pytest.approx(scipy.integrate.trapezoid(
        filter_spectrum(dense, fit), dense), rel=0.05)


def test_wave_loads_follow_the_vehicle_and_decay_with_depth(vehicle):
    """Surge: (m - X_udot) w0^2 e^(-kz) as an equivalent current (/ -X_u); k = w0^2 / g."""
    h = vehicle.hull
    w0, g = 0.7302, vehicle.environment.gravity
    velocity = build_loop(vehicle, "velocity")
    expected = (h.mass - h.X_udot) * w0**2 / -h.X_u
    assert velocity.sea_wave_gain(w0, 0.0) == pytest.approx(expected)
    assert velocity.sea_wave_gain(w0, 40.0) == pytest.approx(expected * math.exp(-w0**2 / g * 40))
    pitch = build_loop(vehicle, "pitch")
    assert pitch.sea_wave_gain(w0, 0.0) == pytest.approx(
        (h.mass - h.Z_wdot) * _spheroid_second_moment(h.length) * w0**4 / g, rel=1e-12)


def _spheroid_second_moment(length):
    """int x^2 dm / m over a prolate spheroid's length, by quadrature of its section area
    pi r(x)^2, r = (D/2) sqrt(1 - (2x/L)^2) (the diameter cancels)."""
    half = length / 2

    def area(x):  # the section area in units of pi (D/2)^2
        return 1.0 - (x / half) ** 2

    second, _ = scipy.integrate.quad(lambda x: x**2 * area(x), -half, half, epsabs=0,
                                     epsrel=1e-13)
    mass, _ = scipy.integrate.quad(area, -half, half, epsabs=0, epsrel=1e-13)
    return second / mass


def test_pitch_wave_moment_is_the_spheroids_not_a_rods():
    """The quadrature gives L^2 / 20, 3/5 of a uniform rod's L^2 / 12."""
    assert _spheroid_second_moment(1.2) == pytest.approx(1.2**2 / 20, rel=1e-12)
    assert _spheroid_second_moment(1.2) / (1.2**2 / 12) == pytest.approx(0.6, rel=1e-12)


def test_cli_sea_state_options(run_cli, tmp_path):
    out = tmp_path / "run"
    code, _, err = run_cli("simulate", "pitch", "--wave", "--spectrum", "jonswap", "--hs", "2",
                           "--tp", "7", "--depth", "3", "--gains", "1,0.1,1", "--horizon", "30",
                           "--no-plots", "--out", str(out))
    assert code == 0, err
    code, _, err = run_cli("simulate", "pitch", "--wave", "--spectrum", "bretschneider",
                           "--gains", "1,0.1,1", "--out", str(tmp_path / "bad"))
    assert code == 2 and "--spectrum 'bretschneider'" in err
    assert not (tmp_path / "bad").exists()


def test_run_config_carries_sea_state_and_inner(tmp_path):
    from auvtune.runs.config import load_run_config, validated

    path = tmp_path / "run.toml"
    path.write_text('loop = "pitch"\ninner = "lqr"\n[scenario]\nwave = true\n'
                    'spectrum = "jonswap"\nhs = 2.0\ntp = 7.0\ngamma = 2.0\ndepth = 3.0\n')
    settings = validated(load_run_config(path))
    wave = settings.scenario.wave
    assert settings.inner == "lqr"
    assert (wave.wave_form, wave.spectrum, wave.hs, wave.tp, wave.gamma, wave.depth) == (
        "sea-state", "jonswap", 2.0, 7.0, 2.0, 3.0)


def test_omega0_is_checked_against_nyquist_only_where_it_is_used(run_cli, tmp_path):
    """At dt = 6 s the Nyquist frequency pi/6 = 0.524 rad/s is below Table 3's omega0
    (0.7302 rad/s, the --omega0 default) but above a 20 s swell's peak 2 pi/20 = 0.314
    rad/s: the sea-state filter, whose omega0 is the peak, runs; Table 3's is refused."""
    from auvtune.runs.config import validated

    scenario = {"wave": True, "tp": 20.0, "dt": 6.0, "horizon": 600.0}
    sea = validated({"loop": "roll", "scenario": scenario}).scenario
    assert filter_fit(sea).omega0 == pytest.approx(2 * math.pi / 20.0, rel=1e-15)
    code, _, err = run_cli("simulate", "roll", "--wave", "--tp", "20", "--dt", "6",
                           "--horizon", "600", "--gains", "1,0,1", "--no-plots",
                           "--out", str(tmp_path / "sea"))
    assert code == 0, err
    for form in ("paper", "eq46"):
        code, _, err = run_cli("simulate", "roll", "--wave", "--wave-form", form, "--dt", "6",
                               "--horizon", "600", "--gains", "1,0,1", "--no-plots",
                               "--out", str(tmp_path / form))
        assert (code, err) == (2, "error: --omega0 0.7302 rad/s: must be below the Nyquist "
                                  "frequency pi/dt = 0.5236 rad/s\n")
        assert not (tmp_path / form).exists()
