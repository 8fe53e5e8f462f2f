"""Figures and tables: every plot function draws on the Axes it is given and returns it, and what it
draws is the data it was given (read back from the artists, compared with values computed here).

Tolerances: drawn values are float64 copies of the inputs, so they must agree to 1e-12 relative;
the published Figure 4 ranges are read to the paper's rounding (±0.5 °/s, ±0.05 m/s²).
"""

from __future__ import annotations

import copy
import csv
import io
import itertools
import json
import os
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from broadbench.metrics import METRICS, Metric, error_angles, trial_rmse
from broadbench.quality import trial_stats
from broadbench.reports import AlgorithmResult
from broadbench.reports import figures as F
from broadbench.reports.style import OKABE_ITO, Palette
from broadbench.reports.tables import Interval, group_table, leaderboard_table, trial_table
from broadbench.search.summary import SearchSummary
from reports_support import GROUPS, bowl_grid, result_of, synthetic_results

REFERENCE = "reference/results_madgwick_average_rmse.json"


@pytest.fixture(scope="module")
def results():
    return synthetic_results()


@pytest.fixture(scope="module")
def palette(results):
    return Palette(r.label for r in results)


def new_axes():
    return Figure().add_subplot()


def bars(ax):
    return [p for p in ax.patches if isinstance(p, Rectangle)]


# --- every plot function takes an Axes and returns it -----------------------------------------------------


def test_plot_functions_return_the_axes_they_were_given(results, palette, small02):
    one, two, _ = results
    angles = error_angles(small02.opt_quat[::-1].copy(), small02.opt_quat)
    chars = [trial_stats(small02)]
    calls = [
        lambda ax: F.plot_parameter_curve(ax, one, palette[one.label]),
        lambda ax: F.plot_parameter_map(ax, two),
        lambda ax: F.plot_group_errors(ax, results, Metric.HEADING, palette),
        lambda ax: F.plot_group_difference(ax, one, two),
        lambda ax: F.plot_tagp(ax, results, palette),
        lambda ax: F.plot_generalization(ax, results, palette),
        lambda ax: F.plot_motion_characteristics(ax, chars),
        lambda ax: F.plot_error_timeseries(
            ax,
            np.arange(len(angles)) / small02.rate,
            np.rad2deg(angles[:, 0]),
            small02.movement,
            small02.rate,
            Metric.TOTAL,
            "#000000",
        ),
    ]
    for call in calls:
        ax = new_axes()
        assert call(ax) is ax
        assert ax.has_data()


# --- Figure 8 ---------------------------------------------------------------------------------------------


def test_parameter_curve_draws_the_mean_over_trials_and_marks_each_optimum(results, palette):
    one = results[0]
    ax = F.plot_parameter_curve(new_axes(), one, palette[one.label])
    beta = np.array([s["beta"] for s in one.grid.settings])
    mean = one.grid.rmse_deg.mean(axis=1)
    curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == len(beta)]
    assert len(curves) == 3
    for k, line in enumerate(curves):
        np.testing.assert_allclose(line.get_xdata(), np.sort(beta))
        np.testing.assert_allclose(line.get_ydata(), mean[np.argsort(beta), k], rtol=1e-12)
        assert line.get_color() == palette[one.label]
    star = [ln for ln in ax.get_lines() if ln.get_marker() == "*"]
    assert len(star) == 1
    k = int(np.argmin(mean[:, 0]))
    assert star[0].get_xdata()[0] == beta[k] and star[0].get_ydata()[0] == pytest.approx(mean[k, 0], rel=1e-12)
    assert "TAGP" in ax.get_legend().get_texts()[0].get_text()


def test_parameter_map_places_every_setting_and_the_tagp_star(results):
    two = results[1]
    ax = F.plot_parameter_map(new_axes(), two)
    mesh = ax.collections[0]
    kp = sorted({s["Kp"] for s in two.grid.settings})
    ki = sorted({s["Ki"] for s in two.grid.settings})
    values = np.asarray(mesh.get_array()).reshape(len(ki), len(kp))
    mean = two.grid.rmse_deg.mean(axis=1)[:, 0]
    for s, setting in enumerate(two.grid.settings):
        assert values[ki.index(setting["Ki"]), kp.index(setting["Kp"])] == pytest.approx(mean[s], rel=1e-12)
    star = next(ln for ln in ax.get_lines() if ln.get_marker() == "*")
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (two.tagp_params["Kp"], two.tagp_params["Ki"])


