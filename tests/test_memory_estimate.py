"""The size check's memory estimate (auvtune.limits.estimate_run) is not low for large runs.

Reference values: peak resident memory of whole runs, measured with ``/usr/bin/time -v``
on the shared 2-core development machine (bench/bench_memory.py repeats the measurement):
``auvtune simulate velocity --gains 60,5,2`` and ``auvtune velocity --population 8
--generations 1``, both with ``--current 0.1-4 --current-levels 10 --no-plots`` and the
default dt of 0.05 s, so 4 recorded traces x 10 scenarios x horizon/dt steps of the
response table. Before this calibration the estimate was 0.49 of the measured peak at
horizon 5000 s (1016 MB against 2071 MB).
"""

from __future__ import annotations

import pytest

from auvtune.settings import run_settings

KIB = 1024
# (command, horizon [s]) -> measured peak resident set [bytes]
MEASURED = {
    ("simulate", 1250.0): 747_748 * KIB,
    ("simulate", 2500.0): 1_205_048 * KIB,
    ("simulate", 5000.0): 2_022_412 * KIB,
    ("tuning", 1250.0): 734_176 * KIB,
    ("tuning", 2500.0): 1_170_592 * KIB,
    ("tuning", 5000.0): 1_996_244 * KIB,
}


@pytest.mark.parametrize("kind, horizon", sorted(MEASURED))
def test_the_estimate_covers_the_measured_peak_within_20_percent(kind, horizon):
    optimise = kind == "tuning"
    settings = run_settings(loop="velocity", gains=[] if optimise else [(60.0, 5.0, 2.0)],
                            scenario={"horizon": horizon, "current": "0.1-4",
                                      "current_levels": 10},
                            ga={"population": 8, "generations": 1})
    estimate = settings.estimate(optimise).memory_bytes
    measured = MEASURED[kind, horizon]
    assert measured <= estimate <= 1.2 * measured, f"estimate / measured = {estimate / measured}"
