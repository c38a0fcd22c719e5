"""Suggestions for what was misspelt: the nearest choice of an option, the nearest key of
the settings (for a config file, a batch file and ``--set``)."""

from __future__ import annotations

import difflib
from typing import Any

from pydantic import BaseModel

__all__ = ["nearest_key", "suggestion"]


def suggestion(value: Any, choices) -> str:
    """``"; did you mean 'x'?"`` for a misspelt choice close to one of ``choices``, else
    ``""``: a choice with the same letters (two swapped, ``itea``), else the closest by
    :mod:`difflib`, as click's own suggestions."""
    text, names = str(value), [str(c) for c in choices]
    close = [name for name in names if sorted(name) == sorted(text)]
    close = close or difflib.get_close_matches(text, names, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every key of ``model`` as a file or ``--set`` writes it (``scenario.horizon``)."""
    keys = []
    for name, info in model.model_fields.items():
        key = prefix + (info.alias or name)
        annotation = info.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            keys.extend(_keys(annotation, key + "."))
        else:
            keys.append(key)
    return keys


def nearest_key(key: str, model: type[BaseModel]) -> str:
    """``"; did you mean 'scenario.horizon'?"`` for an unknown key close to one of
    ``model``'s (misspelt, or without its section), else ``""``."""
    keys = _keys(model)
    section, _, leaf = key.rpartition(".")
    same_leaf = [k for k in keys if k.rpartition(".")[2] == leaf]
    if len(same_leaf) == 1:  # in another section (``horizon`` for ``scenario.horizon``)
        return f"; did you mean {same_leaf[0]!r}?"
    siblings = [k for k in keys if k.rpartition(".")[0] == section]
    if section and siblings:  # a known section: one of its own keys, misspelt
        close = difflib.get_close_matches(leaf, [k.rpartition(".")[2] for k in siblings], n=1)
        return f"; did you mean {section + '.' + close[0]!r}?" if close else ""
    return suggestion(key, keys)
