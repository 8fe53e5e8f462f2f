"""The suite without the full dataset: its tests are skipped with the reason, on every pytest-xdist worker
too (the workers inherit the controller's environment, which points at the small cut)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_full_dataset_tests_are_skipped_without_it_also_on_workers():
    env = {k: v for k, v in os.environ.items() if k != "BROADBENCH_DATA"}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rs", "-n", "2", "-p", "no:cacheprovider", "tests/test_data.py"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout[-3000:]
    assert "needs the full BROAD dataset" in done.stdout, done.stdout[-3000:]
