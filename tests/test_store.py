"""The SQLite results store: keys, resume, stale rows, kill-and-resume, concurrent writers, exports."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import search_analytic  # noqa: F401  (registers offset)
import search_plugins  # noqa: F401  (registers lowpass_triad, slow_triad)
from broadbench.algorithms import get, register
from broadbench.cli.main import run
from broadbench.errors import DataError, SelectionError
from broadbench.evaluation import MISSING, OK
from broadbench.execution import run_grid
from broadbench.search import search, summary_from_store
from broadbench.store import Cell, ResultsStore, canonical_params
from broadbench.store.results import SCHEMA_VERSION
from old_stores import as_schema_3

TESTS = Path(__file__).parent


@pytest.fixture(scope="module")
def two(small):
    return small.trials("2,32")


def _env(**extra) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    env.update(extra)
    return env


def _cli(*argv: str) -> list[str]:
    """The broadbench CLI in a fresh interpreter with the test plugins registered."""
    code = (
        "import sys, search_plugins, search_analytic; from broadbench.cli.main import run; sys.exit(run(sys.argv[1:]))"
    )
    return [sys.executable, "-c", code, *argv]


def _rows(path: Path) -> int:
    if not path.exists():
        return 0
    with sqlite3.connect(path, timeout=30) as db:
        try:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        except sqlite3.OperationalError:  # the file exists, its schema is not committed yet
            return 0


def test_canonical_params_are_order_free_and_exact():
    assert canonical_params({"b": 2, "a": 0.12}) == canonical_params({"a": 0.12, "b": 2.0}) == '{"a":0.12,"b":2.0}'
    assert canonical_params({"a": 0.1 + 0.2}) != canonical_params({"a": 0.3})  # no silent rounding in keys
    # Keys are remembered by value; -0.0 equals 0.0 but keeps its own key, whichever comes first.
    assert [canonical_params({"a": z}) for z in (0.0, -0.0, 0.0, -0.0)] == ['{"a":0.0}', '{"a":-0.0}'] * 2
    assert canonical_params({"a": np.float64(0.25), "b": 1}) == canonical_params({"b": True, "a": 0.25})


@given(st.lists(st.dictionaries(st.sampled_from("abc"), st.floats(allow_nan=False) | st.integers(-9, 9)), max_size=8))
def test_remembered_keys_are_the_json_of_each_setting(settings):
    # The remembered key of a setting is always the one computed afresh (JSON of the sorted floats).
    for s in settings:
        fresh = json.dumps({k: float(s[k]) for k in sorted(s)}, sort_keys=True, separators=(",", ":"))
        assert canonical_params(s) == fresh


def test_second_run_computes_nothing_and_loads_identical_numbers(tmp_path, two, small):
    store = ResultsStore(tmp_path / "r.sqlite")
    first = run_grid(two, "offset", {"beta": [0.1, 0.2, 0.3]}, store=store, groups=small.groups)
    assert (first.computed, first.reused) == (6, 0)
    again = run_grid(two, "offset", {"beta": [0.1, 0.2, 0.3, 0.4]}, store=store)
    assert (again.computed, again.reused) == (2, 6)  # only the new setting
    np.testing.assert_array_equal(again.grid.rmse_deg[:3], first.grid.rmse_deg)  # SQLite REAL is a float64
    loaded = ResultsStore(tmp_path / "r.sqlite").load("offset")
    assert loaded.settings == [{"beta": b} for b in (0.1, 0.2, 0.3, 0.4)]
    np.testing.assert_array_equal(loaded.rmse_deg, again.grid.rmse_deg)
    assert loaded.trial_groups["32_disturbed_attached_magnet_1cm"] == ("all_trials", "disturbed", "attached_magnet")


def test_a_schema_3_store_moves_to_id_keyed_cells_with_every_row_and_checksum(tmp_path, two, small):
    path = tmp_path / "r.sqlite"
    store = ResultsStore(path)
    run_grid(two, "offset", {"beta": [0.1, 0.2, 0.3]}, store=store, groups=small.groups)
    store.put([Cell("ghost", "v", "1", {"k": 1.0}, "elsewhere", "e" * 64, (1.0, 2.0, 3.0), OK)])  # no trial record
    before = store.rows()
    store.close()
    as_schema_3(path)
    image = path.read_bytes()
    assert ResultsStore(path, read_only=True).rows() == before  # read only: read as it is, left unchanged
    assert path.read_bytes() == image

    migrated = ResultsStore(path)
    assert migrated.rows() == before  # every column, created_at included; each row's checksum verified
    again = run_grid(two, "offset", {"beta": [0.1, 0.2, 0.3, 0.4]}, store=migrated)
    assert (again.computed, again.reused) == (2, 6)
    assert migrated.load("offset").trial_groups["32_disturbed_attached_magnet_1cm"] == (
        "all_trials",
        "disturbed",
        "attached_magnet",
    )
    migrated.close()
    with sqlite3.connect(path) as db:
        kinds = dict(db.execute("SELECT name, type FROM sqlite_master WHERE name IN ('results', 'cells', 'results_3')"))
        assert kinds == {"results": "view", "cells": "table"}
        assert db.execute("SELECT COUNT(*) FROM cells").fetchone()[0] == len(before) + 2
        assert db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == SCHEMA_VERSION


def test_a_store_of_a_newer_schema_is_refused_untouched(tmp_path, two):
    path = tmp_path / "r.sqlite"
    store = ResultsStore(path)
    run_grid(two, "offset", {"beta": [0.1]}, store=store)
    store.close()
    with sqlite3.connect(path) as db:
        db.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    image = path.read_bytes()
    with pytest.raises(DataError, match="schema version 99, this broadbench writes"):
        ResultsStore(path).entries()
    assert path.read_bytes() == image


def test_changed_trial_file_or_version_never_reuses_rows(tmp_path, two):
    store = ResultsStore(tmp_path / "r.sqlite")
    run_grid(two, "offset", {"beta": [0.1]}, store=store)
    edited = [replace(two[0], file_hash="0" * 64), two[1]]
    rerun = run_grid(edited, "offset", {"beta": [0.1]}, store=store)
    assert (rerun.computed, rerun.reused) == (1, 1)
    bumped = replace(get("offset"), version="2")
    register(bumped)
    try:
        with pytest.raises(SelectionError, match="version '2' \\(the installed one\\)"):
            store.load("offset")  # old rows are not passed off as the new version's
        assert store.load("offset", version="1").version == "1"
        assert run_grid(two, "offset", {"beta": [0.1]}, store=store).computed == 2
        assert store.load("offset").version == "2"
    finally:
        register(replace(bumped, version="1"))
    assert {(e.version, e.n_rows) for e in store.entries()} == {("1", 3), ("2", 2)}


def test_lookup_marks_absent_cells_missing(tmp_path, two):
    store = ResultsStore(tmp_path / "r.sqlite")
    store.put([Cell("offset", "default", "1", {"beta": 0.5}, two[0].name, two[0].file_hash, (1.0, 2.0, 3.0), OK)])
    g = store.lookup("offset", "default", "1", [{"beta": 0.5}], two)
    assert list(g.status[0]) == [OK, MISSING] and g.rmse_deg[0, 0].tolist() == [1.0, 2.0, 3.0]
    assert np.isnan(g.rmse_deg[0, 1]).all() and g.reason(0, 1) == "not evaluated yet"


def test_a_run_returns_what_the_store_reads_back(tmp_path, dataset):
    # run_grid assembles its result from the chunks as they land (no second lookup): it must equal
    # the store's own reading of the same cells, failed cells and reasons included. kernelled
    # fails on trial 3 (retried per trial) and gives NaN for beta > 0.9; 0.1 comes twice.
    trials = dataset.trials("2,3")  # kernelled's kernel fails on trial 3
    store = ResultsStore(tmp_path / "s.sqlite")
    settings = [{"beta": 0.1}, {"beta": 0.95}, {"beta": 0.2}, {"beta": 0.1}]
    ran = run_grid(trials, "kernelled", settings, store=store).grid
    back = store.lookup("kernelled", ran.variant, ran.version, ran.settings[1:], trials)
    np.testing.assert_array_equal(ran.rmse_deg[1:], back.rmse_deg)
    np.testing.assert_array_equal(ran.status[1:], back.status)
    np.testing.assert_array_equal(ran.runtime_s[1:], back.runtime_s)
    assert {(s - 1, t): r for (s, t), r in ran.reasons.items() if s > 0} == back.reasons
    assert ran.n_not_ok == 4 + 1 and (ran.status != MISSING).all()  # trial 3 for all, 0.95 on 2
    np.testing.assert_array_equal(ran.rmse_deg[0], ran.rmse_deg[3])


def test_put_block_writes_the_rows_put_writes(tmp_path):
    # The chunk fast path must store exactly what per-cell put stores (NaN/Inf as NULL, reasons, order).
    settings = [{"beta": 0.5}, {"beta": 0.25}]
    trials = [("a", "ha"), ("b", "hb")]
    rmse = [(1.0, 2.0, 3.0), (np.nan, np.inf, 0.5), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)]
    status, reason, runtime = [OK, "failed", OK, OK], ["", "diverged", "", ""], [0.1, np.nan, 0.3, 0.4]
    block, cells = ResultsStore(tmp_path / "block.sqlite"), ResultsStore(tmp_path / "cells.sqlite")
    assert block.put_block("offset", "default", "1", settings, trials, rmse, status, reason, runtime) == 4
    pairs = [(s, t) for s in settings for t in trials]
    cells.put(
        [
            Cell("offset", "default", "1", s, t[0], t[1], r, st, rs, rt)
            for (s, t), r, st, rs, rt in zip(pairs, rmse, status, reason, runtime, strict=True)
        ]
    )
    strip = lambda rows: [{k: v for k, v in r.items() if k != "created_at"} for r in rows]  # noqa: E731 - a one-line helper local to this test
    assert strip(block.rows()) == strip(cells.rows())
    nulls = [r for r in block.rows() if r["status"] == "failed"]
    assert [(r["trial"], r["total_rmse_deg"], r["heading_rmse_deg"], r["runtime_s"]) for r in nulls] == [
        ("b", None, None, None)
    ]


def test_store_summary_equals_the_search(tmp_path, two, small):
    store = ResultsStore(tmp_path / "r.sqlite")
    live = search(
        two,
        "lowpass_triad",
        grid_items=["tau=0,0.2,0.4"],
        store=store,
        groups=small.groups,
        n_trials_total=small.n_total,
        n_bootstrap=50,
    ).to_json()
    stored = summary_from_store(ResultsStore(tmp_path / "r.sqlite"), "lowpass_triad", n_bootstrap=50).to_json()
    for key in ("tagp", "itop", "objectives", "groups", "trials", "cv", "ci95_total_rmse_deg", "n_trials_total"):
        assert stored[key] == live[key], key


def test_not_a_store_is_a_one_line_error(tmp_path):
    bad = tmp_path / "junk.sqlite"
    bad.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(DataError, match="not a broadbench results store"):
        ResultsStore(bad).entries()


def test_sigkill_loses_nothing_stored_and_the_same_command_resumes(tmp_path):
    db = tmp_path / "r.sqlite"
    common = ["search", "slow_triad", "--grid", "tau=0:0.9:0.1", "--trials", "2,32", "--json", "--bootstrap", "10"]
    argv = [*common, "--store", str(db)]
    proc = subprocess.Popen(
        _cli(*argv), env=_env(SLOW_TRIAD_SLEEP="0.25"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline and _rows(db) < 4:
            time.sleep(0.1)
        seen = _rows(db)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGKILL
    kept = _rows(db)
    assert 4 <= seen <= kept < 20  # every committed chunk survived; the run was really cut short
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    resumed = subprocess.run(
        _cli(*argv), env=_env(SLOW_TRIAD_SLEEP="0"), capture_output=True, text=True, timeout=300, check=False
    )
    assert resumed.returncode == 0, resumed.stderr
    out = json.loads(resumed.stdout)
    assert out["search"]["computed"] == 20 - kept and out["search"]["reused"] == kept
    fresh = subprocess.run(
        _cli(*common, "--store", str(tmp_path / "fresh.sqlite")),
        env=_env(SLOW_TRIAD_SLEEP="0"),
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    assert json.loads(fresh.stdout)["trials"] == out["trials"]


def test_sigint_stops_cleanly_and_keeps_results(tmp_path):
    db = tmp_path / "r.sqlite"
    argv = ["search", "slow_triad", "--grid", "tau=0:0.9:0.1", "--trials", "2,32", "--store", str(db), "--json"]
    proc = subprocess.Popen(
        _cli(*argv), env=_env(SLOW_TRIAD_SLEEP="0.25"), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline and _rows(db) < 2:
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "run the same command to resume" in err
    assert 2 <= _rows(db) < 20


WRITER = """
import sys
from broadbench.store import Cell, ResultsStore
store = ResultsStore(sys.argv[1])
start, stop = int(sys.argv[2]), int(sys.argv[3])
for k in range(start, stop):  # one transaction per cell: the most lock contention there can be
    store.put([Cell("writer", "default", "1", {"k": float(k)}, "t", "h", (k, 2.0 * k, 3.0 * k), "ok")])
