"""Benchmark: the size check's memory estimate against the measured peak memory of runs.

Runs ``auvtune simulate velocity --gains 60,5,2 --current 0.1-4 --current-levels 10`` and a
one-generation tuning run of the same scenarios (population 8) at several horizons under
``/usr/bin/time -v`` (its peak resident set), and prints, for each, the estimate of
:func:`auvtune.limits.estimate_run` (as the command computes it before the run) over the
measured peak: at least 1 means the estimate is not low. The peak is dominated by the
recorded responses, so it hardly depends on the load of a shared machine.

Keep the horizons modest: at the default 0.05 s, 5000 s with 10 current levels is
4 million response rows, about 2 GB.

Run: PYTHONPATH=. python bench/bench_memory.py [--horizons 1250 2500 5000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from bench_startup import ROOT, measure

sys.path.insert(0, str(ROOT))

from auvtune.settings import run_settings  # noqa: E402

SCENARIO = ["--current", "0.1-4", "--current-levels", "10", "--no-plots"]


def estimate_mb(loop: str, horizon: float, optimise: bool, population: int) -> float:
    """The command's estimate [MB] (10^6 bytes) before it runs."""
    settings = run_settings(loop=loop, gains=[(60.0, 5.0, 2.0)] if not optimise else [],
                            scenario={"horizon": horizon, "current": "0.1-4",
                                      "current_levels": 10},
                            ga={"population": population, "generations": 1})
    return settings.estimate(optimise).memory_bytes / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=float, nargs="+", default=[1250, 2500, 5000])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for horizon in args.horizons:
            for kind, command, optimise in (
                    ("simulate", ["simulate", "velocity", "--gains", "60,5,2"], False),
                    ("tuning", ["velocity", "--population", "8", "--generations", "1"], True)):
                out = Path(tmp) / f"{kind}-{horizon:g}"
                _, peak_mib = measure([sys.executable, "-m", "auvtune", *command,
                                       "--horizon", f"{horizon:g}", *SCENARIO,
                                       "--out", str(out)])
                peak = peak_mib * 1024 * 1024 / 1e6
                estimate = estimate_mb("velocity", horizon, optimise, 8)
                rows = 4 * 10 * round(horizon / 0.05)
                print(f"{kind} --horizon {horizon:g}: {rows:,} response rows, peak "
                      f"{peak:.0f} MB, estimate {estimate:.0f} MB, "
                      f"estimate_over_peak {estimate / peak:.2f}")


if __name__ == "__main__":
    main()
