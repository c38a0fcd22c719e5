"""The plant factory: one builder per subsystem and the coupled system (paper Sec. 3).

Conventions (all modules of this package)
-----------------------------------------
- Body frame x forward, y starboard, z down (SNAME / Fossen); angles in rad, positive by
  the right-hand rule about x (roll phi), y (pitch theta) and z (yaw psi).
- Hydrodynamic coefficients use SNAME symbols and signs (damping coefficients <= 0).
- Actuator inputs are physical forces [N] and moments [N*m]; their limits are in the
  vehicle file.
- Every builder returns a python-control ``StateSpace`` with named states, inputs, outputs.
"""

from auvtune.model.caudal import (
    INNER_LOOPS,
    PolePlacement,
    caudal_fin,
    inner_feedback,
    place_caudal_poles,
    stabilised_caudal_fin,
)
from auvtune.model.coupled import coupled_system, subsystems
from auvtune.model.dorsal import dorsal_fin
from auvtune.model.hull import hull_surge_roll
from auvtune.model.kinematics import fin_kinematics
from auvtune.model.pectoral import pectoral_fin

__all__ = [
    "INNER_LOOPS",
    "PolePlacement",
    "caudal_fin",
    "inner_feedback",
    "place_caudal_poles",
    "stabilised_caudal_fin",
    "coupled_system",
    "subsystems",
    "dorsal_fin",
    "hull_surge_roll",
    "fin_kinematics",
    "pectoral_fin",
]
