"""Reference tests whose oracle is independent of the code under test.

Each test builds its expected value from a textbook formula or from python-control written
out here, never from auvtune's own helpers: a formula that is wrong in every copy inside
auvtune fails these tests. They pin what a mutation sample of the core code found unpinned:
the sign of the PID's numerator in the continuous closed loop, stability exactly on the unit
circle, a NaN margin, the delay margin of a loop with several gain crossovers, files at
exactly the size limit, and the hull's hoop-yield depth.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from auvtune import limits
from auvtune.analysis.stress import MATERIALS, assess_stress
from auvtune.errors import ConfigError
from auvtune.files import read_text
from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant, build_loop, closed_loop_poles
from auvtune.loop.sampled import sampled_margins
from auvtune.model.vehicle import load_vehicle
from auvtune.tuning.constraints import Constraints, violation

FILTER = 20.0  # derivative filter N [rad/s], the schema's default


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def _textbook_pid(kp: float, ki: float, kd: float, n: float) -> ct.TransferFunction:
    """Parallel PID with a first-order derivative filter, Kp + Ki/s + Kd N s/(s + N)
    (Astrom and Hagglund, Advanced PID Control, 2006, Sec. 3.4), summed term by term."""
    s = ct.tf("s")
    return kp + ki / s + kd * n * s / (s + n)


@pytest.mark.parametrize("name", ["velocity", "roll", "pitch"])
@pytest.mark.parametrize("gains", [(40.0, 5.0, 2.0), (3.0, 0.2, 0.5), (120.0, 30.0, 0.1)])
def test_continuous_closed_loop_poles_solve_one_plus_cp(vehicle, name, gains):
    """Every reported pole p satisfies 1 + C(p) P(p) = 0, C the textbook PID and P the
    command-to-output channel evaluated here from the plant's matrices; and there are as
    many as the minimal loop's order (a sign error in C's numerator gives 1 - C P)."""
    loop = build_loop(vehicle, name)
    a, b, c = loop.plant.A, loop.plant.B[:, :1], loop.plant.C
    pid = _textbook_pid(*gains, FILTER)
    poles = closed_loop_poles(loop, PIDGains(*gains), FILTER)
    identity = np.eye(a.shape[0])
    for p in poles:
        plant = complex((c @ np.linalg.solve(p * identity - a, b))[0, 0])
        open_loop = complex(pid(p)) * plant
        assert abs(1.0 + open_loop) <= 1e-6 * (1.0 + abs(open_loop)), (name, gains, p)
    # at most the plant's order plus the PID's (an integrator and the filter)
    assert 1 <= poles.size <= a.shape[0] + 2


def _scalar_loop(a_d: float, dt: float = 0.1) -> LoopPlant:
    """A one-state loop plant whose ZOH discretisation has the pole ``a_d`` (> 0)."""
    plant = ct.ss([[math.log(a_d) / dt]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]])
    return LoopPlant(name="test", plant=plant, limit=1.0, command="u", output="y",
                     disturbance="d", units={"u": "-", "y": "-", "d": "-"}, wave_gain=0.0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the plant's pole at z = 1 itself
def test_a_closed_loop_pole_exactly_on_the_unit_circle_is_not_stable():
    """Zero gains leave the plant's own pole; at |z| = 1 exactly the loop is not
    asymptotically stable (Astrom and Wittenmark, Computer-Controlled Systems, Sec. 3.2)."""
    model = discretise(_scalar_loop(0.5), 0.1)
    model = type(model)(**{**model.__dict__, "ad": np.array([[1.0]])})
    margins = sampled_margins(model, PIDGains(0.0, 0.0, 0.0), FILTER)
    assert margins.spectral_radius == 1.0
    assert not margins.closed_loop_stable
    # just inside, it is
    inside = type(model)(**{**model.__dict__, "ad": np.array([[1.0 - 1e-12]])})
    assert sampled_margins(inside, PIDGains(0.0, 0.0, 0.0), FILTER).closed_loop_stable


@pytest.mark.parametrize("figure, limit", [("ms", "max_ms"), ("mt", "max_mt"),
                                           ("gain_margin_db", "min_gm_db"),
                                           ("phase_margin_deg", "min_pm_deg")])
def test_a_nan_figure_violates_its_constraint(figure, limit):
    """An undefined margin or peak is no evidence of a margin: it violates the constraint."""
    values = {"ms": 1.5, "mt": 1.2, "gain_margin_db": 10.0, "phase_margin_deg": 50.0}
    constraints = Constraints(max_ms=2.0, max_mt=1.5, min_gm_db=6.0, min_pm_deg=30.0)
    metrics = {key: np.array([value, value]) for key, value in values.items()}
    metrics[figure] = np.array([values[figure], np.nan])
    metrics["stable"] = np.array([True, True])
    metrics["spectral_radius"] = np.array([0.5, 0.5])
    total = violation(constraints, metrics)
    assert total[0] == 0.0
    assert total[1] > 0.0



def test_an_unstable_loop_with_an_undefined_radius_is_infeasible():
    """An unstable loop scores 1e4 times its spectral radius (docs/model.md, Constraints);
    one whose radius is undefined (NaN, or inf from overflowing gains) scores no less than
    one just outside the unit circle, never 0."""
    constraints = Constraints(max_ms=2.0)
    metrics = {"ms": np.array([1.5, 1.5, 1.5, 1.5]), "stable": np.array([False] * 4),
               "spectral_radius": np.array([1.0 + 1e-9, np.nan, np.inf, 3.0])}
    total = violation(constraints, metrics)
    assert total[0] == pytest.approx(1e4, rel=1e-6)
    assert total[3] == pytest.approx(3e4, rel=1e-12)
    assert total[1] >= total[0] and total[2] >= total[0]

def _resonant_loop() -> LoopPlant:
    """An integrator in series with a lightly damped zero pair (1.5 rad/s) below a lightly
    damped pole pair (2 rad/s), as a collocated flexible mode: with a proportional gain of
    0.5 its |L| crosses 1 three times (at 0.5 rad/s, then on either side of the resonance)."""
    s = ct.tf("s")
    pair = (s**2 + 2 * 0.01 * 1.5 * s + 2.25) / (s**2 + 2 * 0.01 * 2.0 * s + 4.0) * 4.0 / 2.25
    channel = ct.ss(pair / s)
    a, b, c = channel.A, channel.B, channel.C
    plant = ct.ss(a, np.hstack([b, b]), c, np.zeros((1, 2)))
    return LoopPlant(name="test", plant=plant, limit=1.0, command="u", output="y",
                     disturbance="d", units={"u": "-", "y": "-", "d": "-"}, wave_gain=0.0)


def test_delay_margin_is_the_smallest_over_several_gain_crossovers():
    """python-control's ``stability_margins(returnall=True)`` of the same sampled loop,
    written out here (ZOH plant by ``sample_system``, a proportional controller), gives every gain crossover; the delay margin is the least PM_i / w_i
    (Skogestad and Postlethwaite, Multivariable Feedback Control, Sec. 2.4.3)."""
    dt, kp = 0.05, 0.5
    loop = _resonant_loop()
    margins = sampled_margins(discretise(loop, dt), PIDGains(kp, 0.0, 0.0), FILTER)
    assert margins.closed_loop_stable

    plant = ct.sample_system(ct.ss(loop.plant.A, loop.plant.B[:, :1], loop.plant.C, 0), dt,
                             method="zoh")
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(kp * plant, returnall=True)
    wgc, pm = np.asarray(wgc), np.asarray(pm)
    assert wgc.size >= 3  # the case this test is for
    expected = min(math.radians(p % 360.0) / w for p, w in zip(pm, wgc, strict=True))
    assert margins.delay_margin_s == pytest.approx(expected, rel=1e-6)
    # the phase margin reported is the one smallest in magnitude, at its own crossover
    i = int(np.argmin(np.abs(pm)))
    assert margins.phase_margin_deg == pytest.approx(pm[i], rel=1e-6)
    assert margins.crossover_rad_s == pytest.approx(wgc[i], rel=1e-6)


def test_a_file_of_exactly_the_limit_is_read_and_one_byte_more_is_refused(tmp_path):
    limit = 4096
    exact = tmp_path / "exact.toml"
    exact.write_bytes(b"#" * (limit - 1) + b"\n")
    assert len(read_text(exact, "config file", limit=limit)) == limit
    over = tmp_path / "over.toml"
    over.write_bytes(b"#" * limit + b"\n")
    with pytest.raises(ConfigError, match="config file"):
        read_text(over, "config file", limit=limit)
    assert limits.MAX_TEXT_FILE_BYTES > limit  # the default limit is not what is tested here


def test_hoop_yield_depth_by_hand(vehicle):
    """Thin-walled cylinder: hoop stress p D / (2 t) (Roark's Formulas for Stress and
    Strain, 7th ed., Table 13.1 case 1b) reaches the allowable stress where the static head
    plus the dynamic pressure of the flow, rho g h + rho U^2 / 2, equals 2 t sigma / D."""
    rho = vehicle.environment.water_density
    g = vehicle.environment.gravity
    speed = vehicle.environment.cruise_speed
    d, t = vehicle.hull.diameter, vehicle.hull.wall_thickness
    sigma = MATERIALS["aluminium"].allowable_min_mpa * 1e6
    expected = (2 * t * sigma / d - 0.5 * rho * speed**2) / (rho * g)
    report = assess_stress(vehicle, depth=10.0, speed=speed, current=0.0, material="aluminium")
    assert report.modes["hull_hoop_yield"].failure_depth_m == pytest.approx(expected, rel=1e-12)
    # at that depth the hull's hoop stress is the allowable one
    at_failure = assess_stress(vehicle, depth=expected, speed=speed, current=0.0,
                               material="aluminium")
    assert at_failure.part_stress_mpa["hull"] == pytest.approx(sigma / 1e6, rel=1e-12)