def test_parameter_axis_is_logarithmic_for_log_scale_parameters():
    from broadbench.algorithms import get

    vqf = get("vqf")
    assert vqf.param("tauAcc").scale == "log"
    grid = bowl_grid("vqf", {"tauAcc": [0.5, 1, 2, 4, 8]}, {"tauAcc": 2.0}, variant=vqf.default_variant)
    ax = F.plot_parameter_curve(new_axes(), result_of(grid), "#000000")
    assert ax.get_xscale() == "log" and "[s]" in ax.get_xlabel()


# --- Figure 9 ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("metric", METRICS)
def test_group_bars_are_the_tagp_values_and_dots_the_per_trial_optima(results, palette, metric):
    ax = F.plot_group_errors(new_axes(), results, metric, palette)
    names = list(GROUPS)
    drawn = bars(ax)
    assert len(drawn) == len(names) * len(results)
    for j, r in enumerate(results):
        widths = [b.get_width() for b in drawn[j * len(names) : (j + 1) * len(names)]]
        expected = [r.summary.groups[g]["tagp"][metric.key] for g in names]
        for w, e in zip(widths, expected, strict=True):
            assert (np.isnan(w) and e is None) or w == pytest.approx(e, rel=1e-12)
    dots = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    itop = [r.summary.groups[g]["itop"][metric.key] for r in results for g in names]
    drawn_itop = [x for ln in dots for x in ln.get_xdata()]
    np.testing.assert_allclose(drawn_itop, [np.nan if v is None else v for v in itop], rtol=1e-12)
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels[-1] == "office environment (none present)" and labels[0] == "all trials (5)"


def test_group_difference_is_a_minus_b(results):
    a, b = results[:2]
    ax = F.plot_group_difference(new_axes(), a, b)
    names = [g for g in GROUPS]
    drawn = bars(ax)
    for k, metric in enumerate(METRICS):
        for i, g in enumerate(names):
            w = drawn[k * len(names) + i].get_width()
            if a.summary.groups[g]["n_trials"] == 0:
                assert np.isnan(w)
            else:
                assert w == pytest.approx(
                    a.summary.groups[g]["tagp"][metric.key] - b.summary.groups[g]["tagp"][metric.key], rel=1e-12
                )


def test_figure_9_from_the_published_madgwick_results(data_dir, palette):
    """The published per-group values (all 39 trials) drawn as bars: the drawn widths are those numbers."""
    ref = json.loads((data_dir / REFERENCE).read_text())
    groups = {
        g: {"n_trials": 1, "tagp": v["tagp_parameters"], "itop": v["minimum_value"]} for g, v in ref["groups"].items()
    }
    summary = {
        "algorithm": "madgwick",
        "variant": "paper",
        "n_trials": 39,
        "n_trials_total": 39,
        "tagp": {**ref["groups"]["all_trials"]["tagp_parameters"], "params": ref["tagp_parameters"]},
        "itop": ref["groups"]["all_trials"]["minimum_value"],
        "groups": groups,
        "trials": {},
        "label": "madgwick",
    }
    r = AlgorithmResult(SearchSummary.from_json(summary))
    ax = F.plot_group_errors(new_axes(), [r], Metric.TOTAL, palette)
    widths = [b.get_width() for b in bars(ax)]
    assert widths[0] == pytest.approx(4.958704334872709)  # the paper's TAGP, 4.96°
    assert widths == pytest.approx([v["tagp_parameters"]["total_rmse_deg"] for v in ref["groups"].values()])


# --- Figure 10 and generalization -------------------------------------------------------------------------


def test_tagp_bars_are_sorted_best_first_with_one_colour_per_algorithm(results, palette):
    ax = F.plot_tagp(new_axes(), results, palette)
    drawn = bars(ax)
    ordered = sorted(results, key=lambda r: r.tagp.total)
    assert [t.get_text() for t in ax.get_xticklabels()] == [r.label for r in ordered]
    for i, r in enumerate(ordered):
        for k, metric in enumerate(METRICS):
            b = drawn[3 * i + k]
            assert b.get_height() == pytest.approx(r.tagp[metric], rel=1e-12)
            assert b.get_edgecolor()[:3] == pytest.approx(_rgb(palette[r.label]))


