"""broadbench — the BROAD benchmark for robust inertial orientation estimation.

Data flows one way: ``data`` → ``algorithms`` → ``evaluation`` / ``search`` → ``store`` → ``reports``.
Conventions (see :mod:`broadbench.frames`): SI units, quaternions ``[w, x, y, z]``, sensor-to-ENU.
"""


def __getattr__(name: str) -> str:
    # The installed version is read on first use: importlib.metadata costs a tenth of a second of every
    # command's start-up, and most commands never print it.
    if name != "__version__":
        raise AttributeError(f"module 'broadbench' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("broadbench")
    except PackageNotFoundError:  # running from a source tree without installation
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value


N_TRIALS_TOTAL = 39
"""Number of trials in the full BROAD dataset; aggregates on fewer say "N of 39 trials"."""


def trials_note(n: int, total: int = N_TRIALS_TOTAL) -> str:
    """The caveat every aggregate carries when the dataset is incomplete."""
    if n >= total:
        return f"all {total} trials"
    return f"{n} of {total} trials — not the paper's {total}-trial numbers"


__all__ = ["N_TRIALS_TOTAL", "__version__", "trials_note"]
