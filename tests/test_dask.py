"""The same grid on a Dask LocalCluster (loopback, two worker processes) gives identical numbers:
Python plugins, a failing plugin, a fused kernel that fails on a trial, and the Rust Madgwick kernel."""

from __future__ import annotations

import json

import distributed
import numpy as np
import pytest

import search_analytic  # noqa: F401  (registers kernelled)
import search_plugins  # noqa: F401  (registers lowpass_triad, flaky)
from broadbench.cli.main import run
from broadbench.errors import SelectionError
from broadbench.execution import run_grid
from broadbench.store import ResultsStore


@pytest.fixture(scope="module")
def cluster():
    # Worker processes load the trials by path and import the plugin modules themselves.
    with distributed.LocalCluster(
        processes=True, n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as c:
        yield c


GRIDS = {
    "lowpass_triad": {"tau": [0.0, 0.2, 0.5]},
    "flaky": {"tau": [0.0, 0.2, 0.5]},
    "kernelled": {"beta": [0.1, 0.2, 0.95]},
    "madgwick": {"beta": [0.05, 0.12, 0.2]},
}


@pytest.mark.parametrize("algorithm", list(GRIDS))
def test_dask_run_matches_the_local_run(cluster, small, tmp_path, algorithm):
    trials = small.trials()  # flaky fails on trial 02: failed cells must match too
    grid = GRIDS[algorithm]
    local = run_grid(trials, algorithm, grid).grid
    store = ResultsStore(tmp_path / "r.sqlite")
    remote = run_grid(trials, algorithm, grid, store=store, scheduler=cluster.scheduler_address)
    assert remote.computed == 9
    np.testing.assert_array_equal(remote.grid.rmse_deg, local.rmse_deg)  # bit for bit, NaN where failed
    np.testing.assert_array_equal(remote.grid.status, local.status)
    assert remote.grid.reasons == local.reasons
    assert run_grid(trials, algorithm, grid, store=store, scheduler=cluster.scheduler_address).computed == 0


def test_cli_scheduler_option(cluster, tmp_path, capsys):
    argv = ["search", "lowpass_triad", "--grid", "tau=0,0.3", "--trials", "2,32", "--json", "--bootstrap", "10"]
    assert run([*argv, "--store", str(tmp_path / "a.sqlite"), "--scheduler", cluster.scheduler_address]) == 0
    remote = json.loads(capsys.readouterr().out)
    assert run([*argv, "--store", str(tmp_path / "b.sqlite")]) == 0
    local = json.loads(capsys.readouterr().out)
    assert remote["trials"] == local["trials"] and remote["tagp"] == local["tagp"]


def test_unreachable_scheduler_is_a_one_line_error(small, monkeypatch):
    monkeypatch.setattr("broadbench.execution.engine.DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(SelectionError, match="cannot reach the Dask scheduler"):
        run_grid(small.trials("2"), "lowpass_triad", {"tau": [0.1]}, scheduler="tcp://127.0.0.1:9")
