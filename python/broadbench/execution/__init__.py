"""Running missing work: fused Rust kernels in-process, Python algorithms in a process pool
(``jobs``), or any algorithm on a Dask distributed cluster (``scheduler="tcp://HOST:PORT"``).

``run_grid(trials, algorithm, grid, variant, store=ResultsStore(...))`` returns a
:class:`RunResult` (the full :class:`~broadbench.results.GridResult` plus how many cells were
computed now and how many came from the store). ``progress=`` takes a :data:`Progress` callback
(the CLI's bar is ``broadbench.cli.progress.progress_bar``).
"""

from broadbench.execution.engine import Progress, RunResult, run_grid, worker_pool
from broadbench.execution.worker import Chunk, TrialRef, run_chunk

__all__ = ["Chunk", "Progress", "RunResult", "TrialRef", "run_chunk", "run_grid", "worker_pool"]
