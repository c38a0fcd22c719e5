"""Units in the column names of auvtune's CSV files.

A column that holds a quantity with a unit carries the unit as a suffix of its name, so that
a spreadsheet shows it: ``output_m_per_s``, ``control_N_m``, ``kp_N_s_per_m``,
``itae_rad_s2``. The suffix is the unit's factors joined by ``_``: a factor is a unit
symbol with its exponent when that is not 1 (``s2`` is s², ``rad2`` is rad²), the factors
with negative exponents come after ``per``. So ``N_m`` is N·m, ``m_per_s`` m/s and
``N_s2_per_m`` N·s²/m. A column without a suffix is dimensionless (``ms``,
``spectral_radius``) or not a quantity (``source``, ``seed``).

Units are handled as maps from a symbol to its exponent (``{"N": 1, "m": -1}``), built from
the strings of a loop's ``units`` (``"m/s"``, ``"N*m"``, ``"rad"``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable

__all__ = ["LOG_QUANTITIES", "QUANTITIES", "column_name", "parse", "plain_columns", "plain_name",
           "power", "product", "strip", "suffix", "text"]

# the columns of a run's files that carry a unit: the loop's signals, the gains, the
# integral costs and the objectives of a Pareto front (auvtune.tuning.columns gives each
# its unit)
QUANTITIES = ("reference", "output", "steady_state_error", "control", "peak_control",
              "control_tv", "control_rms", "disturbance", "kp", "ki", "kd", "itae", "iae",
              "ise", "itse", "cost", "effort", "noise", "recovery")
LOG_QUANTITIES = ("best", "mean", "std", "worst")  # ga_log.csv: costs

_SYMBOLS = ("N", "m", "rad", "s")  # every symbol a loop's units use (SI)
_FACTOR = re.compile(rf"({'|'.join(_SYMBOLS)})(\d*)")


def parse(unit: str) -> dict[str, int]:
    """A unit string of a loop (``"m/s"``, ``"N*m"``, ``"rad"``) as symbol exponents.

    Raises
    ------
    ValueError
        For a symbol that is not one of N, m, rad, s.
    """
    exponents: dict[str, int] = {}
    numerator, _, denominator = unit.partition("/")
    for sign, part in ((1, numerator), (-1, denominator)):
        for factor in filter(None, part.split("*")):
            if factor not in _SYMBOLS:
                raise ValueError(f"unit {unit!r}: unknown symbol {factor!r}")
            exponents[factor] = exponents.get(factor, 0) + sign
    return {symbol: power for symbol, power in exponents.items() if power}


def product(*units: dict[str, int]) -> dict[str, int]:
    """The product of units."""
    result: dict[str, int] = {}
    for unit in units:
        for symbol, exponent in unit.items():
            result[symbol] = result.get(symbol, 0) + exponent
    return {symbol: power for symbol, power in result.items() if power}


def power(unit: dict[str, int], exponent: int) -> dict[str, int]:
    """``unit`` raised to an integer power."""
    return {symbol: power * exponent for symbol, power in unit.items() if power * exponent}


def suffix(unit: dict[str, int]) -> str:
    """The column-name suffix of a unit (``{"N": 1, "s": 1, "m": -1}`` -> ``"N_s_per_m"``;
    ``""`` for a dimensionless one)."""
    def factors(sign: int) -> list[str]:
        return [symbol + (str(abs(unit[symbol])) if abs(unit[symbol]) != 1 else "")
                for symbol in _SYMBOLS if unit.get(symbol, 0) * sign > 0]

    above, below = factors(1), factors(-1)
    if not below:
        return "_".join(above)
    return "_".join([*above, "per", *below]) if above else "_".join(["per", *below])


def column_name(name: str, unit: dict[str, int]) -> str:
    """``name`` with the suffix of ``unit`` (``name`` itself if dimensionless)."""
    text = suffix(unit)
    return f"{name}_{text}" if text else name


def _is_suffix(text: str) -> bool:
    parts = text.split("_")
    if parts.count("per") > 1:
        return False
    factors = [part for part in parts if part != "per"]
    return bool(factors) and all(_FACTOR.fullmatch(part) for part in factors)


def plain_name(column: str, names: Iterable[str]) -> str:
    """The plain name of a file's ``column`` among ``names`` (``kp_N_s_per_m`` -> ``kp``),
    or ``column`` itself if it is none of them with a unit suffix. A file written before
    the units were added has the plain names already."""
    for name in names:
        if column.startswith(name + "_") and _is_suffix(column[len(name) + 1:]):
            return name
    return column


def plain_columns(columns: Iterable[str], names: Iterable[str] = QUANTITIES) -> dict[str, str]:
    """The renaming from a file's columns to the plain names (only those that differ)."""
    names = tuple(names)
    renamed = {column: plain_name(column, names) for column in columns}
    return {column: name for column, name in renamed.items() if name != column}


_SUPERSCRIPT = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def text(unit: dict[str, int]) -> str:
    """A unit as a person reads it: ``"N s²/m"``, ``"N m/(rad s)"``, ``""`` if dimensionless."""
    def factors(sign: int) -> list[str]:
        return [symbol + (str(abs(unit[symbol])).translate(_SUPERSCRIPT)
                          if abs(unit[symbol]) != 1 else "")
                for symbol in _SYMBOLS if unit.get(symbol, 0) * sign > 0]

    above, below = " ".join(factors(1)) or "1", factors(-1)
    if not below:
        return "" if above == "1" else above
    return f"{above}/{below[0]}" if len(below) == 1 else f"{above}/({' '.join(below)})"


def strip(column: str) -> str:
    """The plain name of a column of a run's files (``kp_N_s_per_m`` -> ``kp``): for
    ``frame.rename(columns=strip)``."""
    return plain_name(column, (*QUANTITIES, *LOG_QUANTITIES))
