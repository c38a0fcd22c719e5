"""The hull's surge drag as the vehicle has it, in the linear velocity loop: the quadratic
drag of the nonlinear model as a correction force on the linear model's secant ``X_u``.

The linear surge model ``(m - X_udot) udot = X_u (u - u_c) + tau_X`` takes the drag as
its secant at cruise, ``X_u u_r``; the nonlinear model's is
``X(u_r) = (X_u - X_u|u| U) u_r + X_u|u| |u_r| u_r`` (:mod:`auvtune.model.nonlinear`),
equal to it at ``u_r = U`` and five times smaller at a fifth of the cruise speed. The
evaluator adds the difference

    dX(u_r) = X(u_r) - X_u u_r = X_u|u| (|u_r| - U) u_r   [N]

to the surge row, held over each sample and computed from the speed and the scenario's
current at its start (``u_r = u - u_c``, u_c positive from astern). It enters exactly as
the current does, ``X_u (u - u_c)``: as the current ``dX / -X_u`` [m/s] that would give the
same force, added to the loop's disturbance input (docs/model.md, "Surge drag as flown").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from auvtune.model.vehicle import Vehicle

__all__ = ["SurgeDrag", "drag_current", "surge_drag_of"]


@dataclass(frozen=True)
class SurgeDrag:
    """The quadratic surge drag's correction to the linear secant.

    Attributes
    ----------
    X_u : float
        The linear model's secant [kg/s] (< 0).
    X_u_abs_u : float
        The quadratic drag coefficient X_u|u| [kg/m] (<= 0).
    cruise_speed : float
        U [m/s], where the two drags agree.
    """

    X_u: float
    X_u_abs_u: float
    cruise_speed: float

    def force(self, water_speed):
        """``dX(u_r) = X(u_r) - X_u u_r`` [N] at the water speed ``u_r = u - u_c`` [m/s]."""
        u_r = np.asarray(water_speed, dtype=float)
        return self.X_u_abs_u * (np.abs(u_r) - self.cruise_speed) * u_r

    @property
    def current_gain(self) -> float:
        """``X_u|u| / -X_u`` [s/m]: ``dX / -X_u = current_gain (|u_r| - U) u_r`` is the
        current [m/s] that gives the correction force through ``X_u (u - u_c)``."""
        return self.X_u_abs_u / -self.X_u

    def kernel_coefficients(self) -> tuple[float, float]:
        """``(current_gain, U)``: what the compiled kernel needs (:mod:`auvtune.sim.kernel`)."""
        return self.current_gain, self.cruise_speed


def surge_drag_of(vehicle: Vehicle) -> SurgeDrag | None:
    """The vehicle's surge-drag correction, or ``None`` where there is none to make: a
    linear hull (``X_u_abs_u = 0``, the nonlinear model's drag is then ``X_u u_r`` too)."""
    h = vehicle.hull
    if h.X_u_abs_u == 0.0 or h.X_u == 0.0:
        return None
    return SurgeDrag(X_u=h.X_u, X_u_abs_u=h.X_u_abs_u,
                     cruise_speed=vehicle.environment.cruise_speed)


@njit(cache=True)
def drag_current(water_speed, current_gain, cruise_speed):  # pragma: no cover - numba
    """The correction as the equivalent current [m/s], ``g (|u_r| - U) u_r``
    (:attr:`SurgeDrag.current_gain` ``g``, :attr:`SurgeDrag.cruise_speed` ``U``), for the
    compiled kernels (:mod:`auvtune.sim.kernel`, :mod:`auvtune.sim.mimo_simulate`)."""
    return current_gain * (abs(water_speed) - cruise_speed) * water_speed
