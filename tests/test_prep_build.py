"""End to end: raw recordings made from real trials (un-aligned with one set of frames, as one lab
day, and un-synchronized each with its own offset and drift) → ``build`` → a dataset that
``broadbench.data`` loads and whose ground truth matches BROAD's."""

from __future__ import annotations

import json

import numpy as np
import scipy.io

from broadbench.data import Dataset, load_trial
from broadbench.prep import build
from prep_support import heading_offset_and_rmse, random_frames, raw_recordings, write_h5


def test_build_from_raw_recordings(dataset, tmp_path):
    rng = np.random.default_rng(42)
    frames = random_frames(rng)
    align_trial = dataset.trials("02")[0]
    imu, omc, _ = raw_recordings(align_trial, frames, 0.7, 120.0)
    write_h5(tmp_path / "align_imu.h5", imu)
    scipy.io.savemat(tmp_path / "align_omc.mat", omc)

    config = {
        "alignment": {"imu": "align_imu.h5", "omc": "align_omc.mat"},
        "groups": [{"name": "rotation", "level": 1, "category": "motion"}],
        "trials": [],
    }
    truth = {}
    for number, offset, drift in (("03", -1.2, -80.0), ("10", 1.6, 250.0)):
        trial = dataset.trials(number)[0]
        crop = slice(0, int(100 * trial.rate))  # the start rest and part of the motion: fast enough
        imu, omc, u = raw_recordings(trial, frames, offset, drift, crop)
        np.savez(tmp_path / f"{number}_imu.npz", **imu)
        write_h5(tmp_path / f"{number}_omc.h5", omc)
        config["trials"].append(
            {
                "name": f"{number}_mine",
                "description": trial.description,
                "imu": f"{number}_imu.npz",
                "omc": f"{number}_omc.h5",
                "groups": ["rotation"] if number == "03" else ["translation"],
            }
        )
        truth[f"{number}_mine"] = u
    (tmp_path / "build.json").write_text(json.dumps(config))

    result = build(tmp_path / "build.json", tmp_path / "out")

    ours = Dataset.open(tmp_path / "out")
    assert [e.name for e in ours.select("group:rotation")] == ["03_mine"]
    for built in result.trials:
        u = truth[built.name]
        assert abs(built.sync.offset_s - u.offset_s) < 1e-3
        for path in ours.entry(built.name).files.values():
            t = load_trial(path)
            np.testing.assert_array_equal(t.gyr, u.gyr)
            offset_deg, rmse = heading_offset_and_rmse(t.opt_quat, u.reference, u.movement)
            # The frames came from another trial's alignment recording, as in BROAD.
            assert rmse < 0.3 and abs(offset_deg) < 2.0
            assert np.mean(t.movement == u.movement) > 0.97
    prep = json.loads((tmp_path / "out" / "data_hdf5" / "trials.json").read_text())["trials"]["10_mine"]["prep"]
    assert abs(prep["sync"]["drift_ppm"] - 250.0) < 5.0
