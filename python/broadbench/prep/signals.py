"""Signal helpers shared by synchronization, alignment, annotation and the quality checks."""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt

from broadbench.frames import quat_conj, quat_mul, quat_to_rotvec

LOWPASS_HZ = 10.0
"""Cutoff of the zero-phase low-pass both appendices apply before comparing IMU and OMC signals."""


def lowpass(x: np.ndarray, rate: float, cutoff_hz: float = LOWPASS_HZ) -> np.ndarray:
    """Zero-phase (forward-backward) 2nd-order Butterworth low-pass along axis 0.

    Zero phase matters: any filter delay would shift the estimated time offset.
    """
    b, a = butter(2, cutoff_hz / (rate / 2))
    x = np.asarray(x, float)
    # filtfilt needs more samples than its padding; shorter signals are returned unfiltered.
    if len(x) <= 3 * max(len(a), len(b)):
        return x.copy()
    return filtfilt(b, a, x, axis=0)


def valid_rows(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, float)
    return np.isfinite(x).all(axis=1) if x.ndim == 2 else np.isfinite(x)


def fill_gaps(x: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Linear interpolation over invalid rows (edges held), so a filter does not spread NaN."""
    x = np.array(x, float)
    valid = valid_rows(x) if valid is None else np.asarray(valid, bool)
    if valid.all() or not valid.any():
        return x
    idx = np.arange(len(x))
    cols = x.reshape(len(x), -1)
    for c in range(cols.shape[1]):
        cols[:, c] = np.interp(idx, idx[valid], cols[valid, c])
    return cols.reshape(x.shape)


def dilate(mask: np.ndarray, n: int) -> np.ndarray:
    """Grows the True runs of a boolean array by ``n`` samples on both sides."""
    mask = np.asarray(mask, bool)
    if n <= 0 or not mask.any():
        return mask.copy()
    kernel = np.ones(2 * n + 1)
    return np.convolve(mask.astype(float), kernel, mode="same") > 0.5


def backward_rate(quat: np.ndarray, rate: float) -> np.ndarray:
    """Body-frame angular rate (N, 3) in rad/s from consecutive orientations (paper eqs. A1–A2).

    The rate of ``q(t_{k-1})⁻¹ ⊗ q(t_k)`` is assigned to ``t_k`` as the paper writes it (BROAD's
    own synchronization uses this convention, so it must be kept to reproduce its time base).
    Row 0 and rows next to a NaN orientation are NaN.
    """
    q = np.asarray(quat, float)
    out = np.full((len(q), 3), np.nan)
    if len(q) > 1:
        out[1:] = quat_to_rotvec(quat_mul(quat_conj(q[:-1]), q[1:])) * rate
    return out


def central_rate(quat: np.ndarray, rate: float) -> np.ndarray:
    """Body-frame angular rate (N, 3) in rad/s by the central difference ``q(t_{k-1})⁻¹ ⊗ q(t_{k+1})``
    over two sample periods: centred on ``t_k``, so it has no half-sample lag. First/last row NaN."""
    q = np.asarray(quat, float)
    out = np.full((len(q), 3), np.nan)
    if len(q) > 2:
        out[1:-1] = quat_to_rotvec(quat_mul(quat_conj(q[:-2]), q[2:])) * (rate / 2)
    return out
