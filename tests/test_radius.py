"""The spectral radius of a population's sampled loops in the Hessenberg form of
auvtune.loop.radius against the eigenvalues of closed-loop matrices built here."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from test_sampled import _closed_loop_matrix

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LOOPS, build_loop
from auvtune.loop.radius import hessenberg_loop, spectral_radii

FILTER = 20.0  # [rad/s], the default derivative filter


@pytest.fixture(scope="module")
def loops(vehicle):
    return {name: build_loop(vehicle, name) for name in LOOPS}


@pytest.mark.parametrize("dt, bandwidth", [(0.05, FILTER), (0.01, FILTER), (0.2, 5.0),
                                           (0.05, 100.0)])
def test_hessenberg_radius_against_eigenvalues_of_the_matrix_built_here(loops, dt, bandwidth):
    """Gains over eight decades: max |eig| of the matrix built here on the same discretised
    plant (numpy's eigvals, balanced and reduced its own way) to 1e-10 relative; the form
    is upper Hessenberg with the same eigenvalues. dt = 0.01 s crowds the poles nearer
    z = 1 than the default does."""
    rng = np.random.default_rng(13)
    for name, loop in loops.items():
        model = discretise(loop, dt)
        plant = ct.ss(model.ad, model.bu[:, None], model.c[None, :], 0, dt)
        n = model.ad.shape[0]
        gains = imc_baseline(loop).as_array() * 10.0 ** rng.uniform(-4, 4, size=(100, 3))
        gains[::5, 1] = 0.0
        gains[::7, 2] = 0.0
        form = hessenberg_loop(model, bandwidth)
        radius = spectral_radii(form, gains)
        matrices = form.matrices(gains)
        assert not np.any(np.tril(matrices, -2)), name
        for r, (kp, ki, kd), matrix in zip(radius, gains, matrices, strict=True):
            built = _closed_loop_matrix(plant, PIDGains(kp, ki, kd), dt, bandwidth)
            if ki == 0.0:  # the integrator's eigenvalue 1 becomes 0, as in the form
                built[n, n] = 0.0
            expected = np.abs(np.linalg.eigvals(built)).max()
            assert r == pytest.approx(expected, rel=1e-10), name
            assert np.abs(np.linalg.eigvals(matrix)).max() == pytest.approx(expected, rel=1e-10)
        assert 0 < (radius < 1.0).sum() < radius.size, name  # stable and unstable loops


def test_hessenberg_radius_of_gains_that_are_not_finite_is_nan(loops, capfd):
    """NaN, not a LAPACK complaint on the terminal."""
    form = hessenberg_loop(discretise(loops["pitch"], 0.05), FILTER)
    radius = spectral_radii(form, np.array([[np.nan, 1.0, 1.0], [1.0, np.inf, 1.0],
                                            [1.0, 1.0, 1.0]]))
    assert np.isnan(radius[:2]).all() and 0.0 < radius[2] < 1.0
    assert capfd.readouterr() == ("", "")
