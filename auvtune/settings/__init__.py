"""A run's settings: one schema (:mod:`auvtune.settings.schema`) for the command line, run
config and batch files, ``run.json`` and ``checkpoint.json``."""

from auvtune.settings.schema import (
    COMBINE,
    COSTS,
    DERIVATIVE_MODES,
    INNER_LOOPS,
    LOOPS,
    SPECTRA,
    TABLE3_PEAK_PERIOD,
    WAVE_FORMS,
    ConstraintSettings,
    ControllerSettings,
    GAOptions,
    RobustTuningSettings,
    RunSettings,
    ScenarioSettings,
    run_settings,
)

__all__ = ["COMBINE", "COSTS", "DERIVATIVE_MODES", "INNER_LOOPS", "LOOPS", "SPECTRA",
           "TABLE3_PEAK_PERIOD", "WAVE_FORMS", "ConstraintSettings", "ControllerSettings",
           "GAOptions", "RobustTuningSettings", "RunSettings", "ScenarioSettings",
           "run_settings"]
