"""The caudal fin's matrices against Theodorsen's lift and moment for prescribed harmonic
plunge and pitch (Theodorsen, NACA Report 496, 1935; Bisplinghoff, Ashley and Halfman,
Aeroelasticity, 1955, Sec. 5-6), written out here in Theodorsen's own notation.

The fin's frequency response gives the actuator force and torque that hold a prescribed
motion ``Z = Z0 exp(i w t)``, ``alpha = alpha0 exp(i w t)``; the fin's own rigid-body
equations (docs/model.md, Eqs. 16-17) then give the hydrodynamic lift and moment the model
applies. Theodorsen's are those of a foil of half chord ``a`` plunging ``h = -Z`` (positive
down) at its pivot, ``a_h = b / a`` half chords aft of mid-chord, and pitching ``alpha``
nose up, with the exact ``C(k)`` from Hankel functions. docs/model.md says the moment is
taken about mid-chord, where the fin's mass centre is (Eq. 16's ``Zddot + b alphaddot``):
Theodorsen's moment about the pivot is moved there here, ``M_mid = M_pivot - a_h a L``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import hankel2

from auvtune.model.caudal import caudal_fin
from auvtune.model.vehicle import load_vehicle

# the approximation's worst |C_approx(ik) - C(k)| over the fins' range 0 < k <= 1.031
# (docs/model.md, "Theodorsen approximation")
APPROXIMATION_ERROR = 0.022
REDUCED_FREQUENCIES = (0.05, 0.2, 0.5, 1.0)
MOTIONS = {"plunge": (0.01, 0.0), "pitch": (0.0, 0.1), "both": (0.01, 0.1 * np.exp(0.7j))}


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def theodorsen_c(k: float) -> complex:
    """C(k) = H1(k) / (H1(k) + i H0(k)), Hankel functions of the second kind."""
    h1, h0 = hankel2(1, k), hankel2(0, k)
    return complex(h1 / (h1 + 1j * h0))


def rational_c(vehicle, k: float) -> complex:
    """The vehicle file's rational approximation (paper Eq. 20) at i k, summed here."""
    t, s = vehicle.theodorsen, 1j * k
    return ((t.a3 * s**3 + t.a2 * s**2 + t.a1 * s + t.a0)
            / (s**3 + t.b2 * s**2 + t.b1 * s + t.b0))


def theodorsen_loads(vehicle, omega: float, z0: complex, alpha0: complex, c: complex):
    """Lift (positive in +Z) [N], moment about the pivot and about mid-chord (nose up)
    [N*m] on the whole span, Theodorsen's per unit span times the span (strip theory)."""
    fin, rho = vehicle.caudal_fin, vehicle.environment.water_density
    u, b, span = vehicle.environment.cruise_speed, fin.half_chord, fin.span
    ah = fin.pivot_offset / b
    s = 1j * omega
    hd, hdd = -s * z0, -s * s * z0  # h = -Z
    al, ald, aldd = alpha0, s * alpha0, s * s * alpha0
    w34 = hd + u * al + b * (0.5 - ah) * ald  # downwash at three-quarter chord
    lift = (np.pi * rho * b**2 * (hdd + u * ald - b * ah * aldd)
            + 2 * np.pi * rho * u * b * c * w34)
    pivot = (np.pi * rho * b**2 * (b * ah * hdd - u * b * (0.5 - ah) * ald
                                   - b**2 * (1 / 8 + ah**2) * aldd)
             + 2 * np.pi * rho * u * b**2 * (ah + 0.5) * c * w34)
    return span * lift, span * pivot, span * (pivot - ah * b * lift), span * w34


def model_loads(vehicle, omega: float, z0: complex, alpha0: complex):
    """Lift and moment the fin model applies while it moves as prescribed: the actuator
    input from its frequency response, then Eqs. 16-17 solved for L and M."""
    fin = vehicle.caudal_fin
    plant = caudal_fin(vehicle)
    s = 1j * omega
    response = np.linalg.solve(s * np.eye(plant.nstates) - plant.A, plant.B)[:2]  # Z, alpha
    force, torque = np.linalg.solve(response, np.array([z0, alpha0]))
    b = fin.pivot_offset
    lift = fin.mass * s**2 * (z0 + b * alpha0) - force
    moment = fin.inertia * s**2 * alpha0 - torque + b * force
    return lift, moment


def test_exact_theodorsen_function_against_its_table():
    """C(k) = F + iG from Hankel functions against the tabulated values (Bisplinghoff,
    Ashley and Halfman, Table 5-1, three decimals)."""
    for k, f, g in [(0.1, 0.832, -0.172), (0.5, 0.598, -0.151), (1.0, 0.539, -0.100)]:
        c = theodorsen_c(k)
        assert abs(c.real - f) < 1.5e-3 and abs(c.imag - g) < 1.5e-3, k


@pytest.mark.parametrize("k", REDUCED_FREQUENCIES)
@pytest.mark.parametrize("motion", MOTIONS)
def test_fin_loads_are_theodorsens_with_the_rational_c(vehicle, k, motion):
    """With the rational C of the vehicle file put into Theodorsen's formulas, the fin
    model's lift and mid-chord moment agree to rounding: this checks the matrices and the
    filter's realisation (docs/errata.md#E1), not the approximation."""
    z0, alpha0 = MOTIONS[motion]
    omega = k * vehicle.environment.cruise_speed / vehicle.caudal_fin.half_chord
    lift, _, mid, _ = theodorsen_loads(vehicle, omega, z0, alpha0, rational_c(vehicle, k))
    model_lift, model_moment = model_loads(vehicle, omega, z0, alpha0)
    assert abs(model_lift - lift) <= 1e-8 * abs(lift)
    assert abs(model_moment - mid) <= 1e-8 * abs(mid)


@pytest.mark.parametrize("k", REDUCED_FREQUENCIES)
@pytest.mark.parametrize("motion", MOTIONS)
def test_fin_loads_are_theodorsens_to_the_approximations_accuracy(vehicle, k, motion):
    """Against the exact C(k). Only the circulatory terms carry C, so the model may differ
    from Theodorsen by at most |dC| times their factor: 2 pi rho U a |w| on the lift and
    pi rho U a^2 |w| on the mid-chord moment (per unit span), |dC| <= 0.022 over the fins'
    range. The moment about the pivot is not what the model applies (it differs by more)."""
    fin, rho = vehicle.caudal_fin, vehicle.environment.water_density
    u, a = vehicle.environment.cruise_speed, fin.half_chord
    z0, alpha0 = MOTIONS[motion]
    omega = k * u / a
    lift, pivot, mid, w34 = theodorsen_loads(vehicle, omega, z0, alpha0, theodorsen_c(k))
    model_lift, model_moment = model_loads(vehicle, omega, z0, alpha0)
    lift_tolerance = 2 * np.pi * rho * u * a * abs(w34) * APPROXIMATION_ERROR
    moment_tolerance = np.pi * rho * u * a**2 * abs(w34) * APPROXIMATION_ERROR
    assert abs(model_lift - lift) <= lift_tolerance
    assert abs(model_moment - mid) <= moment_tolerance
    assert abs(model_moment - pivot) > 2 * moment_tolerance  # the point is told apart
    # and the tolerance is tight enough to tell the unsteady wake from none (C = 1)
    if k >= 0.2:
        quasi_lift, _, quasi_mid, _ = theodorsen_loads(vehicle, omega, z0, alpha0, 1.0)
        assert abs(quasi_lift - lift) > 2 * lift_tolerance
        assert abs(quasi_mid - mid) > 2 * moment_tolerance
