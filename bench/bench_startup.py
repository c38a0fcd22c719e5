"""Benchmark: the default run against its import floor.

Runs ``auvtune velocity --current 0.1-4`` (into a temporary folder) and
``python -c "import <its dependencies>"`` under ``/usr/bin/time -v``, each ``--repeat``
times alternately, and prints the least CPU time (user + sys) and peak memory (maximum
resident set) of each and the ratio of the CPU times. The compiled kernels are cached
after the first run, which is done before timing.

Run: PYTHONPATH=. python bench/bench_startup.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

# what `auvtune velocity` imports (python-control brings matplotlib.pyplot with it)
DEPENDENCIES = ("numpy, scipy, control, deap, pandas, typer, rich, pydantic, numba, "
                "matplotlib.pyplot")


def measure(command: list[str]) -> tuple[float, float]:
    """CPU seconds (user + sys) and peak resident memory [MB] of one run."""
    done = subprocess.run(["/usr/bin/time", "-v", *command], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")

    def field(name: str) -> float:
        return float(re.search(rf"{re.escape(name)}: ([\d.]+)", done.stderr).group(1))

    cpu = field("User time (seconds)") + field("System time (seconds)")
    return cpu, field("Maximum resident set size (kbytes)") / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = [sys.executable, "-m", "auvtune", "velocity", "--current", "0.1-4", "--force",
               "--out", str(Path(tmp) / "run")]
        floor = [sys.executable, "-c", f"import {DEPENDENCIES}"]
        measure(run)  # compile or load the kernels' cache once
        runs, floors = [], []
        for _ in range(args.repeat):
            runs.append(measure(run))
            floors.append(measure(floor))
    run_cpu, run_mb = min(runs)
    floor_cpu, floor_mb = min(floors)
    print(f"auvtune velocity --current 0.1-4: CPU {run_cpu:.2f} s, peak memory {run_mb:.0f} MB")
    print(f"import {DEPENDENCIES}: CPU {floor_cpu:.2f} s, peak memory {floor_mb:.0f} MB")
    print(f"cpu_ratio_vs_imports: {run_cpu / floor_cpu:.2f}")
    print(f"peak_memory_mb: {run_mb:.0f}")


if __name__ == "__main__":
    main()
