"""Worker processes under failure: a plugin that raises, exits, dies or segfaults fails exactly its cells with a
reason; --timeout stops a cell that hangs and stores it as failed; killing the parent (SIGKILL) takes the
workers with it within seconds. The plugins are a module written to a folder, referenced as module:function,
exactly as a user's plugin is."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from broadbench.cli.main import run
from broadbench.store import ResultsStore

BROADBENCH = str(Path(sys.executable).with_name("broadbench"))

PLUGIN = """
    import ctypes, os, sys, time
    import numpy as np
    from broadbench.algorithms.baselines import triad

    def ok(trial, *, k=1.0):
        return triad(trial, "default", {})

    def _bad_on_16(trial, do):
        if trial.number == 16:  # misbehaves on one trial only: the other trial's cells must stay ok
            do()
        return triad(trial, "default", {})

    def raises(trial, *, k=1.0):
        return _bad_on_16(trial, lambda: 1 / 0)

    def exits(trial, *, k=1.0):
        return _bad_on_16(trial, lambda: sys.exit(3))

    def dies(trial, *, k=1.0):
        return _bad_on_16(trial, lambda: os._exit(7))

    def segfault(trial, *, k=1.0):
        return _bad_on_16(trial, lambda: ctypes.string_at(0))

    def hungry(trial, *, k=1.0):
        return _bad_on_16(trial, lambda: np.ones((10**13, 4)))

    def hangs(trial, *, k=1.0):
        return _bad_on_16(trial, lambda: time.sleep(3600))
