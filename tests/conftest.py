"""Shared fixtures.

Two datasets: the full BROAD data, found through $BROADBENCH_DATA (CI sets it; ``make`` uses
../shared/broad when it sits beside the checkout), and ``tests/data/broad``, a few seconds cut from
three BROAD trials that ships with the tests. Tests that need the full data carry the ``dataset``
marker (tests asking for the ``dataset``, ``data_dir`` or ``trial02`` fixtures get it automatically)
and are skipped, with the reason, when $BROADBENCH_DATA is not set. Without it, code that looks the
data up itself (the CLI, the examples of the docs) finds the small cut through $BROADBENCH_DATA.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import settings

from broadbench.data import Dataset

SMALL_DIR = Path(__file__).parent / "data" / "broad"
FULL_FIXTURES = {"dataset", "data_dir", "trial02"}
_FULL: dict[str, Path | None] = {"dir": None}
SKIP_REASON = "needs the full BROAD dataset: set BROADBENCH_DATA to a BROAD folder"


# The same examples on every run: a property that fails in CI fails again on the developer's machine, and a
# run cannot turn red by drawing a new case (longer hunts: BB_EXAMPLES, or a profile of your own).
settings.register_profile("broadbench", derandomize=True)
settings.load_profile("broadbench")


def pytest_configure(config):
    # Decoded trials are cached per test session, never in the user's cache directory.
    import tempfile

    os.environ.setdefault("BROADBENCH_CACHE", tempfile.mkdtemp(prefix="broadbench-cache-"))
    # The CLI prints at the terminal's width; tests read its output as a pipe does (100 columns), also in the
    # pytest-xdist workers of `make test`, which are given COLUMNS=80.
    for name in ("COLUMNS", "LINES"):
        os.environ.pop(name, None)
    config.addinivalue_line("markers", "dataset: needs the full BROAD dataset ($BROADBENCH_DATA); skipped without it")
    value = os.environ.get("BROADBENCH_DATA")
    # The small cut is never the full dataset: pytest-xdist's workers inherit it from the controller below.
    if value and Path(value).resolve() != SMALL_DIR.resolve():
        if not Path(value).is_dir():
            raise pytest.UsageError(f"BROADBENCH_DATA={value} is not a folder; point it at a BROAD folder or unset it")
        _FULL["dir"] = Path(value)
    else:
        os.environ["BROADBENCH_DATA"] = str(SMALL_DIR)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if FULL_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.dataset)
        if _FULL["dir"] is None and item.get_closest_marker("dataset"):
            item.add_marker(pytest.mark.skip(reason=SKIP_REASON))


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if _FULL["dir"] is None:
        pytest.skip(SKIP_REASON)
    return _FULL["dir"]


@pytest.fixture(scope="session")
def dataset(data_dir) -> Dataset:
    return Dataset.open(data_dir)


@pytest.fixture(scope="session")
def trial02(dataset):
    return dataset.load("02_undisturbed_slow_rotation_B")


@pytest.fixture(scope="session")
def env_data() -> Dataset:
    """The data the CLI finds by itself: the full dataset when $BROADBENCH_DATA is set, else the small cut.
    For tests that compare a CLI run with a library call on the same trials."""
    return Dataset.open()


@pytest.fixture(scope="session")
def small() -> Dataset:
    """The cut of three BROAD trials in tests/data/broad (always present)."""
    return Dataset.open(SMALL_DIR)


@pytest.fixture(scope="session")
def small02(small):
    """4000 samples (14 s) of trial 02, slow rotation, from 1000 samples before its movement phase."""
    return small.load("02_undisturbed_slow_rotation_B")


def cut(trial, start: int, n: int):
    """Samples ``start`` … ``start + n - 1`` of a trial, as a trial."""
    from dataclasses import replace

    s = slice(start, start + n)
    return replace(
        trial,
        gyr=trial.gyr[s],
        acc=trial.acc[s],
        mag=trial.mag[s],
        opt_quat=trial.opt_quat[s],
        opt_pos=trial.opt_pos[s],
        movement=trial.movement[s],
    )


def write_broad_hdf5(path: Path, fields: dict, rate: float = 2000 / 7, info: str = "synthetic") -> Path:
    """Writes a file in BROAD's HDF5 layout (test helper for bad-input cases)."""
    with h5py.File(path, "w") as f:
        for k, v in fields.items():
            f.create_dataset(k, data=v)
        f.attrs["sampling_rate"] = rate
        f.attrs["info"] = info
    return path


def synthetic_fields(n: int = 200, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return {
        "imu_gyr": rng.normal(size=(n, 3)) * 0.1,
        "imu_acc": np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(size=(n, 3)) * 0.01,
        "imu_mag": np.tile([0.0, 20.0, -40.0], (n, 1)),
        "opt_quat": q,
        "opt_pos": rng.normal(size=(n, 3)),
        "movement": np.ones(n, dtype=bool),
    }
