"""The benchmark engine: grid syntax, TAGP/ITOP/groups/CV/bootstrap against plain reference loops,
failure isolation, optimisers on analytic algorithms, compare, and the CLI contract."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import search_analytic  # noqa: F401  (registers offset, logoffset, kernelled)
import search_plugins  # noqa: F401  (registers lowpass_triad, flaky, slow_triad)
from broadbench.algorithms import get
from broadbench.cli.main import run
from broadbench.data.dataset import Group
from broadbench.errors import SelectionError
from broadbench.evaluation import FAILED, OK, GridResult, evaluate_algorithm, evaluate_grid
from broadbench.search import search, summarize
from broadbench.search.compare import compare, paired_stats, side
from broadbench.search.grid import linear_range, parse_grid_item, resolve_grid
from broadbench.search.summary import bootstrap_tagp

# Short trials keep the real-data tests quick: 02, 05 (rotation), 24 (tapping), 32 (attached magnet).
FEW = "2,16,32"  # the three trials of tests/data/broad


@pytest.fixture(scope="module")
def few(small):
    return small.trials(FEW)


# -- grid syntax ------------------------------------------------------------------------------------


def test_paper_beta_range_is_exact():
    name, values = parse_grid_item("beta=0.01:0.30:0.01")
    assert name == "beta" and len(values) == 30
    assert values[11] == 0.12 and values[0] == 0.01 and values[-1] == 0.3  # exact floats, no 0.12000000000000001


def test_paper_mahony_grid_size():
    assert len(linear_range(0.02, 2.0, 0.02)) == 100 and len(linear_range(0, 0.004, 0.0001)) == 41


def test_lists_single_values_and_log_ranges():
    assert parse_grid_item("beta=0.2,0.05,0.1")[1] == [0.05, 0.1, 0.2]
    assert parse_grid_item("beta=0.3")[1] == [0.3]
    _, v = parse_grid_item("gain=log:0.001:10:5")
    assert v == pytest.approx([0.001, 0.01, 0.1, 1.0, 10.0], rel=1e-12)


@given(st.floats(-5, 5), st.floats(0.001, 3), st.integers(0, 200))
@settings(max_examples=200, deadline=None)
def test_linear_range_property(start, step, n):
    stop = start + n * step
    v = linear_range(start, stop, step)
    assert len(v) == n + 1  # inclusive of STOP despite rounding
    assert np.all(np.diff(v) > 0)
    assert np.allclose(np.diff(v), step, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    "item, words",
    [
        ("beta", "NAME=VALUES"),
        ("beta=0.3:0.1:0.01", "STOP >= START"),
        ("beta=a,b", "cannot be read"),
        ("beta=log:0:1:3", "0 < START"),
        ("beta=0:1", "three fields"),
        ("beta=nan", "non-finite"),
    ],
)
def test_bad_grid_items_say_what_to_write(item, words):
    with pytest.raises(SelectionError) as e:
        parse_grid_item(item)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_grid_values_are_checked_against_the_parameter():
    algo = get("offset")
    with pytest.raises(SelectionError, match="outside"):
        resolve_grid(algo, ["beta=0.5:1.5:0.5"])
    with pytest.raises(SelectionError, match="no parameter 'gamma'"):
        resolve_grid(algo, ["gamma=1"])
    # No --grid: every parameter's default grid (here 11 values spanning the bounds).
    assert resolve_grid(algo) == {"beta": pytest.approx(list(np.linspace(0, 1, 11)))}


# -- summary against plain loops ----------------------------------------------------------------------

GROUPS = [
    Group("all_trials"),
    Group("a", 2, "motion"),
    Group("b", 2, "motion"),
    Group("c", 2, "disturbance"),
    Group("empty", 2, "disturbance"),
    Group("x", 2, "speed"),
]


def _reference(R: np.ndarray, members: dict[str, tuple[str, ...]]) -> dict:
    """TAGP / ITOP / objectives / groups / LOTO / LOGO written as the definitions read."""
    S, T, _ = R.shape
    names = list(members)
    mean = lambda s, m, ts: sum(R[s, t, m] for t in ts) / len(ts)  # noqa: E731 - one line that reads as the definition
    s_best = min(range(S), key=lambda s: (mean(s, 0, range(T)), s))
    out = {
        "tagp": [mean(s_best, m, range(T)) for m in range(3)],
        "s": s_best,
        "itop": [sum(min(R[s, t, m] for s in range(S)) for t in range(T)) / T for m in range(3)],
        "obj": [min(mean(s, m, range(T)) for s in range(S)) for m in range(3)],
    }
    out["groups"] = {}
    for g in GROUPS:
        ts = [j for j, n in enumerate(names) if g.name in members[n]]
        out["groups"][g.name] = (
            None
            if not ts
            else (
                [mean(s_best, m, ts) for m in range(3)],
                [sum(min(R[s, t, 0] for s in range(S)) for t in ts) / len(ts)],
            )
        )

    def cv(folds):
        scores = []
        for held in folds:
            rest = [t for t in range(T) if t not in held]
            if not rest:  # nothing left to tune on: the fold cannot be scored
                continue
            s = min(range(S), key=lambda s: (mean(s, 0, rest), s))
            scores += [R[s, t, 0] for t in held]
        return sum(scores) / len(scores) if scores else None

    out["loto"] = cv([[t] for t in range(T)])
    part = {}
    for j, n in enumerate(names):
        key = next((g for g in ("a", "b", "c", "empty") if g in members[n]), n)
        part.setdefault(key, []).append(j)
    out["logo"] = cv(list(part.values()))
    return out


@given(st.integers(2, 6), st.integers(3, 7), st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None)
def test_summary_matches_the_definitions(S, T, seed):
    rng = np.random.default_rng(seed)
    R = rng.uniform(0.5, 10, size=(S, T, 3))
    groups_of = [
        ("all_trials", rng.choice(["a", "b", "c"]), "x") if k % 2 else ("all_trials", rng.choice(["a", "c"]))
        for k in range(T)
    ]
    members = {f"t{k}": tuple(g) for k, g in enumerate(groups_of)}
    grid = GridResult("toy", "default", [{"p": float(i)} for i in range(S)], list(members), R, trial_groups=members)
    s = summarize(grid, GROUPS, n_bootstrap=50, seed=seed)
    ref = _reference(R, members)
    tol = dict(rel=1e-12, abs=1e-12)  # the same sums in another order: only rounding differs
    assert [s.tagp[k] for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")] == pytest.approx(
        ref["tagp"], **tol
    )
    assert s.tagp["params"] == {"p": float(ref["s"])}
    assert [s.itop[k] for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")] == pytest.approx(
        ref["itop"], **tol
    )
    assert [s.objectives[m]["value_deg"] for m in ("total", "heading", "inclination")] == pytest.approx(
        ref["obj"], **tol
    )
    for name, expected in ref["groups"].items():
        g = s.groups[name]
        if expected is None:
            assert g["n_trials"] == 0 and g["tagp"] is None and "no present trial" in g["note"]
        else:
            assert [
                g["tagp"][k] for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")
            ] == pytest.approx(expected[0], **tol)
            assert g["itop"]["total_rmse_deg"] == pytest.approx(expected[1][0], **tol)
    assert s.cv["loto_total_rmse_deg"] == pytest.approx(ref["loto"], **tol)
    assert s.cv["logo_total_rmse_deg"] == (None if ref["logo"] is None else pytest.approx(ref["logo"], **tol))
    # Held-out scoring can never beat tuning on the scored trials themselves.
    assert s.cv["loto_total_rmse_deg"] >= s.tagp["total_rmse_deg"] - 1e-12
    assert s.cv["loto_gap_deg"] == pytest.approx(s.cv["loto_total_rmse_deg"] - s.tagp["total_rmse_deg"])
    assert s.itop["total_rmse_deg"] <= s.tagp["total_rmse_deg"] + 1e-12
    assert set(s.trials) == set(members)


def test_bootstrap_matches_a_loop_and_is_seeded():
    rng = np.random.default_rng(1)
    total = rng.uniform(1, 9, size=(5, 8))
    ok = np.ones_like(total, dtype=bool)
    lo, hi = bootstrap_tagp(total, ok, n=400, seed=7)
    idx = np.random.default_rng(7).integers(0, 8, size=400 * 8).reshape(400, 8)
    loop = [min(total[s, row].mean() for s in range(5)) for row in idx]
    assert (lo, hi) == pytest.approx(tuple(np.quantile(loop, [0.025, 0.975])), rel=1e-12)
    assert bootstrap_tagp(total, ok, n=400, seed=7) == (lo, hi)
    assert bootstrap_tagp(total, ok, n=400, seed=8) != (lo, hi)
    assert lo <= total.mean(axis=1).min() <= hi


# -- failure isolation --------------------------------------------------------------------------------


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_plugin_fails_alone_and_is_counted(dataset, jobs):
    trials = dataset.trials("2,3,5,24")
    s = search(trials, "flaky", grid_items=["tau=0,0.1"], jobs=jobs, groups=dataset.groups, n_bootstrap=10)
    reasons = {f["trial"][:2]: f["reason"] for f in s.failures}
    assert len(s.failures) == 6  # trials 2, 3, 5 at both settings
    assert "RuntimeError: filter exploded" in reasons["02"]
    assert "NaN/Inf" in reasons["03"] and "59211 samples" in reasons["05"]
    assert s.tagp["n_failed"] == 3 and s.itop["n_failed"] == 3
    assert s.trials["24_disturbed_tapping_A"]["status"] == "ok"
    assert s.trials["02_undisturbed_slow_rotation_B"]["status"] == "failed"
    # The average covers the one trial that worked, and says so: not a silently "better" number.
    good = evaluate_grid([trials[3]], "lowpass_triad", [{"tau": 0.0}, {"tau": 0.1}])
    assert s.tagp["total_rmse_deg"] == pytest.approx(np.nanmin(good.rmse_deg[:, 0, 0]), rel=1e-12)
    assert s.groups["rotation"]["n_failed"] == 3 and s.groups["rotation"]["tagp"]["total_rmse_deg"] is None


def test_a_setting_that_fails_never_wins(few):
    # kernelled: NaN for beta > 0.9 (closest to nothing, so a naive nanmean would not even notice).
    g = evaluate_grid(few, "kernelled", {"beta": [0.137, 0.95]})
    assert (g.status[0] == OK).all() and (g.status[1] == FAILED).all()
    assert g.reasons[(1, 0)] == "grid kernel returned NaN/Inf"
    s = summarize(g, n_bootstrap=10)
    assert s.tagp["params"] == {"beta": 0.137} and s.tagp["n_failed"] == 0


def test_a_kernel_error_is_retried_per_trial(dataset):
    trials = dataset.trials("2,3")
    g = evaluate_grid(trials, "kernelled", {"beta": [0.1, 0.2]})
    assert list(g.status[:, 0]) == [OK, OK] and list(g.status[:, 1]) == [FAILED, FAILED]
    assert "kernel cannot handle trial 3" in g.reasons[(0, 1)]
    assert g.rmse_deg[1, 0, 0] == pytest.approx(10 * abs(0.2 - 0.137), abs=1e-6)


# -- real data cross-checks ------------------------------------------------------------------------------


def test_grid_cells_equal_single_evaluations(few):
    # Two independent paths: the grid engine and evaluate_algorithm (one setting at a time).
    s = search(few, "lowpass_triad", grid_items=["tau=0,0.3"], n_bootstrap=10)
    for tau in (0.0, 0.3):
        single = evaluate_algorithm(few, "lowpass_triad", tau=tau)
        if s.tagp["params"]["tau"] == tau:
            for name, r in single.trials.items():
                assert s.trials[name]["tagp"]["total_rmse_deg"] == pytest.approx(r.total, rel=1e-12)
    best = {
        n: min(evaluate_algorithm(few, "lowpass_triad", tau=t).trials[n].total for t in (0.0, 0.3)) for n in s.trials
    }
    assert {n: t["best_total_rmse_deg"] for n, t in s.trials.items()} == pytest.approx(best, rel=1e-12)


def test_analytic_search_finds_the_known_optimum(few):
    s = search(few, "offset", grid_items=["beta=0.05:0.30:0.01"], n_bootstrap=10)
    assert s.tagp["params"] == {"beta": 0.14}
    # RMSE of a constant 10·|β−β*| degree heading offset is that angle on every trial.
    assert s.tagp["total_rmse_deg"] == pytest.approx(10 * 0.003, abs=1e-6)
    assert s.tagp["heading_rmse_deg"] == pytest.approx(10 * 0.003, abs=1e-6)
    assert s.tagp["inclination_rmse_deg"] == pytest.approx(0, abs=1e-6)
    assert s.ci95_total_rmse_deg == pytest.approx([0.03, 0.03], abs=1e-6)  # identical trials: no spread


# -- continuous search ----------------------------------------------------------------------------------------


def test_optimize_finds_a_linear_optimum_within_budget(few):
    s = search(few[:2], "offset", optimize=True, budget=40, seed=3, n_bootstrap=10)
    assert s.search["mode"] == "optimize" and s.search["n_evaluated"] <= 40
    assert s.tagp["params"]["beta"] == pytest.approx(0.137, abs=2e-3)  # Powell's xtol in the unit box is 1e-4
    again = search(few[:2], "offset", optimize=True, budget=40, seed=3, n_bootstrap=10)
    assert again.tagp == s.tagp  # seeded: the same run twice


def test_optimize_searches_log_scaled_parameters_in_log_space(few):
    s = search(few[:2], "logoffset", optimize=True, budget=40, seed=0, n_bootstrap=10)
    assert s.search["log_scaled"] == ["gain"]
    assert s.tagp["params"]["gain"] == pytest.approx(0.02, rel=0.02)
    assert s.n_settings <= 40


def test_optimize_two_parameters_one_linear_one_log(few):
    s = search(few[:1], "offset2", optimize=True, budget=60, seed=1, n_bootstrap=10)
    assert s.search["log_scaled"] == ["gain"] and s.search["n_evaluated"] <= 60
    assert s.tagp["params"]["beta"] == pytest.approx(0.137, abs=5e-3)
    assert s.tagp["params"]["gain"] == pytest.approx(0.02, rel=0.05)


def test_refine_polishes_the_grid_optimum(few):
    s = search(few[:2], "offset", grid_items=["beta=0:1:0.1"], refine=True, budget=25, n_bootstrap=10)
    assert s.search["start"] == {"beta": 0.1} and s.search["bounds"] == {"beta": [0.0, 0.2]}
    assert s.tagp["params"]["beta"] == pytest.approx(0.137, abs=2e-3)
    assert s.tagp["total_rmse_deg"] < 10 * 0.037  # better than the grid's best


# -- compare ----------------------------------------------------------------------------------------------------


def _exact_wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided exact signed-rank p-value by enumerating every sign pattern (no ties, no zeros)."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1
    w = ranks[d > 0].sum()
    stats = [
        sum(r for r, sgn in zip(ranks, signs, strict=True) if sgn) for signs in itertools.product([0, 1], repeat=len(d))
    ]
    mean = ranks.sum() / 2
    return min(1.0, sum(abs(x - mean) >= abs(w - mean) - 1e-9 for x in stats) / len(stats))


@given(st.lists(st.floats(-5, 5).filter(lambda x: abs(x) > 1e-3), min_size=2, max_size=9, unique=True))
@settings(max_examples=50, deadline=None)
def test_wilcoxon_p_matches_exact_enumeration(diffs):
    d = np.array(diffs)
    if len(np.unique(np.abs(d))) < len(d):
        return  # tied magnitudes: scipy switches to the normal approximation
    out = paired_stats(d)
    assert out["wilcoxon_p"] == pytest.approx(_exact_wilcoxon_p(d), rel=1e-9)
    assert out["a_wins"] == int((d < 0).sum()) and out["b_wins"] == int((d > 0).sum())


def test_compare_identical_algorithms_ties_everywhere(small, few):
    a = side(few, "lowpass_triad", params={"tau": 0.0})
    b = side(few, "triad")  # tau = 0 is plain TRIAD
    c = compare(a, b, small.groups)
    assert c.overall["ties"] == len(few) and c.overall["wilcoxon_p"] is None
    assert c.groups["tapping"]["n_trials"] == 0


def test_compare_at_tagp_settings(small, few):
    a = side(few, "offset", grid_items=["beta=0.1:0.2:0.01"])
    b = side(few, "offset", params={"beta": 0.3})
    assert a.how == "tagp" and a.params == {"beta": 0.14}
    c = compare(a, b, small.groups).to_json()
    assert c["overall"]["a_wins"] == len(few)
    assert c["overall"]["mean_diff_deg"] == pytest.approx(10 * (0.003 - 0.163), abs=1e-6)
    # n trials all one way: the exact two-sided p-value is 2 / 2**n.
    assert c["overall"]["wilcoxon_p"] == pytest.approx(2 / 2 ** len(few))


# -- CLI --------------------------------------------------------------------------------------------------------


def test_cli_search_json_contract(tmp_path, capsys):
    rc = run(
        [
            "search",
            "offset",
            "--grid",
            "beta=0.1:0.2:0.05",
            "--trials",
            "2,32",
            "--store",
            str(tmp_path / "r.sqlite"),
            "--bootstrap",
            "20",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "algorithm",
        "variant",
        "n_trials",
        "n_trials_total",
        "tagp",
        "itop",
        "objectives",
        "groups",
        "trials",
        "cv",
        "ci95_total_rmse_deg",
    ):
        assert key in out
    three = {"total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"}
    assert three | {"params"} <= set(out["tagp"]) and three <= set(out["itop"])
    assert set(out["objectives"]) == {"total", "heading", "inclination"}
    assert {"params", "value_deg"} <= set(out["objectives"]["heading"])
    g = out["groups"]["all_trials"]
    assert three <= set(g["tagp"]) and three <= set(g["itop"]) and g["n_trials"] == 2
    t = out["trials"]["02_undisturbed_slow_rotation_B"]
    assert three <= set(t["tagp"]) and {"best_params", "best_total_rmse_deg"} <= set(t)
    assert {"loto_total_rmse_deg", "logo_total_rmse_deg"} <= set(out["cv"])
    assert len(out["ci95_total_rmse_deg"]) == 2
    assert out["n_trials"] == 2 and out["n_trials_total"] == 39
    assert out["tagp"]["params"] == {"beta": 0.15}


def test_cli_search_tables_carry_the_trial_note(tmp_path, capsys):
    rc = run(
        [
            "search",
            "offset",
            "--grid",
            "beta=0.1,0.2",
            "--trials",
            "2",
            "--store",
            str(tmp_path / "r.sqlite"),
            "--bootstrap",
            "10",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "1 of 39 trials" in out and "leave-one-group-out" in out and "no present trial" in out


@pytest.mark.parametrize(
    "argv, words",
    [
        (["search", "offset", "--grid", "beta=0:2:0.5"], "outside [0.0, 1.0]"),
        (["search", "offset", "--grid", "beta=0:1"], "three fields"),
        (["search", "nosuchthing"], "unknown algorithm"),
        (["search", "offset", "--jobs", "0", "--grid", "beta=0.1"], "jobs=0 is not a positive number"),
        (["search", "offset", "--jobs", "0", "--grid", "beta=0.1"], "(option --jobs)"),
        (["search", "offset", "--grid", "beta"], "(option --grid)"),
        (["search", "offset", "--optimize", "--refine"], "(option --refine)"),
        (["search", "triad", "--optimize"], "no parameters"),
    ],
)
def test_cli_bad_input_is_one_line(tmp_path, capsys, argv, words):
    rc = run([*argv, "--trials", "2", "--store", str(tmp_path / "r.sqlite")])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.strip().count("\n") == 0


def test_library_errors_speak_in_arguments_not_flags(small02):
    # A Python caller never typed a flag: the message names the argument, and the CLI adds its option.
    from broadbench.execution import run_grid

    cases = [
        (lambda: run_grid([small02], "offset", {"beta": [0.1]}, jobs=0), "jobs"),
        (lambda: parse_grid_item("beta"), "grid_items"),
        (lambda: search([small02], "offset", optimize=True, refine=True), "refine"),
        (lambda: search([small02], "offset", optimize=True, budget=0), "budget"),
    ]
    for call, argument in cases:
        with pytest.raises(SelectionError) as e:
            call()
        assert e.value.argument == argument and "--" not in str(e.value)


def test_progress_reaches_the_callback_the_caller_supplies(small02):
    from contextlib import contextmanager

    from broadbench.execution import run_grid

    calls = []

    @contextmanager
    def progress(total, label):
        calls.append(("open", total, label))
        yield lambda n: calls.append(("advance", n))

    run_grid([small02], "offset", {"beta": [0.1, 0.2, 0.3]}, progress=progress)
    assert calls[0] == ("open", 3, "offset:default")
    assert sum(c[1] for c in calls[1:]) == 3 and all(c[0] == "advance" for c in calls[1:])


def test_leaderboard_uses_the_paper_grid_or_optimises(few):
    from broadbench.search.leaderboard import leaderboard, uses_grid

    assert uses_grid(get("offset")) and uses_grid(get("triad")) and not uses_grid(get("offset2"))
    board = leaderboard(few[:1], ["offset2", "offset"], budget=8, n_bootstrap=10)
    modes = {s.algorithm: (s.search["mode"], s.n_settings) for s in board.summaries}
    assert modes["offset"] == ("grid", 11) and modes["offset2"][0] == "optimize" and modes["offset2"][1] <= 8


def test_cli_leaderboard_and_compare(tmp_path, capsys):
    store = str(tmp_path / "r.sqlite")
    assert (
        run(["leaderboard", "offset", "triad", "--trials", "2,32", "--store", store, "--bootstrap", "10", "--json"])
        == 0
    )
    board = json.loads(capsys.readouterr().out)
    assert [e["algorithm"] for e in board["entries"]] == ["offset", "triad"]  # offset's TAGP is ~0.03°
    assert board["entries"][0]["rank"] == 1 and board["n_trials"] == 2
    assert run(["compare", "offset", "triad", "--trials", "2,32", "--store", store, "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["a"]["setting"] == "tagp" and c["overall"]["a_wins"] == 2
    assert run(["leaderboard", "offset", "triad", "--trials", "2,32", "--store", store, "--bootstrap", "10"]) == 0
    out = capsys.readouterr().out
    assert "Leaderboard" in out and "Groups" in out and "2 of 39 trials" in out


def test_a_leaderboard_in_worker_processes_is_the_one_computed_in_process(few, tmp_path):
    # Worker processes take cells longest trial first and get the next before the last is stored; the
    # optimiser, the stored rows and every number of the leaderboard must not notice (BasicVQF: a Python
    # adapter, one cell per chunk).
    from broadbench.search.leaderboard import leaderboard
    from broadbench.store import ResultsStore

    lengths = [t.n_samples for t in few]
    assert lengths != sorted(lengths, reverse=True)  # the pool sends them in another order
    docs, stored = [], []
    for jobs in (1, 2):
        store = ResultsStore(tmp_path / f"jobs{jobs}.sqlite")
        docs.append(
            leaderboard(few, ["vqf-basic", "triad"], budget=6, store=store, n_bootstrap=20, jobs=jobs).to_json()
        )
        stored.append([{k: v for k, v in r.items() if k not in ("runtime_s", "created_at")} for r in store.rows()])
    assert json.dumps(docs[0]) == json.dumps(docs[1])
    n = {e["algorithm"]: e["n_settings"] for e in docs[0]["entries"]}
    assert stored[0] == stored[1] and len(stored[0]) == len(few) * (n["vqf-basic"] + n["triad"]) > 2 * len(few)


def test_trials_without_a_file_run_in_the_pool_too(few):
    from dataclasses import replace

    from broadbench.execution import run_grid

    in_memory = [replace(t, path=None) for t in few[:2]]
    pooled = run_grid(in_memory, "offset", {"beta": [0.1, 0.2]}, jobs=2).grid
    local = run_grid(few[:2], "offset", {"beta": [0.1, 0.2]}).grid
    np.testing.assert_array_equal(pooled.rmse_deg, local.rmse_deg)


@given(st.integers(1, 5), st.integers(1, 6), st.integers(0, 2**32 - 1))
@settings(max_examples=100, deadline=None)
def test_failed_cells_never_make_a_setting_look_better(S, T, seed):
    from broadbench.search import best_common

    rng = np.random.default_rng(seed)
    values = rng.uniform(1, 10, size=(S, T))
    ok = rng.random((S, T)) > 0.3
    s, mean, n_failed = best_common(values, ok)
    fewest = min((~ok[i]).sum() for i in range(S))
    if fewest == T:
        assert s is None and n_failed == T
        return
    candidates = [i for i in range(S) if (~ok[i]).sum() == fewest]
    means = {i: values[i, ok[i]].mean() for i in candidates}
    assert s == min(candidates, key=lambda i: (means[i], i)) and n_failed == fewest
    assert mean == pytest.approx(means[s], rel=1e-12)


def test_grid_result_masks_failed_cells_without_touching_the_input():
    scores = np.ones((1, 2, 3))
    g = GridResult("x", "default", [{}], ["a", "b"], scores, np.array([[OK, FAILED]], dtype=object), {(0, 1): "boom"})
    assert np.isnan(g.rmse_deg[0, 1]).all() and (scores == 1).all()
    assert g.failures() == [{"params": {}, "trial": "b", "status": "failed", "reason": "boom"}]
    assert g.n_not_ok == 1


def test_6d_variants_are_flagged(few):
    flags = {
        v: search(few[:1], "vqf", v, grid_items=["tauAcc=3"], n_bootstrap=5).search["heading_meaningful"]
        for v in ("9D", "6D")
    }
    assert flags == {"9D": True, "6D": False}


def test_cli_shows_failed_cells_with_reasons(tmp_path, capsys):
    rc = run(
        [
            "search",
            "flaky",
            "--grid",
            "tau=0",
            "--trials",
            "2,32",
            "--store",
            str(tmp_path / "r.sqlite"),
            "--bootstrap",
            "10",
        ]
    )
    out = " ".join(capsys.readouterr().out.split())  # captions wrap to fit 100 columns
    assert rc == 0 and "Failed cells (1 in all" in out and "RuntimeError: filter exploded" in out
    assert "1 setting×trial cells FAILED" in out


def test_optimize_in_a_pool_equals_optimize_in_process(few):
    serial = search(few[:2], "logoffset", optimize=True, budget=12, seed=5, n_bootstrap=10)
    pooled = search(few[:2], "logoffset", optimize=True, budget=12, seed=5, n_bootstrap=10, jobs=2)
    assert pooled.tagp == serial.tagp and pooled.trials == serial.trials and pooled.n_settings == serial.n_settings


def test_6d_variants_are_tuned_on_inclination(few):
    # Synthetic grid: setting 0 is best in total, setting 1 in inclination.
    R = np.array([[[1.0, 0.5, 3.0]], [[5.0, 4.0, 2.0]]])
    grid = GridResult("toy", "6D", [{"p": 0.0}, {"p": 1.0}], ["t"], R, trial_groups={"t": ("all_trials",)})
    s = summarize(grid, n_bootstrap=5, tune_on="inclination").to_json()
    assert s["tagp"]["params"] == {"p": 1.0} and s["tagp"]["tuned_on"] == "inclination"
    assert s["trials"]["t"]["best_params"] == {"p": 1.0} and s["ci95_metric"] == "inclination"
    assert summarize(grid, n_bootstrap=5).to_json()["tagp"]["params"] == {"p": 0.0}
    real = search(few[:1], "vqf", "6D", optimize=True, budget=4, n_bootstrap=5)
    assert real.tagp["tuned_on"] == real.search["objective"] == "inclination"
