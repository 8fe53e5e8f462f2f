"""The ``broadbench`` command line: every verb is a thin wrapper over a library call."""

import os

# A command's arithmetic runs in the Rust core and in its own pools: OpenBLAS's threads (NumPy's and
# SciPy's) would only spin up and wait, ~0.1 s of CPU per command. A caller's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
