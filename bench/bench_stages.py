"""Benchmark: where the default run's CPU time goes, stage by stage.

Runs ``auvtune velocity --current 0.1-4`` once in this process (after one run in a
subprocess, so that the compiled kernels are cached) and prints the CPU time
(``time.process_time``: every thread of the process) of the dependencies' imports (the
floor of ``bench_startup.py``), of auvtune's command line and modules, and of each stage of
the run, measured by wrapping the functions that do them. A stage's time includes what it
calls: numba's start-up (its typing and target registries, at the first call of a cached
kernel) is counted inside the stage that first calls one, and printed on its own as well.
What no stage covers (typer and rich, the run folder's handling, gains.csv, run.json) is
the remainder. The interpreter's start and exit are not in any of it (``bench_startup.py``
measures the whole process).

The machine may be shared: compare stages of one run, or runs at the same load.

Run: PYTHONPATH=. python bench/bench_stages.py
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT))

COMMAND = ["velocity", "--current", "0.1-4", "--force"]

# (module, function, what it does) of the run's stages, in the order they run
STAGES = [
    ("auvtune.tuning.tune", "run_problem", "the problem: loop, scenarios, baseline gains"),
    ("auvtune.tuning.tune", "search_gains", "the GA and its refinement"),
    ("auvtune.tuning.tune", "evaluate_gain_sets", "every gain set simulated, its figures"),
    ("auvtune.analysis.verdict", "run_verdict", "the verdict (checks.csv)"),
    ("auvtune.runs.record", "write_text", "response.csv"),
    ("auvtune.loop.sampled", "sampled_margins", "loop.png's margins (imported when drawn)"),
    ("auvtune.plots", "response_png", "response.png"),
    ("auvtune.plots", "loop_png", "loop.png"),
    ("auvtune.plots", "convergence_png", "convergence.png"),
]


def _timed(function, spent: dict, key: str):
    def timed(*args, **kwargs):
        start = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            spent[key] = spent.get(key, 0.0) + time.process_time() - start

    return timed


def main() -> None:
    from bench_startup import floor_modules

    from auvtune.__main__ import FULL_COLLECTION_EVERY

    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "run")
        subprocess.run([sys.executable, "-m", "auvtune", *COMMAND, "--out", out], check=True,
                       capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        young, middle, _ = gc.get_threshold()
        gc.set_threshold(young, middle, FULL_COLLECTION_EVERY)  # as the entry point does
        spent: dict[str, float] = {}
        start = time.process_time()
        for name in floor_modules():
            importlib.import_module(name)
        spent["floor"] = time.process_time() - start
        start = time.process_time()
        from auvtune.cli.main import main as cli_main

        for module, _, _ in STAGES:
            importlib.import_module(module)
        spent["modules"] = time.process_time() - start
        for module, name, _ in STAGES:
            target = sys.modules[module]
            if hasattr(target, name):
                setattr(target, name, _timed(getattr(target, name), spent, name))
        from numba.core.dispatcher import Dispatcher

        load = Dispatcher._compile_for_args
        Dispatcher._compile_for_args = _timed(load, spent, "numba")
        start = time.process_time()
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                cli_main([*COMMAND, "--out", out])
        except SystemExit as exc:
            if exc.code:
                raise
        finally:
            Dispatcher._compile_for_args = load
        run = time.process_time() - start
    print(f"CPU seconds of each stage of auvtune {' '.join(COMMAND[:3])}:")
    print(f"{spent['floor']:7.3f}  the dependencies' imports (the floor)")
    print(f"{spent['modules']:7.3f}  auvtune's command line and modules")
    covered = 0.0
    for _, name, what in STAGES:
        if name in spent:
            covered += spent[name]
            print(f"{spent[name]:7.3f}  {what}")
    print(f"{spent.get('numba', 0.0):7.3f}    of which numba's start-up, loading the "
          "cached kernels")
    print(f"{run - covered:7.3f}  the remainder (typer, rich, the run folder, gains.csv, "
          "run.json)")
    print(f"{spent['modules'] + run:7.3f}  beyond the floor, in all")


if __name__ == "__main__":
    main()
