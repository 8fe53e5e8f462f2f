"""The self-describing store and the one TAGP definition.

* A store keeps each algorithm version's metadata and each search run: a store written by a plugin that
  is no longer importable still lists, shows and reports; a version-1 store (no metadata) opens, keeps
  every row and gains the metadata when written again.
* Every verb names the same TAGP setting (issue 16): one store built through the leaderboard, then
  ``leaderboard``, ``results show``, ``compare`` and ``report`` give the same value and setting for every
  algorithm — exactly (same floats, same summary code) or, for compare's own mean of its per-trial
  values, to 1e-12 relative (a mean of the same floats summed in another order).
"""

from __future__ import annotations

import csv
import json
import sqlite3
import sys
import textwrap

import numpy as np
import pytest

import search_analytic  # noqa: F401  (registers offset)
from broadbench.algorithms import get
from broadbench.algorithms import registry as algorithm_registry
from broadbench.cli.main import run
from broadbench.errors import SelectionError
from broadbench.execution import run_grid
from broadbench.search import format_setting, search, summary_from_store, tagp_setting
from broadbench.store import Cell, ResultsStore
from broadbench.store.results import SCHEMA_VERSION
from old_stores import as_schema_3

TRIALS = "2,24"

PLUGIN = textwrap.dedent(
    '''
    import numpy as np
    from scipy.signal import lfilter

    from broadbench.algorithms import Param, algorithm
    from broadbench.frames import quat_from_matrix


    @algorithm(params=[Param("tau", 0.2, "s", (0.01, 5.0), "log")], dims="6D", version="7")
    def estimate(trial, *, tau):
        """TRIAD on low-passed accelerometer and magnetometer (the example plugin of docs/algorithms.md)."""
        a = np.exp(-1.0 / (trial.rate * tau))
        acc, _ = lfilter([1 - a], [1, -a], trial.acc, axis=0, zi=a * trial.acc[:1])
        mag, _ = lfilter([1 - a], [1, -a], trial.mag, axis=0, zi=a * trial.mag[:1])
        up = acc / np.linalg.norm(acc, axis=1, keepdims=True)
        east = np.cross(mag, up)
        east /= np.linalg.norm(east, axis=1, keepdims=True)
        north = np.cross(up, east)
        return quat_from_matrix(np.stack([east, north, up], axis=1))
    '''
)


