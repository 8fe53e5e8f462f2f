"""broadbench — the BROAD benchmark for robust inertial orientation estimation.

Data flows one way: ``data`` → ``algorithms`` → ``evaluation`` / ``search`` → ``store`` → ``reports``.
Conventions (see :mod:`broadbench.frames`): SI units, quaternions ``[w, x, y, z]``, sensor-to-ENU.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("broadbench")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

N_TRIALS_TOTAL = 39
"""Number of trials in the full BROAD dataset; aggregates on fewer say "N of 39 trials"."""


def trials_note(n: int, total: int = N_TRIALS_TOTAL) -> str:
    """The caveat every aggregate carries when the dataset is incomplete."""
    if n >= total:
        return f"all {total} trials"
    return f"{n} of {total} trials — not the paper's {total}-trial numbers"


__all__ = ["N_TRIALS_TOTAL", "__version__", "trials_note"]
