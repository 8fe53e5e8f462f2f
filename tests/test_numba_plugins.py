"""numba plugins: x-io Mahony/Madgwick written as numba plugins reproduce the built-in Rust filters;
failures are per cell; results resume from the store; the version and the compiled driver follow the
plugin's source, and a second process loads the machine code from numba's cache instead of compiling."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import numba_filters  # registers numba-mahony, numba-madgwick, numba-faulty, numba-breaks(32)
from broadbench.algorithms import get, numba_filter
from broadbench.checks import ESTIMATE_NORM_TOL
from broadbench.errors import SelectionError
from broadbench.evaluation import evaluate_grid
from broadbench.execution import run_grid
from broadbench.metrics import trial_rmse
from broadbench.store import ResultsStore

TESTS = Path(__file__).resolve().parent
# The same float64 trajectories scored by two float64 implementations of the same metric (the
# plugin scores against the reference turned into its NWU frame, Rust scores the ENU trajectory):
# what remains is rounding, ~1e-13°; 1e-9° is the bound.
TOL_DEG = 1e-9

CASES = {
    "numba-mahony": ("mahony", "f64", [{"Kp": 0.5, "Ki": 0.0}, {"Kp": 0.74, "Ki": 0.0012}, {"Kp": 2.0, "Ki": 0.004}]),
    "numba-madgwick": ("madgwick", "fixed64", [{"beta": 0.05}, {"beta": 0.12}, {"beta": 0.3}]),
}


@pytest.mark.parametrize("plugin", list(CASES))
def test_plugin_matches_the_builtin_filter_on_every_trial(plugin, dataset):
    builtin, variant, settings = CASES[plugin]
    trials = dataset.trials()
    grid = evaluate_grid(trials, plugin, settings)
    assert (grid.status == "ok").all()
    for i, s in enumerate(settings):
        for j, t in enumerate(trials):
            q = get(builtin).estimate(t, variant, **s)
            r = trial_rmse(q, t.opt_quat, t.movement)
            np.testing.assert_allclose(grid.rmse_deg[i, j], [r.total, r.heading, r.inclination], rtol=0, atol=TOL_DEG)
    # The trajectory itself is the Rust filter's, bit for bit (same operations in the same order).
    t = dataset.trials("24")[0]
    np.testing.assert_array_equal(
        get(plugin).estimate(t, **settings[1]), get(builtin).estimate(t, variant, **settings[1])
    )


def test_read_only_trials_run_as_writable_ones(dataset):
    # The trial cache hands out read-only views of its mapped entries; the driver only reads them.
    def copied(t, writeable):
        arrays = {f: getattr(t, f).copy() for f in ("gyr", "acc", "mag", "opt_quat", "movement")}
        for a in arrays.values():
            a.flags.writeable = writeable
        return replace(t, **arrays)

    trials = dataset.trials("2,3")
    settings = [{"beta": 0.1}, {"beta": 0.3}, {"beta": 0.5}]
    grids = [evaluate_grid([copied(t, w) for t in trials], "numba-madgwick", settings) for w in (False, True)]
    assert all((g.status == "ok").all() for g in grids)
    np.testing.assert_array_equal(grids[0].rmse_deg, grids[1].rmse_deg)


def test_failures_are_cells_and_results_resume(dataset, tmp_path):
    trials = dataset.trials("2,3")
    store = ResultsStore(tmp_path / "r.sqlite")
    grid = {"beta": [0.1, 6.0, 8.5]}
    run = run_grid(trials, "numba-faulty", grid, store=store)
    g = run.grid
    assert run.computed == 6
    assert (g.status[0] == "ok").all() and (g.status[1:] == "failed").all()
    assert "NaN/Inf or not of unit norm at sample 0" in g.reasons[(1, 0)]
    assert "ValueError: beta >= 8 refused" in g.reasons[(2, 1)]
    again = run_grid(trials, "numba-faulty", grid, store=store)
    assert again.computed == 0 and again.reused == 6
    np.testing.assert_array_equal(again.grid.rmse_deg, g.rmse_deg)
    assert again.grid.reasons == g.reasons


@pytest.mark.parametrize("plugin", ["numba-breaks", "numba-breaks32"])
def test_a_quaternion_gone_bad_mid_trial_fails_its_cell_naming_the_sample(plugin, dataset):
    # (sample, scale) per setting: NaN from 500 and 900, just past the unit-norm tolerance from 700,
    # just inside it from 300; six settings span a block of four and a padded one, and both lanes of
    # the driver.
    tol = ESTIMATE_NORM_TOL
    breaks = [(0, 1.0), (500, -1.0), (0, 1.0), (700, 1 + 1.1 * tol), (300, 1 + 0.9 * tol), (900, -1.0)]
    trials = dataset.trials("2,3")
    settings = [{"at": float(at), "scale": scale} for at, scale in breaks]
    grid = evaluate_grid(trials, plugin, settings)
    for j, t in enumerate(trials):
        for i, sample in ((1, 500), (3, 700), (5, 900)):
            assert grid.status[i, j] == "failed"
            assert f"quaternion is NaN/Inf or not of unit norm at sample {sample}" in grid.reasons[(i, j)]
        # The held start scored by the exact metric; the grid's lane metric is within 5e-11 relative of
        # it, and a quaternion scaled within the tolerance scores as the unit one (the angles are ratios).
        r = trial_rmse(get(plugin).estimate(t, **settings[0]), t.opt_quat, t.movement)
        for i in (0, 2, 4):
            assert grid.status[i, j] == "ok"
            np.testing.assert_allclose(grid.rmse_deg[i, j], [r.total, r.heading, r.inclination], rtol=1e-10)


PLUGIN = """
    import math
    from broadbench.algorithms import Param, numba_filter

    @numba_filter(params=[Param("gain", 0.5, "", (0.0, 1.0))], state_size=4)
    class Hold:
        def init(state, params, rate, q0, gyr, acc, mag):
            for i in range(4):
                state[i] = q0[i]

        def step(state, params, dt, gyr, acc, mag):
            state[0] = state[0] * (1.0 + 0.0 * params[0])
