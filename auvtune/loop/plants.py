"""The three tuned loops (paper Sec. 6): which actuator drives which output, and its limit.

============  ==================  ===========  ==================  ========================
loop          plant               command      output              disturbance input
============  ==================  ===========  ==================  ========================
velocity      caudal (placed) +   F_a_cmd [N]  u [m/s]             u_c [m/s] (current)
              hull
roll          caudal (placed) +   tau_a_cmd    phi [rad]           K_wave [N*m] (waves)
              hull                [N*m]
pitch         pectoral            tau_M [N*m]  theta [rad]         M_wave [N*m] (waves)
============  ==================  ===========  ==================  ========================

The caudal fin is first closed by its inner loop (the vehicle file's ``caudal_fin.inner``
or ``--inner``: Sec. 4.2.1's pole placement by default, an LQR, or none, so that the PID
drives the applied force directly as Sec. 6.1 reads); the PID's output saturates at the
vehicle file's actuator limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from auvtune.errors import ConfigError
from auvtune.loop.pid import PIDGains, pid_transfer_function
from auvtune.loop.surge_drag import SurgeDrag, surge_drag_of
from auvtune.model import (
    PolePlacement,
    hull_surge_roll,
    inner_feedback,
    pectoral_fin,
    stabilised_caudal_fin,
)
from auvtune.model.linalg import minimal_realisation
from auvtune.model.vehicle import Vehicle
from auvtune.settings import LOOPS

__all__ = ["LOOPS", "PAPER_GAINS", "LoopPlant", "build_loop", "closed_loop_poles",
           "flown_limits"]


# Paper Eqs. 60-63, in the loops' actuator units (N or N*m per unit of output error).
# int x^2 dm / (m L^2) along a prolate spheroid of length L about its centre: the section
# area, hence the mass and the strip added mass (pi rho r(x)^2 per length), goes as
# 1 - (2x/L)^2, so int x^2 dm = m (L/2)^2 / 5 = m L^2 / 20 (the a^2 part of the spheroid's
# I_y = m (a^2 + b^2) / 5, Fossen 2021 Sec. 8.4.2); a uniform rod would give 1/12
SPHEROID_LENGTH_MOMENT = 1.0 / 20.0

PAPER_GAINS = {
    ("velocity", False): PIDGains(2.8879, 3.0501, 10.0419),  # Eq. 60, no disturbance
    ("velocity", True): PIDGains(5.789, 0.161, 17.516),  # Eq. 61, ocean current
    ("roll", True): PIDGains(78.35, 0.249, 131.53),  # Eq. 62, waves
    ("pitch", True): PIDGains(11.789, 4.04, 23.83),  # Eq. 63, waves
}


@dataclass(frozen=True)
class LoopPlant:
    """A SISO loop plant with one disturbance input.

    Attributes
    ----------
    name : str
    plant : control.StateSpace
        Inputs ``[command, disturbance]``, output ``[output]``, no feed-through.
    limit : float
        Actuator saturation, +-limit in the command's unit (the paper's symmetric limit).
    lower, upper : float or None
        The command's saturation as flown, ``[lower, upper]``, when it differs from
        ``+-limit`` (:func:`flown_limits`); ``None``: ``+-limit``.
    command, output, disturbance : str
        Signal names; ``units`` maps each to its unit.
    wave_gain : float
        Disturbance input per unit of the wave filter's output (``--wave-form paper``): a
        moment [N*m] for roll and pitch; for the velocity loop the current speed [m/s] whose
        drag equals the wave surge force, ``wave_surge_gain / -X_u`` (exact: both enter the
        surge equation alone).
    wave_inertia : float
        The mass that turns the waves' orbital acceleration into the disturbance
        (``--wave-form sea-state``, :meth:`sea_wave_gain`): velocity ``(m - X_udot) / -X_u``
        [s] (a surge force as an equivalent current), roll the dorsal fin's added mass times
        its lever arm about the hull axis [kg*m], pitch ``(m - Z_wdot) L^2 / 20`` [kg*m^2]
        (:data:`SPHEROID_LENGTH_MOMENT`).
    wave_slope : int
        1 if the load comes from the acceleration's gradient along the hull (pitch), else 0.
    gravity : float
        [m/s^2], for the deep-water wave number.
    surge_drag : SurgeDrag or None
        The velocity loop's quadratic surge drag as a correction to the secant ``X_u``
        (:mod:`auvtune.loop.surge_drag`), that the simulation adds; ``None``: the linear
        drag alone (the plant's matrices are the same either way).
    """

    name: str
    plant: ct.StateSpace
    limit: float
    command: str
    output: str
    disturbance: str
    units: dict[str, str]
    wave_gain: float
    wave_inertia: float = 0.0
    wave_slope: int = 0
    gravity: float = 9.81
    lower: float | None = None
    upper: float | None = None
    surge_drag: SurgeDrag | None = None

    @property
    def u_min(self) -> float:
        """The command's lower limit as the loop saturates it."""
        return -self.limit if self.lower is None else self.lower

    @property
    def u_max(self) -> float:
        """The command's upper limit as the loop saturates it."""
        return self.limit if self.upper is None else self.upper

    def sea_wave_gain(self, omega0: float, depth: float) -> float:
        """Disturbance per metre of surface elevation of a wave of frequency omega0 [rad/s].

        A body short against the wave feels the orbital acceleration ``omega0^2 eta
        e^(-k z)`` at depth z, ``k = omega0^2 / g``: as a Froude-Krylov plus added-mass
        (Morison inertia) force ``(m - X_udot) omega0^2 e^(-kz) eta`` in surge (head seas);
        in pitch, the acceleration varies along the hull by ``k x`` (long-wave expansion)
        and its moment about the centre, with the inertia distributed as the spheroid's
        sections, is ``(m - Z_wdot) k L^2 / 20 omega0^2 e^(-kz) eta``;
        in roll (beam seas), an axisymmetric hull feels none, and the dorsal fin's sway
        added mass ``pi rho a^2 s`` at its lever arm does.
        """
        k = omega0**2 / self.gravity
        return self.wave_inertia * omega0**2 * k**self.wave_slope * math.exp(-k * depth)

    def paper_gains(self, disturbed: bool) -> PIDGains | None:
        """The paper's gains for this loop and case, where it gives them."""
        return PAPER_GAINS.get((self.name, disturbed)) or PAPER_GAINS.get((self.name, True))


def flown_limits(vehicle: Vehicle, loop: str) -> tuple[float, float]:
    """The command's range ``[u_min, u_max]`` of a loop as the vehicle has it.

    The linear surge model is not a deviation about cruise: ``(m - X_udot) du/dt =
    X_u (u - u_c) + tau_X`` holds speed and thrust themselves, so the command's range is
    the fin's thrust range ``[min_thrust, max_thrust]`` mapped back through the inner
    loop's steady gain ``thrust_gain / max_force`` (a steady full command gives the Table 2
    thrust, :func:`auvtune.model.caudal.place_caudal_poles`), within ``+-max_force``:
    ``[0, 127] N`` for the shipped vehicle (the fin cannot reverse). Roll likewise maps
    ``+-max_roll_moment`` through ``roll_moment_gain / max_torque`` (within
    ``+-max_torque``); pitch keeps ``+-max_moment``.
    """
    fin = vehicle.caudal_fin
    if loop == "velocity":
        scale = fin.max_force / fin.thrust_gain
        return (max(-fin.max_force, fin.min_thrust * scale),
                min(fin.max_force, fin.max_thrust * scale))
    if loop == "roll":
        high = min(fin.max_torque, fin.max_roll_moment * fin.max_torque / fin.roll_moment_gain)
        return -high, high
    return -vehicle.pectoral_fin.max_moment, vehicle.pectoral_fin.max_moment


def build_loop(vehicle: Vehicle, loop: str, placement: PolePlacement | None = None,
               inner: str | None = None, flown: bool = False,
               quadratic_drag: bool = False) -> LoopPlant:
    """Assemble the plant of one loop from the plant factory.

    ``flown`` gives the command the vehicle's own range (:func:`flown_limits`) instead of
    the paper's symmetric ``+-limit``. ``placement`` fixes the caudal fin's inner loop (for
    example the nominal vehicle's when the coefficients are perturbed); by default it is
    computed for ``vehicle`` under the reading ``inner`` (``placement``, ``lqr`` or
    ``none``; the vehicle file's by default). ``quadratic_drag`` gives the velocity loop
    the hull's quadratic surge drag in simulation (:attr:`LoopPlant.surge_drag`).

    Raises
    ------
    ConfigError
        If ``loop`` is not one of :data:`LOOPS`.
    """
    if loop in ("velocity", "roll") and placement is None:
        placement = inner_feedback(vehicle, inner)
    h, dorsal = vehicle.hull, vehicle.dorsal_fin
    if loop == "velocity":
        parts = [stabilised_caudal_fin(vehicle, placement), hull_surge_roll(vehicle)]
        names = ("F_a_cmd", "u_c", "u")
        limit = vehicle.caudal_fin.max_force
        # X_u (u - u_c) + X_wave = X_u (u - u_c - X_wave / -X_u): a surge force as a current
        gain = vehicle.hull.wave_surge_gain / -vehicle.hull.X_u if vehicle.hull.X_u else 0.0
        inertia, slope = ((h.mass - h.X_udot) / -h.X_u if h.X_u else 0.0), 0
        units = {"F_a_cmd": "N", "u": "m/s", "u_c": "m/s"}
    elif loop == "roll":
        parts = [stabilised_caudal_fin(vehicle, placement), hull_surge_roll(vehicle)]
        names = ("tau_a_cmd", "K_wave", "phi")
        limit, gain = vehicle.caudal_fin.max_torque, vehicle.hull.wave_roll_gain
        rho = vehicle.environment.water_density
        added_mass = math.pi * rho * dorsal.half_chord**2 * dorsal.span
        inertia, slope = added_mass * (h.diameter / 2 + dorsal.span / 2), 0
        units = {"tau_a_cmd": "N*m", "phi": "rad", "K_wave": "N*m"}
    elif loop == "pitch":
        parts = [pectoral_fin(vehicle)]
        names = ("tau_M", "M_wave", "theta")
        limit, gain = vehicle.pectoral_fin.max_moment, vehicle.hull.wave_pitch_gain
        inertia, slope = (h.mass - h.Z_wdot) * h.length**2 * SPHEROID_LENGTH_MOMENT, 1
        units = {"tau_M": "N*m", "theta": "rad", "M_wave": "N*m"}
    else:
        raise ConfigError(f"unknown loop {loop!r}: expected one of {', '.join(LOOPS)}")
    command, disturbance, output = names
    lower, upper = flown_limits(vehicle, loop) if flown else (None, None)
    if flown and not lower < upper:
        raise ConfigError(f"the {loop} loop's command range [{lower:g}, {upper:g}] is empty: "
                          "check the vehicle file's caudal_fin thrust limits")
    plant = ct.interconnect(
        parts,
        inplist=[command, disturbance],
        inputs=[command, disturbance],
        outlist=[output],
        outputs=[output],
        name=f"{loop}_plant",
        check_unused=False,
    )
    return LoopPlant(
        name=loop,
        plant=ct.ss(plant),
        limit=limit,
        command=command,
        output=output,
        disturbance=disturbance,
        units=units,
        wave_gain=gain,
        wave_inertia=inertia,
        wave_slope=slope,
        gravity=vehicle.environment.gravity,
        lower=lower,
        upper=upper,
        surge_drag=surge_drag_of(vehicle) if quadratic_drag and loop == "velocity" else None,
    )


def closed_loop_poles(loop: LoopPlant, gains: PIDGains, filter_bandwidth: float) -> np.ndarray:
    """Poles [1/s] of the linear loop (continuous PID, no saturation) closed around the plant.

    The command-to-output channel is reduced to its minimal realisation first: modes the
    command cannot move or the output cannot see (the free fin's pitch angle under
    ``inner = "none"``, for one) are not the loop's.
    """
    a, b, c = minimal_realisation(loop.plant.A, loop.plant.B[:, :1], loop.plant.C)
    # a zero gain leaves a pole of C(s) cancelled by a zero (Ki = 0: s = 0): not the loop's
    pid = ct.ss(pid_transfer_function(gains, filter_bandwidth).minreal())
    closed = ct.feedback(ct.series(pid, ct.ss(a, b, c, np.zeros((1, 1)))), 1)
    return np.linalg.eigvals(closed.A)