def test_generalization_shows_tagp_its_ci_and_both_cross_validations(results, palette):
    ax = F.plot_generalization(new_axes(), results, palette)
    ordered = sorted(results, key=lambda r: r.tagp.total)
    whiskers = [c for c in ax.collections if c.__class__.__name__ == "LineCollection"]
    assert len(whiskers) == len(ordered)
    for r, w in zip(ordered, whiskers, strict=True):
        (_, lo), (_, hi) = w.get_segments()[0]
        assert (lo, hi) == pytest.approx(r.ci95, rel=1e-12)
    squares = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_marker() == "s"]
    diamonds = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_marker() == "D"]
    assert squares == pytest.approx([r.cv_loto for r in ordered])
    assert diamonds == pytest.approx([r.cv_logo for r in ordered])


# --- Figure 4 ---------------------------------------------------------------------------------------------


def test_figure_4_places_every_trial_in_its_class(dataset):
    """The points are quality.trial_stats of each present trial (tested there against the paper's
    Section 3.1 ranges), one marker shape per class."""
    stats = [trial_stats(t) for t in dataset.trials()]
    ax = F.plot_motion_characteristics(new_axes(), stats)
    drawn = {c.get_label().split(" (")[0]: c.get_offsets() for c in ax.collections if isinstance(c, PathCollection)}
    for kind, label in (("slow", "undisturbed slow"), ("fast", "undisturbed fast"), ("disturbed", "disturbed")):
        expected = [(st.gyr_rms_dps, st.acc_rms) for st in stats if F.motion_kind(st.groups) == kind]
        np.testing.assert_allclose(drawn[label], expected)
    assert sum(len(v) for v in drawn.values()) == len(stats) == len(dataset.present)
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert len(ax.texts) == len(stats)  # every trial labelled with its number
    slow_max = max(st.gyr_rms_dps for st in stats if F.motion_kind(st.groups) == "slow")
    assert slow_max == pytest.approx(124, abs=0.5)  # Section 3.1: slow trials reach 124 °/s (trial 03)


def test_dataset_figure_says_how_many_of_39_trials(small):
    fig = F.figure_dataset([trial_stats(t) for t in small.trials("02,16,32")], small.n_total)
    assert "3 of 39 trials" in fig.get_suptitle()


# --- per-trial error plot ---------------------------------------------------------------------------------


def test_trial_error_figure_shades_the_motion_phases_and_reports_the_kernel_rmse(small02):
    from broadbench.algorithms import get
    from broadbench.quality import runs

    q = get("triad").estimate(small02)
    angles = error_angles(q, small02.opt_quat)
    fig = F.figure_trial_errors(small02, angles, "triad", {}, "#E69F00")
    rmse = trial_rmse(q, small02.opt_quat, small02.movement)  # the Rust kernel; the figure computes in NumPy
    spans = runs(small02.movement)
    for ax, metric in zip(fig.axes, METRICS, strict=True):
        shaded = [p for p in ax.patches if p.get_facecolor()[:3] == pytest.approx(_rgb("#E8E8E8"))]
        assert len(shaded) == len(spans)
        text = " ".join(t.get_text() for t in ax.texts)
        assert f"RMSE {rmse[metric]:.2f}°" in text  # 0.005° is far above the kernels' 1e-9° agreement
        np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.rad2deg(angles[:, METRICS.index(metric)]))
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_trial_error_figure_margins_hold_its_labels(small02):
    # The figure has fixed margins (no layout engine): every panel with its labels must stay inside the
    # figure and clear of the next panel, also with three-digit error ticks.
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from broadbench.algorithms import get

    angles = np.clip(10 * error_angles(get("triad").estimate(small02), small02.opt_quat), 0.0, np.pi)  # up to 180°
    fig = F.figure_trial_errors(small02, angles, "triad", {"gain": 0.5}, "#E69F00")
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    width, height = fig.bbox.width, fig.bbox.height
    for box in boxes:
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= width and box.y1 <= height, (box, width, height)
    for upper, lower in itertools.pairwise(boxes):
        assert lower.y1 <= upper.y0 + 1, (upper, lower)  # a pixel of slack for antialiased edges


