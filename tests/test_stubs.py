"""The hand-kept type stubs of the Rust module match it: names, parameters, their order, kinds and defaults.

mypy's stubtest compares each stub signature with the runtime ``__text_signature__`` that PyO3 generates.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import broadbench

STUB = Path(broadbench.__file__).with_name("_core.pyi")
ALLOWLIST = Path(__file__).with_name("stubtest_allowlist.txt")


def _stubtest(mypypath: Path | None = None) -> subprocess.CompletedProcess:
    env = None if mypypath is None else {**os.environ, "MYPYPATH": str(mypypath)}
    return subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "broadbench._core", "--allowlist", str(ALLOWLIST)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )


def test_stubs_match_extension_module():
    proc = _stubtest()
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_a_wrong_parameter_name_or_default_is_reported(tmp_path):
    # A stub package earlier on the mypy path shadows the shipped stub: guo's sigma_mag
    # renamed, guo_grid's threads without its default.
    text = STUB.read_text()
    assert "sigma_mag: float," in text and "threads: int | None = None" in text
    stub = tmp_path / "broadbench"
    stub.mkdir()
    (stub / "__init__.pyi").write_text("")
    (stub / "_core.pyi").write_text(
        text.replace("sigma_mag: float,", "sigma_magnet: float,", 1).replace(
            "threads: int | None = None", "threads: int | None", 1
        )
    )
    proc = _stubtest(tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'stub parameter "sigma_magnet" differs from runtime parameter "sigma_mag"' in proc.stdout
    assert 'runtime parameter "threads" has a default value but stub parameter does not' in proc.stdout
