"""A claim of the paper and auvtune's verdict on it (``auvtune reproduce``).

Verdicts say what the evidence is:

- ``match``: an independent computation reproduces the value or statement (one that does not
  read back a number the model was built from);
- ``mismatch``: an independent computation contradicts it;
- ``by construction``: it holds because the model was built from it (a coefficient set
  from the claimed number, a structure that cannot produce anything else): no evidence;
- ``not checkable``: the paper omits the inputs (dimensions, loads, method) a check needs;
  auvtune's number rests on assumed inputs and is shown for scale only;
- ``depends on reading``: it holds under some readings of the paper (the caudal fin's
  inner loop, the sample time) and not others;
- ``paper inconsistent``: the paper's own statements or equations contradict each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["READINGS", "VERDICTS", "VERDICT_MEANINGS", "Claim", "by_reading", "fmt"]

VERDICT_MEANINGS = {
    "match": "an independent computation reproduces it",
    "mismatch": "an independent computation contradicts it",
    "by construction": "it holds because the model was built from it: no evidence",
    "not checkable": "the paper omits the inputs a check needs; auvtune's number is for scale",
    "depends on reading": "it holds under some readings (inner loop, sample time), not others",
    "paper inconsistent": "the paper's own statements contradict each other",
}
VERDICTS = tuple(VERDICT_MEANINGS)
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
    """``value`` to ``digits`` significant digits with its unit; ``n/a`` for None or a value
    that is not finite (no margin: the loop never crosses)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    text = f"{value:.{digits}g}"
    return f"{text} {unit}".strip()


def by_reading(holds: dict) -> str:
    """The verdict of an independent check made under several readings: ``match`` if the
    claim holds under every one, ``mismatch`` under none, else ``depends on reading``."""
    if all(holds.values()):
        return "match"
    return "depends on reading" if any(holds.values()) else "mismatch"
