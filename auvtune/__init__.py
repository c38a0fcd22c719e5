"""auvtune: GA tuning of PID loops on a coupled linear model of a biomimetic AUV.

The Python API (each loaded on first use, so that ``import auvtune`` stays cheap):

- :func:`tune`, :func:`simulate`, :func:`verdict`, :func:`analyze`, :func:`load_vehicle`,
  :func:`controller` (:mod:`auvtune.api`);
- :class:`RunSettings` and :func:`run_settings`, the settings of a run
  (:mod:`auvtune.settings`).
"""

import importlib

__version__ = "0.1.0"

_LAZY = {"tune": "auvtune.api", "simulate": "auvtune.api", "verdict": "auvtune.api",
         "analyze": "auvtune.api", "analyse": "auvtune.api", "load_vehicle": "auvtune.api",
         "controller": "auvtune.api",
         "RunSettings": "auvtune.settings", "run_settings": "auvtune.settings"}
__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'auvtune' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
