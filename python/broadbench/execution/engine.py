"""Running a grid: look up the store, compute only the missing cells, store each chunk as it lands."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass

import numpy as np

from broadbench.algorithms import Algorithm, get
from broadbench.algorithms.plugins import SpeedNote
from broadbench.data.dataset import Group
from broadbench.errors import SelectionError
from broadbench.execution.pool import ThreadPool, WorkerPool
from broadbench.execution.worker import Chunk, ChunkResult, TrialRef, prime, run_chunk
from broadbench.results import MISSING, OK, GridResult, cells_of, expand_grid
from broadbench.store import AlgorithmInfo, ResultsStore

KERNEL_CELLS_PER_CHUNK = 8192
"""A fused-kernel chunk: large enough that the per-call costs (converting the trials, one store
transaction) stay a few percent of its kernel time, small enough that a kill loses under a second of
work. ``make bench`` measures the search end to end against the kernel alone."""
KERNEL_LANES = 64
"""Settings per chunk are a multiple of this: the f32 Rust kernels step four 16-lane AVX-512 registers
(64 settings) at once, and a smaller chunk leaves registers idle."""
DASK_CONNECT_TIMEOUT_S = 10.0
MAX_JOBS = 4 * (os.cpu_count() or 1)
"""More worker processes than this only contend for the cores (and each holds a copy of what it loads)."""
MAX_CELLS = 5_000_000
"""Settings × trials one run may hold: its result arrays take ~60 bytes a cell (300 MB here), and at the
Rust kernels' ~1 s per 10⁴ cells on the paper's trials it is hours of work (the paper's Mahony grid on 39
trials is 160 000 cells). Counted before the grid is expanded."""

Progress = Callable[[int, str], AbstractContextManager[Callable[[int], None]]]
"""How a run reports progress: ``progress(total, label)`` opens a display of ``total`` cells for the
run named ``label`` and yields ``advance(n)``, called as each chunk of ``n`` cells lands. The CLI
supplies a progress bar; the library draws nothing itself."""


@dataclass
class RunResult:
    grid: GridResult
    computed: int
    reused: int


def _chunks(
    algo, variant: str, settings: list[dict], trials: list, missing: np.ndarray, fused: bool
) -> list[tuple[Chunk, list[int], list[int]]]:
    """Missing cells as chunks, each with its settings' and trials' indices. Settings missing the
    same trials share fused-kernel chunks; other algorithms get one chunk per cell, each setting's
    longest trials first, so that a pool's last chunks of a setting are short ones (an optimiser step is
    one setting: its workers finish nearly together)."""
    module = getattr(algo.estimator, "__module__", "") or ""
    by_pattern: dict[bytes, list[int]] = {}
    for i, row in enumerate(missing):  # a row's bytes name the trials it misses, without listing them per row
        by_pattern.setdefault(row.tobytes(), []).append(i)
    by_trials = {tuple(np.flatnonzero(missing[rows[0]]).tolist()): rows for rows in by_pattern.values()}
    by_trials.pop((), None)  # settings with every cell stored
    out = []
    for cols, rows in by_trials.items():
        if fused:
            step = KERNEL_LANES * max(1, math.ceil(KERNEL_CELLS_PER_CHUNK / len(cols) / KERNEL_LANES))
            blocks = [(rows[k : k + step], list(cols)) for k in range(0, len(rows), step)]
        else:
            longest_first = sorted(cols, key=lambda j: -trials[j].n_samples)
            blocks = [([i], [j]) for i in rows for j in longest_first]
        for srows, tcols in blocks:
            chunk = Chunk(
                algo.name,
                variant,
                module,
                tuple(tuple(settings[i].items()) for i in srows),
                tuple(TrialRef.of(trials[j]) for j in tcols),
            )
            out.append((chunk, srows, tcols))
    return out


def _key(chunk: Chunk) -> tuple:
    # Landed results come back in any order, from other processes too: known by content.
    return chunk.settings, tuple(t.name for t in chunk.trials)


def _fill(grid: GridResult, rows: list[int], cols: list[int], result: ChunkResult) -> None:
    """Writes a landed chunk into the run's result as a lookup of the store would read it back."""
    shape = (len(rows), len(cols))
    cells = np.ix_(rows, cols)
    status = np.asarray(result.status, dtype=object).reshape(shape)
    rmse = np.asarray(result.rmse_deg, dtype=float).reshape(*shape, 3)
    ok = status == OK
    grid.rmse_deg[cells] = np.where(ok[..., None], rmse, np.nan)
    grid.status[cells] = status
    grid.runtime_s[cells] = np.asarray(result.runtime_s, dtype=float).reshape(shape)
    if grid.reasons:  # a failed cell computed again that succeeds now
        for i, j in cells_of(ok):
            grid.reasons.pop((rows[i], cols[j]), None)
    for i, j in cells_of(~ok):
        grid.reasons[rows[i], cols[j]] = result.reason[i * len(cols) + j]


