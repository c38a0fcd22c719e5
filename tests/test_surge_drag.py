"""The velocity loop's surge drag as flown (auvtune.loop.surge_drag): the quadratic drag's
correction to the linear secant X_u, in the compiled kernel and in the Python open loop,
and the paper's linear drag under --idealised."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.loop.surge_drag import surge_drag_of
from auvtune.model.nonlinear import nonlinear_model
from auvtune.settings import RunSettings
from auvtune.sim.simulate import Scenarios, held_command_response, simulate_batch

# the paper's CFD bare-hull drag at cruise (Sec. 2): 26.14 N at U = 2.57 m/s
CFD_DRAG, CRUISE = 26.14, 2.57


def test_the_correction_vanishes_at_cruise_and_matches_the_cfd_drag_at_0_52_m_s(vehicle):
    """At the cruise water speed the secant and the quadratic drag are both the CFD drag:
    no correction. At 0.52 m/s (a 2.05 m/s current from astern at cruise) the secant gives
    26.14 (0.52 / 2.57) = 5.289 N and the quadratic drag 26.14 (0.52 / 2.57)^2 = 1.070 N: the
    correction is the difference, 4.219 N of less drag (the file's X_u and X_u|u| are the
    CFD drag rounded to 5 digits). It is the nonlinear model's own drag minus X_u u_r."""
    drag = surge_drag_of(vehicle)
    assert drag.force(CRUISE) == pytest.approx(0.0, abs=1e-12 * CFD_DRAG)
    assert drag.force(-CRUISE) == pytest.approx(0.0, abs=1e-12 * CFD_DRAG)
    ratio = 0.52 / CRUISE
    assert drag.force(0.52) == pytest.approx(CFD_DRAG * (ratio - ratio**2), rel=2e-4)
    assert drag.force(0.52) == pytest.approx(4.219, abs=1e-3)
    model = nonlinear_model(vehicle)
    speeds = np.linspace(-4.0, 4.0, 17)
    own = model.linear_damping[0, 0] * speeds + model.quadratic_damping[0] * np.abs(
        speeds) * speeds
    np.testing.assert_allclose(drag.force(speeds), own - vehicle.hull.X_u * speeds,
                               atol=1e-12 * CFD_DRAG)


def test_a_linear_hull_has_no_correction(vehicle):
    from dataclasses import replace

    linear = replace(vehicle, hull=replace(vehicle.hull, X_u_abs_u=0.0))
    assert surge_drag_of(linear) is None
    assert build_loop(linear, "velocity", quadratic_drag=True).surge_drag is None
    assert build_loop(vehicle, "roll", quadratic_drag=True).surge_drag is None


def _coasting(vehicle, quadratic: bool):
    """The velocity loop with the command held at zero (no thrust), from rest, in a 1 m/s
    current from astern: the kernel's speed (zero gains) and the Python open loop's."""
    model = discretise(build_loop(vehicle, "velocity", flown=True, quadratic_drag=quadratic),
                       0.05, latency=1)
    time = np.arange(801) * 0.05
    current = np.ones((1, time.size))
    scenarios = Scenarios(time=time, reference=np.zeros((1, time.size)), disturbance=current,
                          names=["current"], error_bound=1e3, current=current)
    kernel = simulate_batch(model, np.zeros((1, 3)), scenarios, filter_bandwidth=20.0,
                            record=True).outputs[0, 0]
    return time, kernel, held_command_response(model, 0.0, scenarios)[0]


def test_a_coasting_vehicle_follows_the_quadratic_drag(vehicle):
    """No thrust, at rest in a 1 m/s current from astern: the current's drag pushes the
    hull up to the current's speed by (m - X_udot) du/dt = X(u - u_c), the nonlinear
    model's drag (integrated here by scipy). The kernel holds the correction over each
    0.05 s sample: a lag of half a sample on a speed that changes by at most 0.065 m/s per
    second, 2e-3 m/s at most; the linear secant alone would reach 0.999 m/s in the 40 s
    (10.17 / 61.16 1/s), the quadratic drag 0.72 m/s."""
    time, kernel, python = _coasting(vehicle, quadratic=True)
    np.testing.assert_allclose(kernel, python, atol=1e-12)
    model = nonlinear_model(vehicle)
    mass = vehicle.hull.mass - vehicle.hull.X_udot

    def surge(_, u):
        u_r = u - 1.0
        return (model.linear_damping[0, 0] * u_r
                + model.quadratic_damping[0] * np.abs(u_r) * u_r) / mass

    exact = solve_ivp(surge, (0.0, time[-1]), [0.0], t_eval=time, rtol=1e-10,
                      atol=1e-12).y[0]
    np.testing.assert_allclose(kernel, exact, atol=2e-3)
    assert exact[-1] == pytest.approx(0.72, abs=0.01)
    _, linear, _ = _coasting(vehicle, quadratic=False)
    assert linear[-1] > 0.99  # the secant's drag, five times the quadratic one at low speed


def test_the_default_run_simulates_the_quadratic_drag_and_idealised_the_linear(vehicle):
    """The as-flown default, the paper's linear drag with --idealised whatever the field
    says (the idealised golden runs keep their numbers), and ``linear`` on request."""
    from auvtune.tuning.problem import run_loop

    assert RunSettings(loop="velocity").quadratic_drag
    assert not RunSettings(loop="velocity", idealised=True).quadratic_drag
    assert not RunSettings(loop="velocity", surge_drag="linear").quadratic_drag
    assert run_loop(vehicle, RunSettings(loop="velocity")).surge_drag is not None
    assert run_loop(vehicle, RunSettings(loop="velocity", idealised=True,
                                         surge_drag="quadratic")).surge_drag is None


def test_the_scenarios_carry_the_current_without_the_waves(vehicle):
    """The drag's water speed is u - u_c: the waves' surge force, which the velocity loop's
    disturbance carries as an equivalent current, is no flow past the hull."""
    from auvtune.tuning.problem import run_loop, run_scenarios

    settings = RunSettings(loop="velocity", scenario={"current": "1", "wave": True,
                                                      "horizon": 20.0, "current_time": 10.0})
    scenarios = run_scenarios(run_loop(vehicle, settings), vehicle, settings)
    step = (scenarios.time >= 10.0).astype(float)
    np.testing.assert_array_equal(scenarios.current,
                                  np.broadcast_to(step, scenarios.current.shape))
    assert not np.array_equal(scenarios.disturbance, scenarios.current)


def test_robust_tunings_perturbed_vehicles_have_their_own_surge_drag(vehicle):
    """Robust tuning's perturbed plants simulate the drag as the nominal one does, each
    with its own secant X_u (perturbed) and the file's X_u|u|; none under --idealised."""
    from auvtune.settings import RobustTuningSettings
    from auvtune.tuning.problem import run_loop, run_model
    from auvtune.tuning.robust import robust_plants

    for idealised in (False, True):
        settings = RunSettings(loop="velocity", idealised=idealised)
        nominal = run_model(run_loop(vehicle, settings), settings)
        plants = robust_plants(vehicle, "velocity", settings.inner_loop,
                               RobustTuningSettings(samples=3), 0, nominal)
        drags = [model.surge_drag for model in plants.models]
        if idealised:
            assert drags == [None] * 4
            continue
        assert [d.X_u for d in drags[1:]] == [v.hull.X_u for v in plants.vehicles]
        assert {d.X_u_abs_u for d in drags} == {vehicle.hull.X_u_abs_u}
