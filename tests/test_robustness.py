"""Robustness sweeps: numbers against direct evaluation, store keying and resume, clean results untouched,
the report rebuilt from the store, and the CLI."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import search_plugins  # noqa: F401  (registers lowpass_triad, a plugin-style Python algorithm)
from broadbench import perturb
from broadbench.cli.main import run
from broadbench.errors import SelectionError
from broadbench.evaluation import evaluate_grid
from broadbench.execution import run_grid
from broadbench.metrics import Metric, Rmse
from broadbench.reports import build_report
from broadbench.search.robustness import (
    STANDARD_RETUNE,
    Curve,
    Point,
    Sweep,
    load_sweeps,
    parse_sweep,
    robustness,
    standard_suite,
    suite_targets,
)
from broadbench.store import ResultsStore

TRIALS = "2,24"
TARGETS = ["madgwick@xio", "lowpass_triad", "vqf@6D"]
SWEEPS = [Sweep("gyro_bias", (0.5, 2.0)), Sweep("mag_hard_iron", (20.0,))]


@pytest.fixture(scope="module")
def swept(dataset, tmp_path_factory):
    store = ResultsStore(tmp_path_factory.mktemp("rob") / "r.sqlite")
    trials = dataset.trials(TRIALS)
    result = robustness(trials, TARGETS, SWEEPS, seed=3, retune=["madgwick"], store=store)
    return trials, store, result


def _curve(result, label, kind):
    return next(c for c in result.curves if c.label == label and c.sweep.kind == kind)


def test_fixed_points_are_the_algorithm_run_on_the_perturbed_trials(swept):
    trials, _, result = swept
    for label, name, variant in (("madgwick@xio", "madgwick", "xio"), ("lowpass_triad", "lowpass_triad", None)):
        c = _curve(result, label, "gyro_bias")
        assert [p.level for p in c.fixed] == [0.0, 0.5, 2.0]
        for p in c.fixed:
            direct = evaluate_grid(perturb.perturb_all(trials, f"gyro_bias={p.level}", 3), name, [p.params], variant)
            # The same kernels on the same arrays: equal to the last bit.
            assert np.array_equal([p.rmse.total, p.rmse.heading, p.rmse.inclination], direct.rmse_deg[0].mean(axis=0))
        assert c.fixed[0] == c.clean


def test_six_d_variant_reads_inclination_only_and_ignores_the_magnetometer(swept):
    _, _, result = swept
    c = _curve(result, "vqf@6D", "mag_hard_iron")
    assert c.tuned_on is Metric.INCLINATION and np.isnan(c.clean.rmse.total)
    assert c.fixed[-1].rmse.inclination == c.clean.rmse.inclination  # 6D never reads mag: identical
    assert c.threshold() is None


def test_retuned_is_never_worse_than_fixed_and_only_where_asked(swept):
    _, _, result = swept
    c = _curve(result, "madgwick@xio", "gyro_bias")
    assert c.retuned is not None and all(r.n_settings == 30 for r in c.retuned)
    assert all(r.rmse.total <= f.rmse.total for r, f in zip(c.retuned, c.fixed, strict=True))
    assert _curve(result, "lowpass_triad", "gyro_bias").retuned is None


def test_threshold_interpolates_the_first_crossing():
    def pt(level, total):
        return Point(level, Rmse(total, total, total), {})

    sweep = Sweep("gyro_bias", (1.0, 2.0, 3.0))
    curve = Curve("a", "v", "a", sweep, 0, Metric.TOTAL, pt(0, 2.0), [pt(0, 2.0), pt(1, 2.5), pt(2, 3.5), pt(3, 9)])
    assert curve.threshold() == pytest.approx(1.5)  # 2.5 → 3.5 crosses 3.0 halfway
    flat = Curve("a", "v", "a", sweep, 0, Metric.TOTAL, pt(0, 2.0), [pt(0, 2.0), pt(1, 2.9)])
    assert flat.threshold() is None


def test_threshold_of_a_rate_interpolates_in_one_over_the_rate():
    def pt(level, total):
        return Point(level, Rmse(total, total, total), {})

    sweep = Sweep("rate", (100.0, 50.0))
    curve = Curve("a", "v", "a", sweep, 0, Metric.TOTAL, pt(0, 2.0), [pt(0, 2.0), pt(100, 2.5), pt(50, 3.5)])
    assert curve.threshold() == pytest.approx(1 / 0.015)  # halfway between 1/100 and 1/50: 66.7 Hz
    early = Curve("a", "v", "a", sweep, 0, Metric.TOTAL, pt(0, 2.0), [pt(0, 2.0), pt(100, 4.0)])
    # Off counts as BROAD's own 285.7 Hz: halfway in 1/rate between it and 100 Hz, never above the native rate.
    assert early.threshold() == pytest.approx(2 / (7 / 2000 + 1 / 100))


def test_a_retune_grid_holding_the_clean_setting_fills_every_cell(dataset, tmp_path):
    # The clean setting is also a grid point: it must be one row, computed once, not a second empty one.
    trials = dataset.trials("2")
    store = ResultsStore(tmp_path / "g.sqlite")
    run_grid(trials, "lowpass_triad", {"tau": [0.2]}, store=store)
    r = robustness(trials, ["lowpass_triad"], [Sweep("acc_noise", (0.3,))], retune=True,
                   retune_grids={"lowpass_triad": ["tau=0.1,0.2,0.5"]}, store=store)  # fmt: skip
    c = r.curves[0]
    assert c.clean.params == {"tau": 0.2} and [p.n_settings for p in c.retuned] == [3, 3]
    assert all(np.isfinite(p.rmse.total) for p in c.fixed + c.retuned)


def test_each_level_runs_once_and_the_clean_trials_once_for_every_sweep(dataset, monkeypatch):
    import broadbench.search.robustness as rob

    calls = []

    def spy(trials, algorithm, *args, **kwargs):
        calls.append((algorithm, tuple(t.name for t in trials)))
        return run_grid(trials, algorithm, *args, **kwargs)

    monkeypatch.setattr(rob, "run_grid", spy)
    trials = dataset.trials("2")
    sweeps = [Sweep("gyro_bias", (1.0,)), Sweep("mag_hard_iron", (20.0,))]
    r = robustness(trials, ["madgwick@xio"], sweeps, store=ResultsStore(":memory:"))
    assert len(calls) == len(set(calls)) == 3  # the clean trials, gyro_bias=1, mag_hard_iron=20
    for c in r.curves:
        assert [p.level for p in c.fixed] == [0.0, c.sweep.levels[0]] and c.fixed[0] == c.clean


def test_the_store_keys_sweeps_by_spec_and_seed_and_resumes(swept):
    trials, store, result = swept
    names = {r["trial"] for r in store.perturbed_rows()}
    assert {n for n in names if n.endswith("~gyro_bias=0.5~s3")} == {f"{t.name}~gyro_bias=0.5~s3" for t in trials}
    again = robustness(trials, TARGETS, SWEEPS, seed=3, retune=["madgwick"], store=store)
    assert again.computed == 0 and again.reused > 0
    assert [c.to_json() for c in again.curves] == [c.to_json() for c in result.curves]
    other_seed = robustness(trials, ["madgwick@xio"], SWEEPS[:1], seed=4, store=store)
    assert other_seed.computed > 0


def test_clean_results_leave_perturbed_rows_out(swept):
    _, store, _ = swept
    grid = store.load("madgwick", "xio")
    assert all(perturb.SEP not in n for n in grid.trial_names) and len(grid.trial_names) == 2
    entry = next(e for e in store.entries() if e.algorithm == "madgwick")
    assert entry.n_trials == 2


def test_load_sweeps_rebuilds_the_run_from_the_store(swept):
    _, store, result = swept
    clean = {(c.algorithm, c.variant): c.clean.params for c in result.curves}
    loaded = load_sweeps(store, clean)
    by = {(c.label, c.sweep.kind, c.seed): c.to_json() for c in loaded.curves}
    for c in result.curves:
        got = by[(c.label, c.sweep.kind, c.seed)]
        assert got["fixed"] == c.to_json()["fixed"] and got["clean_params"] == c.clean.params
        if c.retuned:
            assert got["retuned"] == c.to_json()["retuned"]


def test_report_has_a_robustness_section_when_the_store_holds_sweeps(swept, tmp_path):
    _, store, _ = swept
    report = build_report(store, ["madgwick@xio", "vqf@6D"], tmp_path / "rep", formats=("svg",))
    assert "robustness_gyro_bias" in report.figures and "robustness_thresholds" in report.tables
    html = report.html.read_text()
    assert '<h2 id="robustness">Robustness</h2>' in html
    md = (tmp_path / "rep" / "tables" / "robustness_gyro_bias.md").read_text()
    assert "madgwick@xio" in md and "2 of 39 trials" in md


def test_report_without_sweeps_has_no_robustness_section(dataset, tmp_path):
    store = ResultsStore(tmp_path / "clean.sqlite")
    run_grid(dataset.trials(TRIALS), "madgwick", {"beta": [0.05, 0.1]}, "xio", store=store)
    report = build_report(store, None, tmp_path / "rep", formats=("svg",))
    assert "Robustness" not in report.html.read_text() and not any(k.startswith("robustness") for k in report.tables)


@pytest.mark.parametrize(
    ("text", "kind", "levels", "fixed"),
    [
        ("gyro_bias=0:2:0.5", "gyro_bias", (0.0, 0.5, 1.0, 1.5, 2.0), ()),
        ("gyro_bias=1+mag_hard_iron=0,10", "mag_hard_iron", (0.0, 10.0), (("gyro_bias", 1.0),)),
        ("rate=100,50", "rate", (50.0, 100.0), ()),
    ],
)
def test_parse_sweep(text, kind, levels, fixed):
    s = parse_sweep(text)
    assert (s.kind, s.levels, s.fixed) == (kind, levels, fixed)


def test_rate_levels_run_from_clean_to_the_lowest_rate():
    assert Sweep("rate", (100.0, 25.0, 50.0)).ordered_levels == [0.0, 100.0, 50.0, 25.0]


def test_two_swept_kinds_in_one_perturb_is_an_error():
    with pytest.raises(SelectionError, match="sweeps 2 kinds"):
        parse_sweep("gyro_bias=0,1+mag_noise=0,1")


def test_standard_suite_documents_every_range():
    suite = standard_suite()
    assert len(suite) >= 12
    for s in suite:
        assert perturb.KINDS[s.kind].source and 0.0 in s.levels


def test_standard_suite_runs_vqf_without_rest_bias_estimation_beside_vqf():
    pytest.importorskip("vqf")
    targets, retuned = suite_targets()
    assert targets[targets.index("vqf") + 1] == "vqf@9D-no-rest-bias" and "vqf" not in retuned
    assert suite_targets(["vqf"]) == (["vqf"], [])  # named algorithms are run as named


def test_standard_suite_retunes_every_builtin_rust_filter_on_a_valid_grid():
    from broadbench.algorithms import algorithm_names, get
    from broadbench.search.grid import resolve_grid

    tunable_rust = {n for n in algorithm_names() if get(n).runs_in == "rust" and get(n).params}
    assert tunable_rust <= set(STANDARD_RETUNE), tunable_rust - set(STANDARD_RETUNE)
    for name, items in STANDARD_RETUNE.items():
        grid = resolve_grid(get(name), items)  # names and values checked against the parameters' bounds
        assert 2 <= math.prod(len(v) for v in grid.values()) <= 120, name  # a re-tune, sized for minutes in all


def test_cli_json_and_one_line_errors(tmp_path, capsys, data_dir):
    argv = ["robustness", "madgwick@xio", "--trials", "2", "--store", str(tmp_path / "c.sqlite")]
    assert run([*argv, "--perturb", "gyro_noise=0,0.5", "--json", "--data", str(data_dir)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_trials"] == 1 and doc["curves"][0]["perturbation"] == "gyro_noise"
    assert [p["level"] for p in doc["curves"][0]["fixed"]] == [0.0, 0.5]
    assert run([*argv, "--perturb", "gyro_bais=1"]) == 2
    assert "unknown perturbation 'gyro_bais'" in capsys.readouterr().err
    assert run([*argv, "--suite", "deluxe"]) == 2
    assert run(["robustness", "madgwick", "--grid", "beta=0.1"]) == 2


@pytest.mark.dataset  # the page's Python example loads trial 24, which the small cut does not hold
def test_readme_robustness_examples_run(tmp_path, monkeypatch, capsys):
    from docs_support import DOCS, markdown_section
    from test_readme import section_commands

    page = DOCS / "robustness.md"
    monkeypatch.chdir(tmp_path)
    commands = section_commands(page, "Robustness: sensor faults")
    assert len(commands) == 3
    for argv in commands:
        assert run(argv) == 0, argv
    assert (tmp_path / "robustness" / "robustness_thresholds.md").is_file()
    code = re.search(r"```python\n(.*?)```", markdown_section(page, "Robustness: sensor faults"), re.S).group(1)
    exec(compile(code, str(page), "exec"), {})
    assert "24_disturbed_tapping_A~gyro_bias=1+mag_hard_iron=20~s0" in capsys.readouterr().out
