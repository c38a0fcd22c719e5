"""The consistent-hull option: Munk moment and added-mass cross terms (hull.munk = true)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvtune.model import dorsal_fin, pectoral_fin


def test_munk_heave_pitch_eigenvalues_match_a_hand_calculation(vehicle):
    """Default hull numbers (baauv.toml), U = 2.57 m/s, W = 554.75 N:

    M_w(Munk) = -(Z_wdot - X_udot) U = -(-48.618 + 4.612) 2.57 = +113.10 N*s
    Z_q(cross) = -X_udot U = 4.612 * 2.57 = +11.853 N*s
    mass matrix [[m - Z_wdot, -m x_g], [-m x_g, I_y - M_qdot]] = [[105.167, -4.2412],
    [-4.2412, 6.9559]]; forces [[Z_w, Z_q + m U + 11.853, 0], [M_w + 113.10,
    M_q - m x_g U, -W z_gb]] = [[-5.2583, 157.18, 0], [113.10, -24.956, -11.095]].
    The heave-pitch-theta eigenvalues of M^-1 F (with theta' = q) are computed here from
    these numbers alone; one is about +3.86 1/s: the bare hull diverges in pitch."""
    m, x_g, u = 56.549, 0.075, 2.57
    munk_mw = -(-48.618 - (-4.612)) * u
    cross_zq = 4.612 * u
    mass = np.array([[56.549 + 48.618, -m * x_g], [-m * x_g, 4.3260 + 2.6299]])
    forces = np.array([[-5.2583, 0.0 + m * u + cross_zq, 0.0],
                       [0.0 + munk_mw, -14.056 - m * x_g * u, -m * 9.81 * 0.02]])
    a = np.zeros((3, 3))
    a[:2] = np.linalg.solve(mass, forces)
    a[2, 1] = 1.0
    expected = np.sort_complex(np.linalg.eigvals(a))
    consistent = vehicle.with_overrides({"hull.munk": True})
    got = np.sort_complex(np.linalg.eigvals(pectoral_fin(consistent).A))
    assert munk_mw == pytest.approx(113.10, abs=0.01)
    assert got == pytest.approx(expected, rel=1e-3, abs=1e-4)
    assert got.real.max() == pytest.approx(3.86, abs=0.01)


def test_munk_off_leaves_the_default_model(vehicle):
    off = vehicle.with_overrides({"hull.munk": False})
    assert np.array_equal(pectoral_fin(off).A, pectoral_fin(vehicle).A)
    assert np.array_equal(dorsal_fin(off).A, dorsal_fin(vehicle).A)
    # the yaw Munk moment N_v = -(X_udot - Y_vdot) U = -113.10 destabilises sway-yaw too
    on = dorsal_fin(vehicle.with_overrides({"hull.munk": True}))
    assert np.linalg.eigvals(on.A).real.max() > 1.0


def test_analyze_reports_stability_with_and_without_munk(run_cli):
    code, out, _ = run_cli("analyze", "--json")
    assert code == 0
    munk = json.loads(out)["munk"]
    assert munk["vehicle_file"] is False
    assert munk["without"]["pectoral"]["asymptotically_stable"]
    assert not munk["with"]["pectoral"]["asymptotically_stable"]
    assert not munk["with"]["dorsal"]["asymptotically_stable"]
