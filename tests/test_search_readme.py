"""The docs page "Benchmark" (docs/benchmark.md) runs as written: every shell command (on one short trial, so the suite
stays quick) and the Python loading example against the store those commands filled."""

from __future__ import annotations

import re
import shlex

import pytest

from broadbench.cli.main import run
from docs_support import DOCS, markdown_section

PAGE = DOCS / "benchmark.md"
# Verbs that select trials get one short trial and a small bootstrap appended.
SELECTING = {"search", "leaderboard", "compare"}


def section() -> str:
    return markdown_section(PAGE, "Benchmark: TAGP, ITOP, groups, cross-validation, comparison")


def commands() -> list[list[str]]:
    block = re.search(r"```bash\n(.*?)```", section(), re.S).group(1)
    out = []
    for line in block.splitlines():
        argv = shlex.split(line, comments=True)
        assert argv[0] == "broadbench", line
        out.append(argv[1:])
    return out


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Runs the commands in a fresh working directory (the default store lands there)."""
    import os

    here = os.getcwd()
    work = tmp_path_factory.mktemp("readme")
    os.chdir(work)
    try:
        codes = []
        for argv in commands():
            extra = ["--trials", "2"] + (["--bootstrap", "10"] if argv[0] in ("search", "leaderboard") else [])
            codes.append((argv, run(argv + (extra if argv[0] in SELECTING else []))))
        yield work, codes
    finally:
        os.chdir(here)


def test_every_shell_command_succeeds(ran):
    work, codes = ran
    assert len(codes) >= 10
    assert [argv for argv, rc in codes if rc != 0] == []
    assert (work / "broadbench-results.sqlite").is_file() and (work / "results.parquet").is_file()


def test_python_example_loads_the_store(ran):
    import os

    work, _ = ran
    code = re.search(r"```python\n(.*?)```", section(), re.S).group(1)
    here = os.getcwd()
    os.chdir(work)
    try:
        ns: dict = {}
        exec(compile(code, str(PAGE), "exec"), ns)
    finally:
        os.chdir(here)
    grid, summary = ns["grid"], ns["summary"]
    # The page ran the paper grid and --refine for Madgwick xio on one trial: 30 grid values plus polish.
    assert grid.rmse_deg.shape[1:] == (1, 3) and len(grid.settings) > 30
    assert summary["algorithm"] == "madgwick" and summary["variant"] == "xio" and summary["n_trials"] == 1
