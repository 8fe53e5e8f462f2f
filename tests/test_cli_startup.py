"""Start-up of the command line: a verb imports what it runs, no more.

Each check runs in a fresh interpreter (an import made by an earlier test would hide one made here).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from broadbench.cli.main import VERBS, app

HEAVY = ("numba", "llvmlite", "scipy", "matplotlib", "dask", "distributed", "h5py", "pandas")


def _imported_after(argv: list[str], *, top_level: bool = True) -> set[str]:
    """Packages (or, with ``top_level=False``, modules) in sys.modules after ``broadbench ARGV`` ran in a
    new process."""
    name = "m.split('.')[0]" if top_level else "m"
    code = (
        "import contextlib, io, sys\n"
        "from broadbench.cli.main import run\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    run({argv!r})\n"
        f"print(' '.join(sorted({{{name} for m in sys.modules}})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


@pytest.mark.parametrize("argv", [["--version"], ["--help"]])
def test_version_and_help_import_no_verb_and_no_numpy(argv):
    modules = _imported_after(argv)
    assert "numpy" not in modules
    assert modules.isdisjoint(HEAVY)


def test_a_verbs_help_imports_no_heavy_library():
    assert _imported_after(["search", "--help"]).isdisjoint(HEAVY)


def test_a_search_of_a_built_in_algorithm_imports_no_adapter_and_no_other_heavy_library(tmp_path):
    # The search's own path: the Rust core, NumPy, and the HDF5 reader when a trial is not in the decoded-trial
    # cache. pydantic would come with a typer that coerces parameters through it (~0.1 s of every command's
    # start-up, see pyproject.toml).
    data = Path(__file__).parent / "data" / "broad"
    argv = ["search", "madgwick", "--variant", "xio", "--data", str(data), "--store", str(tmp_path / "s.sqlite")]
    modules = _imported_after(argv, top_level=False)
    assert "numpy" in modules and "sqlite3" in modules  # the search ran
    assert {m.split(".")[0] for m in modules}.isdisjoint(set(HEAVY) - {"h5py"} | {"pydantic"})
    # A built-in algorithm needs no adapter of another package, nor the installed packages' metadata
    # their versions are read from (~15 ms).
    assert "importlib.metadata" not in modules
    assert not any(m.startswith("broadbench.algorithms.adapters") for m in modules)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in Linux's /proc/self/task")
def test_the_command_line_starts_no_blas_threads_unless_asked():
    # NumPy's and SciPy's OpenBLAS would each start a thread per core that spins and waits (~0.1 s of CPU
    # per command); the commands' arithmetic runs in the Rust core. A caller's own setting is kept.
    code = (
        "import os\nimport broadbench.cli.main\nimport numpy, scipy.linalg\n"
        "print(len(os.listdir('/proc/self/task')), os.environ['OPENBLAS_NUM_THREADS'])"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    one = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    assert one.split() == ["1", "1"]
    env["OPENBLAS_NUM_THREADS"] = "2"
    kept = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    assert kept.split()[1] == "2" and int(kept.split()[0]) > 1


def test_the_root_help_lists_each_verb_with_its_own_summary():
    root = typer.main.get_command(app)
    assert root.list_commands(None) == list(VERBS)
    for name, (_, summary) in VERBS.items():
        command = root.get_command(None, name)
        # the real command or group, not the placeholder the root lists
        assert command.name == name and (command.callback or getattr(command, "commands", None)), name
        assert (command.help or "").split("\n\n")[0] == summary, name


@pytest.mark.parametrize("argv", [["algorithms", "--json"], ["data", "list", "--json"]])
def test_the_garbage_collector_pauses_for_start_up_only(argv, tmp_path):
    """The console entry pauses the cyclic collector while it starts, the command's own work (a group's
    subcommand too) runs with it on again, and at exit every object is frozen out of the last collection.
    The collector's state is read when parsing starts, when the command writes its output (its verb module,
    imported later, takes the recording ``print_json``), and at exit."""
    code = (
        "import atexit, gc, sys\n"
        "import broadbench.cli.main as cli, broadbench.cli.output as output\n"
        "seen = []\n"
        "def recording(run):\n"
        "    def wrapper(*args, **kwargs):\n"
        "        seen.append(gc.isenabled())\n"
        "        return run(*args, **kwargs)\n"
        "    return wrapper\n"
        "cli.run, output.print_json = recording(cli.run), recording(output.print_json)\n"
        "atexit.register(lambda: print(*seen, gc.isenabled(), gc.get_freeze_count() > 0, file=sys.stderr))\n"
        f"sys.argv = ['broadbench', *{argv!r}]\n"
        "cli.main()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    # start-up paused, the command's output with the collector on, on at exit, and frozen
    assert done.stderr.split()[-4:] == ["False", "True", "True", "True"]