# --- palette ----------------------------------------------------------------------------------------------


def test_palette_is_fixed_for_builtins_distinct_and_colour_blind_safe():
    p = Palette(["vqf", "madgwick", "mahony", "plugin_a", "plugin_b", "madgwick@other"])
    assert p["madgwick"] == OKABE_ITO["blue"] and p["mahony"] == OKABE_ITO["vermillion"]
    assert Palette(["mahony", "madgwick"])["madgwick"] == OKABE_ITO["blue"]  # independent of order and company
    assert p["vqf"] == OKABE_ITO["sky_blue"] and p["madgwick@other"] not in (p["madgwick"], p["vqf"])
    many = Palette([f"algo{i}" for i in range(30)] + ["madgwick"])
    assert len(set(many.colors.values())) == 31 and many["madgwick"] == OKABE_ITO["blue"]
    assert many["algo0"] == "#332288" and many["algo8"] == OKABE_ITO["yellow"]  # yellow, weakest, last


def test_one_colour_per_algorithm_across_figures(results, palette):
    one = results[0]
    curve = F.plot_parameter_curve(new_axes(), one, palette[one.label]).get_lines()[0].get_color()
    tagp_ax = F.plot_tagp(new_axes(), results, palette)
    group_ax = F.plot_group_errors(new_axes(), results, Metric.TOTAL, palette)
    label_index = [t.get_text() for t in tagp_ax.get_xticklabels()].index(one.label)
    assert bars(tagp_ax)[3 * label_index].get_facecolor()[:3] == pytest.approx(_rgb(curve))
    assert bars(group_ax)[0].get_facecolor()[:3] == pytest.approx(_rgb(curve))


def _rgb(color: str):
    from matplotlib.colors import to_rgb

    return to_rgb(color)


# --- tables -----------------------------------------------------------------------------------------------


def test_leaderboard_in_every_format(results):
    table = leaderboard_table(results)
    ordered = sorted(results, key=lambda r: r.tagp.total)
    assert [row[0] for row in table.rows] == [r.algorithm for r in ordered]

    rows = list(csv.reader(io.StringIO(table.to_csv())))
    header, body = rows[0], rows[1:]
    assert header[-2:] == ["TAGP 95 % CI [°] lo", "TAGP 95 % CI [°] hi"]
    for r, row in zip(ordered, body, strict=True):
        assert float(row[header.index("TAGP total [°]")]) == r.tagp.total  # CSV keeps full precision
        assert float(row[header.index("ITOP total [°]")]) == r.itop.total
        assert (float(row[-2]), float(row[-1])) == r.ci95
    assert body[-1][2] == "(none)" and body[0][3] == "30 stored"  # no parameters; chosen over

    md = table.to_markdown().splitlines()
    lines = [ln for ln in md if ln.startswith("|")]
    assert len(lines) == 2 + len(results) and all(ln.count("|") == len(table.columns) + 1 for ln in lines)
    assert f"{ordered[0].tagp.total:.2f}" in lines[2]
    assert "5 of 39 trials" in table.to_markdown()

    tex = table.to_latex()
    for rule in (r"\toprule", r"\midrule", r"\bottomrule"):
        assert tex.count(rule) == 1
    body_tex = tex.split(r"\midrule")[1].split(r"\bottomrule")[0].strip().splitlines()
    assert len(body_tex) == len(results) and all(ln.count("&") == len(table.columns) - 1 for ln in body_tex)
    assert r"95 \% CI [$^\circ$]" in tex and "5 of 39 trials" in tex


def test_group_and_trial_tables_are_long_and_complete(results):
    groups = group_table(results)
    assert len(groups.rows) == (len(GROUPS) - 1) * len(results) + 1
    office = [row for row in groups.rows if row[0] == "office_environment"]
    assert len(office) == 1 and office[0][1:3] == [0, "no present trial"] and all(v is None for v in office[0][3:])
    assert "| office_environment | 0 | no present trial | — |" in groups.to_markdown()
    assert r"office\_environment" in groups.to_latex()

    trials = trial_table(results)
    assert len(trials.rows) == len(results[0].summary.trials) * len(results)
    first = trials.rows[0]
    entry = results[0].summary.trials[first[0]]
    assert first[2:5] == [entry["tagp"][m.key] for m in METRICS]
    assert first[-1] == f"beta={entry['best_params']['beta']:g}"


