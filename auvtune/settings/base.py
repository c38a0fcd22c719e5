"""The foundations of the settings schema: the choices a run offers, Table 3's wave
constants, and :class:`Section`, the base of every part of the settings."""

from __future__ import annotations

import math
from typing import Annotated, Literal, get_args

from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError, ValidationInfo

from auvtune.settings.fields import problem
from auvtune.settings.fields import settings_error as _settings_error

__all__ = ["ANTIWINDUP", "COMBINE", "COSTS", "DERIVATIVE_MODES", "INNER_LOOPS", "JOINT_COMBINE",
           "JONSWAP_GAMMA", "LOOPS", "PAPER_CURRENT", "SPECTRA", "TABLE3_OMEGA0",
           "TABLE3_PEAK_PERIOD", "WAVE_FORMS", "Section", "Seed", "partial"]

Loop = Literal["velocity", "roll", "pitch"]
Cost = Literal["itae", "iae", "ise", "itse"]
Combine = Literal["mean", "max"]
Derivative = Literal["error", "measurement"]
Inner = Literal["placement", "lqr", "none"]
Antiwindup = Literal["clamp", "backcalc"]
Plant = Literal["linear", "nonlinear"]
WaveForm = Literal["sea-state", "paper", "eq46"]
Spectrum = Literal["pm", "jonswap"]
JointCombine = Literal["sum", "max"]  # the two loops' costs of a joint run
LOOPS, COSTS, COMBINE = get_args(Loop), get_args(Cost), get_args(Combine)
DERIVATIVE_MODES, INNER_LOOPS = get_args(Derivative), get_args(Inner)
ANTIWINDUP = get_args(Antiwindup)
WAVE_FORMS, SPECTRA = get_args(WaveForm), get_args(Spectrum)
JOINT_COMBINE = get_args(JointCombine)

PAPER_CURRENT = "0.1-4"  # m/s, the paper's current steps (Sec. 7.2, Eq. 61)

TABLE3_OMEGA0 = 0.7302  # rad/s, the paper's Table 3 dominant wave frequency
TABLE3_PEAK_PERIOD = 2 * math.pi / TABLE3_OMEGA0  # s, Table 3's omega_0 read as the peak
JONSWAP_GAMMA = 3.3  # the JONSWAP peak-enhancement factor's North Sea mean (DNV-RP-C205)
_MAX_SEED = 2**63 - 1  # seeds are stored in gains.csv as 64-bit integers


def partial(info: ValidationInfo) -> bool:
    return bool(info.context and info.context.get("partial"))


class Section(BaseModel):
    """A part of the settings: strict types, no unknown keys, immutable.

    Constructing one raises pydantic's ``ValidationError`` for a bad value;
    :func:`run_settings` raises :class:`~auvtune.errors.ConfigError` with the one-line
    message of the command line instead.
    """

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True,
                              populate_by_name=True)

    @classmethod
    def checked(cls, data: dict | None = None, /, **values):
        """Validated from nested data and keyword values (these win); a bad value raises
        :class:`~auvtune.errors.ConfigError` in one line, named by its flag."""
        try:
            return cls.model_validate({**(data or {}), **values})
        except ValidationError as exc:
            raise _settings_error(exc, cls) from None


def _seed_check(value: int) -> int:
    if not 0 <= value <= _MAX_SEED:
        raise problem(f"must be an integer in [0, 2**63 - 1], got {value}")
    return value


Seed = Annotated[int, AfterValidator(_seed_check)]
