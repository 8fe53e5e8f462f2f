"""Scoring a user's own estimates and the baseline algorithms, through the library and the CLI."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import scipy.io
from scipy.spatial.transform import Rotation

from broadbench.algorithms import get
from broadbench.cli.main import run
from broadbench.evaluation import evaluate_estimates, load_estimates
from broadbench.frames import EarthFrame, quat_conj, quat_mul, quat_rotate

TRIALS = "2,26"  # 02 is read from HDF5 (present in both formats), 26 exists only as MAT


def _filled(q):
    """Ground truth with NaN rows replaced by identity, so it is a valid estimate everywhere."""
    q = q.copy()
    q[~np.isfinite(q).all(axis=1)] = [1, 0, 0, 0]
    return q


@pytest.fixture(scope="module")
def two_trials(dataset):
    return dataset.trials(TRIALS)


def test_frame_conversions_map_axes_correctly():
    """Earth axes written in ENU: NED's north/east/down and NWU's north/west/up."""
    from broadbench.frames import _TO_ENU

    east, north, up = np.eye(3)
    np.testing.assert_allclose(
        quat_rotate(_TO_ENU[EarthFrame.NED], [[1, 0, 0], [0, 1, 0], [0, 0, 1]]), [north, east, -up], atol=1e-15
    )
    np.testing.assert_allclose(
        quat_rotate(_TO_ENU[EarthFrame.NWU], [[1, 0, 0], [0, 1, 0], [0, 0, 1]]), [north, -east, up], atol=1e-15
    )


@pytest.mark.parametrize("frame", list(EarthFrame))
def test_ground_truth_in_any_frame_scores_zero(two_trials, frame):
    from broadbench.frames import _TO_ENU

    estimates = {t.name: quat_mul(quat_conj(_TO_ENU[frame]), _filled(t.opt_quat)) for t in two_trials}
    result = evaluate_estimates(two_trials, estimates, frame=frame)
    assert result.n_trials == 2 and result.mean.total < 1e-6


def test_heading_offset_is_pure_heading_error(two_trials):
    est = {t.name: _filled(t.opt_quat) for t in two_trials}
    r = evaluate_estimates(two_trials, est, heading_offset_deg=5.0)
    assert r.mean.heading == pytest.approx(5.0, abs=1e-6) and r.mean.inclination < 1e-6


def test_estimate_files_all_formats(tmp_path, two_trials):
    rng = np.random.default_rng(1)
    est = {}
    for t in two_trials:
        noise = Rotation.from_rotvec(rng.normal(scale=0.02, size=(t.n_samples, 3))).as_quat()
        est[t.name] = quat_mul(np.roll(noise, 1, axis=1), _filled(t.opt_quat))
    np.savez(tmp_path / "e.npz", **est)
    scipy.io.savemat(tmp_path / "e.mat", est)
    with h5py.File(tmp_path / "e.hdf5", "w") as f:
        for k, v in est.items():
            f[k] = v
    (tmp_path / "csv").mkdir()
    for k, v in est.items():
        np.savetxt(tmp_path / "csv" / f"{k}.csv", v, delimiter=",", header="w,x,y,z", comments="")
    expected = evaluate_estimates(two_trials, est).mean
    assert 0.5 < expected.total < 3  # 0.02 rad per axis noise ≈ 1.98° RMS
    for name in ("e.npz", "e.mat", "e.hdf5", "csv"):
        got = evaluate_estimates(two_trials, load_estimates(tmp_path / name)).mean
        assert got.total == pytest.approx(expected.total, rel=1e-12), name


def test_cli_eval_estimates_json_contract(tmp_path, two_trials, capsys):
    np.savez(tmp_path / "e.npz", **{t.name: _filled(t.opt_quat) for t in two_trials})
    assert run(["eval", "--estimates", str(tmp_path / "e.npz"), "--trials", TRIALS, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_trials"] == 2 and doc["n_trials_total"] == 39
    assert set(doc["trials"]) == {t.name for t in two_trials}
    assert set(doc["mean"]) == {"total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"}
    assert doc["mean"]["total_rmse_deg"] < 1e-6


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda t: t.opt_quat[:-5], "has 3995 samples, expected 4000 like the trial"),
        (lambda t: np.zeros((t.n_samples, 3)), r"has shape \(4000, 3\)"),
        (lambda t: np.full((t.n_samples, 4), np.nan), "NaN/Inf at sample 0"),
        (lambda t: np.tile([2.0, 0, 0, 0], (t.n_samples, 1)), "not a unit quaternion"),
    ],
)
def test_cli_bad_estimates_one_line_exit_2(tmp_path, small, capsys, make, message):
    t = small.load("2")
    np.savez(tmp_path / "bad.npz", **{t.name: make(t)})
    assert run(["eval", "--estimates", str(tmp_path / "bad.npz"), "--trials", "2", "--data", str(small.root)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "bad.npz" in err and len(err.splitlines()) == 1
    assert __import__("re").search(message, err)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["eval", "nosuchalgo", "--trials", "2"], "unknown algorithm 'nosuchalgo'"),
        (["eval", "strapdown", "--trials", "99"], "no trial matches '99'"),
        (["eval", "strapdown", "--param", "beta=1", "--trials", "2"], "has no parameter 'beta'"),
        (["eval", "strapdown", "--param", "beta", "--trials", "2"], "is not NAME=NUMBER"),
        (["eval", "--estimates", "/nonexistent.npz"], "file not found"),
        (["data", "info", "37"], None),
    ],
)
def test_cli_bad_input(argv, message, capsys):
    rc = run(argv)
    err = capsys.readouterr().err
    if message is None:  # a missing trial is information, not an error
        assert rc == 0
        return
    assert rc == 2 and message in err and "Traceback" not in err


def test_debug_flag_shows_traceback():
    with pytest.raises(Exception, match="unknown algorithm"):
        run(["--debug", "eval", "nosuchalgo"])


def test_strapdown_matches_scipy_integration(small02):
    n = 3000
    q0 = small02.first_valid_reference()
    est = get("strapdown").estimate(small02)[:n]
    steps = Rotation.from_rotvec(small02.gyr[:n] / small02.rate)
    r = Rotation.from_quat(np.roll(q0, -1))
    expected = []
    for k in range(n):
        r = r * steps[k]
        expected.append(r.as_quat())
    expected = np.roll(np.array(expected), 1, axis=1)
    expected *= np.sign(expected[:, :1] * est[:, :1])
    np.testing.assert_allclose(est, expected, atol=1e-10)


def test_triad_is_exact_for_noise_free_static_sensor():
    from broadbench.data import Trial

    q_true = np.roll(Rotation.from_euler("xyz", [10, -20, 130], degrees=True).as_quat(), 1)
    up_s = quat_rotate(quat_conj(q_true), [0, 0, 9.81])
    mag_s = quat_rotate(quat_conj(q_true), [0, 19.0, -45.0])  # field north and down, as in Berlin
    n = 5
    t = Trial(
        "s",
        100.0,
        np.zeros((n, 3)),
        np.tile(up_s, (n, 1)),
        np.tile(mag_s, (n, 1)),
        np.tile(q_true, (n, 1)),
        np.zeros((n, 3)),
        np.ones(n, bool),
    )
    est = get("triad").estimate(t)
    np.testing.assert_allclose(np.abs(np.sum(est * q_true, axis=1)), 1.0, atol=1e-12)


@pytest.mark.dataset
def test_data_list_json_contract(capsys):
    assert run(["data", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 39 and sum(r["present"] for r in rows) == 30
    assert set(rows[0]) == {"name", "present", "groups", "duration_s", "motion_s"}
    missing = [r for r in rows if not r["present"]]
    assert all(r["duration_s"] is None for r in missing)