def test_group_table_shows_dashes_for_a_result_without_that_group(results):
    # Results summarised over other trials.json groups lack some groups; that used to raise a TypeError.
    group = next(g for g, (n, _, _) in results[0].groups().items() if n > 0)
    summary = copy.deepcopy(results[1].summary)
    del summary.groups[group]
    other = AlgorithmResult(summary, results[1].grid, results[1].info)
    rows = [row for row in group_table([results[0], other]).rows if row[0] == group and row[2] == other.label]
    assert len(rows) == 1 and all(np.isnan(v) for v in rows[0][3:])


def test_interval_cells_with_a_missing_end_show_a_dash():
    from broadbench.reports.tables import Table

    t = Table("t", ["a", "ci"], [["x", Interval(float("nan"), 1.0)]])
    assert "| x | — |" in t.to_markdown()
    assert t.to_csv().splitlines()[1] == "x,,1.0"


def test_a_summary_missing_contract_keys_is_a_one_line_error():
    from broadbench.errors import DataError

    with pytest.raises(DataError, match="lacks groups, trials"):
        SearchSummary.from_json(
            {"algorithm": "x", "variant": "v", "n_trials": 1, "n_trials_total": 39, "tagp": {}, "itop": {}}
        )


def test_six_d_results_show_only_inclination():
    """A 6D variant's heading starts anywhere: its heading and total numbers are "—" in every table and
    absent from every figure; inclination stays, and its optimum is the one marked."""
    grid = bowl_grid("vqf", {"tauAcc": [0.5, 1, 2, 4, 8]}, {"tauAcc": 2.0}, variant="6D")
    r = result_of(grid)
    assert r.six_d and r.primary is Metric.INCLINATION  # from the metadata: vqf's 6D variant
    assert np.isnan(r.tagp.total) and np.isnan(r.tagp.heading) and r.tagp.inclination > 0
    row = leaderboard_table([r]).rows[0]
    assert [np.isnan(v) for v in row[4:10]] == [True, True, False, True, False, False]  # CV: of the tuned summary
    assert "6D (no magnetometer)" in leaderboard_table([r]).note

    ax = F.plot_parameter_curve(new_axes(), r, "#000000")
    curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 5]
    assert [bool(np.isnan(ln.get_ydata()).all()) for ln in curves] == [True, True, False]
    star = next(ln for ln in ax.get_lines() if ln.get_marker() == "*")
    params, value = r.objective(Metric.INCLINATION)
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (params["tauAcc"], value)
    assert "inclination optimum" in ax.get_title()

    heights = [b.get_height() for b in bars(F.plot_tagp(new_axes(), [r], Palette([r.label])))]
    assert np.isnan(heights[0]) and np.isnan(heights[1]) and heights[2] == pytest.approx(r.tagp.inclination)


def test_figure_8_is_drawn_against_the_parameters_the_search_varied():
    grid = bowl_grid(
        "vqf", {"tauAcc": [0.5, 1, 2, 4, 8], "tauMag": [9.0]}, {"tauAcc": 2.0, "tauMag": 9.0}, variant="9D"
    )
    r = result_of(grid)
    assert r.param_names == ["tauAcc"]  # tauMag stayed at 9 s
    ax = F.plot_parameter_curve(new_axes(), r, "#000000")
    assert "tau" in ax.get_xlabel() and "Acc" in ax.get_xlabel()


_cell_text = st.text(alphabet="ab_%&|#$~^{}\\ °−", min_size=1, max_size=8)
_cell_num = st.floats(allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(_cell_text, _cell_num, _cell_num), min_size=1, max_size=6))
def test_tables_survive_any_text_and_number(rows):
    """Property: whatever the names hold (Markdown pipes, LaTeX specials) and whatever the numbers (NaN
    included), every format keeps one cell per column and CSV gives the floats back exactly."""
    from broadbench.reports.tables import Table

    table = Table("t_%", ["name", "a [°]", "b [°]"], [list(r) for r in rows], note="n_1 & 2")
    md = [ln for ln in table.to_markdown().splitlines() if ln.startswith("|")]
    assert all(len(re.split(r"(?<!\\)\|", ln)) == 5 for ln in md)
    parsed = list(csv.reader(io.StringIO(table.to_csv())))[1:]
    assert [r[0] for r in parsed] == [r[0] for r in rows]
    for got, (_, a, b) in zip(parsed, rows, strict=True):
        for text, value in zip(got[1:], (a, b), strict=True):
            assert (text == "" and np.isnan(value)) or float(text) == value
    body = table.to_latex().split(r"\midrule")[1].split(r"\bottomrule")[0].strip().splitlines()
    assert all(len(re.findall(r"(?<!\\)&", ln)) == 2 for ln in body)