def _json(capsys, argv: list[str]):
    assert run(argv) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_a_store_written_by_a_vanished_plugin_still_lists_shows_and_reports(tmp_path, monkeypatch, capsys):
    (tmp_path / "vanishing_plugin.py").write_text(PLUGIN, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    db = str(tmp_path / "r.sqlite")
    name = "vanishing_plugin:estimate"
    searched = _json(
        capsys,
        ["search", name, "--grid", "tau=0.05,0.2,0.8", "--trials", "2", "--store", db, "--bootstrap", "10", "--json"],
    )
    # Gone: not importable, not registered (as in a fresh process without the module).
    sys.modules.pop("vanishing_plugin")
    sys.path.remove(str(tmp_path))
    algorithm_registry._REGISTRY.pop(name)
    with pytest.raises(SelectionError):
        get(name)

    (entry,) = _json(capsys, ["results", "list", "--store", db, "--json"])
    assert (entry["label"], entry["kind"], entry["dims"], entry["version"], entry["recorded"]) == (
        name,
        "plugin",
        "6D",
        "7",
        True,
    )
    shown = _json(capsys, ["results", "show", name, "--store", db, "--bootstrap", "10", "--json"])
    assert shown["tagp"] == searched["tagp"] and shown["tagp"]["tuned_on"] == "inclination"  # 6D, from the store
    assert shown["tagp_source"]["source"] == "stored" and shown["tagp_source"]["n_settings"] == 3

    from broadbench.reports import build_report, load_results

    report = build_report(db, None, tmp_path / "report", formats=("svg",))
    assert report.algorithms == [name] and "fig08_vanishing_plugin_estimate" in report.figures
    (result,) = load_results(ResultsStore(db))
    assert result.six_d and result.param_unit_scale("tau") == ("s", "log")  # axis unit and scale: stored


def test_a_version_1_store_opens_and_gains_the_metadata_when_written(tmp_path, dataset):
    path = tmp_path / "old.sqlite"
    trials = dataset.trials(TRIALS)
    store = ResultsStore(path)
    run_grid(trials, "offset", {"beta": [0.1, 0.2]}, store=store, groups=dataset.groups)
    ghost = Cell("ghost", "v1", "3", {"k": 1.0, "g": 2.0}, trials[0].name, trials[0].file_hash, (1.0, 0.5, 0.8), "ok")
    store.put([ghost])  # an algorithm nobody has installed
    store.close()
    as_schema_3(path)
    with sqlite3.connect(path) as db:  # what a version-1 store looked like
        db.executescript(
            "DROP TABLE algorithms; DROP TABLE runs; UPDATE meta SET value = '1' WHERE key = 'schema_version';"
        )

    reopened = ResultsStore(path)
    entries = {e.algorithm: e for e in reopened.entries()}
    assert {e.n_rows for e in entries.values()} == {4, 1}  # every row kept
    assert not entries["offset"].recorded and not entries["ghost"].recorded
    assert entries["ghost"].kind == "plugin" and entries["ghost"].label == "ghost"
    assert reopened.load("ghost").settings == [{"g": 2.0, "k": 1.0}]  # parameter names from the rows
    assert summary_from_store(reopened, "ghost", n_bootstrap=5).tagp["params"] == {"g": 2.0, "k": 1.0}
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == SCHEMA_VERSION

    run_grid(trials, "offset", {"beta": [0.3]}, store=reopened)  # written again: now it describes itself
    info = reopened.algorithm_info("offset", get("offset").version)
    assert info.recorded and [p.name for p in info.params] == [p.name for p in get("offset").params]
    assert {e.algorithm: e.recorded for e in reopened.entries()} == {"offset": True, "ghost": False}


TARGETS = ("madgwick@xio", "vqf", "vqf@6D", "triad")  # a paper grid, the optimiser, a 6D variant, no parameters


@pytest.fixture(scope="module")
def board_store(tmp_path_factory):
    """One store built through the leaderboard, as `make demo` builds it (smaller: 2 trials, budget 6)."""
    db = str(tmp_path_factory.mktemp("board") / "r.sqlite")
    argv = ["leaderboard", *TARGETS, "--trials", TRIALS, "--budget", "6", "--store", db, "--bootstrap", "20", "--json"]
    assert run(argv) == 0
    return db


def test_every_verb_names_the_same_tagp_setting(board_store, tmp_path, capsys):
    db = board_store
    capsys.readouterr()
    board = _json(capsys, ["leaderboard", *TARGETS, "--trials", TRIALS, "--budget", "6", "--store", db, "--json"])
    entries = {e["label"]: e for e in board["entries"]}
    assert set(entries) == {"madgwick@xio", "vqf@9D", "vqf@6D", "triad"}
    assert all(e["search"]["computed"] == 0 for e in entries.values())  # the second call only reads the store

    from broadbench.reports import build_report

    report = build_report(db, None, tmp_path / "report", formats=("svg",))
    with open(report.tables["leaderboard"][1], newline="", encoding="utf-8") as f:  # the CSV: full precision
        table = {(r["algorithm"], r["variant"]): r for r in csv.DictReader(f)}

    for label, e in entries.items():
        name, variant = e["algorithm"], e["variant"]
        key = e["tagp"]["tuned_on"] + "_rmse_deg"  # inclination for the 6D variant
        shown = _json(capsys, ["results", "show", name, "--variant", variant, "--store", db, "--json"])
        assert shown["tagp"] == e["tagp"] and shown["tagp_source"] == e["tagp_source"], label
        assert e["tagp_source"]["source"] == "stored" and e["tagp_source"]["n_settings"] == e["n_settings"]

        row = table[(name, variant)]
        assert row["TAGP setting"] == format_setting(e["tagp"]["params"]), label
        assert float(row[f"TAGP {e['tagp']['tuned_on']} [°]"]) == e["tagp"][key], label
        assert row["chosen over"] == f"{e['n_settings']} stored"

        metric = e["tagp"]["tuned_on"]
        c = _json(
            capsys, ["compare", label, "madgwick@xio", "--metric", metric, "--trials", TRIALS, "--store", db, "--json"]
        )
        assert c["a"]["params"] == (e["tagp"]["params"] or {}) and c["a"]["tagp_source"] == e["tagp_source"], label
        assert c["b"]["params"] == entries["madgwick@xio"]["tagp"]["params"]
        mean_a = np.mean([t["a_deg"] for t in c["trials"].values()])
        assert mean_a == pytest.approx(e["tagp"][key], rel=1e-12), label


def test_compare_names_where_its_setting_comes_from(board_store, capsys):
    assert run(["compare", "vqf", "madgwick@xio", "--trials", TRIALS, "--store", board_store]) == 0
    out = " ".join(capsys.readouterr().out.split())  # the caption wraps
    assert "A's setting: best of all" in out and "settings stored for vqf@9D" in out
    assert "B's setting: best of all 30 settings stored for madgwick@xio" in out


def test_a_verb_that_needs_a_search_runs_it_stores_it_and_says_so(tmp_path, dataset, capsys):
    db = str(tmp_path / "fresh.sqlite")
    c = _json(capsys, ["compare", "offset", "triad", "--trials", TRIALS, "--store", db, "--json"])
    source = c["a"]["tagp_source"]
    assert source["source"] == "searched" and "searched now as `broadbench search` would" in source["description"]
    # Exactly what `search offset` computes on these trials (its default grid), and now stored.
    direct = search(dataset.trials(TRIALS), "offset", n_bootstrap=0)
    assert c["a"]["params"] == direct.tagp["params"] and source["n_settings"] == direct.n_settings
    shown = _json(capsys, ["results", "show", "offset", "--store", db, "--json", "--bootstrap", "10"])
    assert shown["tagp"]["params"] == c["a"]["params"] and shown["n_settings"] == direct.n_settings
    again = _json(capsys, ["compare", "offset", "triad", "--trials", TRIALS, "--store", db, "--json"])
    assert again["a"]["tagp_source"]["source"] == "stored"  # the second time it is in the store


def test_a_named_run_or_a_given_setting_pins_the_choice(tmp_path, dataset, capsys):
    db = str(tmp_path / "runs.sqlite")
    common = ["--trials", TRIALS, "--store", db, "--bootstrap", "10", "--json"]
    coarse = _json(capsys, ["search", "offset", "--grid", "beta=0.1,0.5,0.9", *common])
    fine = _json(capsys, ["search", "offset", "--grid", "beta=0.4,0.45,0.55", *common])
    assert (coarse["search"]["run"], fine["search"]["run"]) == (1, 2)
    everything = tagp_setting(ResultsStore(db), "offset", trials=dataset.trials(TRIALS), n_bootstrap=0)
    assert everything.n_settings == 6 and everything.source == "stored"
    pinned = _json(capsys, ["results", "show", "offset", "--run", "1", "--store", db, "--json", "--bootstrap", "10"])
    assert pinned["tagp"] == coarse["tagp"] and pinned["tagp_source"]["source"] == "run"
    assert pinned["tagp_source"]["description"] == "best of the 3 settings of search run 1"
    c = _json(capsys, ["compare", "offset", "offset", "--run-a", "1", "--param-b", "beta=0.45", "--trials", TRIALS,
                       "--store", db, "--json"])  # fmt: skip
    assert c["a"]["params"] == coarse["tagp"]["params"] and c["a"]["tagp_source"]["run"] == 1
    assert c["b"]["params"] == {"beta": 0.45} and c["b"]["tagp_source"] == {"source": "given"}
    assert run(["results", "show", "offset", "--run", "9", "--store", db]) == 2
    assert "no search run 9" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["madgwick", "mahony", "lig", "guo", "triad", "strapdown", "vqf", "fusion", "offset"])
def test_metadata_reads_back_as_recorded(tmp_path, name):
    from broadbench.store import AlgorithmInfo

    algo = get(name)
    info = AlgorithmInfo.of(algo)
    store = ResultsStore(tmp_path / "m.sqlite")
    store.record_algorithm(info)
    back = store.algorithm_info(name, algo.version)
    assert back == info  # bounds of ±inf, paper grids, every variant's dims included
    assert [p.name for p in back.params] == [p.name for p in algo.params]
    assert [back.heading_meaningless(v) for v in algo.variants] == [algo.heading_meaningless(v) for v in algo.variants]
