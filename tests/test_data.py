"""Dataset access on the real BROAD files: formats, selection, location, and one-line errors."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from broadbench.data import Dataset, load_trial, resolve_data_dir
from broadbench.data.location import ENV_VAR, user_data_dir
from broadbench.errors import DataError, SelectionError
from conftest import synthetic_fields, write_broad_hdf5


def test_hdf5_and_mat_copies_of_trial_02_are_identical(data_dir):
    h = load_trial(data_dir / "data_hdf5" / "02_undisturbed_slow_rotation_B.hdf5")
    m = load_trial(data_dir / "data_mat" / "02_undisturbed_slow_rotation_B.mat")
    assert h.rate == pytest.approx(2000 / 7) and m.rate == h.rate
    for field in ("gyr", "acc", "mag", "opt_quat", "opt_pos", "movement"):
        np.testing.assert_array_equal(getattr(h, field), getattr(m, field), err_msg=field)
    assert h.gyr.dtype == np.float64 and h.movement.dtype == bool


def test_trial_fields_are_in_project_units(trial02):
    g = np.linalg.norm(trial02.acc[~trial02.movement], axis=1)
    assert 9.6 < np.median(g) < 10.0  # m/s² at rest
    assert 20 < np.median(np.linalg.norm(trial02.mag, axis=1)) < 80  # µT, Berlin field ≈ 50 µT
    finite = np.isfinite(trial02.opt_quat).all(axis=1)
    np.testing.assert_allclose(np.linalg.norm(trial02.opt_quat[finite], axis=1), 1.0, atol=1e-6)
    assert (~finite).sum() > 0  # BROAD has optical dropouts; they stay NaN


def test_dataset_counts_each_trial_once(dataset):
    assert len(dataset.entries) == 39
    present = dataset.present
    assert len(present) == 30
    both = [e for e in present if len(e.files) == 2]
    assert [e.name for e in both] == ["02_undisturbed_slow_rotation_B"]
    assert both[0].path().suffix == ".hdf5"


@pytest.mark.parametrize(
    "spec, expected",
    [
        ("24-31", [24, 25, 26, 27, 28, 29, 30, 31]),
        ("2", [2]),
        ("02,5", [2, 5]),
        ("*attached_magnet*", [32, 33, 34, 35, 36]),
        ("group:tapping", [24, 25]),
        ("07_undisturbed_fast_rotation_B", [7]),
    ],
)
def test_selection(small, spec, expected):
    # Selection reads trials.json, so the small cut (BROAD's trials.json, 3 trials present) selects as BROAD does.
    assert [e.number for e in small.select(spec)] == expected


def test_selection_of_group_includes_missing_unless_present_only(dataset):
    office = dataset.select("group:office_environment")
    assert [e.number for e in office] == [37, 38] and not any(e.present for e in office)
    with pytest.raises(SelectionError, match="none of the trials"):
        dataset.select("group:office_environment", present_only=True)
    assert [e.number for e in dataset.select("group:disturbed", present_only=True)] == list(range(24, 37))


@pytest.mark.parametrize(
    "spec, message",
    [("99", "no trial matches '99'"), ("group:nope", "unknown group 'nope'"), ("bogus_name", "no trial matches")],
)
def test_unknown_selection_is_an_error(small, spec, message):
    with pytest.raises(SelectionError, match=message):
        small.select(spec)


def test_location_precedence(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "env"))
    assert resolve_data_dir(tmp_path / "explicit") == tmp_path / "explicit"
    assert resolve_data_dir(None) == tmp_path / "env"
    monkeypatch.delenv(ENV_VAR)
    assert resolve_data_dir(None) == user_data_dir()


def test_flat_folder_layout(tmp_path, data_dir):
    shutil.copy(data_dir / "data_hdf5" / "trials.json", tmp_path / "trials.json")
    shutil.copy(data_dir / "data_mat" / "26_disturbed_phone_vibration_A.mat", tmp_path)
    ds = Dataset.open(tmp_path)
    assert [e.name for e in ds.present] == ["26_disturbed_phone_vibration_A"]
    assert ds.load("26").groups[-1] == "vibration"


# --- bad input: every case names the file and the field, and says what is wrong -----------------


def _bad(tmp_path, **changes):
    fields = synthetic_fields()
    fields.update(changes)
    return write_broad_hdf5(tmp_path / "bad.hdf5", {k: v for k, v in fields.items() if v is not None})


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"imu_acc": None}, "field 'imu_acc' is missing"),
        ({"imu_gyr": np.zeros((200, 2))}, r"field 'imu_gyr' has shape \(200, 2\), expected \(N, 3\)"),
        ({"imu_mag": np.zeros((200, 3), dtype=np.int32)}, "field 'imu_mag' has dtype int32"),
        ({"opt_pos": np.zeros((150, 3))}, "field 'opt_pos' has 150 samples, expected 200"),
        (
            {"imu_gyr": np.where(np.arange(200)[:, None] == 7, np.nan, 0.0) * np.ones((1, 3))},
            "'imu_gyr' has NaN/Inf at sample 7",
        ),
        ({"opt_quat": np.tile([2.0, 0, 0, 0], (200, 1))}, "'opt_quat' is not a unit quaternion at sample 0"),
        ({"movement": np.full(200, 3)}, "'movement' has values other than 0/1"),
    ],
)
def test_bad_trial_fields(tmp_path, changes, message):
    path = _bad(tmp_path, **changes)
    with pytest.raises(DataError, match=message) as info:
        load_trial(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_missing_corrupt_and_truncated_files(tmp_path, data_dir):
    with pytest.raises(DataError, match="file not found"):
        load_trial(tmp_path / "nope.hdf5")
    junk = tmp_path / "junk.hdf5"
    junk.write_bytes(b"this is not hdf5" * 100)
    with pytest.raises(DataError, match="not a readable HDF5 file"):
        load_trial(junk)
    src = (data_dir / "data_hdf5" / "02_undisturbed_slow_rotation_B.hdf5").read_bytes()
    cut = tmp_path / "cut.hdf5"
    cut.write_bytes(src[: len(src) // 2])
    with pytest.raises(DataError, match="HDF5"):
        load_trial(cut)
    mat = (data_dir / "data_mat" / "02_undisturbed_slow_rotation_B.mat").read_bytes()
    cut_mat = tmp_path / "cut.mat"
    cut_mat.write_bytes(mat[: len(mat) // 3])
    with pytest.raises(DataError, match="MAT"):
        load_trial(cut_mat)


def test_missing_dataset_folder_and_index(tmp_path):
    with pytest.raises(DataError, match="dataset folder not found"):
        Dataset.open(tmp_path / "absent")
    with pytest.raises(DataError, match=r"no trials.json"):
        Dataset.open(tmp_path)
    (tmp_path / "trials.json").write_text("{not json")
    with pytest.raises(DataError, match=r"not a BROAD trials.json"):
        Dataset.open(tmp_path)


def test_decoded_trial_cache(tmp_path, data_dir, monkeypatch):
    """A cached trial equals a fresh decode; a changed file or a damaged entry is decoded again."""
    from broadbench.data import cache

    monkeypatch.setenv(cache.ENV_VAR, str(tmp_path / "cache"))
    src = tmp_path / "t.hdf5"
    shutil.copy(data_dir / "data_hdf5" / "07_undisturbed_fast_rotation_B.hdf5", src)
    fresh = load_trial(src)
    entries = list((tmp_path / "cache").glob("*.trial"))
    assert len(entries) == 1
    cached = load_trial(src)
    for field in ("gyr", "acc", "mag", "opt_quat", "opt_pos", "movement"):
        np.testing.assert_array_equal(getattr(cached, field), getattr(fresh, field), err_msg=field)
        assert getattr(cached, field).dtype == getattr(fresh, field).dtype
    assert (cached.rate, cached.file_hash, cached.description) == (fresh.rate, fresh.file_hash, fresh.description)
    assert not cached.gyr.flags.writeable  # a view of the mapped entry: nothing can write into the cache
    whole = entries[0].read_bytes()
    entries[0].write_bytes(whole[: len(whole) // 2])  # truncated: its arrays would run past the end
    np.testing.assert_array_equal(load_trial(src).gyr, fresh.gyr)
    entries[0].write_bytes(b"damaged")
    np.testing.assert_array_equal(load_trial(src).gyr, fresh.gyr)
    # Replacing the file (new size and mtime) must not serve the old arrays.
    write_broad_hdf5(src, synthetic_fields(n=50))
    assert load_trial(src).n_samples == 50
    monkeypatch.setenv(cache.ENV_VAR, "off")
    assert cache.load(src) is None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.sampled_from([0.5, np.nan, np.inf, -np.inf]), st.integers(0, 3))))
def test_a_trials_scored_samples_are_its_motion_samples_with_a_finite_reference(rows):
    # Each row: movement, the value put into one quaternion component (the others stay finite).
    from broadbench.data import Trial

    n = len(rows)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    for i, (_, value, column) in enumerate(rows):
        q[i, column] = value
    movement = np.array([m for m, _, _ in rows], dtype=bool)
    zeros = np.zeros((n, 3))
    trial = Trial("t", 100.0, zeros, zeros, zeros, q, zeros, movement)
    expected = sum(1 for i in range(n) if movement[i] and all(np.isfinite(q[i])))
    assert trial.n_scored == expected
    assert (trial.unscored_reason() is None) == (expected > 0)