def test_three_parameters_give_one_profile_panel_each():
    grid = bowl_grid(
        "guo",
        {"sigma_gyr": [0.001, 0.01, 0.1], "sigma_acc": [0.01, 0.1], "sigma_mag": [0.01, 0.1, 1.0]},
        {"sigma_gyr": 0.01, "sigma_acc": 0.1, "sigma_mag": 0.1},
        variant="9D",
    )
    r = result_of(grid)
    mean = grid.rmse_deg.mean(axis=1)
    ax = F.plot_parameter_profile(new_axes(), r, "sigma_mag", "#000000")
    total = next(ln for ln in ax.get_lines() if ln.get_label() == "total")
    for x, y in zip(total.get_xdata(), total.get_ydata(), strict=True):
        expected = min(mean[s, 0] for s, setting in enumerate(grid.settings) if setting["sigma_mag"] == x)
        assert y == pytest.approx(expected, rel=1e-12)
    assert ax.get_xscale() == "log"  # guo's noise parameters are searched in log space
    fig = F.figure_parameter(r, Palette([r.label]))
    assert len([a for a in fig.axes if a.get_visible()]) == 3 and "of 39 trials" in fig.get_suptitle()


def test_parameter_map_of_scattered_settings_colours_each_point():
    """Settings from an optimiser form no grid: each is a coloured point, its colour its mean total RMSE."""
    rng = np.random.default_rng(3)
    settings = [
        {"Kp": float(a), "Ki": float(b)}
        for a, b in zip(rng.uniform(0.1, 2, 25), rng.uniform(0, 0.004, 25), strict=True)
    ]
    grid = bowl_grid("mahony", settings, {"Kp": 0.7, "Ki": 0.0012})
    r = result_of(grid)
    ax = F.plot_parameter_map(new_axes(), r)
    points = ax.collections[0]
    np.testing.assert_allclose(points.get_offsets(), [[s["Kp"], s["Ki"]] for s in settings])
    np.testing.assert_allclose(points.get_array(), grid.rmse_deg.mean(axis=1)[:, 0], rtol=1e-12)


def test_trial_errors_of_a_six_d_estimate_grey_out_heading_and_total(small02):
    from broadbench.algorithms import get

    q = get("triad").estimate(small02)
    fig = F.figure_trial_errors(small02, error_angles(q, small02.opt_quat), "x@6D", {}, "#0072B2", six_d=True)
    colours = [ax.get_lines()[0].get_color() for ax in fig.axes]
    assert colours == [F.NEUTRAL, F.NEUTRAL, "#0072B2"]
    assert all(any("6D" in t.get_text() for t in ax.texts) for ax in fig.axes[:2])
    assert not any("6D" in t.get_text() for t in fig.axes[2].texts)


def _pid_and_square(k: int) -> tuple[int, int]:
    return os.getpid(), k * k


def _fails() -> None:
    raise ValueError("figure 3 cannot be drawn")


def test_figure_jobs_run_in_forked_workers_in_order_and_raise_their_errors():
    from functools import partial

    from broadbench.reports.parallel import run_jobs

    drawn = run_jobs([partial(_pid_and_square, k) for k in range(12)], 2)
    assert [square for _, square in drawn] == [k * k for k in range(12)]
    assert os.getpid() not in {pid for pid, _ in drawn}  # drawn in the workers, not here
    assert {pid for pid, _ in run_jobs([partial(_pid_and_square, 1)], 2)} == {os.getpid()}  # one job: no fork
    with pytest.raises(ValueError, match="figure 3"):
        run_jobs([partial(_pid_and_square, 1), _fails], 2)