def _store(store: ResultsStore, result: ChunkResult, version: str) -> None:
    c = result.chunk
    store.put_block(
        c.algorithm,
        c.variant,
        version,
        [dict(s) for s in c.settings],
        [(t.name, t.file_hash) for t in c.trials],
        result.rmse_deg,
        result.status,
        result.reason,
        result.runtime_s,
    )


@contextmanager
def _silent(total: int, label: str) -> Iterator[Callable[[int], None]]:
    yield lambda n: None


def run_grid(
    trials: list,
    algorithm: Algorithm | str,
    grid,
    variant: str | None = None,
    *,
    store: ResultsStore | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
    groups: Sequence[Group] = (),
    n_trials_total: int | None = None,
    pool: WorkerPool | ThreadPool | None = None,
    timeout_s: float | None = None,
) -> RunResult:
    """Every setting of ``grid`` on every trial, computing only what ``store`` lacks.

    Fused-kernel (Rust) algorithms run in this process (the kernel uses all cores); Python algorithms
    run in a process pool of ``jobs`` workers; with ``scheduler`` (``tcp://HOST:PORT``) every chunk
    runs on that Dask cluster and workers load the trials by path. Each finished chunk is written to
    the store in one transaction, so an interrupted run resumes where it stopped. ``pool`` (from
    :func:`worker_pool`) reuses one pool across calls, as an optimiser's many small steps want.
    ``timeout_s`` bounds each cell of a Python algorithm: one that overruns is stopped and stored as failed
    (so are the cells of a worker process that dies). ``progress`` (see :data:`Progress`) is told of every
    chunk that lands.
    """
    algo = algorithm if isinstance(algorithm, Algorithm) else get(algorithm)
    variant, _ = algo.resolve(variant, {})
    check_jobs(jobs)
    if scheduler:
        scheduler = check_scheduler(scheduler)
    check_cells(grid, len(trials))
    check_timeout(timeout_s)
    settings = [algo.resolve(variant, s)[1] for s in expand_grid(grid)]
    # Without a file, an in-memory store keeps the one code path (and dedups repeated settings).
    store = store if store is not None else ResultsStore(":memory:")
    store.record_dataset(trials, groups, n_trials_total or _total(trials))
    store.record_algorithm(AlgorithmInfo.of(algo))  # the store describes what it holds (labels, units, 6D)
    found = store.lookup(algo.name, variant, algo.version, settings, trials)
    missing = found.status == MISSING
    n_missing = int(missing.sum())
    fused = algo.grid_kernel is not None
    chunks = _chunks(algo, variant, settings, trials, missing, fused)

    # The result is what was found plus each chunk as it lands: a second lookup would read the whole grid again.
    where = {_key(c): (srows, tcols) for c, srows, tcols in chunks}
    note = SpeedNote(algo, n_missing, 1 if jobs == 1 or scheduler else jobs)
    display = progress if progress is not None and n_missing else _silent
    with display(n_missing, f"{algo.name}:{variant}") as advance:

        def land(result: ChunkResult) -> None:
            _store(store, result, algo.version)
            _fill(found, *where[_key(result.chunk)], result)
            advance(result.chunk.n_cells)
            note.add(result.runtime_s)

        todo = [c for c, _, _ in chunks]
        if scheduler:
            _run_dask(scheduler, todo, land)
        elif fused:
            _overlapped(chunks, trials, land)
        elif pool is not None:
            pool.run(todo, land)
        elif (jobs == 1 or len(chunks) <= 1) and timeout_s is None and algo.runs_in != "plugin":
            for chunk, _, tcols in chunks:
                land(run_chunk(chunk, [trials[j] for j in tcols]))
        else:
            # A plugin runs in worker processes even with one job: one that crashes fails its cells alone.
            with worker_pool(jobs, trials, timeout_s, threads=algo.releases_gil) as fresh:
                fresh.run(todo, land)

    found.n_trials_total = n_trials_total or _total(trials)
    return RunResult(found, n_missing, len(settings) * len(trials) - n_missing)


