"""The prep and data-check verbs end to end through the CLI, with their --json contracts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from broadbench.cli.main import run
from broadbench.frames import quat_conj, quat_mul, quat_to_rotvec
from prep_support import random_frames, raw_recordings


def angle_deg(a, b) -> float:
    return float(np.degrees(np.linalg.norm(quat_to_rotvec(quat_mul(quat_conj(a), b)))))


def save_npz(path, fields):
    np.savez(path, **fields)
    return str(path)


@pytest.fixture(scope="module")
def raw(dataset, tmp_path_factory):
    """An alignment recording (trial 02) and a trial (10, first 100 s) from one lab day."""
    d = tmp_path_factory.mktemp("raw")
    frames = random_frames(np.random.default_rng(11))
    imu, omc, u = raw_recordings(dataset.trials("02")[0], frames, -0.8, 150.0)
    trial = dataset.trials("10")[0]
    imu10, omc10, _ = raw_recordings(trial, frames, 1.1, -60.0, slice(0, int(100 * trial.rate)))
    return {
        "dir": d,
        "frames": frames,
        "u": u,
        "align_imu": save_npz(d / "a_imu.npz", imu),
        "align_omc": save_npz(d / "a_omc.npz", omc),
        "imu": save_npz(d / "t_imu.npz", imu10),
        "omc": save_npz(d / "t_omc.npz", omc10),
    }


def json_out(capsys, argv):
    assert run(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_sync_align_annotate_build_and_check(raw, capsys):
    d = raw["dir"]
    s = json_out(capsys, ["prep", "sync", raw["align_imu"], raw["align_omc"], "-o", str(d / "synced.hdf5"), "--json"])
    assert {"offset_s", "scale", "drift_ppm", "rmse_dps"} <= set(s)
    assert abs(s["offset_s"] + 0.8) < 1e-3 and abs(s["drift_ppm"] - 150.0) < 5.0

    a = json_out(capsys, ["prep", "align", str(d / "synced.hdf5"), "-o", str(d / "alignment.json"), "--json"])
    assert {"q_sensor_body", "q_earth_omc", "gyr_bias", "acc_bias", "g"} <= set(a)
    f = raw["frames"]
    # The body rotation is recovered to a fraction of a degree; the OMC frame up to the heading,
    # which comes from the trial's magnetometer (within 2°).
    assert angle_deg(a["q_sensor_body"], f.q_sensor_body) < 0.5
    assert angle_deg(a["q_earth_omc"], f.q_earth_omc) < 2.0
    np.testing.assert_allclose(np.degrees(a["gyr_bias"]), np.degrees(f.gyr_bias), atol=0.6)

    n = json_out(capsys, ["prep", "annotate", str(d / "synced.hdf5"), "--json"])
    assert n["source"] == "auto" and n["agreement_with_file"] == 1.0 and len(n["intervals"]) == 1

    config = {
        "alignment": "alignment.json",
        "trials": [
            {"name": "10_mine", "imu": raw["imu"], "omc": raw["omc"], "groups": ["translation"], "description": "mine"}
        ],
    }
    (d / "build.json").write_text(json.dumps(config))
    b = json_out(capsys, ["prep", "build", str(d / "build.json"), "-o", str(d / "out"), "--format", "hdf5", "--json"])
    assert [t["name"] for t in b["trials"]] == ["10_mine"] and list(b["files"]) == ["hdf5"]
    assert abs(b["trials"][0]["sync"]["offset_s"] - 1.1) < 1e-3

    c = json_out(capsys, ["data", "check", "--data", str(d / "out"), "--json"])
    assert c["n_trials"] == 1 and c["trials"][0]["name"] == "10_mine"
    assert {"clipped_samples", "repeated", "omc_spikes", "gaps", "gyr_bias_dps", "gyr_noise_dps", "verdict"} <= set(
        c["trials"][0]
    )
    st = json_out(capsys, ["data", "stats", "10_mine", "--data", str(d / "out"), "--json"])
    assert {"gyr_rms_dps", "gyr_p99_dps", "acc_rms", "acc_p99"} <= set(st["trials"][0])


@pytest.mark.dataset
def test_check_and_stats_on_broad(capsys):
    c = json_out(capsys, ["data", "check", "2,7", "--json"])
    assert [t["verdict"] for t in c["trials"]] == ["ok", "ok"] and c["n_trials_total"] == 39
    assert run(["data", "stats", "2,7"]) == 0
    assert "2 of 39 trials" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["prep", "sync", "nosuch_imu.h5", "nosuch_omc.h5"], "nosuch_imu.h5: file not found"),
        (["prep", "build", "nosuch.json", "-o", "x"], "nosuch.json: cannot read the build configuration"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, message, capsys):
    assert run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_missing_raw_field_names_file_and_field(tmp_path, capsys):
    save_npz(tmp_path / "imu.npz", {"imu_gyr": np.zeros((10, 3)), "imu_acc": np.zeros((10, 3)), "sampling_rate": 100.0})
    save_npz(
        tmp_path / "omc.npz", {"opt_quat": np.zeros((10, 4)), "opt_pos": np.zeros((10, 3)), "sampling_rate": 100.0}
    )
    assert run(["prep", "sync", str(tmp_path / "imu.npz"), str(tmp_path / "omc.npz")]) == 2
    assert "imu.npz: field 'imu_mag' is missing" in capsys.readouterr().err
