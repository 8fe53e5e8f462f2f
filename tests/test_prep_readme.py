"""The docs page "Build your own benchmark" (docs/prep.md) runs as written (Python example and shell commands)."""

from __future__ import annotations

import json
import re
import shlex

import numpy as np

from broadbench.cli.main import run
from docs_support import DOCS, markdown_section
from prep_support import OMC_RATE, heading_offset_and_rmse, random_frames, raw_recordings, write_h5

PAGE = DOCS / "prep.md"


def section() -> str:
    return markdown_section(PAGE, "Build your own benchmark")


def test_python_example_runs(dataset, capsys):
    code = re.search(r"```python\n(.*?)```", section(), re.S).group(1)
    trial = dataset.trials("02")[0]
    imu, omc, u = raw_recordings(trial, random_frames(np.random.default_rng(3)), 0.4, 90.0)
    ns = {
        "gyr": imu["imu_gyr"],
        "acc": imu["imu_acc"],
        "mag": imu["imu_mag"],
        "imu_rate": trial.rate,
        "omc_quat": omc["opt_quat"],
        "omc_pos": omc["opt_pos"],
        "omc_rate": OMC_RATE,
    }
    exec(compile(code, str(PAGE), "exec"), ns)
    printed = re.search(r"offset (\S+) s, drift (\S+) ppm", capsys.readouterr().out)
    assert abs(float(printed[1]) - 0.4) < 1e-3 and abs(float(printed[2]) - 90.0) < 5.0
    _, rmse = heading_offset_and_rmse(ns["truth"], u.reference, u.movement)
    assert rmse < 0.3
    assert ns["movement"].shape == (len(u.gyr),)


def test_shell_commands_run(dataset, tmp_path, monkeypatch, capsys):
    frames = random_frames(np.random.default_rng(8))
    imu, omc, _ = raw_recordings(dataset.trials("05")[0], frames, 1.0, -40.0)
    write_h5(tmp_path / "align_imu.h5", imu)
    write_h5(tmp_path / "align_omc.h5", omc)
    trial = dataset.trials("11")[0]
    imu, omc, _ = raw_recordings(trial, frames, -0.5, 30.0, slice(0, int(80 * trial.rate)))
    np.savez(tmp_path / "t_imu.npz", **imu)
    np.savez(tmp_path / "t_omc.npz", **omc)
    (tmp_path / "motion.csv").write_text("start_s,end_s\n40,150\n")
    (tmp_path / "build.json").write_text(
        json.dumps(
            {
                "alignment": "alignment.json",
                "trials": [{"name": "11_mine", "imu": "t_imu.npz", "omc": "t_omc.npz", "groups": ["translation"]}],
            }
        )
    )
    monkeypatch.chdir(tmp_path)
    shell = re.search(r"```sh\n(.*?)```", section(), re.S).group(1)
    commands = [shlex.split(line.split("#")[0]) for line in shell.strip().splitlines()]
    for argv in commands:
        assert argv[0] == "broadbench"
        assert run(argv[1:]) == 0, argv
    assert "11_mine" in capsys.readouterr().out
    assert (tmp_path / "mydata" / "data_mat" / "11_mine.mat").is_file()
