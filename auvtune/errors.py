"""Exceptions raised by auvtune's core; only the CLI turns them into messages and exit codes."""

__all__ = ["AuvtuneError", "ConfigError", "Interrupted", "ModelError", "ResultsError"]


class AuvtuneError(Exception):
    """Base class of every error auvtune raises on purpose."""


class ConfigError(AuvtuneError, ValueError):
    """A vehicle file, run option or config file is malformed or non-physical."""


class ModelError(AuvtuneError, ValueError):
    """A model cannot be built or analysed as asked (dimensions, signals, placement)."""


class ResultsError(AuvtuneError):
    """A results folder cannot be written as asked (exists, not writable)."""


class Interrupted(AuvtuneError):
    """A run or batch was stopped (Ctrl-C); what it says it kept can be resumed."""
