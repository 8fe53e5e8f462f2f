"""Time synchronization on real trials un-synchronized with known offsets and clock drifts.

Tolerances: offset 1 ms (under a third of the 3.5 ms sample period), drift 5 ppm (under 3 ms over a
10-minute trial), and 0.15° RMS between the resampled and the
original orientation over motion (the 285.7 → 120 → 285.7 Hz round trip alone costs up to ~0.09°).
"""

from __future__ import annotations

import numpy as np
import pytest

from broadbench.data import Dataset
from broadbench.errors import DataError
from broadbench.metrics import trial_rmse
from broadbench.prep import sync
from prep_support import OMC_RATE, unsync

# "Any trial": every present one (about half a second each). 11 and 27 rotate little, so the coarse
# search lands a few ms off and the refinement has to move from a start close to its optimum (a start
# near zero once stalled the solver).
TRIALS = [f"{e.number:02d}" for e in Dataset.open().present]


@pytest.mark.parametrize("number", TRIALS)
def test_sync_recovers_offset_and_drift(dataset, number):
    trial = dataset.trials(number)[0]
    rng = np.random.default_rng(int(number))
    offset, drift = rng.uniform(-2.0, 2.0), rng.uniform(-300.0, 300.0)
    u = unsync(trial, offset, drift)

    result = sync(u.gyr, u.imu_rate, u.omc_quat, OMC_RATE)

    assert abs(result.offset_s - offset) < 1e-3
    assert abs(result.drift_ppm - drift) < 5.0
    quat, pos = result.resample(u.omc_quat, u.omc_pos)
    assert quat.shape == (len(u.gyr), 4) and pos.shape == (len(u.gyr), 3)
    covered = np.isfinite(quat).all(axis=1)
    assert trial_rmse(quat, u.reference, u.movement & covered).total < 0.15


def test_sync_with_opposite_sign_extremes(dataset):
    # The far ends of the offsets and drifts sync must handle: OMC starts 2 s before the IMU, its clock runs fast.
    trial = dataset.trials("03")[0]
    u = unsync(trial, -2.0, -300.0)
    result = sync(u.gyr, u.imu_rate, u.omc_quat, OMC_RATE)
    assert abs(result.offset_s + 2.0) < 1e-3
    assert abs(result.drift_ppm + 300.0) < 5.0


def test_resample_marks_samples_outside_the_omc_recording_nan(dataset):
    trial = dataset.trials("02")[0]
    u = unsync(trial, 1.5, 0.0)
    quat, _ = sync(u.gyr, u.imu_rate, u.omc_quat, OMC_RATE).resample(u.omc_quat)
    # The OMC starts 1.5 s after the IMU: the first 1.5 s of IMU samples have no ground truth,
    # later ones have it wherever the original has (gaps widen by at most one OMC sample per side).
    start = int(1.5 * u.imu_rate)
    finite, ref_finite = np.isfinite(quat).all(axis=1), np.isfinite(u.reference).all(axis=1)
    assert not finite[: start - 1].any()
    assert finite[start + 1 :].mean() > ref_finite[start + 1 :].mean() - 0.01


def test_sync_rejects_bad_shapes():
    with pytest.raises(DataError, match=r"omc_quat: has shape \(10, 3\)"):
        sync(np.zeros((100, 3)), 100.0, np.zeros((10, 3)), 120.0)
    with pytest.raises(DataError, match="imu_rate"):
        sync(np.zeros((100, 3)), -1.0, np.zeros((10, 4)), 120.0)
