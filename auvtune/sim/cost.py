"""Integral costs of the tracking error, and the finite penalty for diverging candidates.

For the error e(t) = r(t) - y(t) sampled at t_k = k dt over the horizon T (rectangle rule):

.. math::

    IAE = \\sum |e_k| dt,\\quad ISE = \\sum e_k^2 dt,\\quad
    ITAE = \\sum t_k |e_k| dt,\\quad ITSE = \\sum t_k e_k^2 dt

A candidate whose error leaves the bound ``|e| <= E`` (or whose state overflows) has
diverged. Every other candidate's cost is at most the cost of ``|e| = E`` over the whole
horizon (``bound``), so the penalty ``bound * (2 - t_div / T)`` is finite, worse than any
non-diverged candidate, and still prefers candidates that diverge later.

A weighted effort term ``w TV(u)`` added to the cost (:func:`effort_term`) is kept below
``w 2 C``, with ``C = 2 u_max T/dt`` the total variation of a saturated command reversing
every sample: up to ``C`` it is ``w TV`` itself (a saturated command never exceeds ``C``),
beyond it ``w C (2 - C/TV)``, still rising with TV. ``w 2 C`` is added to the bound, so a
diverged run costs more than every bounded one even without saturation, where the variation
of a bounded but chattering command has no limit of its own.
"""

from __future__ import annotations

import numpy as np

from auvtune.errors import ConfigError
from auvtune.settings import COMBINE, COSTS  # the names a run may choose

__all__ = ["COSTS", "COMBINE", "combine_costs", "cost_bound", "effort_term", "integral_costs",
           "penalised"]



def integral_costs(error: np.ndarray, time: np.ndarray) -> dict[str, np.ndarray]:
    """All four costs of error histories ``(..., T)`` on the grid ``time`` (T,)."""
    dt = float(time[1] - time[0])
    abs_e = np.abs(error)
    sq_e = error * error
    return {
        "iae": abs_e.sum(axis=-1) * dt,
        "ise": sq_e.sum(axis=-1) * dt,
        "itae": abs_e @ time * dt,
        "itse": sq_e @ time * dt,
    }


def cost_bound(cost: str, error_bound: float, horizon: float) -> float:
    """Largest cost a candidate with ``|e| <= error_bound`` over ``horizon`` [s] can have."""
    return {
        "iae": error_bound * horizon,
        "ise": error_bound**2 * horizon,
        "itae": error_bound * horizon**2 / 2,
        "itse": error_bound**2 * horizon**2 / 2,
    }[cost]


def effort_term(control_tv: np.ndarray, weight: float, tv_cap: float) -> np.ndarray:
    """The effort ``weight * TV`` added to a cost, bent above ``tv_cap`` so that it stays below
    ``2 weight tv_cap`` (pass that as ``extra_bound`` to :func:`penalised`); see above."""
    tv = np.asarray(control_tv, dtype=float)
    beyond = tv > tv_cap
    bent = tv_cap * (2.0 - tv_cap / np.where(beyond, tv, tv_cap))
    return weight * np.where(beyond, bent, tv)


def penalised(
    value: np.ndarray,
    diverged: np.ndarray,
    divergence_time: np.ndarray,
    cost: str,
    error_bound: float,
    horizon: float,
    extra_bound: float = 0.0,
) -> np.ndarray:
    """Replace the cost of diverged runs by the finite penalty described above.

    ``extra_bound`` bounds any term added to the cost (the weighted control effort).
    """
    bound = cost_bound(cost, error_bound, horizon) + extra_bound
    penalty = bound * (2.0 - np.clip(divergence_time, 0.0, horizon) / horizon)
    return np.where(diverged, penalty, value)


def combine_costs(per_scenario: np.ndarray, how: str) -> np.ndarray:
    """Combine ``(P, S)`` costs over scenarios: ``mean`` or worst case ``max``."""
    if how == "mean":
        return per_scenario.mean(axis=-1)
    if how == "max":
        return per_scenario.max(axis=-1)
    raise ConfigError(f"--combine {how!r}: expected one of {', '.join(COMBINE)}")