"""

CHILD = """
import json, sys
sys.path.insert(0, sys.argv[1])
import holdplugin
from broadbench.algorithms import get
from broadbench.data import Dataset
algo = get("holdplugin:Hold")
g = algo.grid_kernel(Dataset.open().trials("2"), "default", [{"gain": 0.5}])
d = algo.grid_kernel.plugin.driver()
print(json.dumps({"version": algo.version, "rmse": g[0].tolist(), "file": d.__file__,
                  "hits": sum(d.grid.stats.cache_hits.values()), "misses": sum(d.grid.stats.cache_misses.values())}))
"""


def test_compiled_code_is_cached_and_keyed_on_the_source(tmp_path, data_dir):
    plugin = tmp_path / "plugins"
    plugin.mkdir()
    (plugin / "holdplugin.py").write_text(textwrap.dedent(PLUGIN))
    env = {**os.environ, "BROADBENCH_CACHE": str(tmp_path / "cache"), "BROADBENCH_DATA": str(data_dir)}

    def child() -> dict:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(plugin)], env=env, capture_output=True, text=True, check=True
        )
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, second = child(), child()
    assert (first["misses"], first["hits"]) == (1, 0)  # compiled
    assert (second["misses"], second["hits"]) == (0, 1)  # loaded from the cache
    assert second["version"] == first["version"] and second["rmse"] == first["rmse"]
    assert Path(first["file"]).is_relative_to(tmp_path / "cache")
    # Editing the plugin's file is a new version and a new driver, compiled afresh.
    (plugin / "holdplugin.py").write_text(textwrap.dedent(PLUGIN) + "\n# edited\n")
    edited = child()
    assert edited["version"] != first["version"] and edited["file"] != first["file"]
    assert (edited["misses"], edited["hits"]) == (1, 0)


def test_without_numba_the_plugin_fails_in_one_line_naming_the_extra(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "numba" else real(name, *a))
    with pytest.raises(SelectionError, match=r"needs numba.*broadbench\[numba\]") as e:
        numba_filter("x", state_size=4, register=False)(numba_filters.Faulty)
    assert "\n" not in str(e.value)


def test_code_numba_cannot_compile_is_a_one_line_error(dataset):
    class Bad:
        def init(state, params, rate, q0, gyr, acc, mag):
            state[0] = object()

        def step(state, params, dt, gyr, acc, mag):
            pass

    Bad.__module__, Bad.__qualname__ = __name__, "Bad"
    globals()["Bad"] = Bad
    algo = numba_filter("bad-numba", state_size=4, register=False)(Bad).__broadbench_algorithm__
    with pytest.raises(SelectionError, match="numba cannot compile plugin 'bad-numba'") as e:
        algo.grid_kernel(dataset.trials("2"), "default", [{}])
    assert "\n" not in str(e.value)


def test_dask_run_matches_the_local_run(dataset, tmp_path):
    distributed = pytest.importorskip("distributed")
    trials = dataset.trials("2,24")
    grid = {"Kp": [0.5, 1.0], "Ki": [0.0, 0.001]}
    local = run_grid(trials, "numba-mahony", grid).grid
    with distributed.LocalCluster(
        processes=True, n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as c:
        remote = run_grid(trials, "numba-mahony", grid, scheduler=c.scheduler_address)
    assert remote.computed == 8
    np.testing.assert_array_equal(remote.grid.rmse_deg, local.rmse_deg)


SEEN: list[tuple[int, int]] = []


def _recording_triad(trial, variant, params):
    import threading

    from broadbench.algorithms.baselines import triad

    SEEN.append((os.getpid(), threading.get_ident()))
    return triad(trial, "default", {})


@pytest.mark.parametrize("releases_gil", [True, False])
def test_gil_free_algorithms_run_on_threads_of_this_process(dataset, releases_gil):
    from broadbench.algorithms import Algorithm, Param, register

    name = f"recording-triad-{releases_gil}"
    register(
        Algorithm(
            name,
            "TRIAD that records where it ran (test)",
            _recording_triad,
            (Param("tau", 0.1),),
            runs_in="plugin",
            releases_gil=releases_gil,
        )
    )
    SEEN.clear()
    grid = run_grid(dataset.trials("2,3"), name, {"tau": [0.1, 0.2]}, jobs=2).grid
    assert (grid.status == "ok").all()
    # Process-pool workers record in their own memory, so this process sees nothing from them.
    assert len(SEEN) == (4 if releases_gil else 0)
    assert {pid for pid, _ in SEEN} <= {os.getpid()}


def test_a_slow_python_plugin_gets_one_estimate_naming_the_fast_routes(dataset, monkeypatch, capsys):
    import search_plugins  # noqa: F401  (registers lowpass_triad)
    from broadbench.algorithms import plugins

    monkeypatch.setattr(plugins, "SLOW_RUN_S", 0.0)
    monkeypatch.setattr(plugins, "_noted", set())
    trials = dataset.trials("2,3")
    run_grid(trials, "lowpass_triad", {"tau": [0.1, 0.2]})
    err = capsys.readouterr().err
    assert err.count("note: lowpass_triad runs at Python speed") == 1
    assert "these 4 cells need about" in err and "@numba_filter" in err and "myfilter.c" in err
    run_grid(trials, "lowpass_triad", {"tau": [0.3]})  # once per algorithm
    run_grid(trials, "numba-mahony", {"Kp": [0.5]})  # compiled plugins are fast: no note
    assert "note:" not in capsys.readouterr().err
