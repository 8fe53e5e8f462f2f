"""BROAD-format writing: what is written loads through broadbench.data exactly like BROAD."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import scipy.io

from broadbench.data import Dataset, load_trial
from broadbench.errors import DataError
from broadbench.prep import TrialRecord, write_dataset, write_trial


def record_of(trial, n: int = 3000) -> TrialRecord:
    s = slice(0, n)
    return TrialRecord(
        trial.name,
        trial.rate,
        trial.gyr[s],
        trial.acc[s],
        trial.mag[s],
        trial.opt_quat[s],
        trial.opt_pos[s],
        trial.movement[s],
        description=trial.description,
        groups=tuple(g for g in trial.groups if g != "all_trials"),
    )


def test_written_dataset_loads_like_broad(small, tmp_path):
    trials = small.trials("02,16")  # slow and fast
    records = [record_of(t) for t in trials]
    groups = [{"name": g.name, "level": g.level, "category": g.category} for g in small.groups]
    files = write_dataset(tmp_path, records, groups=groups)

    assert sorted(files) == ["hdf5", "mat"]
    ours = Dataset.open(tmp_path)
    assert [e.name for e in ours.present] == [t.name for t in trials]
    assert {g.name for g in ours.groups} >= set(trials[1].groups)
    assert [e.name for e in ours.select("group:fast")] == [trials[1].name]
    for t, r in zip(trials, records, strict=True):
        entry = ours.entry(t.name)
        assert sorted(entry.files) == ["hdf5", "mat"]
        for path in entry.files.values():
            back = load_trial(path)
            assert back.rate == t.rate
            np.testing.assert_array_equal(back.gyr, r.gyr)
            np.testing.assert_array_equal(back.opt_quat, r.opt_quat)  # NaN rows included
            np.testing.assert_array_equal(back.movement, r.movement)
        assert entry.groups == t.groups
    # No temporary files are left behind.
    assert not list(tmp_path.rglob(".*tmp"))


def test_files_have_broads_fields_and_types(dataset, tmp_path):
    trial = dataset.trials("02")[0]
    h5 = write_trial(record_of(trial, 500), tmp_path / "x.hdf5")
    mat = write_trial(record_of(trial, 500), tmp_path / "x.mat")
    with h5py.File(h5) as ours, h5py.File(trial.path) as broad:
        assert set(ours) == set(broad)
        assert set(ours.attrs) == set(broad.attrs)
        for name in broad:
            assert ours[name].dtype == broad[name].dtype
            assert ours[name].shape[1:] == broad[name].shape[1:]
    ours_mat = scipy.io.loadmat(mat)
    broad_mat = scipy.io.loadmat(dataset.entry("02").files["mat"])
    for name in ("imu_gyr", "movement", "sampling_rate", "opt_quat"):
        assert ours_mat[name].dtype == broad_mat[name].dtype
        assert ours_mat[name].shape[1:] == broad_mat[name].shape[1:]


def test_invalid_record_is_refused_before_anything_is_written(small02, tmp_path):
    trial = small02
    r = record_of(trial)
    bad = TrialRecord(r.name, r.rate, r.gyr, r.acc, r.mag, r.opt_quat * 2.0, r.opt_pos, r.movement)
    with pytest.raises(DataError, match="not a unit quaternion"):
        write_trial(bad, tmp_path / "bad.hdf5")
    assert not list(tmp_path.iterdir())