"""


def test_two_concurrent_writers_do_not_corrupt_the_store(tmp_path):
    db = tmp_path / "r.sqlite"
    ResultsStore(db).entries()  # create it, as a first `search` would
    procs = [
        subprocess.Popen([sys.executable, "-c", WRITER, str(db), str(a), str(b)], stderr=subprocess.PIPE, text=True)
        for a, b in ((0, 300), (150, 450))
    ]  # overlapping keys too
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        rows = con.execute("SELECT params, total_rmse_deg, heading_rmse_deg FROM results").fetchall()
    assert len(rows) == 450
    assert all(h == 2 * t and json.loads(p)["k"] == t for p, t, h in rows)


def test_two_concurrent_searches_share_a_store(tmp_path):
    db = tmp_path / "r.sqlite"
    runs = [
        subprocess.Popen(
            _cli(
                "search",
                "slow_triad",
                "--grid",
                grid,
                "--trials",
                "2,32",
                "--store",
                str(db),
                "--json",
                "--bootstrap",
                "10",
            ),
            env=_env(SLOW_TRIAD_SLEEP="0.05"),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for grid in ("tau=0:0.5:0.1", "tau=0.3:0.9:0.1")
    ]
    outs = []
    for p in runs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        outs.append(json.loads(out))
    assert _rows(db) == 20  # 10 distinct settings x 2 trials, overlap stored once
    both = json.loads(
        subprocess.run(
            _cli("results", "show", "slow_triad", "--store", str(db), "--json", "--bootstrap", "10"),
            env=_env(),
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        ).stdout
    )
    assert both["n_settings"] == 10
    for out in outs:  # the overlapping settings have the same numbers whoever computed them
        for name, t in out["trials"].items():
            if out["tagp"]["params"]["tau"] >= 0.3:
                assert both["trials"][name]["best_total_rmse_deg"] <= t["tagp"]["total_rmse_deg"]


def test_results_cli_list_show_export(tmp_path, capsys):
    db = str(tmp_path / "r.sqlite")
    assert (
        run(
            [
                "search",
                "offset",
                "--grid",
                "beta=0.1,0.2",
                "--trials",
                "2,32",
                "--store",
                db,
                "--json",
                "--bootstrap",
                "10",
            ]
        )
        == 0
    )
    searched = json.loads(capsys.readouterr().out)
    assert run(["results", "list", "--store", db, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == [
        {
            "algorithm": "offset",
            "variant": "default",
            "version": "1",
            "n_settings": 2,
            "n_trials": 2,
            "n_rows": 4,
            "n_failed": 0,
            "label": "offset",
            "kind": "plugin",  # defined in a test module, not in broadbench
            "dims": "9D",
            "recorded": True,
        }
    ]
    assert run(["results", "show", "offset", "--store", db, "--json", "--bootstrap", "10"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["tagp"] == searched["tagp"] and shown["groups"] == searched["groups"]
    assert run(["results", "export", str(tmp_path / "r.csv"), "--csv", "--store", db]) == 0
    with open(tmp_path / "r.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and {json.loads(r["params"])["beta"] for r in rows} == {0.1, 0.2}
    assert run(["results", "export", str(tmp_path / "r.parquet"), "--parquet", "--store", db]) == 0
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "r.parquet").to_pylist()
    assert sorted(r["total_rmse_deg"] for r in table) == sorted(float(r["total_rmse_deg"]) for r in rows)
    capsys.readouterr()
    assert run(["results", "list", "--store", str(tmp_path / "none.sqlite")]) == 2
    assert "results store not found" in capsys.readouterr().err
    assert run(["results", "show", "nothing", "--store", db]) == 2
    assert "no stored results for algorithm 'nothing'" in capsys.readouterr().err
