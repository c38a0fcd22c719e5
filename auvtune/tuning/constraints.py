"""Robustness constraints of a tuning run and their total normalised violation.

Each constraint is normalised by its own limit, so that the terms add up without units:

- ``Ms <= max_ms``: ``max(0, Ms / max_ms - 1)``; likewise ``Mt <= max_mt``;
- ``GM >= min_gm_db`` [dB]: ``max(0, (min_gm_db - GM) / min_gm_db)``; likewise PM [deg];
- ``recovery <= max_recovery_s``: ``max(0, recovery / max_recovery_s - 1)`` (the worst
  scenario);
- ``delay margin >= min_delay_margin_s`` [s] (the additional delay the sampled loop with its
  latency tolerates): ``max(0, (min - DM) / min)``;
- ``noise gain <= max_noise_gain``: the command's RMS per unit of sensor-noise std
  (:func:`auvtune.loop.frequency.noise_gain`), ``max(0, gain / max - 1)``.

Each term is capped at ``TERM_CAP``; a sampled closed loop that is not stable (spectral
radius >= 1) has violation ``UNSTABLE * spectral radius``, above every stable candidate's
violation and smaller the closer it is to stability. Margins are those of the sampled loop
(:mod:`auvtune.loop.sampled`). Feasible means a violation of exactly 0. The GA ranks candidates
by Deb's feasibility rules (:mod:`auvtune.tuning.ga`): feasible before infeasible, feasible by
cost, infeasible by violation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TERM_CAP", "UNSTABLE", "Constraints", "violation"]

TERM_CAP = 1e3
UNSTABLE = 1e4  # > 5 capped terms


@dataclass(frozen=True)
class Constraints:
    """Limits on the sampled loop; ``None`` leaves a quantity free.

    The run's limits resolved to the loop's units (:func:`auvtune.tuning.problem.constraints_of`
    builds them from :class:`~auvtune.settings.ConstraintSettings`, which validated every
    value; they are not checked again here).

    Attributes
    ----------
    enabled : bool
        False: no constraint at all, not even stability (``--no-constraints``).
    max_ms, max_mt : float or None
        Peaks of |S| and |T| (> 1).
    min_gm_db : float or None
        Gain margin [dB] (> 0).
    min_pm_deg : float or None
        Phase margin [deg] (in (0, 180)).
    max_recovery_s : float or None
        Recovery time after the current step [s] (> 0).
    min_delay_margin_s : float or None
        Delay margin [s] (> 0): ``--min-delay-margin`` times the latency.
    max_noise_gain : float or None
        Command RMS per unit noise std [actuator unit per m/s or rad] (> 0):
        ``--max-noise-rms`` times the actuator range over the noise std.
    """

    enabled: bool = True
    max_ms: float | None = None  # a run's default is auvtune.settings.ConstraintSettings'
    max_mt: float | None = None
    min_gm_db: float | None = None
    min_pm_deg: float | None = None
    max_recovery_s: float | None = None
    min_delay_margin_s: float | None = None
    max_noise_gain: float | None = None

    @property
    def figures(self) -> tuple[str, ...]:
        """The sampled-loop figures that these limits constrain (names of
        :func:`auvtune.loop.screening.constraint_metrics`)."""
        if not self.enabled:
            return ()
        limits = (("ms", self.max_ms), ("mt", self.max_mt), ("gain_margin_db", self.min_gm_db),
                  ("phase_margin_deg", self.min_pm_deg),
                  ("delay_margin_s", self.min_delay_margin_s))
        return tuple(name for name, limit in limits if limit is not None)

    @property
    def needs_noise(self) -> bool:
        """The noise gain is constrained (it is computed apart from the figures)."""
        return self.enabled and self.max_noise_gain is not None

    @property
    def needs_recovery(self) -> bool:
        return self.enabled and self.max_recovery_s is not None


def _excess(value: np.ndarray, limit: float, upper: bool) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    with np.errstate(invalid="ignore"):
        term = value / limit - 1.0 if upper else (limit - value) / limit
    # an undefined margin or peak (NaN) counts as fully violated; inf is capped, -inf is 0
    return np.where(np.isnan(term), TERM_CAP, np.clip(term, 0.0, TERM_CAP))


def violation(constraints: Constraints, metrics: dict[str, np.ndarray],
              recovery_s: np.ndarray | None = None) -> np.ndarray:
    """Total normalised violation ``(P,)`` (0 = feasible); see the module docstring.

    ``metrics`` is :func:`auvtune.loop.sampled.constraint_metrics`'s result (``stable`` decides,
    the spectral radius is read only where it is False); ``recovery_s`` the
    worst recovery time per candidate (needed with ``max_recovery_s``).
    """
    rho = np.asarray(metrics["spectral_radius"], dtype=float)
    if not constraints.enabled:
        return np.zeros(rho.shape)
    total = np.zeros(rho.shape)  # the terms of the limits set, in this order
    for figure, limit, upper in (("ms", constraints.max_ms, True),
                                 ("mt", constraints.max_mt, True),
                                 ("gain_margin_db", constraints.min_gm_db, False),
                                 ("phase_margin_deg", constraints.min_pm_deg, False),
                                 ("delay_margin_s", constraints.min_delay_margin_s, False),
                                 ("noise_gain", constraints.max_noise_gain, True)):
        if limit is not None:
            total = total + _excess(metrics[figure], limit, upper)
    if constraints.max_recovery_s is not None:
        total = total + _excess(recovery_s, constraints.max_recovery_s, upper=True)
    # the radius may be NaN where the loop is certified stable without it
    stable = np.asarray(metrics["stable"], dtype=bool)
    return np.where(stable, total, UNSTABLE * np.nan_to_num(rho, nan=1e3, posinf=1e3))
