"""The array checks every boundary uses, and the one file reader: each check passes good input unchanged
and names the first bad sample; the three formats read to the same arrays."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st

from broadbench import checks
from broadbench.errors import DataError
from broadbench.readers import load_estimates, read_arrays


@given(st.integers(1, 200), st.data())
@settings(max_examples=100, deadline=None)
def test_finite_names_the_first_bad_row(n, data):
    a = np.zeros((n, 3))
    bad = sorted(data.draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=5)))
    for k in bad:
        a[k, data.draw(st.integers(0, 2))] = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    with pytest.raises(DataError, match=f"field 'x' has NaN/Inf at sample {bad[0]}$"):
        checks.finite(a, "field 'x'", None)


@given(st.integers(1, 100), st.data())
@settings(max_examples=100, deadline=None)
def test_unit_norm_names_the_worst_row_and_skips_lost_tracking(n, data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    checks.unit_norm(q, "q", None, tol=1e-9)
    k = data.draw(st.integers(0, n - 1))
    q[k] *= 1.5
    with pytest.raises(DataError, match=f"q is not a unit quaternion at sample {k} \\(norm 1.5000\\)"):
        checks.unit_norm(q, "q", None, tol=1e-3)
    q[k] = np.nan  # a NaN row is lost tracking, not a bad norm, where the caller says so
    checks.unit_norm(q, "q", None, tol=1e-3, skip_nan=True)


def test_rows_shape_dtype_and_conversion():
    a = np.arange(12, dtype=np.float32).reshape(4, 3)[:, ::-1]  # float32, not contiguous
    out = checks.rows(a, 3, "field 'g'", "f.h5")
    assert out.dtype == np.float64 and out.flags.c_contiguous and (out == a).all()
    with pytest.raises(DataError, match=r"^f.h5: field 'g' has shape \(4, 3\), expected \(N, 4\)$"):
        checks.rows(a, 4, "field 'g'", "f.h5")
    with pytest.raises(DataError, match=r"^gyr: has shape \(4, 3\), expected \(10, 2\)$"):
        checks.rows(a, 2, "", "gyr", n=10)  # no subject: ``where`` names the argument
    with pytest.raises(DataError, match="has dtype int64, expected floating point"):
        checks.rows(np.zeros((2, 3), dtype=np.int64), 3, "field 'g'", None)
    assert checks.rows([[1, 2, 3]], 3, "x", None, kind=None).dtype == np.float64
    assert checks.rows(np.zeros((0, 3)), 3, "x", None).shape == (0, 3)
    checks.finite(np.zeros((0, 3)), "x", None)


def test_lengths_and_rate():
    arrays = {"imu_gyr": np.zeros((5, 3)), "imu_acc": np.zeros((5, 3)), "opt_pos": np.zeros((4, 3))}
    with pytest.raises(DataError, match="field 'opt_pos' has 4 samples, expected 5 like imu_gyr"):
        checks.same_length(arrays, "f")
    assert checks.same_length({k: v for k, v in arrays.items() if k != "opt_pos"}, "f") == 5
    assert checks.rate(np.array([[100.0]]), "f") == 100.0
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(DataError, match=r"sampling_rate is .* Hz, outside 1–100000 Hz"):
            checks.rate(bad, "f")


def test_the_three_formats_read_to_the_same_arrays(tmp_path):
    arrays = {"a": np.arange(12.0).reshape(4, 3), "b": np.eye(4)}
    with h5py.File(tmp_path / "x.hdf5", "w") as f:
        for k, v in arrays.items():
            f.create_dataset(k, data=v)
        f.attrs["sampling_rate"] = 50.0
    scipy.io.savemat(tmp_path / "x.mat", {**arrays, "sampling_rate": 50.0})
    np.savez(tmp_path / "x.npz", **arrays, sampling_rate=50.0)
    for name in ("x.hdf5", "x.mat", "x.npz"):
        f = read_arrays(tmp_path / name, "test", names=("a", "b", "sampling_rate"))
        f.require(("a", "b"))
        for k, v in arrays.items():
            np.testing.assert_array_equal(f.arrays[k], v)
        assert checks.rate(f.sampling_rate(), name) == 50.0
        with pytest.raises(DataError, match="field 'c' is missing"):
            f.require(("c",))
    assert set(load_estimates(tmp_path / "x.npz")) == {"a", "b", "sampling_rate"}


def test_unknown_unreadable_and_missing_files_are_one_line_errors(tmp_path):
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(DataError, match=r"unknown trial file type '.txt' — use .hdf5, .mat$"):
        read_arrays(tmp_path / "x.txt", "trial", formats=("hdf5", "mat"))
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(DataError, match=r"junk\.npz: not a readable NPZ file"):
        read_arrays(tmp_path / "junk.npz", "estimates")
    with pytest.raises(DataError, match=r"nope\.h5: file not found"):
        read_arrays(tmp_path / "nope.h5", "recording")


def _reference_estimate_check(q: np.ndarray) -> None:
    """What check_estimate did before its one-pass clearance: both full checks on every estimate."""
    checks.finite(q, "estimate for t", "w")
    checks.unit_norm(q, "estimate for t", "w", tol=checks.ESTIMATE_NORM_TOL, hint="give unit quaternions, w first")


def _outcome(check, q) -> str:
    try:
        check(q)
    except DataError as e:
        return str(e)
    return "passed"


@given(st.integers(1, 60), st.data())
@settings(max_examples=300, deadline=None)
def test_estimate_check_decides_as_the_full_checks(n, data):
    # Norms at and a few ulp around the tolerance, NaN/Inf rows, and finite values whose squares
    # overflow: check_estimate's one-pass clearance must never pass what the full checks refuse, nor
    # change the sample or norm its error names.
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    tol = checks.ESTIMATE_NORM_TOL
    edges = [1 - tol, 1 + tol, *np.nextafter(1 + tol, [0, 2]), *np.nextafter(1 - tol, [0, 2]), 1 + 2 * tol]
    for k in data.draw(st.sets(st.integers(0, n - 1), max_size=3)):
        q[k] *= data.draw(st.sampled_from([*edges, np.nan, np.inf, 1e200]))
    trial = type("T", (), {"name": "t", "n_samples": n})()
    assert _outcome(lambda a: checks.check_estimate(a, trial, "w"), q) == _outcome(_reference_estimate_check, q)


def test_clearly_unit_clears_unit_rows_and_nothing_else():
    q = np.tile([0.5, 0.5, 0.5, 0.5], (4, 1))
    assert checks.clearly_unit(q, 1e-2) and checks.clearly_unit(q[:0], 1e-2)
    for bad in (np.nan, np.inf, 1e200, 1.0 + 1e-2):
        q2 = q.copy()
        q2[2] *= bad
        assert not checks.clearly_unit(q2, 1e-2)
