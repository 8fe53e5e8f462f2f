"""The Done-when check of the benchmark engine: on the present trials, ``broadbench search madgwick
--variant xio`` over the paper's grid reproduces the published per-trial grid results
(reference/results_madgwick_average_rmse.json: each trial's RMSE at the TAGP setting β = 0.12 and its
minimum over β = 0.01…0.30), and everything aggregated from them (means, ITOP, groups).

Tolerance 1e-6 °: the xio variant runs the published single-precision arithmetic operation by operation
from the published initial orientation, so only the metric may differ: the fused kernel computes the
error angles in float32 lanes (squares summed in float64), ≤ 1e-7 relative to the double-precision
metric the published numbers used (observed ≤ 6e-8 °; with a float64 metric it was ≤ 1e-12 °).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from broadbench.metrics import METRICS
from broadbench.search import search
from broadbench.store import ResultsStore

TOL = 1e-6
KEYS = [m.key for m in METRICS]


@pytest.fixture(scope="module")
def reference(data_dir) -> dict:
    return json.loads((data_dir / "reference" / "results_madgwick_average_rmse.json").read_text())


@pytest.fixture(scope="module")
def xio(dataset):
    store = ResultsStore(":memory:")
    summary = search(
        dataset.trials(),
        "madgwick",
        "xio",
        store=store,
        groups=dataset.groups,
        n_trials_total=dataset.n_total,
        n_bootstrap=200,
    )
    return summary, store.load("madgwick", "xio")


def test_default_grid_is_the_papers(xio, reference):
    summary, grid = xio
    assert [s["beta"] for s in grid.settings] == [round(0.01 * k, 2) for k in range(1, 31)]
    assert grid.settings[reference["tagp_parameter_ind"][0]] == reference["tagp_parameters"] == {"beta": 0.12}
    assert summary.n_trials == 30 and summary.n_trials_total == 39 and not summary.failures


def test_each_trial_at_the_published_tagp_setting(xio, reference):
    _, grid = xio
    at = grid.rmse_deg[grid.settings.index({"beta": 0.12})]
    for j, name in enumerate(grid.trial_names):
        assert at[j] == pytest.approx([reference["trials"][name]["tagp_parameters"][k] for k in KEYS], abs=TOL), name


def test_each_trial_minimum_over_the_grid(xio, reference):
    summary, grid = xio
    for j, name in enumerate(grid.trial_names):
        published = [reference["trials"][name]["minimum_value"][k] for k in KEYS]
        assert grid.rmse_deg[:, j].min(axis=0) == pytest.approx(published, abs=TOL), name
        assert summary.trials[name]["best_total_rmse_deg"] == pytest.approx(published[0], abs=TOL)


def test_aggregates_on_the_present_trials(xio, reference):
    summary, grid = xio
    names = grid.trial_names
    published_itop = [np.mean([reference["trials"][n]["minimum_value"][k] for n in names]) for k in KEYS]
    assert [summary.itop[k] for k in KEYS] == pytest.approx(published_itop, abs=TOL)
    at = grid.rmse_deg[grid.settings.index({"beta": 0.12})]
    published_mean = [np.mean([reference["trials"][n]["tagp_parameters"][k] for n in names]) for k in KEYS]
    assert list(at.mean(axis=0)) == pytest.approx(published_mean, abs=TOL)
    # TAGP is the best common setting on these 30 trials, so it is at most the published setting's mean.
    assert summary.tagp["total_rmse_deg"] <= published_mean[0] + TOL
    assert abs(summary.tagp["params"]["beta"] - 0.12) <= 0.02  # near the paper's 39-trial optimum


def test_groups_at_the_published_setting_and_per_trial_optima(xio, reference, dataset):
    summary, grid = xio
    at = grid.rmse_deg[grid.settings.index({"beta": 0.12})]
    for group in dataset.groups:
        names = [n for n in grid.trial_names if group.name in grid.trial_groups[n]]
        entry = summary.groups[group.name]
        assert entry["n_trials"] == len(names)
        if not names:
            assert entry["tagp"] is None and "no present trial" in entry["note"]
            continue
        published = [np.mean([reference["trials"][n]["minimum_value"][k] for n in names]) for k in KEYS]
        assert [entry["itop"][k] for k in KEYS] == pytest.approx(published, abs=TOL), group.name
        idx = [grid.trial_names.index(n) for n in names]
        expected = [np.mean([reference["trials"][n]["tagp_parameters"][k] for n in names]) for k in KEYS]
        assert list(at[idx].mean(axis=0)) == pytest.approx(expected, abs=TOL), group.name


def test_objectives_cv_and_ci_are_consistent(xio):
    summary, _ = xio
    o = summary.objectives
    # The paper reads β≈0.05 for inclination and β≈0.15 for heading off its 39-trial curves; on 30 trials the
    # order must hold: inclination wants a smaller β than total, heading a larger one.
    assert o["inclination"]["params"]["beta"] < summary.tagp["params"]["beta"] < o["heading"]["params"]["beta"]
    assert summary.cv["loto_total_rmse_deg"] >= summary.tagp["total_rmse_deg"]
    assert summary.cv["logo_total_rmse_deg"] >= summary.tagp["total_rmse_deg"]
    lo, hi = summary.ci95_total_rmse_deg
    assert lo < summary.tagp["total_rmse_deg"] < hi


def test_compare_madgwick_mahony_at_the_papers_settings(dataset):
    from scipy.stats import wilcoxon

    from broadbench.evaluation import evaluate_algorithm
    from broadbench.search.compare import compare, side

    trials = dataset.trials()
    a = side(trials, "madgwick", "xio", {"beta": 0.12})
    b = side(trials, "mahony", "xio", {"Kp": 0.74, "Ki": 0.0012})
    c = compare(a, b, dataset.groups).to_json()
    # Independent path: one trajectory per trial through `estimate`, scored on its own (not the fused kernel).
    ea = evaluate_algorithm(trials, "madgwick", "xio", beta=0.12).trials
    eb = evaluate_algorithm(trials, "mahony", "xio", Kp=0.74, Ki=0.0012).trials
    diff = {n: ea[n].total - eb[n].total for n in ea}
    assert {n: t["diff_deg"] for n, t in c["trials"].items()} == pytest.approx(
        diff, abs=1e-6
    )  # kernel metric: FMA/rsqrt
    assert c["overall"]["a_wins"] == sum(d < 0 for d in diff.values())
    assert c["overall"]["wilcoxon_p"] == pytest.approx(wilcoxon(list(diff.values())).pvalue, rel=1e-6)
    assert c["groups"]["office_environment"]["n_trials"] == 0


def test_the_demo_leaderboard_of_every_builtin(dataset):
    """`make demo`'s leaderboard on one trial: the paper grids for Madgwick and Mahony, a budgeted continuous
    search for the Kalman filters and adapters with several parameters, slow (pure-Python) adapters at their
    defaults, ranked by TAGP."""
    from broadbench.search.leaderboard import builtin_algorithms, default_targets, leaderboard

    names = builtin_algorithms()
    assert {"madgwick", "mahony", "guo", "lig", "fusion", "strapdown", "triad"} <= set(names)
    assert not any(n.startswith(("vqf", "ahrs", "riann")) for n in names)
    # Every adapter whose library is installed (the dev extras install them all) joins the default board;
    # the slow pure-Python ones only when asked for.
    fast = {"vqf", "vqf-basic", "vqf-offline"}
    slow = {"riann", "ahrs-madgwick", "ahrs-mahony", "ahrs-ekf", "ahrs-aqua"}
    assert set(default_targets()) == set(names) | fast
    assert set(default_targets(include_slow=True)) == set(names) | fast | slow
    targets = [*names, "vqf", "ahrs-madgwick"]
    board = leaderboard(dataset.trials("2"), targets, budget=4, n_bootstrap=20)
    modes = {s.algorithm: (s.search["mode"], s.n_settings) for s in board.summaries}
    assert modes["madgwick"] == ("grid", 30) and modes["mahony"] == ("grid", 100 * 41)
    assert modes["guo"][0] == modes["lig"][0] == modes["vqf"][0] == "optimize" and modes["lig"][1] <= 4
    assert modes["ahrs-madgwick"] == ("defaults", 1)
    totals = [s.tagp["total_rmse_deg"] for s in board.ranked]
    assert totals == sorted(totals)
    assert [e["rank"] for e in board.to_json()["entries"]] == list(range(1, len(targets) + 1))
