"""Frame alignment on real trials un-aligned with known rotations and biases.

BROAD's files are already aligned (opt_quat is sensor-to-ENU, opt_pos is in ENU), so they are the
truth. Tolerances: 0.3° RMS over motion once one constant heading offset is removed (well below the
inclination RMSE of the best filters),
and that offset within 2° — it is set from the trial's own magnetometer, while BROAD's heading came
from a separate alignment recording.
"""

from __future__ import annotations

import numpy as np
import pytest

from broadbench.errors import DataError
from broadbench.frames import quat_from_axis_angle, quat_mul
from broadbench.prep import AlignResult, align
from broadbench.quality import check_trial
from prep_support import Frames, heading_offset_and_rmse, unalign


@pytest.mark.parametrize(("number", "lever_arm"), [("02", False), ("03", False), ("05", False), ("07", True)])
def test_align_recovers_frames(dataset, number, lever_arm):
    trial = dataset.trials(number)[0]
    u = unalign(trial, np.random.default_rng(100 + int(number)))

    result = align(u.gyr, u.acc, u.mag, u.omc_quat, u.omc_pos, trial.rate, lever_arm=lever_arm)

    offset_deg, rmse = heading_offset_and_rmse(result.apply(u.omc_quat), trial.opt_quat, trial.movement)
    assert rmse < 0.3
    assert abs(offset_deg) < 2.0
    # BROAD's gyroscope keeps its own turn-on bias on top of ours; a second, independent estimate of
    # it is the mean at rest (quality check). Both agree to 0.1 °/s (bias drift, rest handling).
    rest_bias = np.array(check_trial(trial).gyr_bias_dps)
    np.testing.assert_allclose(np.rad2deg(result.gyr_bias - u.gyr_bias), rest_bias, atol=0.1)
    assert 9.6 < result.g < 10.0


def test_align_converges_from_any_misalignment(dataset):
    # Far beyond a careful lab set-up: a y-up OMC frame (OptiTrack's default) and a body rotated 150° from
    # the sensor. The closed-form start (Kabsch on the rates, gravity from the mean specific force)
    # makes the result the same as for small misalignments.
    trial = dataset.trials("02")[0]
    y_up = quat_mul(quat_from_axis_angle([0, 0, 1], 2.0), quat_from_axis_angle([1, 0, 0], np.pi / 2))
    frames = Frames(quat_from_axis_angle([1, 2, 3], np.deg2rad(150)), y_up, np.deg2rad([0.5, -0.3, 0.8]))
    u = unalign(trial, frames)
    result = align(u.gyr, u.acc, u.mag, u.omc_quat, u.omc_pos, trial.rate)
    offset_deg, rmse = heading_offset_and_rmse(result.apply(u.omc_quat), trial.opt_quat, trial.movement)
    assert rmse < 0.3 and abs(offset_deg) < 2.0


def test_without_lever_arm_fast_rotation_tilts(dataset):
    # The paper's cost ignores the IMU's offset from the body origin; on fast rotation the
    # centripetal acceleration then tilts the result by about a degree (why lever_arm exists).
    trial = dataset.trials("07")[0]
    u = unalign(trial, np.random.default_rng(107))
    plain = align(u.gyr, u.acc, u.mag, u.omc_quat, u.omc_pos, trial.rate)
    _, rmse = heading_offset_and_rmse(plain.apply(u.omc_quat), trial.opt_quat, trial.movement)
    assert rmse > 0.5


def test_alignment_round_trips_through_json(dataset):
    trial = dataset.trials("02")[0]
    crop = slice(0, int(90 * trial.rate))
    u = unalign(trial, np.random.default_rng(5), crop=crop)
    result = align(u.gyr, u.acc, u.mag, u.omc_quat, u.omc_pos, trial.rate)
    again = AlignResult.from_dict(result.as_dict())
    np.testing.assert_allclose(again.apply(u.omc_quat), result.apply(u.omc_quat), atol=1e-12)


def test_align_rejects_unsynchronized_lengths():
    n = 1000
    with pytest.raises(DataError, match=r"omc_quat: has 10 samples, expected 1000 like gyr"):
        align(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((10, 4)), np.zeros((n, 3)), 100.0)
