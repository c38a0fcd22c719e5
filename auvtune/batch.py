"""Batch runs: every run of a batch file in its own folder, on local processes or a Dask
cluster, with a summary; one failing run does not stop the others.

Each run is a pure function of its options (seeded), so where it executes (inline, a
process pool, a Dask worker) does not change its result.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import pandas as pd

from auvtune.config import BatchRun
from auvtune.errors import AuvtuneError, ResultsError
from auvtune.files import read_gains
from auvtune.results import write_csv, write_json
from auvtune.runner import CHECKPOINT, execute_run, is_complete

__all__ = ["SUMMARY_COLUMNS", "execute_batch_run", "run_batch"]

SUMMARY_COLUMNS = ["run", "loop", "disturbance", "seed", "kp", "ki", "kd", "cost", "itae",
                   "status", "error", "elapsed_s"]


def _row(run: BatchRun, gains: pd.DataFrame | None, status: str, error: str,
         elapsed: float) -> dict:
    row = {"run": run.name, "loop": run.options["loop"], "disturbance": run.disturbance,
           "seed": run.options["seed"], "status": status, "error": error, "elapsed_s": elapsed}
    if gains is not None:
        best = gains[gains["source"] == "ga"].iloc[0]
        row.update({key: float(best[key]) for key in ("kp", "ki", "kd", "cost", "itae")})
    return row


def execute_batch_run(run: BatchRun, folder: str, resume: bool, force: bool) -> dict:
    """Execute one run of a batch and return its summary row; never raises for a bad run."""
    started = time.perf_counter()
    path = Path(folder)
    if resume and is_complete(path):
        return _row(run, read_gains(path / "gains.csv"), "done", "", 0.0)
    try:
        result = execute_run(run.options, path, resume=resume and (path / CHECKPOINT).is_file(),
                             force=force, plots=True)
    except AuvtuneError as exc:
        return _row(run, None, "failed", str(exc), time.perf_counter() - started)
    except Exception as exc:  # a bug in one run must not take the batch down
        return _row(run, None, "failed", f"{type(exc).__name__}: {exc}",
                    time.perf_counter() - started)
    return _row(run, result.gains, "ok", "", time.perf_counter() - started)


def run_batch(
    runs: list[BatchRun],
    out: Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    on_done: Callable[[dict], None] | None = None,
) -> pd.DataFrame:
    """Run a batch into ``out``; write ``out/summary.csv`` and return it.

    Parameters
    ----------
    runs : list of BatchRun
    out : Path
        Batch folder; each run goes to ``out/<run name>``.
    workers : int
        Local processes (1 runs inline). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask distributed scheduler (``tcp://host:8786``).
    resume : bool
        Skip finished runs and continue interrupted ones.
    force : bool
        Replace existing run folders.
    on_done : callable, optional
        Called with each run's summary row as it finishes.
    """
    out = Path(out)
    if out.exists() and not (resume or force) and any(out.iterdir()):
        raise ResultsError(f"{out} already exists: pass --resume to continue it or --force")
    if workers < 1:
        raise AuvtuneError(f"--workers must be >= 1, got {workers}")
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "batch.json", [run.model_dump() for run in runs])
    jobs = [(run, str(out / run.name), resume, force) for run in runs]
    rows: dict[str, dict] = {}

    def finished(row: dict) -> None:
        rows[row["run"]] = row
        ordered = [rows[run.name] for run in runs if run.name in rows]
        write_csv(out / "summary.csv", pd.DataFrame(ordered, columns=SUMMARY_COLUMNS))
        if on_done is not None:
            on_done(row)

    if scheduler is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(scheduler, timeout="10s") as client:
            futures = [client.submit(execute_batch_run, *job, pure=False) for job in jobs]
            for future in dask_completed(futures):
                finished(future.result())
    elif workers == 1:
        for job in jobs:
            finished(execute_batch_run(*job))
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(execute_batch_run, *job) for job in jobs]
            for future in as_completed(futures):
                finished(future.result())
    return pd.DataFrame([rows[run.name] for run in runs], columns=SUMMARY_COLUMNS)
