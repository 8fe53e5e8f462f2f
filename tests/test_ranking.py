"""Statistics of the ranking (broadbench.search.ranking) against scipy, direct implementations and
synthetic cases whose answer is known. No dataset needed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import friedmanchisquare, rankdata

from broadbench.evaluation import FAILED, OK, GridResult
from broadbench.search.ranking import (
    RankEntry,
    friedman,
    holm,
    not_significant_groups,
    per_trial_ranks,
    rank_algorithms,
    rank_distribution,
    rank_study,
    smallest_wilcoxon_p,
)
from broadbench.search.summary import bootstrap_tagp, bootstrap_weights, resampled_tagp


def _holm_direct(p: list[float]) -> list[float]:
    """Holm written from its definition: reject H_(i) while p_(i) ≤ α/(m − i + 1); the adjusted p is the
    smallest α at which H_(i) is rejected, found by bisection — no shared formula with the code."""
    m = len(p)
    order = np.argsort(p, kind="stable")

    def rejected(alpha: float, i: int) -> bool:
        return all(p[order[j]] <= alpha / (m - j) for j in range(i + 1))

    out = [0.0] * m
    for i in range(m):
        lo, hi = 0.0, 1.0
        if not rejected(1.0, i):
            out[order[i]] = 1.0
            continue
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (lo, mid) if rejected(mid, i) else (mid, hi)
        out[order[i]] = hi
    return out


def test_holm_hand_made():
    # sorted: 0.005·4 = 0.02, 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 = 0.04 → raised to 0.06 (monotone)
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.02, 0.02]) == pytest.approx([0.04, 0.04])  # ties
    assert holm([0.6, 0.9]) == pytest.approx([1.0, 1.0])  # capped at 1
    assert holm([None, 0.01, None, 0.04]) == [None, pytest.approx(0.02), None, pytest.approx(0.04)]
    assert holm([]) == []


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(1e-6, 1.0), min_size=1, max_size=12))
def test_holm_matches_definition(p):
    assert holm(p) == pytest.approx(_holm_direct(p), abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 8), st.integers(3, 30), st.integers(0, 10_000), st.booleans())
def test_friedman_matches_scipy(k, n, seed, with_ties):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(k, n))
    if with_ties:
        x = np.round(x)  # many ties within trials
    ranks = per_trial_ranks(x, np.ones_like(x, dtype=bool))
    ours = friedman(ranks)
    if ours["statistic"] is None:  # all tied on every trial: scipy divides by zero
        return
    ref = friedmanchisquare(*x)
    assert ours["statistic"] == pytest.approx(ref.statistic, rel=1e-10)
    assert ours["p"] == pytest.approx(ref.pvalue, rel=1e-8, abs=1e-15)
    assert ours["df"] == k - 1


def test_failed_cells_rank_last_and_are_counted():
    values = np.array([[1.0, 5.0, 2.0], [2.0, 1.0, 3.0], [3.0, 2.0, 1.0]])
    ok = np.ones_like(values, dtype=bool)
    ok[0, 1] = ok[2, 1] = False  # two failures on trial 1: they share the last two ranks
    ranks = per_trial_ranks(values, ok)
    assert ranks[:, 1].tolist() == [2.5, 1.0, 2.5]
    r = rank_algorithms(["a", "b", "c"], ["t0", "t1", "t2"], values, ok)
    assert r.n_failed.tolist() == [1, 0, 1]
    assert any("2 failed cells" in n for n in r.notes)
    pair_ab = next(p for p in r.pairs if {p.a, p.b} == {"a", "b"})
    assert pair_ab.stats["n_trials"] == 2 and pair_ab.stats["n_failed"] == 1


def _noisy(rng, n_trials=30):
    base = rng.uniform(2, 8, size=n_trials)  # trials differ in difficulty far more than algorithms
    return {
        "best": base - 1.0,  # better by a constant on every trial
        "twin_a": base + rng.normal(0, 0.05, n_trials),
        "twin_b": base + rng.normal(0, 0.05, n_trials),
        "worst": base + 2.0 + rng.normal(0, 0.05, n_trials),
    }


def test_constant_winner_ranks_first_and_twins_are_grouped():
    rng = np.random.default_rng(1)
    algos = _noisy(rng)
    labels = list(algos)
    values = np.array([algos[a] for a in labels])
    r = rank_algorithms(labels, [f"t{i}" for i in range(30)], values, np.ones_like(values, dtype=bool))
    assert r.order[0] == "best" and r.order[-1] == "worst"
    assert r.mean_rank[labels.index("best")] == 1.0
    for p in r.pairs:
        if "best" in (p.a, p.b):
            assert p.significant and p.p_holm < 0.05
    twins = next(p for p in r.pairs if {p.a, p.b} == {"twin_a", "twin_b"})
    assert not twins.significant
    assert sorted(map(sorted, r.groups)) == [["twin_a", "twin_b"]]
    assert r.tied_with_leader() == {"best"}
    assert r.friedman["p"] < 1e-10


def test_label_permutation_permutes_output():
    rng = np.random.default_rng(2)
    algos = _noisy(rng)
    labels = list(algos)
    values = np.array([algos[a] for a in labels])
    ok = np.ones_like(values, dtype=bool)
    trials = [f"t{i}" for i in range(30)]
    perm = [2, 0, 3, 1]
    a = rank_algorithms(labels, trials, values, ok).to_json()
    b = rank_algorithms([labels[i] for i in perm], trials, values[perm], ok[perm]).to_json()
    assert a["algorithms"] == b["algorithms"]
    assert a["friedman"] == pytest.approx(b["friedman"])
    assert sorted(map(sorted, a["groups"])) == sorted(map(sorted, b["groups"]))
    key = lambda p: (tuple(sorted((p["a"], p["b"]))), p["p_holm"])  # noqa: E731 — a sort key, read once
    assert sorted(map(key, a["pairs"])) == sorted(map(key, b["pairs"]))


def test_groups_are_maximal_runs():
    order = ["a", "b", "c", "d"]
    sig = {frozenset(p): False for p in [("a", "b"), ("b", "c"), ("c", "d"), ("a", "c"), ("b", "d"), ("a", "d")]}
    sig[frozenset(("a", "c"))] = True
    sig[frozenset(("a", "d"))] = True
    assert not_significant_groups(order, sig) == [["a", "b"], ["b", "c", "d"]]
    assert not_significant_groups(order, dict.fromkeys(sig, True)) == []


def test_smallest_p_and_small_group_note():
    assert smallest_wilcoxon_p(5) == 2**-4
    assert smallest_wilcoxon_p(6) == 2**-5
    values = np.array([[1.0, 1.0, 1.0, 1.0, 1.0], [2.0, 2.0, 2.0, 2.0, 2.0]])
    values[0] += [0, 0.1, 0.2, 0.3, 0.4]
    r = rank_algorithms(["a", "b"], list("vwxyz"), values, np.ones((2, 5), bool))
    pair = r.pairs[0]
    assert pair.stats["wilcoxon_p"] == pytest.approx(2**-4)  # every difference of one sign: the exact minimum
    assert not pair.significant
    assert any(n.startswith("too few trials") for n in r.notes)
    assert r.to_json()["smallest_possible_p_holm"] == pytest.approx(2**-4)


def test_resampled_tagp_matches_direct_loop():
    rng = np.random.default_rng(3)
    values = rng.uniform(1, 5, size=(7, 12))
    ok = rng.random((7, 12)) > 0.1
    weights = bootstrap_weights(12, 50, seed=4)
    fast = resampled_tagp(values, ok, weights)
    report = values + rng.normal(0, 1, values.shape)
    fast_report = resampled_tagp(values, ok, weights, report)
    # As the CI always did: candidates are the settings with the fewest failures on all trials, each
    # scored by its mean over the resampled trials it did not fail on.
    n_failed = (~ok).sum(axis=1)
    candidates = np.flatnonzero(n_failed == n_failed.min())
    for b in range(50):
        idx = np.repeat(np.arange(12), weights[b].astype(int))
        means = [values[s, idx[ok[s, idx]]].mean() for s in candidates]
        s = candidates[int(np.argmin(means))]
        assert fast[b] == pytest.approx(min(means))
        assert fast_report[b] == pytest.approx(report[s, idx[ok[s, idx]]].mean())
    lo, hi = bootstrap_tagp(values, ok, n=50, seed=4)
    assert (lo, hi) == pytest.approx(tuple(np.nanquantile(fast, [0.025, 0.975])))


def test_rank_distribution_of_a_dominant_algorithm():
    means = np.array([[1.0, 1.1, 0.9], [2.0, 2.0, 2.0], [3.0, 1.5, 2.5]])
    counts, interval = rank_distribution(means)
    assert counts[0].tolist() == [3, 0, 0]
    assert counts.sum(axis=1).tolist() == [3, 3, 3]
    assert interval[0].tolist() == [1.0, 1.0]


def _grid(name, settings, trials, rmse, status=None, groups=None):
    return GridResult(name, "default", settings, trials, rmse, status=status, trial_groups=groups or {})


def test_rank_study_uses_the_tagp_setting_and_groups():
    rng = np.random.default_rng(5)
    trials = [f"t{i}" for i in range(12)]
    groups = {t: ("slow",) if i < 6 else ("fast",) for i, t in enumerate(trials)}
    difficulty = rng.uniform(2, 6, 12)
    # "tuned": three settings, the middle one best on average; its TAGP values are what it is ranked by.
    tuned = np.stack([difficulty + d for d in (1.5, -0.5, 0.8)])[:, :, None].repeat(3, axis=2)
    flat = (difficulty + 0.5)[None, :, None].repeat(3, axis=2)
    six = (difficulty - 5)[None, :, None].repeat(3, axis=2)
    status = np.full((3, 12), OK, dtype=object)
    status[1, 4] = FAILED
    entries = [
        RankEntry("tuned", _grid("tuned", [{"k": 1.0}, {"k": 2.0}, {"k": 3.0}], trials, tuned, status, groups)),
        RankEntry("flat", _grid("flat", [{}], trials, flat, groups=groups)),
        RankEntry("six", _grid("six", [{}], trials, six, groups=groups), six_d=True),
    ]
    study = rank_study(entries, metric="total", n_bootstrap=200, seed=0)
    overall = study.overall
    assert overall.labels == ["tuned", "flat"]  # 6D ranked apart unless the metric is inclination
    assert study.six_d is not None and study.six_d.labels == ["six"]
    # best_common prefers the settings with the fewest failures: settings 0 and 2 (setting 1 failed once)
    expected = tuned[2, :, 0]
    assert overall.values_deg[0] == pytest.approx(expected)
    assert set(study.groups) == {"slow", "fast"} and study.group_sizes == {"slow": 6, "fast": 6}
    assert study.groups["slow"].trial_names == trials[:6]
    assert overall.rank_counts.sum(axis=1).tolist() == [200, 200]
    inclination = rank_study(entries, metric="inclination", n_bootstrap=0)
    assert inclination.six_d is None and inclination.overall.order[0] == "six"
    itop = rank_study(entries, at="itop", n_bootstrap=0).overall
    assert itop.values_deg[0] == pytest.approx(np.nanmin(np.where(status == OK, tuned[:, :, 0], np.nan), axis=0))


def test_rank_study_leaves_out_trials_not_everyone_has():
    a = RankEntry("a", _grid("a", [{}], ["t0", "t1", "t2"], np.ones((1, 3, 3))))
    b = RankEntry("b", _grid("b", [{}], ["t1", "t2"], 2 * np.ones((1, 2, 3))))
    study = rank_study([a, b], n_bootstrap=0)
    assert study.overall.trial_names == ["t1", "t2"] and study.excluded_trials == ["t0"]


def test_cv_values_are_held_out():
    trials = [f"t{i}" for i in range(4)]
    # Setting 0 is best on t0 alone, setting 1 on the rest: held out, t0 gets setting 1's value.
    r = np.array([[0.0, 9.0, 9.0, 9.0], [5.0, 1.0, 1.0, 1.0]])[:, :, None].repeat(3, axis=2)
    e = RankEntry("a", _grid("a", [{"k": 0.0}, {"k": 1.0}], trials, r))
    other = RankEntry("b", _grid("b", [{}], trials, np.full((1, 4, 3), 3.0)))
    study = rank_study([e, other], at="cv", n_bootstrap=0)
    assert study.overall.values_deg[0].tolist() == [5.0, 1.0, 1.0, 1.0]
    assert rankdata([5.0, 3.0])[0] == study.overall.ranks[0, 0]
