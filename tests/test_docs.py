"""The documentation site builds strictly, and its generated pages follow the code: every option of every
command is in the CLI reference, and every README section a page names exists."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import typer.main

from broadbench.cli.main import app

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "hooks"))
import generate  # noqa: E402  (the mkdocs hook, importable from its folder)


def _commands(cmd, path):
    yield path, cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from _commands(sub, [*path, name])


def test_cli_reference_lists_every_command_and_option():
    text = generate.cli_reference()
    n = 0
    for path, cmd in _commands(typer.main.get_command(app), ["broadbench"]):
        if len(path) > 1:
            assert f"`{' '.join(path)}`" in text
        for p in cmd.params:
            for opt in p.opts if p.param_type_name == "option" else []:
                assert f"`{opt}`" in text, (path, opt)
                n += 1
    assert n > 100  # the walk really reached the verbs' options


def test_every_readme_section_a_page_names_exists():
    markers = [
        m for page in (ROOT / "docs").glob("*.md") for m in re.findall(r"<!-- readme: (.+?) -->", page.read_text())
    ]
    assert len(markers) >= 10
    for heading in markers:
        assert generate._readme_section(heading).strip()


def test_site_builds_strictly(tmp_path):
    mkdocs = Path(sys.executable).with_name("mkdocs")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run(
        [str(mkdocs), "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    cli = (tmp_path / "site" / "cli" / "index.html").read_text(encoding="utf-8")
    assert "broadbench leaderboard" in cli and "--wide" in cli
    api = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    assert "trial_rmse" in api and "ResultsStore" in api
