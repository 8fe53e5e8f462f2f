"""Two baselines that bracket real filters: gyroscope only and accelerometer+magnetometer only."""

from __future__ import annotations

import numpy as np

from broadbench import _core
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm
from broadbench.frames import quat_from_matrix


def strapdown(trial, variant: str, params: dict) -> np.ndarray:
    """Integrates the gyroscope from the first valid ground-truth orientation (bias uncorrected)."""
    return _core.strapdown(trial.gyr, trial.rate, tuple(trial.first_valid_reference()))


def triad(trial, variant: str, params: dict) -> np.ndarray:
    """Per-sample TRIAD: up from the accelerometer, east from mag × up, north = up × east."""
    up = trial.acc / np.linalg.norm(trial.acc, axis=1, keepdims=True)
    east = np.cross(trial.mag, up)
    east /= np.linalg.norm(east, axis=1, keepdims=True)
    north = np.cross(up, east)
    # Rows are the ENU axes in sensor coordinates, so the matrix maps sensor vectors to ENU.
    return quat_from_matrix(np.stack([east, north, up], axis=1))


register(
    Algorithm(
        "strapdown",
        "gyroscope strapdown integration from the first ground-truth orientation",
        strapdown,
        uses_mag=False,
        runs_in="rust",
        dims="3D",
    )
)
register(Algorithm("triad", "accelerometer + magnetometer only (TRIAD per sample, no gyroscope)", triad))
