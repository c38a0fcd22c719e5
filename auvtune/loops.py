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

The caudal fin is first closed by its pole-placement loop (Sec. 4.2.1), so the PID acts on
a stable fin; its output saturates at the vehicle file's actuator limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct

from auvtune.errors import ConfigError
from auvtune.model import PolePlacement, hull_surge_roll, pectoral_fin, stabilised_caudal_fin
from auvtune.pid import PIDGains
from auvtune.vehicle import Vehicle

__all__ = ["LOOPS", "PAPER_GAINS", "LoopPlant", "build_loop"]

LOOPS = ("velocity", "roll", "pitch")

# Paper Eqs. 60-63, in the loops' actuator units (N or N*m per unit of output error).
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
        Actuator saturation, +-limit in the command's unit.
    command, output, disturbance : str
        Signal names; ``units`` maps each to its unit.
    wave_gain : float
        Disturbance input per unit of the wave filter's output: a moment [N*m] for roll and
        pitch; for the velocity loop the current speed [m/s] whose drag equals the wave surge
        force, ``wave_surge_gain / -X_u`` (exact: both enter the surge equation alone).
    """

    name: str
    plant: ct.StateSpace
    limit: float
    command: str
    output: str
    disturbance: str
    units: dict[str, str]
    wave_gain: float

    def paper_gains(self, disturbed: bool) -> PIDGains | None:
        """The paper's gains for this loop and case, where it gives them."""
        return PAPER_GAINS.get((self.name, disturbed)) or PAPER_GAINS.get((self.name, True))


def build_loop(vehicle: Vehicle, loop: str, placement: PolePlacement | None = None) -> LoopPlant:
    """Assemble the plant of one loop from the plant factory.

    ``placement`` fixes the caudal fin's inner loop (for example the nominal vehicle's when
    the coefficients are perturbed); by default it is placed for ``vehicle``.

    Raises
    ------
    ConfigError
        If ``loop`` is not one of :data:`LOOPS`.
    """
    if loop == "velocity":
        parts = [stabilised_caudal_fin(vehicle, placement), hull_surge_roll(vehicle)]
        names = ("F_a_cmd", "u_c", "u")
        limit = vehicle.caudal_fin.max_force
        # X_u (u - u_c) + X_wave = X_u (u - u_c - X_wave / -X_u): a surge force as a current
        gain = vehicle.hull.wave_surge_gain / -vehicle.hull.X_u if vehicle.hull.X_u else 0.0
        units = {"F_a_cmd": "N", "u": "m/s", "u_c": "m/s"}
    elif loop == "roll":
        parts = [stabilised_caudal_fin(vehicle, placement), hull_surge_roll(vehicle)]
        names = ("tau_a_cmd", "K_wave", "phi")
        limit, gain = vehicle.caudal_fin.max_torque, vehicle.hull.wave_roll_gain
        units = {"tau_a_cmd": "N*m", "phi": "rad", "K_wave": "N*m"}
    elif loop == "pitch":
        parts = [pectoral_fin(vehicle)]
        names = ("tau_M", "M_wave", "theta")
        limit, gain = vehicle.pectoral_fin.max_moment, vehicle.hull.wave_pitch_gain
        units = {"tau_M": "N*m", "theta": "rad", "M_wave": "N*m"}
    else:
        raise ConfigError(f"unknown loop {loop!r}: expected one of {', '.join(LOOPS)}")
    command, disturbance, output = names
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
    )
