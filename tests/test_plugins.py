"""Users' algorithms: decorator, module:function reference, update-class, entry points; the
example of docs/algorithms.md runs as written; broken plugins fail loudly with one-line errors."""

from __future__ import annotations

import importlib
import importlib.metadata
import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from broadbench.algorithms import Param, algorithm, catalog, get, registry
from broadbench.algorithms.baselines import triad
from broadbench.cli.main import run
from broadbench.errors import DataError, SelectionError
from broadbench.evaluation import evaluate_algorithm, evaluate_grid
from broadbench.metrics import trial_rmse
from conftest import cut
from docs_support import DOCS, markdown_section


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """A folder on sys.path for throwaway plugin modules; forgets them afterwards."""
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(sys.modules)
    saved = dict(registry._REGISTRY)
    yield tmp_path
    for name in set(sys.modules) - before:
        if str(tmp_path) in (getattr(sys.modules[name], "__file__", None) or ""):
            del sys.modules[name]
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)


def write_module(folder: Path, name: str, source: str) -> None:
    (folder / f"{name}.py").write_text(textwrap.dedent(source))
    importlib.invalidate_caches()


SCALED = """
    import numpy as np
    from broadbench.algorithms.baselines import triad

    def estimate(trial, *, blend=0.5, offset=0.0):
        '''TRIAD, then nothing: blend/offset are recorded to prove they arrive.'''
        estimate.calls.append((blend, offset))
        return triad(trial, "default", {})
    estimate.calls = []
"""


def test_module_function_reference_infers_params_and_passes_them(plugin_dir, small02):
    write_module(plugin_dir, "scaled_plugin", SCALED)
    algo = get("scaled_plugin:estimate")
    assert algo.runs_in == "plugin" and [p.name for p in algo.params] == ["blend", "offset"]
    assert algo.param("blend").default == 0.5 and algo.version.startswith("src-")
    q = algo.estimate(small02, blend=0.25)
    np.testing.assert_array_equal(q, triad(small02, "default", {}))
    assert sys.modules["scaled_plugin"].estimate.calls == [(0.25, 0.0)]
    with pytest.raises(SelectionError, match="has no parameter 'beta'"):
        algo.estimate(small02, beta=1.0)


def test_version_follows_the_source(plugin_dir):
    write_module(plugin_dir, "v1_plugin", SCALED)
    write_module(plugin_dir, "v2_plugin", SCALED.replace("blend=0.5", "blend=0.6"))
    assert get("v1_plugin:estimate").version != get("v2_plugin:estimate").version


def test_decorator_registers_with_param_spec(plugin_dir, small02):
    write_module(
        plugin_dir,
        "deco_plugin",
        """
        from broadbench.algorithms import Param, algorithm
        from broadbench.algorithms.baselines import triad

        @algorithm("deco-triad", params=[Param("tau", 0.5, "s", (0.01, 10.0), "log")], version="7")
        def estimate(trial, *, tau):
            return triad(trial, "default", {})
    """,
    )
    import deco_plugin  # noqa: F401  (registers)

    algo = get("deco-triad")
    assert (algo.version, algo.param("tau").scale, algo.param("tau").bounds) == ("7", "log", (0.01, 10.0))
    assert get("deco_plugin:estimate").name == "deco_plugin:estimate"  # the reference finds it too
    assert algo.estimator.__module__ == "deco_plugin"  # so execution workers import the user's module
    with pytest.raises(SelectionError, match=r"tau=20.0 is outside \[0.01, 10.0\]"):
        algo.estimate(small02, tau=20.0)