"""


@pytest.fixture
def crashy(tmp_path, monkeypatch) -> Path:
    (tmp_path / "crashy.py").write_text(textwrap.dedent(PLUGIN))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _search(capsys, algorithm: str, *extra: str) -> dict:
    capsys.readouterr()
    argv = ["search", algorithm, "--grid", "k=1,2", "--trials", "2,16", "--store", "s.sqlite", "--json", *extra]
    rc = run(argv)
    out, err = capsys.readouterr()
    assert rc == 0 and "Traceback" not in err, err
    return json.loads(out)


@pytest.mark.parametrize(
    "mode, reason",
    [
        ("raises", "ZeroDivisionError: division by zero"),
        ("exits", "SystemExit: 3"),
        ("dies", "exited with code 7"),
        ("segfault", "killed by SIGSEGV"),
        ("hungry", "MemoryError: Unable to allocate"),
    ],
)
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_failing_plugin_fails_exactly_its_cells(mode, reason, jobs, crashy, capsys):
    s = _search(capsys, f"crashy:{mode}", "--jobs", jobs)
    assert s["n_failed_cells"] == 2, s["failures"]  # two settings on trial 16
    assert {f["trial"] for f in s["failures"]} == {"16_undisturbed_fast_translation_B"}
    assert all(reason in f["reason"] for f in s["failures"]), s["failures"]
    assert s["trials"]["02_undisturbed_slow_rotation_B"]["status"] == "ok"
    # Stored as failed with the reason: a rerun reuses them instead of crashing again.
    rows = ResultsStore("s.sqlite", read_only=True).rows(f"crashy:{mode}")
    assert sorted(r["status"] for r in rows) == ["failed", "failed", "ok", "ok"]
    assert _search(capsys, f"crashy:{mode}", "--jobs", jobs)["search"]["computed"] == 0


def test_timeout_stops_a_hanging_cell_and_stores_it(crashy, capsys):
    start = time.monotonic()
    s = _search(capsys, "crashy:hangs", "--jobs", "2", "--timeout", "1.5")
    assert time.monotonic() - start < 60  # the two hanging cells were stopped, not waited for (3600 s)
    assert s["n_failed_cells"] == 2
    assert all("timed out after 1.5 s per cell" in f["reason"] for f in s["failures"])
    assert s["trials"]["02_undisturbed_slow_rotation_B"]["status"] == "ok"
    rows = ResultsStore("s.sqlite", read_only=True).rows("crashy:hangs")
    assert sorted(r["status"] for r in rows) == ["failed", "failed", "ok", "ok"]


def _children(pid: int) -> set[int]:
    kids = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids |= {int(k) for k in (task / "children").read_text().split()}
    return kids


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")  # a zombie has exited; whoever adopted it reaps it


@pytest.mark.parametrize("verb", ["search", "leaderboard"])
def test_sigkill_of_the_parent_takes_the_workers_with_it(verb, crashy):
    target = ["crashy:hangs"] if verb == "leaderboard" else ["crashy:hangs", "--grid", "k=1,2"]
    argv = [BROADBENCH, verb, *target, "--trials", "2,16", "--jobs", "2", "--store", "s.sqlite", "--bootstrap", "10"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(_children(proc.pid)) < 2:
        time.sleep(0.1)
    workers = _children(proc.pid)
    assert len(workers) == 2, "the workers did not start"
    time.sleep(1.0)  # both are inside the plugin now (trial 16 hangs; the other worker idles)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed = time.monotonic()
    while time.monotonic() - killed < 10 and any(_running(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _running(w)], "orphaned workers"
    assert time.monotonic() - killed < 5


def test_plugin_names_and_unbounded_parameters_print_as_given(crashy, capsys):
    """A parameter inferred from a signature has no bounds: the default grid spans its default (finite values,
    no NaN warning); names print as text ("crashy:ok" is no emoji code, "[...]" no markup)."""
    capsys.readouterr()
    assert run(["leaderboard", "crashy:ok", "--trials", "2", "--store", "s.sqlite", "--bootstrap", "10"]) == 0
    out, err = capsys.readouterr()
    assert "crashy:ok" in out and "\U0001f197" not in out and "RuntimeWarning" not in err, out + err
    s = ResultsStore("s.sqlite", read_only=True).load("crashy:ok")
    assert [p["k"] for p in s.settings] == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0]


@pytest.mark.parametrize(
    "module, source, says",
    [
        (
            "crashy",
            None,
            "algorithm crashy:raises failed on trial 16_undisturbed_fast_translation_B: ZeroDivisionError",
        ),
        (
            "syn",
            "def estimate(trial, *, k=1.0)\n    return 1\n",
            "plugin module 'syn' failed while importing (SyntaxError",
        ),
        ("impfail", "import no_such_module_xyz\n", "plugin module 'impfail' cannot be imported (No module named"),
        (
            "raiser",
            "raise RuntimeError('broken at import')\n",
            "failed while importing (RuntimeError: broken at import)",
        ),
        ("exiter", "import sys\nsys.exit(4)\n", "plugin module 'exiter' failed while importing (SystemExit: 4)"),
    ],
)
def test_eval_plugin_failures_are_one_line(module, source, says, crashy, capsys):
    if source is not None:
        (crashy / f"{module}.py").write_text(source)
    target = "crashy:raises" if source is None else f"{module}:estimate"
    capsys.readouterr()
    rc = run(["eval", target, "--trials", "2,16"])
    err = capsys.readouterr().err
    assert rc == 2 and says in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize(
    "mode, reason",
    [
        ("exits", "SystemExit: 3"),
        ("segfault", "killed by SIGSEGV"),
        ("dies", "exited with code 7"),
        ("hungry", "MemoryError"),
    ],
)
def test_eval_plugin_that_crashes_names_it_and_the_reason(mode, reason, crashy, capsys):
    capsys.readouterr()
    rc = run(["eval", f"crashy:{mode}", "--trials", "2,16", "--json"])
    out, err = capsys.readouterr()
    assert rc == 2 and not out, out
    assert f"algorithm crashy:{mode} failed on trial 16_undisturbed_fast_translation_B: " in err and reason in err
    capsys.readouterr()
    assert run(["eval", "crashy:ok", "--trials", "2,16", "--json"]) == 0  # this process survived
    assert json.loads(capsys.readouterr().out)["n_trials"] == 2
