"""The results store: one SQLite file that keeps every evaluated (setting, trial) cell.

Key: (algorithm, variant, algorithm version, parameter values as canonical JSON, trial name, SHA-256
of the trial file). Value: total / heading / inclination RMSE in degrees, status (``ok`` or
``failed``), the failure reason and the runtime. A changed trial file or a bumped
``Algorithm.version`` gives a new key, so stale rows are never reused.

Durability: WAL journal, a busy timeout, and each chunk of cells written in one transaction, so a
run killed at any moment (SIGINT or SIGKILL) keeps every chunk it committed and the same command
resumes with what is missing; several processes may write at once.

Loading API (reports build on this; nothing here recomputes anything)::

    from broadbench.store import ResultsStore, DEFAULT_STORE
    store = ResultsStore("broadbench-results.sqlite")
    store.entries()  # [StoreEntry(algorithm, variant, version, n_settings, n_trials, n_rows, n_failed)]
    grid = store.load("madgwick", "xio")  # GridResult: every stored setting x trial, status per cell
    from broadbench.search import summary_from_store
    summary_from_store(store, "madgwick", "xio").to_json()   # the `broadbench search --json` document

``store.groups()`` returns the trials.json groups recorded with the runs, ``store.rows()`` the flat
table (also ``export_csv`` / ``export_parquet``).
"""

from broadbench.store.results import DEFAULT_STORE, Cell, ResultsStore, StoreEntry, canonical_params

__all__ = ["DEFAULT_STORE", "Cell", "ResultsStore", "StoreEntry", "canonical_params"]
