"""Figures drawn in forked worker processes.

matplotlib draws in single-threaded Python and a report's ~100 figures are independent of each
other, so on N cores they take about 1/N of the time. Jobs are plain closures: the workers are
forked after the jobs are listed, so they inherit them and nothing but the results is pickled.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import TypeVar

from broadbench.errors import DataError
from broadbench.execution.pool import watch_parent

T = TypeVar("T")
_JOBS: Sequence[Callable[[], object]] = ()


def _start_worker(parent: int) -> None:
    threading.Thread(target=watch_parent, args=(parent,), daemon=True).start()


def _run(k: int) -> object:
    return _JOBS[k]()


def run_jobs(jobs: Sequence[Callable[[], T]], n_jobs: int | None = None) -> list[T]:
    """Every job's result, in order, from ``n_jobs`` forked processes (default: one per core); in this
    process when one is enough. An exception raised by a job is raised here."""
    global _JOBS
    n = min(n_jobs or os.cpu_count() or 1, len(jobs))
    if n <= 1:
        return [job() for job in jobs]
    _JOBS = jobs
    try:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(n, mp_context=ctx, initializer=_start_worker, initargs=(os.getpid(),)) as pool:
            return list(pool.map(_run, range(len(jobs))))  # type: ignore[arg-type]
    except BrokenProcessPool:
        raise DataError(
            "a process drawing the report's figures died (out of memory?)",
            hint="run the same command with --jobs 1",
        ) from None
    finally:
        _JOBS = ()
