"""The coupled biomimetic AUV (paper Sec. 3.5, Eq. 53), assembled by signal name.

The caudal fin is in cascade with the hull (its ``tau_X, tau_K`` outputs are the hull's
inputs); the pectoral and dorsal subsystems are in parallel. Disturbance inputs
``u_c`` (current), ``K_wave`` and ``M_wave`` (wave moments) are inputs of the coupled system.
"""

from __future__ import annotations

import control as ct

from auvtune.model.caudal import PolePlacement, caudal_fin, stabilised_caudal_fin
from auvtune.model.dorsal import dorsal_fin
from auvtune.model.hull import hull_surge_roll
from auvtune.model.pectoral import pectoral_fin
from auvtune.model.vehicle import Vehicle

__all__ = ["COUPLED_OUTPUTS", "MAIN_CHANNELS", "coupled_system", "subsystems"]

COUPLED_OUTPUTS = ["u", "p", "phi", "v", "r", "w", "q", "theta"]
# Each actuator's own channel (input, output) of the coupled system: the channels whose
# margins the stability report and the paper's Bode plots (Fig. 12) are about.
MAIN_CHANNELS = (
    ("F_a_cmd", "u"), ("tau_a_cmd", "phi"), ("tau_Y", "v"), ("tau_N", "r"), ("tau_Z", "w"),
    ("tau_M", "theta"),
)
DISTURBANCE_INPUTS = ["u_c", "K_wave", "M_wave"]


def subsystems(vehicle: Vehicle) -> dict[str, ct.StateSpace]:
    """The four open-loop subsystems, keyed ``caudal, hull, dorsal, pectoral``."""
    return {
        "caudal": caudal_fin(vehicle),
        "hull": hull_surge_roll(vehicle),
        "dorsal": dorsal_fin(vehicle),
        "pectoral": pectoral_fin(vehicle),
    }


def coupled_system(
    vehicle: Vehicle, *, stabilised: bool = False, placement: PolePlacement | None = None
) -> ct.StateSpace:
    """Assemble the coupled system from the subsystems by signal name.

    Parameters
    ----------
    vehicle : Vehicle
    stabilised : bool
        Use the caudal fin closed by pole placement (inputs ``F_a_cmd, tau_a_cmd``) instead
        of the open-loop fin (inputs ``F_a, tau_a``).
    placement : PolePlacement, optional
        The placement to use when ``stabilised``; the vehicle file's by default.

    Returns
    -------
    control.StateSpace
        15 states; inputs ``F_a[_cmd], tau_a[_cmd], tau_Y, tau_N, tau_Z, tau_M, u_c, K_wave,
        M_wave``; outputs ``u, p, phi, v, r, w, q, theta``.
    """
    caudal = stabilised_caudal_fin(vehicle, placement) if stabilised else caudal_fin(vehicle)
    parts = [caudal, hull_surge_roll(vehicle), dorsal_fin(vehicle), pectoral_fin(vehicle)]
    inputs = [*caudal.input_labels, "tau_Y", "tau_N", "tau_Z", "tau_M", *DISTURBANCE_INPUTS]
    return ct.interconnect(
        parts,
        inplist=inputs,
        inputs=inputs,
        outlist=COUPLED_OUTPUTS,
        outputs=COUPLED_OUTPUTS,
        name="coupled_stabilised" if stabilised else "coupled",
    )