def test_update_class_plugin_runs_sample_by_sample(plugin_dir, small02):
    write_module(
        plugin_dir,
        "class_plugin",
        """
        import numpy as np

        class Integrator:
            '''Gyro strapdown from identity with a gain on the rate.'''
            def __init__(self, rate, *, gain=1.0):
                self.dt, self.gain, self.q = 1.0 / rate, gain, np.array([1.0, 0, 0, 0])

            def update(self, gyr, acc, mag):
                w = 0.5 * self.dt * self.gain * gyr
                dq = np.concatenate([[1.0], w])
                a, b = self.q, dq
                self.q = np.array([a[0]*b[0]-a[1]*b[1]-a[2]*b[2]-a[3]*b[3], a[0]*b[1]+a[1]*b[0]+a[2]*b[3]-a[3]*b[2],
                                   a[0]*b[2]-a[1]*b[3]+a[2]*b[0]+a[3]*b[1], a[0]*b[3]+a[1]*b[2]-a[2]*b[1]+a[3]*b[0]])
                self.q /= np.linalg.norm(self.q)
                return self.q
    """,
    )
    algo = get("class_plugin:Integrator")
    assert algo.slow and [p.name for p in algo.params] == ["gain"]
    short = cut(small02, 0, 300)
    q = algo.estimate(short, gain=0.0)
    np.testing.assert_allclose(q, np.tile([1.0, 0, 0, 0], (300, 1)))
    q1 = algo.estimate(short)
    assert np.abs(q1 - q).max() > 1e-4  # the gyroscope reached the filter


@pytest.mark.parametrize(
    "body, message",
    [
        ("return np.zeros((len(trial.gyr), 3))", r"shape \(\d+, 3\), expected"),
        ("q = np.tile([1.0, 0, 0, 0], (len(trial.gyr), 1)); q[7] = np.nan; return q", "NaN/Inf at sample 7"),
        ("return np.tile([2.0, 0, 0, 0], (len(trial.gyr), 1))", "not a unit quaternion"),
        ("return np.tile([1.0, 0, 0, 0], (len(trial.gyr) - 1, 1))", "samples, expected \\d+ like the trial"),
    ],
)
def test_bad_output_is_a_clear_error(plugin_dir, small02, body, message):
    write_module(
        plugin_dir,
        "bad_plugin",
        f"""
        import numpy as np
        def estimate(trial):
            {body}
    """,
    )
    with pytest.raises(DataError, match=message) as e:
        get("bad_plugin:estimate").estimate(small02)
    assert "algorithm bad_plugin:estimate" in str(e.value) and "\n" not in str(e.value)


def test_positional_defaults_are_parameters_and_param_specs_are_checked(plugin_dir):
    write_module(plugin_dir, "positional_plugin", "def estimate(trial, gain=0.5):\n    return None\n")
    assert [p.name for p in get("positional_plugin:estimate").params] == ["gain"]
    with pytest.raises(SelectionError, match="not arguments of"):
        algorithm("x", params=[Param("nope", 1.0)], register=False)(lambda trial, *, p=1.0: None)
    with pytest.raises(SelectionError, match="log-scale parameter needs a positive lower bound"):
        Param("tau", 1.0, bounds=(0.0, 2.0), scale="log")
    with pytest.raises(SelectionError, match=r"default 3.0 is outside"):
        Param("tau", 3.0, bounds=(0.0, 2.0))


def test_bad_references_are_one_line_errors(plugin_dir):
    write_module(plugin_dir, "nodefault_plugin", "def estimate(trial, *, p):\n    pass\n")
    cases = [
        ("no_such_module_xyz:estimate", "cannot be imported"),
        ("nodefault_plugin:missing", "no attribute"),
        ("nodefault_plugin:estimate", "parameter 'p' has no default"),
        ("nonsense", "unknown algorithm"),
    ]
    for ref, message in cases:
        with pytest.raises(SelectionError, match=message):
            get(ref)


def test_entry_points_load_and_broken_ones_are_reported(plugin_dir, monkeypatch, small02):
    write_module(plugin_dir, "ep_plugin", SCALED)
    eps = [
        importlib.metadata.EntryPoint("ep-triad", "ep_plugin:estimate", "broadbench.algorithms"),
        importlib.metadata.EntryPoint("ep-broken", "ep_missing_module:estimate", "broadbench.algorithms"),
    ]
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group=None: [e for e in eps if e.group == group])
    monkeypatch.setattr(registry, "_rest_registered", False)
    monkeypatch.setattr(registry, "_BROKEN", {})
    assert "ep-triad" in registry.algorithm_names()
    assert get("ep-triad").estimate(small02).shape == (small02.n_samples, 4)
    cat = catalog()
    assert "ep-broken" in cat.broken and "ModuleNotFoundError" in cat.broken["ep-broken"]
    assert "ep-broken" in cat.to_json()["broken_plugins"]
    with pytest.raises(SelectionError, match="plugin algorithm 'ep-broken' failed to load"):
        get("ep-broken")


