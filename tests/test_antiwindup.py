"""Saturation and clamping anti-windup of the batched simulator against an independent
plain-Python loop, for all three loops.

The reference here shares nothing with auvtune.sim.simulate but the loop plant: it
discretises the full continuous plant itself (zero-order hold through the matrix
exponential of ``[[A, B], [0, 0]] dt``, Franklin, Powell & Workman, Digital Control of
Dynamic Systems, Sec. 4.3), and steps the PID by the equations documented in
auvtune.loop.pid, one sample at a time:

    e_k = r_k - y_k
    u_k = Kp e_k + Ki I_k + Kd N (e_k - f_k)
    f_(k+1) = a f_k + (1 - a) e_k,  a = exp(-N dt)      (filter, exact)
    v_k = clip(u_k, -limit, limit)
    I_(k+1) = I_k + e_k dt, unless v_k != u_k and e_k pushes u_k further out (e_k u_k > 0)
    x_(k+1) = Ad x_k + Bd [v_k, d_k],  y_(k+1) = C x_(k+1)
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.settings import ScenarioSettings
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import simulate_batch

DT, N = 0.05, 20.0


def _zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    phi = scipy.linalg.expm(block * dt)
    return phi[:n, :n], phi[:n, n:]


def plain_loop(loop, gains, reference, disturbance, *, clamp=True):
    """Outputs and (saturated) commands of one run, stepped as the module docstring says."""
    a_d, b_d = _zoh(np.asarray(loop.plant.A), np.asarray(loop.plant.B), DT)
    c = np.asarray(loop.plant.C)[0]
    kp, ki, kd = gains
    decay = math.exp(-N * DT)
    x = np.zeros(a_d.shape[0])
    y = integral = filtered = 0.0
    outputs, commands = [], []
    for r, d in zip(reference, disturbance, strict=True):
        e = r - y
        u = kp * e + ki * integral + kd * N * (e - filtered)
        v = min(max(u, -loop.limit), loop.limit)
        if not clamp or v == u or e * u <= 0:
            integral += e * DT
        filtered = decay * filtered + (1 - decay) * e
        outputs.append(y)
        commands.append(v)
        x = a_d @ x + b_d @ np.array([v, d])
        y = float(c @ x)
    return np.array(outputs), np.array(commands)


def _case(vehicle, loop_name):
    loop = build_loop(vehicle, loop_name, inner="placement")  # the paper's loop
    # velocity: a current step at 20 s on top of the speed step; roll, pitch: a 5 deg step
    current = 1.5 if loop_name == "velocity" else None
    spec = ScenarioSettings(horizon=40.0, dt=DT, current=current, current_time=20.0)
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(0))
    baseline = imc_baseline(loop).as_array()
    # the baseline, and gains large enough to hold the command at its limit for a while
    return loop, scenarios, np.array([baseline, 5 * baseline, [20 * baseline[0],
                                                                 10 * baseline[1], 0.0]])


@pytest.mark.parametrize("loop_name", ["velocity", "roll", "pitch"])
def test_saturated_loop_with_clamping_matches_the_plain_loop(vehicle, loop_name):
    loop, scenarios, gains = _case(vehicle, loop_name)
    batched = simulate_batch(discretise(loop, DT), gains, scenarios, filter_bandwidth=N,
                             saturate=True, record=True)
    saturated_somewhere = windup_matters = False
    for i, row in enumerate(gains):
        for s in range(len(scenarios.names)):
            y, v = plain_loop(loop, row, scenarios.reference[s], scenarios.disturbance[s])
            # the two realisations (minimal Schur form vs the full plant) differ by rounding,
            # ~1e-8 of the output's scale after 800 samples; the command sees that through
            # the PID's gain on the error, kp + kd N
            scale_y = np.abs(y).max()
            tolerance_u = (row[0] + row[2] * N) * 1e-8 * scale_y
            np.testing.assert_allclose(batched.outputs[i, s], y, rtol=0, atol=1e-8 * scale_y)
            np.testing.assert_allclose(batched.controls[i, s], v, rtol=0, atol=tolerance_u)
            saturated_somewhere |= bool(np.any(np.abs(v) == loop.limit))
            y_windup, _ = plain_loop(loop, row, scenarios.reference[s],
                                     scenarios.disturbance[s], clamp=False)
            windup_matters |= bool(np.abs(y_windup - y).max() > 1e-3 * scale_y)
    # the cases exercise what they guard: the limit is reached, and without clamping the
    # integrator would wind up and change the response
    assert saturated_somewhere and windup_matters


def plain_flown_loop(loop, gains, reference, disturbance, noise, *, lower, upper, latency,
                     tracking_time, antiwindup):
    """The controller as flown, one sample at a time (docs/model.md, "The sampled
    controller"; back-calculation: Astrom & Hagglund, Advanced PID Control, 2006, Sec. 3.5):

        y_m = y + n,  e_m = r - y_m
        v = Kp e_m + z + Kd N (e_m - f)
        u = clip(v, lower, upper)
        backcalc: z += dt (Ki e_m + (u - v) / Tt)
        clamp:    z += Ki dt e_m unless (v > upper and e_m > 0) or (v < lower and e_m < 0)
        f = a f + (1 - a) e_m
        the plant receives the u of ``latency`` samples before (0 before the first)
    """
    a_d, b_d = _zoh(np.asarray(loop.plant.A), np.asarray(loop.plant.B), DT)
    c = np.asarray(loop.plant.C)[0]
    kp, ki, kd = gains
    decay = math.exp(-N * DT)
    x = np.zeros(a_d.shape[0])
    y = z = filtered = 0.0
    line = [0.0] * latency
    outputs, commands = [], []
    for r, d, n in zip(reference, disturbance, noise, strict=True):
        e = r - (y + n)
        v = kp * e + z + kd * N * (e - filtered)
        u = min(max(v, lower), upper)
        if antiwindup == "backcalc":
            z += DT * (ki * e + (u - v) / tracking_time)
        elif not ((v > upper and e > 0) or (v < lower and e < 0)):
            z += ki * DT * e
        filtered = decay * filtered + (1 - decay) * e
        outputs.append(y)
        commands.append(u)
        line.append(u)
        applied = line.pop(0)
        x = a_d @ x + b_d @ np.array([applied, d])
        y = float(c @ x)
    return np.array(outputs), np.array(commands)


@pytest.mark.parametrize("antiwindup", ["backcalc", "clamp"])
@pytest.mark.parametrize("loop_name", ["velocity", "roll", "pitch"])
def test_flown_loop_matches_the_plain_loop(vehicle, loop_name, antiwindup):
    """Asymmetric limits (velocity: [0, 127] N, the fin cannot reverse), two samples of
    latency, sensor noise, back-calculation or clamping: the batched kernel and the plain
    loop step the same controller."""
    loop = build_loop(vehicle, loop_name, flown=True)
    lower, upper = loop.lower, loop.upper
    assert (lower, upper) == ((0.0, 127.0) if loop_name == "velocity" else (lower, -lower))
    current = 3.5 if loop_name == "velocity" else None  # above the speed: needs reverse thrust
    spec = ScenarioSettings(horizon=40.0, dt=DT, current=current, current_time=20.0)
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(0), noise_std=1e-3)
    baseline = imc_baseline(loop).as_array()
    gains = np.array([baseline, 5 * baseline])
    batched = simulate_batch(discretise(loop, DT, 2), gains, scenarios, filter_bandwidth=N,
                             saturate=True, record=True, antiwindup=antiwindup,
                             tracking_time=0.3)
    hit = {"lower": False, "upper": False}
    for i, row in enumerate(gains):
        for s in range(len(scenarios.names)):
            y, u = plain_flown_loop(loop, row, scenarios.reference[s],
                                    scenarios.disturbance[s], scenarios.noise[s],
                                    lower=lower, upper=upper, latency=2, tracking_time=0.3,
                                    antiwindup=antiwindup)
            # rounding of the two realisations, ~1e-8 of the output's scale (see above);
            # clamping is discontinuous where v is within rounding of a limit (an
            # integration step taken or not), which the roll loop meets: 1e-7 there
            scale_y = np.abs(y).max() * (10.0 if antiwindup == "clamp" else 1.0)
            tolerance_u = (row[0] + row[2] * N) * 1e-8 * scale_y + 1e-9 * (upper - lower)
            np.testing.assert_allclose(batched.outputs[i, s], y, rtol=0, atol=1e-8 * scale_y)
            np.testing.assert_allclose(batched.controls[i, s], u, rtol=0, atol=tolerance_u)
            hit["lower"] |= bool(np.any(u == lower))
            hit["upper"] |= bool(np.any(u == upper))
    assert hit["upper"] and (hit["lower"] or loop_name != "velocity")


@pytest.fixture(scope="module")
def velocity_optimum():
    """The default velocity run's problem and GA gains (``auvtune velocity --current 0.1-4``)."""
    from auvtune.model.vehicle import load_vehicle
    from auvtune.settings import run_settings
    from auvtune.tuning.tune import tune

    settings = run_settings(loop="velocity", scenario={"current": "0.1-4"})
    result = tune(load_vehicle(), settings)
    gains = result.gains.set_index("source").loc["ga", ["kp", "ki", "kd"]].to_numpy(float)
    return settings, gains


def _line_costs(settings, gains):
    from auvtune.model.vehicle import load_vehicle
    from auvtune.sim.cost import combine_costs
    from auvtune.tuning.problem import tuning_problem

    problem = tuning_problem(load_vehicle(), settings)
    direction = np.array([0.6, -0.8, 0.3])  # no gain left out
    steps = (np.arange(1000) - 500) * 1e-9  # relative
    line = gains[None, :] * (1.0 + steps[:, None] * direction[None, :])
    return combine_costs(problem.evaluate(line)[1]["itae"], settings.combine)


def test_cost_is_continuous_in_the_gains_through_the_default_optimum(velocity_optimum):
    """Back-calculation (the default): along a line through the default velocity optimum,
    1000 gain sets 1e-9 apart (relative), the ITAE moves by far less than 1e-6 (relative)
    from one to the next; a cost that hinges on which side of the limit one sample's
    command falls would jump there."""
    settings, gains = velocity_optimum
    assert settings.antiwindup == "backcalc"
    itae = _line_costs(settings, gains)
    assert np.isfinite(itae).all()
    jumps = np.abs(np.diff(itae)) / itae[:-1]
    assert jumps.max() <= 1e-6


def test_clamping_jumps_where_back_calculation_does_not():
    """Where one sample's command crosses the limit with the error pushing outwards, the
    clamping rule integrates or not: the cost jumps for an arbitrarily small change of the
    gains. The crossing is found by bisection along a line (clamping); 1000 gain sets 1e-9
    apart around it jump by more than 1e-3 under clamping, by less than 1e-6 under
    back-calculation."""
    from auvtune.model.vehicle import load_vehicle
    from auvtune.settings import run_settings
    from auvtune.tuning.problem import tuning_problem

    start, direction = np.array([234.9, 194.4, 31.72]), np.array([0.6, -0.8, 0.3])

    def costs(antiwindup, steps):  # on the linear drag, where the jump was measured
        settings = run_settings(loop="velocity", controller={"antiwindup": antiwindup},
                                scenario={"current": 0.1, "horizon": 60.0,
                                          "current_time": 30.0}, surge_drag="linear")
        line = start[None, :] * (1.0 + np.asarray(steps)[:, None] * direction[None, :])
        return tuning_problem(load_vehicle(), settings).evaluate(line)[1]["itae"][:, 0]

    coarse = np.linspace(0.0, 0.2, 4001)
    itae = costs("clamp", coarse)
    at = int(np.argmax(np.abs(np.diff(itae)) / itae[:-1]))
    low, high = coarse[at], coarse[at + 1]
    for _ in range(40):  # keep the half that holds the jump
        middle = 0.5 * (low + high)
        values = costs("clamp", [low, middle, high])
        low, high = (low, middle) if abs(values[1] - values[0]) > abs(values[2] - values[1]) \
            else (middle, high)
    line = 0.5 * (low + high) + (np.arange(1000) - 500) * 1e-9
    for antiwindup, expected in (("clamp", True), ("backcalc", False)):
        values = costs(antiwindup, line)
        jumps = np.abs(np.diff(values)) / values[:-1]
        assert bool(jumps.max() > 1e-3) is expected, antiwindup
        assert jumps.max() > 1e-3 or jumps.max() <= 1e-6
