"""The documentation site builds strictly, and its generated pages follow the code: every option of every
command is in the CLI reference; the README links every page of the site and holds the section the home page
includes; the one reader of a page's section by heading."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import typer.main

from broadbench.cli.main import app
from docs_support import DOCS, ROOT, generate, markdown_section


def _commands(cmd, path):
    yield path, cmd
    for name in getattr(cmd, "commands", {}):
        yield from _commands(cmd.get_command(None, name), [*path, name])  # the root loads verbs when asked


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


def test_every_readme_section_a_page_includes_exists():
    markers = [m for page in DOCS.glob("*.md") for m in re.findall(r"<!-- readme: (.+?) -->", page.read_text())]
    assert "Quick start" in markers
    for heading in markers:
        assert markdown_section(ROOT / "README.md", heading).strip()


def test_readme_links_every_page_of_the_site():
    pages = set(re.findall(r"^  - [^:\n]+: (\S+\.md)$", (ROOT / "mkdocs.yml").read_text(encoding="utf-8"), re.M))
    assert pages == {p.name for p in DOCS.glob("*.md")}  # every page is in the nav, and every nav entry exists
    linked = set(re.findall(r"\]\(docs/([^)#]+\.md)\)", (ROOT / "README.md").read_text(encoding="utf-8")))
    assert linked == pages - {"index.md"}


def test_markdown_section_follows_levels_and_skips_code(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# Title\n\nintro\n\n## A\n\n```python\n# a.py\nx = 1\n```\n\n### A.1\n\ndeep\n\n## B\n\nb\n")
    assert markdown_section(page, "A") == "```python\n# a.py\nx = 1\n```\n\n### A.1\n\ndeep"
    assert markdown_section(page, "B") == "b"
    assert markdown_section(page, "Title").startswith("intro") and markdown_section(page, "Title").endswith("b")
    with pytest.raises(ValueError, match=r"p\.md has no heading 'a\.py'"):
        markdown_section(page, "a.py")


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