def test_a_name_registered_after_import_keeps_its_algorithm_when_the_adapters_register_later():
    # The adapters of other packages register on the registry's first miss, not at import; an algorithm the
    # user registered under one of their names in between still wins, as when they registered first.
    code = (
        "from broadbench.algorithms import Algorithm, algorithm_names, get, register\n"
        "register(Algorithm('vqf', 'mine', lambda trial, variant, params: None))\n"
        "assert 'ahrs-madgwick' in algorithm_names()\n"  # the adapters are registered now
        "print(get('vqf').description)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "mine"


def readme_example() -> tuple[str, str]:
    """The plugin module and the shell commands of the docs section "Algorithm zoo & plugins"."""
    section = markdown_section(DOCS / "algorithms.md", "Algorithm zoo & plugins")
    code = re.search(r"```python\n# mymodule\.py\n(.*?)```", section, re.S).group(1)
    shell = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return code, shell


def console_script(argv: list[str], cwd: Path, data: Path) -> subprocess.CompletedProcess:
    """The installed ``broadbench`` command in ``cwd``, as a user's shell runs it: no PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"BROADBENCH_DATA": str(data)}
    exe = Path(sys.executable).with_name("broadbench")
    return subprocess.run([str(exe), *argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=300, check=False)


def test_readme_plugin_example_runs(plugin_dir, small, capsys):
    code, shell = readme_example()
    write_module(plugin_dir, "mymodule", code)
    commands = [shlex.split(line) for line in shell.strip().splitlines() if line.startswith("broadbench ")]
    assert commands, "the page shows the commands it runs"
    # Run from the folder that holds mymodule.py, exactly as the page says.
    for argv in commands:
        out = console_script([*argv[1:], "--trials", "02"], plugin_dir, small.root)
        assert out.returncode == 0, (argv, out.stderr)
    assert (plugin_dir / "broadbench-results.sqlite").exists()  # the search stored its cells there
    # The same as path/to/file.py:function, from elsewhere.
    elsewhere = plugin_dir / "elsewhere"
    elsewhere.mkdir()
    out = console_script(
        ["eval", "../mymodule.py:estimate", "--param", "tau=0.2", "--trials", "02", "--json"], elsewhere, small.root
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["n_trials"] == 1
    # The library path gives the same numbers as calling the function and scoring it by hand.
    trial = small.trials("02")[0]
    import mymodule

    expected = trial_rmse(mymodule.estimate(trial, tau=0.2), trial.opt_quat, trial.movement)
    got = evaluate_algorithm([trial], "mymodule:estimate", tau=0.2).trials[trial.name]
    assert got == expected
    grid = evaluate_grid([trial], "mymodule:estimate", {"tau": [0.05, 0.2]})
    assert grid.rmse_deg[1, 0, 0] == pytest.approx(expected.total)


def test_algorithms_cli_lists_everything(capsys):
    import json

    assert run(["algorithms", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    names = {a["name"] for a in listing["algorithms"]}
    assert {"vqf", "vqf-basic", "vqf-offline", "fusion", "ahrs-madgwick", "ahrs-ekf", "riann"} <= names
    vqf = next(a for a in listing["algorithms"] if a["name"] == "vqf")
    assert {p["name"]: p["scale"] for p in vqf["params"]} == {"tauAcc": "log", "tauMag": "log"}
    assert {v["name"]: v["heading_meaningless"] for v in vqf["variants"]}["6D"] is True
    assert run(["algorithms", "no_such_module_xyz:f"]) == 2
