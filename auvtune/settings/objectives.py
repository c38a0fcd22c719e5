"""Multi-objective tuning's settings: the objectives (``--objectives``) and the rule that
picks the run's gains from the front (``--pick``); see :mod:`auvtune.tuning.pareto`."""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import PlainSerializer, PlainValidator

from auvtune.settings.fields import _as_lists, problem

__all__ = ["OBJECTIVES", "Objectives", "Pick", "parse_objectives", "parse_pick"]

OBJECTIVES = ("itae", "iae", "ise", "itse", "effort", "ms", "recovery", "noise")
_BOUND = re.compile(r"^\s*([a-z]+)\s*(<=|>=|<|>)\s*([^\s<>=]+)\s*$")


def parse_objectives(value: Any) -> tuple[str, ...] | None:
    """``"itae,effort"`` or ``["itae", "effort"]`` -> ("itae", "effort"): two or three
    distinct names of :data:`OBJECTIVES`; ``None``, ``""``, ``[]`` -> None (one cost)."""
    if value is None or (isinstance(value, str) and not value.strip()) or value in ((), []):
        return None
    if isinstance(value, str):
        names = [part.strip() for part in value.split(",")]
    elif isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        names = [part.strip() for part in value]
    else:
        raise problem(f"{value!r}: expected names such as itae,effort")
    shown = ",".join(names)
    for name in names:
        if name not in OBJECTIVES:
            raise problem(f"{shown!r}: unknown objective {name!r}: expected two or three of "
                          f"{', '.join(OBJECTIVES)}")
    if len(set(names)) != len(names):
        raise problem(f"{shown!r}: an objective is named twice")
    if not 2 <= len(names) <= 3:
        raise problem(f"{shown!r}: expected two or three of {', '.join(OBJECTIVES)}, got "
                      f"{len(names)}")
    return tuple(names)


Objectives = Annotated[tuple[str, ...] | None, PlainValidator(parse_objectives),
                       PlainSerializer(_as_lists, when_used="json")]


def parse_pick(text: str, objectives: tuple[str, ...]) -> tuple[tuple[str, str, float], ...]:
    """``"knee"`` -> (); ``"ms<=1.6,effort<=50"`` -> bounds ``(name, operator, value)``
    on names among ``objectives``.

    Raises
    ------
    ValueError
        Naming the problem (the caller adds ``--pick``).
    """
    if text.strip() == "knee":
        return ()
    expected = ("expected knee, or bounds such as 'ms<=1.6,effort<=50' on the run's "
                f"objectives ({', '.join(objectives)})")
    bounds = []
    for part in text.split(","):
        match = _BOUND.match(part)
        if match is None:
            raise ValueError(f"{text!r}: {expected}")
        name, operator, number = match.groups()
        if name not in objectives:
            raise ValueError(f"{text!r}: {name!r} is not an objective of the run: {expected}")
        try:
            value = float(number)
        except ValueError:
            raise ValueError(f"{text!r}: {number!r} is not a number: {expected}") from None
        if not math.isfinite(value):
            raise ValueError(f"{text!r}: the bound must be finite")
        bounds.append((name, operator, value))
    return tuple(bounds)


def _pick(value: Any) -> str:
    if not isinstance(value, str):
        raise problem(f"{value!r}: expected knee or bounds such as 'ms<=1.6'")
    return value


Pick = Annotated[str, PlainValidator(_pick)]
