"""Benchmark: the default run against its import floor.

Runs ``auvtune velocity --current 0.1-4`` (into a temporary folder) and the floor,
``python -c "import <its dependencies>"``, under ``/usr/bin/time -v``, alternately
``--repeat`` times, and prints the least CPU time (user + sys, all threads) and the largest
peak memory (maximum resident set) of each, and the ratio of the CPU times. The compiled
kernels are cached after the first run, which is done before timing, and auvtune's modules
are byte-compiled first (``compileall``), as installing it does: the dependencies in
site-packages are, and with ``PYTHONDONTWRITEBYTECODE`` set a source tree would otherwise
compile every module again at every run.

The floor imports every required dependency of ``pyproject.toml`` (numpy, scipy,
python-control, deap, typer, rich, pandas, matplotlib, pydantic, numba, pyyaml: the default
run uses each of them; numba imports yaml), each at its top level, and matplotlib as
``matplotlib.pyplot`` because the default run draws plots (python-control imports pyplot
itself anyway). It
imports nothing more: submodules that some of these packages load only on first use
(``deap.tools``, ``rich.console``, ``pydantic``'s model machinery, typer's option
adapters) and numba's start-up at the first call of a compiled function count against
auvtune, not the floor. Optional dependencies (dask) are not in it: the command does not
import them.

auvtune's entry point makes full garbage collections rarer (``auvtune.__main__``), which
also makes its own import of these packages cheaper than the floor's, run with the
interpreter's defaults. So that this is visible, the floor is measured a second time with
the same setting and the ratio to it printed as well (``..._same_gc``).

The machine may be shared: both measurements come from the same run, alternating, and the
load average is printed before and after; compare ratios, not seconds, across runs.

Run: PYTHONPATH=. python bench/bench_startup.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import statistics
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT))

from auvtune.__main__ import FULL_COLLECTION_EVERY  # noqa: E402

# distributions whose module has another name (numba imports yaml for its configuration)
_IMPORT_NAMES = {"pyyaml": "yaml"}


def floor_modules() -> list[str]:
    """The modules the floor imports: each required dependency's top-level package."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = [re.split(r"[\s<>=!~\[;]", spec, maxsplit=1)[0] for spec in project["dependencies"]]
    modules = [_IMPORT_NAMES.get(name.lower(), name.lower().replace("-", "_")) for name in names]
    return [f"{m}.pyplot" if m == "matplotlib" else m for m in modules]


def measure(command: list[str]) -> tuple[float, float]:
    """CPU seconds (user + sys) and peak resident memory [MB] of one run."""
    done = subprocess.run(["/usr/bin/time", "-v", *command], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")

    def field(name: str) -> float:
        return float(re.search(rf"{re.escape(name)}: ([\d.]+)", done.stderr).group(1))

    cpu = field("User time (seconds)") + field("System time (seconds)")
    return cpu, field("Maximum resident set size (kbytes)") / 1024


def _load() -> str:
    return " ".join(f"{value:.1f}" for value in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    imports = ", ".join(floor_modules())
    print(f"load average before: {_load()} ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory() as tmp:
        run = [sys.executable, "-m", "auvtune", "velocity", "--current", "0.1-4", "--force",
               "--out", str(Path(tmp) / "run")]
        floor = [sys.executable, "-c", f"import {imports}"]
        young, middle, _ = gc.get_threshold()
        same_gc = [sys.executable, "-c", f"import gc; gc.set_threshold({young}, {middle}, "
                                         f"{FULL_COLLECTION_EVERY}); import {imports}"]
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "auvtune")],
                       check=True)
        measure(run)  # compile or load the kernels' cache once
        runs, floors, floors_gc = [], [], []
        for _ in range(args.repeat):
            runs.append(measure(run))
            floors.append(measure(floor))
            floors_gc.append(measure(same_gc))
    print(f"load average after: {_load()}")
    run_cpu, floor_cpu = min(c for c, _ in runs), min(c for c, _ in floors)
    floor_gc_cpu = min(c for c, _ in floors_gc)
    run_mb, floor_mb = max(m for _, m in runs), max(m for _, m in floors)
    pairs = statistics.median(r / f for (r, _), (f, _) in zip(runs, floors, strict=True))
    print(f"auvtune velocity --current 0.1-4: CPU {run_cpu:.2f} s (least of {args.repeat}), "
          f"peak memory {run_mb:.0f} MB")
    print(f"import {imports}: CPU {floor_cpu:.2f} s, peak memory {floor_mb:.0f} MB")
    print(f"the same imports with auvtune's garbage-collector setting: CPU {floor_gc_cpu:.2f} s")
    print(f"median ratio of the {args.repeat} alternating pairs: {pairs:.2f}")
    print(f"cpu_ratio_vs_imports_same_gc: {run_cpu / floor_gc_cpu:.2f}")
    print(f"cpu_ratio_vs_imports: {run_cpu / floor_cpu:.2f}")
    print(f"peak_memory_mb: {run_mb:.0f}")


if __name__ == "__main__":
    main()
