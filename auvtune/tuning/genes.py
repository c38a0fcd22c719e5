"""The GA's genes: one number in [0, 1] per gain, log-scaled, with an exact zero.

Gains that suit a loop span decades (a roll Ki of 0.25 beside a Kd of 130), so a gene
moves a gain by a constant *factor*, not a constant step. For a gain bounded by
``[low, high]``:

- ``low > 0``: ``k = low (high / low)^g`` for ``g`` in [0, 1];
- ``low == 0``: genes below ``ZERO_GENE`` give exactly ``k = 0`` (a PI or PD controller
  stays reachable), and ``g`` in ``[ZERO_GENE, 1]`` maps log-linearly onto
  ``[floor, high]`` with ``floor = high * FLOOR_RATIO``:
  ``k = floor (high / floor)^((g - ZERO_GENE) / (1 - ZERO_GENE))``.

The default bounds of a run (:func:`default_bounds`) are ``[0, 1000 r]`` with ``r`` the
larger of the baseline's and the paper's gain: the log segment then runs from ``1e-3 r`` to
``1000 r``, three decades either side of the reference gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FLOOR_RATIO", "NEAR_BOUND", "UPPER_FACTOR", "ZERO_GENE", "GeneMap",
           "default_bounds"]

ZERO_GENE = 0.02  # genes below this are a zero gain
FLOOR_RATIO = 1e-6  # smallest non-zero gain over the upper bound, when zero is reachable
UPPER_FACTOR = 1e3  # default upper bound over the reference gain
NEAR_BOUND = 0.01  # a gain within 1 % of a bound is reported


def default_bounds(reference: np.ndarray) -> np.ndarray:
    """``[0, UPPER_FACTOR * r]`` per gain (``r`` floored at 1e-3 so that a zero stays usable)."""
    reference = np.maximum(np.asarray(reference, dtype=float), 1e-3)
    return np.column_stack([np.zeros(reference.size), UPPER_FACTOR * reference])


@dataclass(frozen=True)
class GeneMap:
    """Map between genes in [0, 1]^d and gains within ``bounds`` (d, 2)."""

    bounds: np.ndarray

    @property
    def low(self) -> np.ndarray:
        return self.bounds[:, 0]

    @property
    def high(self) -> np.ndarray:
        return self.bounds[:, 1]

    @property
    def has_zero(self) -> np.ndarray:
        return self.low == 0.0

    @property
    def floor(self) -> np.ndarray:
        """Smallest non-zero gain of each gene's log segment."""
        return np.where(self.has_zero, self.high * FLOOR_RATIO, self.low)

    def _start(self) -> np.ndarray:
        return np.where(self.has_zero, ZERO_GENE, 0.0)

    def gains(self, genes: np.ndarray) -> np.ndarray:
        """Gains ``(..., d)`` of genes ``(..., d)`` (clipped into [0, 1])."""
        genes = np.clip(np.asarray(genes, dtype=float), 0.0, 1.0)
        start = self._start()
        position = np.clip((genes - start) / (1.0 - start), 0.0, 1.0)
        values = self.floor * (self.high / self.floor) ** position
        return np.where(self.has_zero & (genes < start), 0.0, values)

    def genes(self, gains: np.ndarray) -> np.ndarray:
        """Genes of gains ``(..., d)``, clipped into the bounds first.

        A zero gain (when reachable) maps to gene 0; a non-zero gain below the floor maps to
        the floor's gene.
        """
        gains = np.clip(np.asarray(gains, dtype=float), self.low, self.high)
        start = self._start()
        with np.errstate(divide="ignore"):
            position = np.log(np.maximum(gains, self.floor) / self.floor) / np.log(
                self.high / self.floor)
        genes = start + (1.0 - start) * np.clip(position, 0.0, 1.0)
        return np.where(self.has_zero & (gains == 0.0), 0.0, genes)

    def near_bounds(self, gains: np.ndarray) -> list[tuple[int, str]]:
        """``(index, "lower"|"upper")`` of each gain within 1 % of a bound.

        Upper: ``k >= 0.99 high``. Lower: ``k <= 1.01 low`` for ``low > 0``; with zero
        reachable, ``k == 0`` (the bound itself) or ``k <= 1.01 floor`` (the end of the
        log segment, below which only zero is left).
        """
        gains = np.asarray(gains, dtype=float)
        out = []
        for i, value in enumerate(gains):
            if value >= self.high[i] * (1 - NEAR_BOUND):
                out.append((i, "upper"))
            elif value <= self.floor[i] * (1 + NEAR_BOUND):
                out.append((i, "lower"))
        return out
