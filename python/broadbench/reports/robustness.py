"""Robustness results drawn and tabulated: per perturbation kind a degradation figure (TAGP total,
heading and inclination against the level, one colour per algorithm; solid at the clean TAGP
setting, dashed re-tuned per level) and tables (TAGP per level; the level at which each algorithm's
TAGP exceeds its clean TAGP by 1°). Everything comes from a :class:`RobustnessResult`, which
:func:`broadbench.search.robustness.load_sweeps` rebuilds from the store: nothing here runs an algorithm.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from broadbench import perturb, trials_note
from broadbench.atomic import atomic_write
from broadbench.metrics import METRICS, Metric
from broadbench.reports.style import DOUBLE_COLUMN_IN, METRIC_LABEL, NEUTRAL, Palette, figure_style
from broadbench.reports.tables import Cell, Table
from broadbench.search.robustness import THRESHOLD_DEG, Curve, RobustnessResult, Sweep
from broadbench.search.summary import format_setting


def sweep_label(sweep: Sweep) -> str:
    k = perturb.kind(sweep.kind)
    return f"{sweep.label} [{k.unit}]"


def plot_degradation(ax: Axes, curves: list[Curve], metric: Metric, palette: Palette) -> Axes:
    """One sweep, one metric: the mean RMSE over trials against the level, one line per algorithm
    (solid: clean TAGP setting; dashed: re-tuned per level). A kind whose harsh end is the small
    level (a rate, a range) draws its clean level (0) as the rightmost point, at "off"."""
    harsher_lower = perturb.kind(curves[0].sweep.kind).harsher == "lower"
    for c in curves:
        if c.six_d and metric is not Metric.INCLINATION:
            continue
        color = palette[c.label]
        for points, style, marker in ((c.fixed, "-", "o"), (c.retuned, "--", None)):
            if not points:
                continue
            xs = [p.level for p in points]
            ys = [p.rmse[metric] for p in points]
            if harsher_lower:
                # 0 ("off") plotted at the top of the range the others span, on a log axis harsher to the right.
                top = max([x for x in xs if x > 0], default=1.0) * 2
                xs = [top if x == 0 else x for x in xs]
            ax.plot(xs, ys, style, color=color, marker=marker, markersize=2.5, linewidth=1.0)
    if harsher_lower:
        ax.set_xscale("log")
        ax.invert_xaxis()
        ticks = sorted({p.level for c in curves for p in c.fixed if p.level > 0})
        top = max(ticks, default=1.0) * 2
        ax.set_xticks([top, *ticks[::-1]])
        ax.set_xticklabels(["off", *(f"{t:g}" for t in ticks[::-1])])
        ax.minorticks_off()
    ax.set_xlabel(sweep_label(curves[0].sweep))
    ax.set_ylabel(f"{METRIC_LABEL[metric]} TAGP [°]")
    return ax


def _legend_handles(curves: list[Curve], palette: Palette) -> list[Line2D]:
    handles = [
        Line2D([], [], color=palette[c.label], marker="o", markersize=3, label=c.label + (" (6D)" if c.six_d else ""))
        for c in curves
    ]
    if any(c.retuned for c in curves):
        handles += [
            Line2D([], [], color=NEUTRAL, linestyle="-", label="clean TAGP setting"),
            Line2D([], [], color=NEUTRAL, linestyle="--", label="re-tuned per level"),
        ]
    return handles


def figure_degradation(curves: list[Curve], palette: Palette) -> Figure:
    """Total, heading and inclination TAGP against the level of one sweep, side by side."""
    with figure_style():
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 2.5))
        axes = fig.subplots(1, 3)
        for ax, metric in zip(axes, METRICS, strict=True):
            plot_degradation(ax, curves, metric, palette)
        fig.legend(handles=_legend_handles(curves, palette), loc="outside lower center", ncols=min(6, len(curves) + 2))
        n, total = min(c.n_trials for c in curves), max(c.n_trials_total for c in curves)
        fig.suptitle(
            f"{sweep_label(curves[0].sweep)} — mean over {trials_note(n, total)}", x=0.0, ha="left", fontsize=7
        )
    return fig


def _value(curve: Curve, point) -> float:
    return point.rmse[curve.tuned_on]


def sweep_table(result: RobustnessResult, sweep: Sweep) -> Table:
    """TAGP (total; inclination for 6D) of each algorithm at each level of one sweep."""
    curves = [c for c in result.curves if c.sweep == sweep]
    levels = sorted({p.level for c in curves for p in c.fixed}, key=perturb.kind(sweep.kind).severity)
    unit = perturb.kind(sweep.kind).unit
    rows: list[list[Cell]] = []
    for c in curves:
        for mode, points in (("clean TAGP setting", c.fixed), ("re-tuned", c.retuned)):
            if not points:
                continue
            at = {p.level: _value(c, p) for p in points}
            threshold = c.threshold(points)
            rows.append(
                [
                    c.label + (" (6D, incl.)" if c.six_d else ""),
                    mode,
                    format_setting(c.clean.params) if mode != "re-tuned" else "per level",
                    _value(c, points[0] if points[0].level == 0 and not sweep.fixed else c.clean),
                    *[at.get(lv, math.nan) for lv in levels],
                    _threshold_text(threshold, levels),
                ]
            )
    return Table(
        f"Robustness — {sweep.label}: TAGP [°] per level ({unit})",
        [
            "algorithm",
            "tuning",
            "setting",
            "clean",
            *[_level_text(sweep, lv) for lv in levels],
            f"+{THRESHOLD_DEG:g}° at",
        ],
        rows,
        note=f"Mean over {trials_note(result.n_trials, result.n_trials_total)}; seed {result.seed}. "
        f"'+{THRESHOLD_DEG:g}° at': the level (interpolated) where the TAGP first exceeds the clean TAGP by "
        f"{THRESHOLD_DEG:g}°; '—' if it never does in the swept range. 6D: inclination. "
        f"{perturb.kind(sweep.kind).doc}.",
        stem="robustness_" + _stem(sweep),
    )


def threshold_table(result: RobustnessResult) -> Table:
    """Per algorithm (clean TAGP setting): the clean TAGP and the +1° level of every sweep."""
    sweeps = result.sweeps()
    labels = list(dict.fromkeys(c.label for c in result.curves))
    by = {(c.label, c.sweep): c for c in result.curves}
    rows: list[list[Cell]] = []
    for label in labels:
        first = next(c for c in result.curves if c.label == label)
        row: list[Cell] = [label + (" (6D, incl.)" if first.six_d else ""), _value(first, first.clean)]
        for s in sweeps:
            c = by.get((label, s))
            levels = [p.level for p in c.fixed] if c else []
            row.append(_threshold_text(c.threshold(), levels) if c else None)
        rows.append(row)
    return Table(
        f"Robustness — level at which TAGP exceeds the clean TAGP by {THRESHOLD_DEG:g}°",
        ["algorithm", "clean TAGP", *[sweep_label(s) for s in sweeps]],
        rows,
        note="At each algorithm's clean TAGP setting; "
        f"mean over {trials_note(result.n_trials, result.n_trials_total)}; "
        f"seed {result.seed}. '—': not reached in the swept range;",
        stem="robustness_thresholds",
    )


def _threshold_text(threshold: float | None, levels: list[float]) -> str:
    if threshold is None:
        return "—"
    if not np.isfinite(threshold):
        return "failed"
    return f"{threshold:.3g}"


def _level_text(sweep: Sweep, level: float) -> str:
    if perturb.kind(sweep.kind).harsher == "lower" and level == 0:
        return "off"
    return f"{level:g}"


def _stem(sweep: Sweep) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9._-]+", "_", sweep.label).strip("_")


def robustness_tables(result: RobustnessResult) -> list[Table]:
    return [threshold_table(result), *(sweep_table(result, s) for s in result.sweeps())]


def robustness_figures(result: RobustnessResult, palette: Palette) -> list[tuple[str, str, str, Figure]]:
    """(key, title, caption, figure) per sweep."""
    out = []
    for s in result.sweeps():
        curves = [c for c in result.curves if c.sweep == s]
        retuned = any(c.retuned for c in curves)
        out.append(
            (
                "robustness_" + _stem(s),
                f"Robustness — {s.label}",
                f"TAGP total, heading and inclination against the level of {perturb.kind(s.kind).doc} "
                f"(seed {result.seed}); solid: each algorithm at its clean TAGP setting"
                + ("; dashed: re-tuned at each level" if retuned else "")
                + ". 6D filters: inclination only.",
                figure_degradation(curves, palette),
            )
        )
    return out


def write_robustness(result: RobustnessResult, out_dir, formats: tuple[str, ...] = ("pdf", "svg", "png")) -> list:
    """Tables (Markdown, CSV, LaTeX) and figures of a result into ``out_dir``; returns the paths written."""
    from pathlib import Path

    from broadbench.errors import DataError
    from broadbench.reports.build import write_tables

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise DataError(
            f"cannot create the folder ({e.strerror})", where=str(out), hint="give another -o DIR"
        ) from None
    paths = [p for written in write_tables(robustness_tables(result), out).values() for p in written]
    palette = Palette(c.label for c in result.curves)
    for key, _, _, fig in robustness_figures(result, palette):
        with figure_style():
            for fmt in formats:
                paths.append(atomic_write(out / f"{key}.{fmt}", partial(fig.savefig, format=fmt)))
    return paths


def robustness_section(result: RobustnessResult, report, palette: Palette, formats: tuple[str, ...]):
    """The report's Robustness section: its figures into ``figures/``, its tables into ``tables/``
    (recorded in ``report``), returned as an HTML section."""
    from broadbench.reports.build import _save, write_tables
    from broadbench.reports.html import FigureBlock, Section

    fig_dir, tab_dir = report.out_dir / "figures", report.out_dir / "tables"
    blocks = []
    for key, title, caption, fig in robustness_figures(result, palette):
        paths, svg = _save(fig, fig_dir, key, formats)
        report.figures[key] = paths
        blocks.append(FigureBlock(key, title, caption, svg, float(fig.get_size_inches()[0])))
    tables = robustness_tables(result)
    report.tables.update(write_tables(tables, tab_dir))
    text = (
        f"Sensor faults added to the trials (broadbench.perturb, seed {result.seed}); each algorithm at its clean "
        "TAGP setting (the one in the leaderboard above) and, where the store holds a re-tuning grid, re-tuned "
        f"at each level. Mean over {trials_note(result.n_trials, result.n_trials_total)}."
    )
    return Section("robustness", "Robustness", text, tables, blocks)
