"""Shared fixtures. The real BROAD data is found through $BROADBENCH_DATA (CI: ../shared/broad)."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from broadbench.data import Dataset


def pytest_configure(config):
    # Decoded trials are cached per test session, never in the user's cache directory.
    import tempfile

    os.environ.setdefault("BROADBENCH_CACHE", tempfile.mkdtemp(prefix="broadbench-cache-"))


def _data_dir() -> Path:
    value = os.environ.get("BROADBENCH_DATA")
    if not value or not Path(value).is_dir():
        raise pytest.UsageError(
            "set BROADBENCH_DATA to a BROAD folder (e.g. ../shared/broad); the tests need real trials"
        )
    return Path(value)


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return _data_dir()


@pytest.fixture(scope="session")
def dataset(data_dir) -> Dataset:
    return Dataset.open(data_dir)


@pytest.fixture(scope="session")
def trial02(dataset):
    return dataset.load("02_undisturbed_slow_rotation_B")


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
