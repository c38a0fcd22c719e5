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
    loop = build_loop(vehicle, loop_name)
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
