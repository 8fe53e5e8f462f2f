"""The docs sections "The dataset" and "Evaluating ..." run as written.

Every ``broadbench`` line of their shell blocks runs through the CLI in a scratch folder that holds the
example estimate files the text names. ``data fetch`` lines are the only ones not run here (they would
download from the internet); the loopback tests in test_fetch.py cover that verb.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from broadbench.cli.main import run
from broadbench.frames import _TO_ENU, EarthFrame, quat_conj, quat_from_axis_angle, quat_mul
from docs_support import DOCS, markdown_section


def section_commands(page: Path, title: str) -> list[list[str]]:
    out = []
    for block in re.findall(r"```bash\n(.*?)```", markdown_section(page, title), re.S):
        for line in block.splitlines():
            argv = shlex.split(line, comments=True)
            assert argv[0] == "broadbench", line
            out.append(argv[1:])
    return out


def _filled(q):
    q = q.copy()
    q[~np.isfinite(q).all(axis=1)] = [1, 0, 0, 0]
    return q


@pytest.fixture()
def scratch(tmp_path, dataset):
    """my_results.npz holds the ground truth (ENU); my_csv_folder/ the same in NED, turned by −90° about
    the vertical, so that `--frame ned --heading-offset 90` brings it back."""
    trials = dataset.trials()
    np.savez(tmp_path / "my_results.npz", **{t.name: _filled(t.opt_quat) for t in trials})
    folder = tmp_path / "my_csv_folder"
    folder.mkdir()
    undo = quat_conj(quat_mul(quat_from_axis_angle([0, 0, 1], np.deg2rad(90)), _TO_ENU[EarthFrame.NED]))
    for t in trials:
        np.savetxt(
            folder / f"{t.name}.csv", quat_mul(undo, _filled(t.opt_quat)), delimiter=",", header="w,x,y,z", comments=""
        )
    here = os.getcwd()
    os.chdir(tmp_path)
    yield tmp_path
    os.chdir(here)


@pytest.mark.parametrize(
    ("page", "title"),
    [("dataset.md", "The dataset"), ("metrics.md", "Evaluating algorithms and your own estimates")],
)
def test_section_commands_run(page, title, scratch, capsys):
    import json

    commands = section_commands(DOCS / page, title)
    runnable = [argv for argv in commands if argv[:2] != ["data", "fetch"]]
    assert len(runnable) >= 4
    for argv in runnable:
        capsys.readouterr()
        if "--estimates" in argv:
            # The example files are the ground truth in their stated frames: every trial scores zero.
            assert run([*argv, "--json"]) == 0, argv
            doc = json.loads(capsys.readouterr().out)
            assert doc["n_trials"] == 30 and doc["mean"]["total_rmse_deg"] < 1e-6, argv
        else:
            assert run(argv) == 0, argv
