"""The names of a tuning run's CSV columns in its files: every quantity with its unit
(:mod:`auvtune.units`), computed from the loop's signal units."""

from __future__ import annotations

from auvtune import units
from auvtune.loop.plants import LoopPlant

__all__ = ["INTEGRAL_UNITS", "file_columns", "log_columns", "quantity_units"]

# The files name every column of a quantity with a unit by the unit (SI, as in run.json's
# "units"; auvtune.units): output_m_per_s for the velocity loop, output_rad for roll and pitch,
# control_N or control_N_m, kp_N_s_per_m, itae_rad_s2. The frames in memory keep the plain
# names above.
_SIGNAL_OF = {"reference": "output", "output": "output", "steady_state_error": "output",
              "control": "command", "peak_control": "command", "control_tv": "command",
              "control_rms": "command", "disturbance": "disturbance"}
# the integral costs: the output's unit to a power times seconds to a power
INTEGRAL_UNITS = {"itae": (1, 2), "iae": (1, 1), "ise": (2, 1), "itse": (2, 2)}


def quantity_units(loop: LoopPlant, cost: str = "itae") -> dict[str, dict[str, int]]:
    """The unit of each column that carries one of ``loop``'s quantities (symbol exponents,
    :mod:`auvtune.units`), ``cost`` the name of the run's cost."""
    second = {"s": 1}
    signal = {name: units.parse(loop.units[getattr(loop, role)])
              for name, role in _SIGNAL_OF.items()}
    output, command = signal["output"], signal["control"]
    integral = {name: units.product(units.power(output, k), units.power(second, j))
                for name, (k, j) in INTEGRAL_UNITS.items()}
    per_output = units.product(command, units.power(output, -1))
    return {**signal, **integral, "cost": integral[cost], "effort": signal["control"],
            "noise": signal["control"], "recovery": second, "kp": per_output,
            "ki": units.product(per_output, units.power(second, -1)),
            "kd": units.product(per_output, second)}


def file_columns(loop: LoopPlant, cost: str = "itae") -> dict[str, str]:
    """The name in gains.csv and response.csv of each column that carries one of ``loop``'s
    quantities (``{"output": "output_m_per_s", "kp": "kp_N_s_per_m", ...}``, ``cost`` the
    cost's name); the other names are the same."""
    return {name: units.column_name(name, unit)
            for name, unit in quantity_units(loop, cost).items()}


def log_columns(loop: LoopPlant, cost: str) -> dict[str, str]:
    """The names in ga_log.csv of the columns that hold costs (best, mean, std, worst)."""
    unit = quantity_units(loop, cost)["cost"]
    return {name: units.column_name(name, unit) for name in ("best", "mean", "std", "worst")}
