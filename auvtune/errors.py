"""Exceptions raised by auvtune's core; only the CLI turns them into messages and exit codes.
Also how messages show what they quote: numbers that round-trip (:func:`exact`), text with
its control characters escaped (:func:`plain`)."""

import unicodedata

__all__ = ["AuvtuneError", "ConfigError", "Interrupted", "ModelError", "ResultsError",
           "UsageError", "exact", "plain"]

# control characters, format characters (bidirectional overrides) and line separators
_UNPRINTABLE = ("Cc", "Cf", "Zl", "Zp")
_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _escaped(char: str) -> str:
    code = ord(char)
    return _NAMED.get(char) or (f"\\x{code:02x}" if code < 0x100 else (
        f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"))


def plain(text: str, *, lines: bool = False) -> str:
    """``text`` with every control or format character escaped: ``"\\x1b[2J"`` for ESC [2J,
    so that text from a file or a user cannot restyle or rewrite a terminal.

    Parameters
    ----------
    text : str
    lines : bool
        Keep newlines and tabs (a console's own multi-line text); otherwise the result is one
        line (an error message).
    """
    if text.isprintable():
        return text
    kept = "\n\t" if lines else ""
    return "".join(_escaped(char) if char not in kept
                   and unicodedata.category(char) in _UNPRINTABLE else char for char in text)


def exact(value: float) -> str:
    """A number for a message that round-trips: ``1`` or ``1e+300`` as ``%g`` writes them,
    ``20.0000001`` in full (``%g`` would say 20, contradicting the input it refuses)."""
    try:
        short = f"{value:g}"
        same = float(short) == value or value != value  # NaN prints as nan
        return short if same else repr(float(value))
    except (TypeError, ValueError, OverflowError):  # not a number, or an integer of 309 digits
        return f"an integer of {len(str(value))} digits" if isinstance(value, int) else str(value)


class AuvtuneError(Exception):
    """Base class of every error auvtune raises on purpose."""


class ConfigError(AuvtuneError, ValueError):
    """A vehicle file, run option or config file is malformed or non-physical."""


class UsageError(ConfigError):
    """A command-line value (an option, ``--set``) or a settings key is malformed, out of
    range, unknown or given in a combination that makes no sense (the command line exits 2)."""


class ModelError(AuvtuneError, ValueError):
    """A model cannot be built or analysed as asked (dimensions, signals, placement)."""


class ResultsError(AuvtuneError):
    """A results folder cannot be written as asked (exists, not writable)."""


class Interrupted(AuvtuneError):
    """A run or batch was stopped (Ctrl-C); what it says it kept can be resumed."""
