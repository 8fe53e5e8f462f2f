"""The docs section "Your own filter, fast" (docs/own-filter.md) runs as written: its filter files are the ones in
examples/, its commands run from the folder holding them (console script, no PYTHONPATH), the
pure-Python and numba tiers give the same numbers and the RMSE the text states."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest

from broadbench.algorithms import get, registry
from broadbench.metrics import trial_rmse
from docs_support import DOCS, ROOT, markdown_section
from test_plugins import console_script


def section() -> str:
    return markdown_section(DOCS / "own-filter.md", "Your own filter, fast")


def code_block(name: str) -> str:
    return re.search(rf"```python\n# {re.escape(name)}\n(.*?)```", section(), re.S).group(1)


@pytest.fixture
def folder(tmp_path):
    saved = dict(registry._REGISTRY)
    for name in ("cf_class.py", "cf_numba.py"):
        (tmp_path / name).write_text(code_block(name))
    yield tmp_path
    for module in ("cf_class", "cf_numba"):
        sys.modules.pop(module, None)
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)


@pytest.mark.parametrize("name", ["cf_class.py", "cf_numba.py"])
def test_the_docs_show_the_example_files(name):
    assert code_block(name) == (ROOT / "examples" / name).read_text(encoding="utf-8")


def test_section_commands_run_from_the_folder(folder, dataset):
    shell = re.search(r"```sh\n(.*?)```", section(), re.S).group(1)
    commands = [line.split()[1:] for line in shell.strip().splitlines()]
    assert len(commands) >= 3
    for argv in commands:
        if "--trials" not in argv:
            argv += ["--trials", "02"]  # the search, on one trial to keep the test short
        out = console_script(argv, folder, dataset.root)
        assert out.returncode == 0, (argv, out.stderr)


def test_the_tiers_agree_and_give_the_stated_rmse(folder, dataset):
    # Same float64 filter in two implementations (NumPy vectors vs scalars): rounding only, ~1e-13°.
    stated = float(re.search(r"Both give ([0-9.]+)° total RMSE on trial 24 at `gain=1.0`", section()).group(1))
    trial = dataset.trials("24")[0]
    scores = []
    for name in ("cf_class.py", "cf_numba.py"):
        q = get(f"{folder / name}:Complementary").estimate(trial, gain=1.0)
        r = trial_rmse(q, trial.opt_quat, trial.movement)
        scores.append([r.total, r.heading, r.inclination])
    np.testing.assert_allclose(scores[0], scores[1], rtol=0, atol=1e-9)
    assert scores[1][0] == pytest.approx(stated, abs=5e-5)  # the text rounds to 4 decimals
