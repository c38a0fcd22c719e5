"""A claim of the paper and auvtune's verdict on it (``auvtune reproduce``).

Verdicts: ``match`` (auvtune reproduces the value or statement), ``mismatch`` (it does not),
``partial`` (part of the statement holds), ``depends on reading`` (it holds under some
inner-loop readings and not others), ``not verifiable`` (the paper's data are missing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["READINGS", "VERDICTS", "Claim", "fmt"]

VERDICTS = ("match", "mismatch", "partial", "depends on reading", "not verifiable")
# the inner-loop readings of the caudal fin (docs/model.md, "Inner-loop readings")
READINGS = ("placement", "lqr", "none")


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what auvtune finds.

    Attributes
    ----------
    id : str
        Short stable identifier, e.g. ``"C01"``.
    section : str
        Where the paper makes it (section, equation, figure).
    statement : str
    paper : str
        The paper's value or statement.
    auvtune : dict of str
        auvtune's value, keyed by inner-loop reading, or ``"model"`` where it does not matter.
    verdict : str
        One of :data:`VERDICTS`.
    explanation : str
    """

    id: str
    section: str
    statement: str
    paper: str
    auvtune: dict[str, str]
    verdict: str
    explanation: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"claim {self.id}: verdict {self.verdict!r} not in {VERDICTS}")


def fmt(value: float, digits: int = 4, unit: str = "") -> str:
    """``value`` to ``digits`` significant digits with its unit; ``n/a`` for NaN or None."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    text = f"{value:.{digits}g}"
    return f"{text} {unit}".strip()
