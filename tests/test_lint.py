"""Each check of `make lint` fails on a deliberately bad file (the clean tree is `make lint` itself).

The checks run with the project's own configuration (pyproject.toml, rustfmt.toml) on files in a temp dir.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _run(*cmd: str | Path, cwd: Path = ROOT, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=300, check=False
    )


def test_ruff_format_check_reports_a_misformatted_file(tmp_path):
    bad = tmp_path / "bad_format.py"
    bad.write_text("x = {  'a':1 }\n")
    proc = _run(BIN / "ruff", "format", "--check", "--config", ROOT / "pyproject.toml", bad)
    assert proc.returncode == 1 and "1 file would be reformatted" in proc.stdout, proc.stdout + proc.stderr


def test_ruff_check_reports_the_chosen_rules(tmp_path):
    bad = tmp_path / "bad_lint.py"
    bad.write_text("import os\n\n\ndef pairs(a, b):\n    return list(zip(a, b))\n")
    proc = _run(BIN / "ruff", "check", "--config", ROOT / "pyproject.toml", "--output-format", "concise", bad)
    assert proc.returncode == 1
    assert "F401" in proc.stdout and "B905" in proc.stdout, proc.stdout + proc.stderr


def test_mypy_reports_a_type_error(tmp_path):
    bad = tmp_path / "bad_types.py"
    bad.write_text("def label(n: int) -> str:\n    return n\n")
    proc = _run(BIN / "mypy", "--config-file", ROOT / "pyproject.toml", "--no-incremental", bad)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'Incompatible return value type (got "int", expected "str")' in proc.stdout


@pytest.mark.skipif(shutil.which("rustfmt") is None, reason="rustfmt is not installed")
def test_rustfmt_check_reports_a_misformatted_file(tmp_path):
    bad = tmp_path / "bad_format.rs"
    bad.write_text('fn main( ) { let x=1 ; println!("{x}") ; }\n')
    proc = _run("rustfmt", "--check", "--edition", "2021", "--config-path", ROOT / "rustfmt.toml", bad)
    assert proc.returncode == 1 and "Diff in" in proc.stdout, proc.stdout + proc.stderr


@pytest.mark.skipif(shutil.which("cargo") is None, reason="cargo is not installed")
def test_clippy_denies_warnings(tmp_path):
    crate = tmp_path / "bad_clippy"
    (crate / "src").mkdir(parents=True)
    (crate / "Cargo.toml").write_text('[package]\nname = "bad_clippy"\nversion = "0.0.0"\nedition = "2021"\n')
    # A warning (needless_range_loop), not an error: only -D warnings makes clippy fail on it.
    (crate / "src" / "main.rs").write_text(
        'fn main() {\n    let v = [1, 2];\n    for i in 0..2 {\n        println!("{}", v[i]);\n    }\n}\n'
    )
    env = {**os.environ, "CARGO_TARGET_DIR": str(tmp_path / "target")}
    warned = _run("cargo", "clippy", "--offline", "--quiet", cwd=crate, env=env)
    assert warned.returncode == 0 and "needless_range_loop" in warned.stderr, warned.stderr
    denied = _run("cargo", "clippy", "--offline", "--quiet", "--", "-D", "warnings", cwd=crate, env=env)
    assert denied.returncode != 0 and "needless_range_loop" in denied.stderr, denied.stderr
