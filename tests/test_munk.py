"""The consistent-hull options: Munk moment and added-mass cross terms (hull.munk), fins' lift
(hull.fin_lift)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvtune.errors import ConfigError
from auvtune.model import dorsal_fin, pectoral_fin
from auvtune.model.hull import fin_lift_terms
from auvtune.model.vehicle import default_vehicle_path, load_vehicle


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


LIFT = {"hull.munk": True, "hull.fin_lift": True}


def test_fin_lift_slope_and_terms_match_a_hand_calculation(vehicle):
    """Helmbold's slope 2 pi A / (2 + sqrt(A^2 + 4)) (Anderson, Fundamentals of Aerodynamics,
    Ch. 5) with A = 0.0976 / 0.0718 = 1.3593 gives 1.9331 1/rad; a pair of fins has
    S = 2 x 0.0718 x 0.0976 = 0.014015 m^2. At U = 2.57 m/s, k = 1/2 rho S a U
    = 500 x 0.014015 x 1.9331 x 2.57 = 34.81 kg/s. A fin at x_f meets the cross-flow
    w - x_f q (v + x_f r), so Z = -k (w - x_f q), M = -x_f Z, Y = -k (v + x_f r), N = x_f Y:
    pectoral (x_f = 0.075 m) Z_w = -34.81, Z_q = M_w = +2.611, M_q = -0.1958;
    dorsal (x_f = -0.3 m) Y_v = -34.81, Y_r = N_v = +10.44, N_r = -3.133."""
    aspect = 0.0976 / 0.0718
    slope = 2 * np.pi * aspect / (2 + np.sqrt(aspect**2 + 4))
    assert slope == pytest.approx(1.9331, abs=1e-4)
    for fin in (vehicle.pectoral_fin, vehicle.dorsal_fin):
        assert fin.lift_slope == pytest.approx(slope, abs=1e-4)
        assert fin.lift_area == pytest.approx(2 * 0.0718 * 0.0976, rel=1e-4)
    k = 500 * 0.014015 * 1.9331 * 2.57
    expected = {"Z_w": -k, "Z_q": k * 0.075, "M_w": k * 0.075, "M_q": -k * 0.075**2,
                "Y_v": -k, "Y_r": k * 0.3, "N_v": k * 0.3, "N_r": -k * 0.09}
    got = fin_lift_terms(vehicle.with_overrides(LIFT))
    assert got == pytest.approx(expected, rel=1e-9)
    assert got["M_w"] == pytest.approx(2.611, abs=1e-3)
    assert got["N_r"] == pytest.approx(-3.133, abs=1e-3)
    assert fin_lift_terms(vehicle) == dict.fromkeys(expected, 0.0)  # off by default


def _hand_heave_pitch(z_w, z_q, m_w, m_q):
    """A of heave-pitch-theta from the default hull numbers plus the given extra terms."""
    m, x_g, u = 56.549, 0.075, 2.57
    mass = np.array([[56.549 + 48.618, -m * x_g], [-m * x_g, 4.3260 + 2.6299]])
    forces = np.array([[-5.2583 + z_w, m * u + z_q, 0.0],
                       [m_w, -14.056 + m_q - m * x_g * u, -m * 9.81 * 0.02]])
    a = np.zeros((3, 3))
    a[:2] = np.linalg.solve(mass, forces)
    a[2, 1] = 1.0
    return a


def test_munk_and_fin_lift_heave_pitch_eigenvalues_match_a_hand_calculation(vehicle):
    """The Munk terms Z_q = 11.853, M_w = 113.10 (test above) plus the pectoral lift terms of
    the hand calculation above; eigenvalues by numpy from those numbers alone. The fins at
    the centre of gravity take only 0.17 1/s off the Munk divergence: still +3.69 1/s."""
    k = 500 * 0.014015 * 1.9331 * 2.57
    hand = _hand_heave_pitch(-k, 4.612 * 2.57 + k * 0.075, 44.006 * 2.57 + k * 0.075,
                             -k * 0.075**2)
    expected = np.sort_complex(np.linalg.eigvals(hand))
    got = np.sort_complex(np.linalg.eigvals(pectoral_fin(vehicle.with_overrides(LIFT)).A))
    assert got == pytest.approx(expected, rel=1e-3, abs=1e-4)
    assert got.real.max() == pytest.approx(3.69, abs=0.01)
    # lift alone (no Munk) keeps the heave-pitch subsystem stable
    alone = pectoral_fin(vehicle.with_overrides({"hull.fin_lift": True}))
    assert np.linalg.eigvals(alone.A).real.max() < 0


@pytest.mark.parametrize("x_cp", [-0.6, -0.3, 0.0, 0.3, 0.6])
def test_no_fin_position_on_the_hull_balances_the_munk_moment(vehicle, x_cp):
    """Static balance needs k x_f = -113.10 N*s, x_f = -113.10 / 34.81 = -3.25 m, aft of the
    1.2 m hull's tail (-0.6 m): wherever the fins sit on the hull, Munk + lift diverges."""
    placed = vehicle.with_overrides({**LIFT, "pectoral_fin.x_cp": x_cp,
                                     "dorsal_fin.x_cp": x_cp})
    assert np.linalg.eigvals(pectoral_fin(placed).A).real.max() > 1.0
    assert np.linalg.eigvals(dorsal_fin(placed).A).real.max() > 1.0


def test_analyze_reports_munk_with_fin_lift(run_cli):
    code, out, _ = run_cli("analyze", "--json")
    assert code == 0
    munk = json.loads(out)["munk"]
    assert munk["vehicle_file_fin_lift"] is False
    poles = np.array(munk["with_fin_lift"]["pectoral"]["poles"])
    assert poles[:, 0].max() == pytest.approx(3.69, abs=0.01)
    assert not munk["with_fin_lift"]["dorsal"]["asymptotically_stable"]
    code, text, _ = run_cli("analyze")
    assert "with Munk + fin lift, pectoral: UNSTABLE" in text


def test_fin_lift_entries_are_optional(tmp_path):
    """A vehicle file without the fin-lift entries loads with no lift; the switch on such a
    file adds nothing, and an out-of-range slope (above thin-airfoil theory's 2 pi) is refused."""
    names = {"fin_lift", "lift_area", "lift_slope", "x_cp"}
    text = default_vehicle_path().read_text(encoding="utf-8")
    kept = [line for line in text.splitlines() if line.split("=")[0].strip() not in names]
    path = tmp_path / "old.toml"
    path.write_text("\n".join(kept) + "\n", encoding="utf-8")
    old = load_vehicle(path)
    assert old.hull.fin_lift is False and old.sources["pectoral_fin.lift_slope"] == "default"
    assert set(fin_lift_terms(old.with_overrides({"hull.fin_lift": True})).values()) == {0.0}
    with pytest.raises(ConfigError, match="lift_slope"):
        old.with_overrides({"dorsal_fin.lift_slope": 7.0})
