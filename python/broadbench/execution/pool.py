"""Worker processes for Python algorithms that know which chunk each of them holds.

A ``concurrent.futures`` process pool breaks as a whole when one worker dies (a plugin's ``os._exit``, a
segfault in C code), cannot stop one overrunning task, and leaves its workers running when the parent is
killed. Here each worker runs one chunk at a time and the parent waits on every worker's pipe and process
sentinel: a worker that dies fails exactly its chunk, with the exit status as the reason, and is replaced;
a chunk that overruns the per-cell timeout is killed the same way; and every worker exits on its own
within a second of its parent's death (it watches its parent's pid), SIGKILL included.
"""

from __future__ import annotations

import ctypes
import faulthandler
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from multiprocessing.connection import wait

import numpy as np

from broadbench.evaluation import _reason
from broadbench.execution.worker import Chunk, ChunkResult, run_chunk
from broadbench.results import FAILED

PARENT_POLL_S = 0.5
"""How often a worker checks that its parent is alive."""


def failed_result(chunk: Chunk, reason: str) -> ChunkResult:
    n = chunk.n_cells
    return ChunkResult(chunk, np.full((n, 3), np.nan), [FAILED] * n, [reason] * n, np.full(n, np.nan))


def _exit_reason(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"the worker process running it was killed by {name}"
    return f"the worker process running it exited with code {exitcode} (os._exit or a crash in the algorithm)"


def watch_parent(parent: int) -> None:
    """Runs in a worker's thread: exits the worker once ``parent`` is gone (SIGKILL included)."""
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:  # re-parented: the parent is gone, and nobody will read our results
            os._exit(1)


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters
KEEP_FREED_BYTES = 256 << 20
MMAP_ABOVE_BYTES = 32 << 20  # glibc's largest mmap threshold on 64-bit


def keep_freed_memory() -> None:
    """Lets this process's C allocator keep the memory a cell frees for the next cell.

    glibc hands large blocks (a trajectory, a filter's output arrays) back to the kernel when they are
    freed, so each cell of a Python filter faulted its megabytes of fresh pages in again, which cost a
    VQF worker up to a third as much system time as the filter's own work. With these limits the blocks
    stay in the heap (a worker holds about its largest cell's memory). Elsewhere (musl, macOS) it does
    nothing. Results do not depend on it."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt(_M_MMAP_THRESHOLD, MMAP_ABOVE_BYTES)
    mallopt(_M_TRIM_THRESHOLD, KEEP_FREED_BYTES)


def _serve(conn, parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and then stops us
    keep_freed_memory()
    faulthandler.disable()  # a crash is reported once, by the parent, as the chunk's reason: no dump on stderr
    threading.Thread(target=watch_parent, args=(parent,), daemon=True).start()
    while True:
        try:
            chunk = conn.recv()
        except (EOFError, OSError):
            os._exit(0)
        try:
            result = run_chunk(chunk)
        except BaseException as e:  # noqa: BLE001 - sys.exit, MemoryError, anything a plugin's import raises
            result = failed_result(chunk, _reason(e))
        try:
            conn.send(result)
        except (OSError, ValueError):
            os._exit(1)


class _Worker:
    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(child, os.getpid()), daemon=True)
        self.process.start()
        child.close()
        self.chunk: Chunk | None = None
        self.deadline = float("inf")

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(5)
        self.conn.close()


class WorkerPool:
    """``jobs`` forked worker processes (they inherit the trials loaded before the pool starts)."""

    def __init__(self, jobs: int, timeout_s: float | None = None):
        self.jobs, self.timeout_s = jobs, timeout_s
        self._ctx = multiprocessing.get_context("fork")
        self._workers: list[_Worker] = []

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        for w in self._workers:
            w.stop()
        self._workers.clear()

    def _budget(self, chunk: Chunk) -> float:
        return float("inf") if self.timeout_s is None else self.timeout_s * chunk.n_cells

    def run(self, chunks: Iterable[Chunk], land: Callable[[ChunkResult], None]) -> None:
        """Runs every chunk, calling ``land`` with each result (in this process) as it arrives."""
        todo = deque(chunks)
        while len(self._workers) < min(self.jobs, len(todo)):
            self._workers.append(_Worker(self._ctx))
        try:
            while True:
                for w in self._workers:
                    self._give(w, todo)
                busy = [w for w in self._workers if w.chunk is not None]
                if not busy:
                    return
                timeout = min(3600.0, max(0.0, min(w.deadline for w in busy) - time.monotonic()))
                ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout))
                for w in busy:
                    if w.conn in ready:
                        try:
                            result = w.conn.recv()
                        except (EOFError, OSError):
                            result = None
                        if result is not None:
                            w.chunk = None
                            self._give(w, todo)  # it computes its next chunk while this one is stored
                            land(result)
                            continue
                    died = w.conn in ready or w.process.sentinel in ready
                    if died or time.monotonic() >= w.deadline:
                        self._replace(w, land, overran=not died)
        except BaseException:
            self.close()
            raise

    def _give(self, w: _Worker, todo: deque[Chunk]) -> None:
        """Sends an idle worker the next chunk, if any is left."""
        if w.chunk is not None or not todo:
            return
        w.chunk = todo.popleft()
        w.deadline = time.monotonic() + self._budget(w.chunk)
        try:
            w.conn.send(w.chunk)
        except OSError:
            pass  # died idle: its sentinel is ready, and the chunk fails below

    def _replace(self, w: _Worker, land: Callable[[ChunkResult], None], overran: bool) -> None:
        """Fails the chunk of a worker that died or overran, and starts a fresh worker in its place."""
        chunk = w.chunk
        assert chunk is not None  # only busy workers are replaced
        w.stop()
        reason = (
            f"timed out after {self.timeout_s:g} s per cell; its worker process was stopped"
            if overran
            else _exit_reason(w.process.exitcode)
        )
        self._workers[self._workers.index(w)] = _Worker(self._ctx)
        land(failed_result(chunk, reason))


class ThreadPool:
    """Threads in this process, for algorithms that release the GIL: no start-up and no pickling, and no
    isolation either (a crash ends the run), so a timeout always gets :class:`WorkerPool`."""

    def __init__(self, jobs: int):
        self._executor = ThreadPoolExecutor(max_workers=jobs)

    def __enter__(self) -> ThreadPool:
        return self

    def __exit__(self, *exc) -> None:
        self._executor.shutdown(cancel_futures=True)

    def run(self, chunks: Iterable[Chunk], land: Callable[[ChunkResult], None]) -> None:
        pending = {self._executor.submit(run_chunk, c) for c in chunks}
        try:
            while pending:
                done, pending = futures_wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    land(f.result())
        except BaseException:
            for f in pending:
                f.cancel()
            raise
