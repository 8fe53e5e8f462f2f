"""``broadbench rank`` on a real results store and the ranking figures: the CLI's numbers are the library's,
figures draw on the Axes they are given, and the statistics read the store without recomputing."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from broadbench.cli.main import run
from broadbench.reports.ranking import (
    figure_critical_difference,
    plot_critical_difference,
    plot_group_ranks,
    plot_rank_distribution,
)
from broadbench.reports.style import Palette
from broadbench.search import summary_from_store
from broadbench.search.ranking import entries_from_store, rank_algorithms, rank_study
from broadbench.store import ResultsStore
from reports_support import STORE_TRIALS, fill_store


@pytest.fixture(scope="module")
def store(tmp_path_factory, env_data):
    return fill_store(tmp_path_factory.mktemp("store") / "results.sqlite", env_data)


def test_rank_json_is_the_library_result_and_uses_each_tagp_setting(store, capsys):
    assert run(["rank", "--store", str(store.path), "--bootstrap", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    study = rank_study(entries_from_store(ResultsStore(store.path)), n_bootstrap=50)
    assert out == json.loads(json.dumps(study.to_json()))
    overall = out["overall"]
    assert overall["n_trials"] == len(overall["trials"]) == 3
    # The value an algorithm is ranked by is its TAGP, as `results show` reports it.
    for entry in overall["algorithms"]:
        name, _, variant = entry["label"].partition("@")
        tagp = summary_from_store(store, name, variant or None, n_bootstrap=0).tagp["total_rmse_deg"]
        assert entry["mean_rmse_deg"] == pytest.approx(tagp, rel=1e-12)
    assert sum(len(p) for p in [overall["pairs"]]) == 6  # 4 algorithms: every pair once
    assert any(n.startswith("too few trials") for n in overall["notes"])  # 3 trials cannot reach α


def test_rank_table_and_bad_options(store, capsys):
    assert run(["rank", "madgwick@xio", "triad", "--store", str(store.path), "--bootstrap", "20"]) == 0
    out = capsys.readouterr().out
    assert "Ranking by total RMSE" in out and "madgwick@xio" in out and "3 of 39 trials" in out
    for argv, message in [
        (["rank", "--at", "best"], "--at 'best'"),
        (["rank", "--alpha", "1.5"], "--alpha"),
        (["rank", "--bootstrap", "-1"], "--bootstrap"),
        (["rank", "nosuch"], "nosuch"),
    ]:
        assert run([*argv, "--store", str(store.path)]) == 2
        assert message in capsys.readouterr().err
    assert run(["rank", "--store", "missing.sqlite"]) == 2
    assert "not found" in capsys.readouterr().err


def test_rank_on_a_selection_of_trials(store, capsys, env_data):
    first = STORE_TRIALS.split(",")[0]
    argv = ["rank", "--store", str(store.path), "--data", str(env_data.root), "--trials", first, "--json"]
    assert run([*argv, "--bootstrap", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["overall"]["n_trials"] == 1


def _ranking(k=5, n=12, seed=0):
    rng = np.random.default_rng(seed)
    values = rng.uniform(1, 3, size=(1, n)) + np.arange(k)[:, None] * 0.3 + rng.normal(0, 0.2, (k, n))
    labels = ["madgwick", "mahony", "lig", "guo", "mine"][:k]
    r = rank_algorithms(labels, [f"t{i}" for i in range(n)], values, np.ones_like(values, bool))
    return r


def test_figures_draw_on_the_given_axes():
    r = _ranking()
    palette = Palette(r.labels)
    ax = Figure().add_subplot()
    assert plot_critical_difference(ax, r, palette) is ax
    thick = [line for line in ax.get_lines() if line.get_linewidth() > 2]
    assert len(thick) == len(r.groups)  # one bar per group of non-significant differences
    texts = {t.get_text().split(" (")[0] for t in ax.texts}
    assert set(r.labels) <= texts
    with pytest.raises(ValueError, match="no bootstrap"):
        plot_rank_distribution(Figure().add_subplot(), r, palette)
    assert figure_critical_difference(r, palette, 39).get_size_inches()[0] > 0


def test_group_heat_map_marks_small_groups():
    from broadbench.evaluation import GridResult
    from broadbench.search.ranking import RankEntry

    trials = [f"t{i}" for i in range(10)]
    groups = {t: ("big",) if i < 8 else ("small",) for i, t in enumerate(trials)}
    rng = np.random.default_rng(1)
    entries = [
        RankEntry(
            name,
            GridResult(
                name,
                "default",
                [{}],
                trials,
                (rng.uniform(1, 2, 10) + k)[None, :, None].repeat(3, 2),
                trial_groups=groups,
            ),
        )
        for k, name in enumerate(["a", "b", "c"])
    ]
    study = rank_study(entries, n_bootstrap=0)
    ax = plot_group_ranks(Figure().add_subplot(), study)
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == ["big (8)", "small (2) †"]


def test_leaderboard_shows_each_rank_interval_and_the_ties_with_the_leader(small, tmp_path, capsys):
    db = tmp_path / "lb.sqlite"
    argv = ["leaderboard", "madgwick@xio", "triad", "strapdown", "--trials", "02,16,32", "--bootstrap", "50"]
    argv += ["--data", str(small.root), "--store", str(db)]
    assert run([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    study = rank_study(entries_from_store(ResultsStore(db)), n_bootstrap=50)
    ranking = doc["ranking"]
    assert set(ranking) == set(study.overall.labels) == {"madgwick@xio", "triad", "strapdown"}
    for i, label in enumerate(study.overall.labels):
        assert ranking[label]["rank_interval95"] == pytest.approx(list(study.overall.rank_interval[i]))
        assert ranking[label]["tied_with_leader"] == (label in study.overall.tied_with_leader())
    # Three trials cannot make any difference significant: everyone is tied with the leader, and says so.
    assert all(r["tied_with_leader"] for r in ranking.values())
    assert run(argv) == 0
    out = capsys.readouterr().out
    for r in ranking.values():
        lo, hi = r["rank_interval95"]
        assert f"{lo:g}–{hi:g}=" in out  # the interval, marked as tied with the leader


def test_a_leaderboard_ranks_exactly_what_the_store_reads_back(small, tmp_path):
    # The leaderboard ranks the grids it chose each TAGP setting over, without reading them again: read
    # back from the store (as `broadbench rank` does) they give the same study, to the last digit — a grid
    # search, an optimised one and a 6D entry ranked among themselves.
    from broadbench.search.leaderboard import leaderboard
    from broadbench.search.ranking import rank_leaderboard

    trials = small.trials("02,16,32")
    store = ResultsStore(tmp_path / "lb.sqlite")
    targets = ["madgwick@xio", "guo", "triad", "vqf-basic@6D", "vqf-basic@9D"]
    board = leaderboard(trials, targets, budget=4, store=store, n_bootstrap=30, groups=small.groups)
    study = rank_leaderboard(board, trials, n_bootstrap=30)
    reread = rank_study(
        entries_from_store(ResultsStore(store.path), targets, trials),
        [t.name for t in trials],
        n_bootstrap=30,
        group_names=[],
        n_trials_total=board.summaries[0].n_trials_total,
    )
    assert study.six_d is not None and len(study.overall.labels) == 4
    assert json.dumps(study.to_json()) == json.dumps(reread.to_json())