def check_jobs(jobs: int) -> int:
    if not 1 <= jobs <= MAX_JOBS:
        raise SelectionError(
            f"jobs={jobs} is not a positive number of processes up to {MAX_JOBS} (4 per CPU core)",
            hint="e.g. 2",
            argument="jobs",
        )
    return jobs


def check_cells(grid, n_trials: int) -> None:
    """Refuses a grid of more than :data:`MAX_CELLS` settings × trials, from its size alone."""
    n_settings = len(grid) if isinstance(grid, list) else math.prod(len(v) for v in grid.values())
    if n_settings * n_trials > MAX_CELLS:
        raise SelectionError(
            f"the grid has {n_settings} settings × {n_trials} trials = {n_settings * n_trials:.3g} cells, "
            f"more than the limit of {MAX_CELLS:.0e}",
            hint="use a coarser grid step, fewer trials, or a continuous search with a budget (--optimize --budget N)",
        )


def _total(trials: list) -> int:
    from broadbench import N_TRIALS_TOTAL

    return max(N_TRIALS_TOTAL, len(trials))


@contextmanager
def worker_pool(
    jobs: int, trials: list, timeout_s: float | None = None, threads: bool = False
) -> Iterator[WorkerPool | ThreadPool]:
    """Worker processes, forked so that they inherit the already loaded ``trials``; with ``threads``
    (algorithms that release the GIL, ``Algorithm.releases_gil``) and no timeout, a thread pool in this
    process, which needs no pickling and no worker start-up (and isolates nothing)."""
    prime(trials)
    if threads and timeout_s is None:
        with ThreadPool(check_jobs(jobs)) as threaded:
            yield threaded
        return
    with WorkerPool(check_jobs(jobs), check_timeout(timeout_s)) as pool:
        yield pool


def check_timeout(timeout_s: float | None) -> float | None:
    if timeout_s is not None and not (math.isfinite(timeout_s) and timeout_s > 0):
        raise SelectionError(
            f"timeout_s={timeout_s} is not a positive number of seconds", hint="e.g. 60", argument="timeout_s"
        )
    return timeout_s


def _overlapped(chunks: list[tuple[Chunk, list[int], list[int]]], trials: list, land) -> None:
    """Fused-kernel chunks in order, the next one computing on a thread (the kernels release the
    GIL) while this thread stores the last: the store writes hide behind the kernel."""
    with ThreadPoolExecutor(max_workers=1) as ahead:
        pending = None
        for chunk, _, tcols in chunks:
            running = ahead.submit(run_chunk, chunk, [trials[j] for j in tcols])
            if pending is not None:
                land(pending.result())
            pending = running
        if pending is not None:
            land(pending.result())


_ADDRESS = re.compile(r"(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")


def check_scheduler(address: str) -> str:
    """A Dask scheduler address ``[tcp://]HOST:PORT``, checked before anything runs (not after a
    connection timeout)."""
    m = _ADDRESS.fullmatch(address.strip())
    if not m or not 0 < int(m[3]) < 65536:
        raise SelectionError(
            f"scheduler '{address}' is not a scheduler address",
            hint="give tcp://HOST:PORT (port 1–65535), e.g. tcp://127.0.0.1:8786",
            argument="scheduler",
        )
    return address.strip()


def _run_dask(scheduler: str, chunks: list[Chunk], land) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SelectionError(
            "a Dask scheduler needs dask.distributed", hint="pip install 'dask[distributed]'", argument="scheduler"
        ) from None
    try:
        client = Client(scheduler, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise SelectionError(
            f"cannot reach the Dask scheduler at {scheduler} ({e})",
            hint="start one with `dask scheduler` and workers with `dask worker HOST:PORT`",
        ) from None
    with client, client.as_current():
        futures = client.map(run_chunk, chunks, pure=False)
        try:
            for future in as_completed(futures):
                land(future.result())
        except BaseException:
            client.cancel(futures)
            raise
