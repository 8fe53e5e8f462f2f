"""Figures and tables of the ranking statistics (``broadbench rank``): the critical-difference diagram,
the bootstrap rank distribution and the per-group mean ranks. Each ``plot_*`` draws on the ``Axes`` it
is given and returns it. Colour means algorithm, as everywhere in a report; the heat map, which has
no algorithm per cell, uses grey levels with the numbers written in."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from broadbench import trials_note
from broadbench.reports.style import DOUBLE_COLUMN_IN, NEUTRAL, SINGLE_COLUMN_IN, Palette, figure_style
from broadbench.reports.tables import Cell, Interval, Table
from broadbench.search.ranking import Ranking, RankStudy

_AT = {"tagp": "TAGP setting", "itop": "per-trial optimum", "cv": "held-out (leave-one-trial-out) setting"}


def _caption(r: Ranking, n_total: int) -> str:
    return f"{r.metric.value} RMSE at the {_AT[r.at]}; {trials_note(len(r.trial_names), n_total)}"


def plot_critical_difference(ax: Axes, r: Ranking, palette: Palette) -> Axes:
    """Mean ranks on an axis (best at the left), each algorithm labelled on its side, and a bar under
    every group whose members do not differ significantly (Wilcoxon signed-rank, Holm, α)."""
    k = len(r.labels)
    mean = dict(zip(r.labels, r.mean_rank, strict=True))
    order = r.order
    half = (k + 1) // 2
    ax.set_xlim(0.5, k + 0.5)
    ax.set_xticks(np.arange(1, k + 1))
    ax.xaxis.set_ticks_position("top")
    ax.tick_params(axis="x", length=3, pad=1)
    for side in ("left", "right", "bottom"):
        ax.spines[side].set_visible(False)
    ax.set_yticks([])
    ax.grid(False)
    step = 1.0
    ax.set_ylim(-(half + 0.6) * step, 0.2)
    ax.axhline(0, color="black", linewidth=0.8)
    for i, label in enumerate(order):
        x = mean[label]
        left = i < half  # the better half is labelled on the rank-1 side
        row = (i if left else k - 1 - i) + 1
        y = -row * step
        end = 0.5 if left else k + 0.5
        color = palette[label]
        ax.plot([x, x, end], [0, y, y], color=color, linewidth=0.9, solid_capstyle="butt")
        ax.annotate(
            f"{label} ({x:.2f})",
            (end, y),
            xytext=(-2 if left else 2, 0),
            textcoords="offset points",
            ha="right" if left else "left",
            va="center",
            fontsize=6.5,
            color=color,
        )
    for g, group in enumerate(r.groups):
        xs = [mean[label] for label in group]
        y = -0.35 - 0.3 * g
        ax.plot([min(xs) - 0.05, max(xs) + 0.05], [y, y], color="black", linewidth=2.2, solid_capstyle="round")
    ax.set_title(f"mean rank (1 = best); bars: no significant difference at α = {r.alpha:g}", fontsize=7, pad=14)
    return ax


def plot_rank_distribution(ax: Axes, r: Ranking, palette: Palette) -> Axes:
    """How often each algorithm takes each rank over the bootstrap resamples (area ∝ frequency), with its
    95 % rank interval as a line."""
    if r.rank_counts is None or r.rank_interval is None:
        raise ValueError("the ranking has no bootstrap rank distribution (n_bootstrap = 0)")
    order = r.order
    index = {label: i for i, label in enumerate(r.labels)}
    k = len(order)
    for y, label in enumerate(order):
        i = index[label]
        freq = r.rank_counts[i] / max(r.n_bootstrap, 1)
        ranks = np.arange(1, k + 1)
        shown = freq > 0
        lo, hi = r.rank_interval[i]
        ax.plot([lo, hi], [y, y], color=palette[label], linewidth=1.0, alpha=0.6)
        ax.scatter(ranks[shown], np.full(shown.sum(), y), s=160 * freq[shown], color=palette[label], zorder=3)
    ax.set_yticks(np.arange(k))
    ax.set_yticklabels(order)
    ax.invert_yaxis()
    ax.set_xticks(np.arange(1, k + 1))
    ax.set_xlim(0.4, k + 0.6)
    ax.set_xlabel("rank in the bootstrap resamples (1 = best)")
    ax.set_title(f"{r.n_bootstrap} resamples of the trials, settings re-tuned; line: 95 % interval", fontsize=7)
    return ax


def plot_group_ranks(ax: Axes, study: RankStudy) -> Axes:
    """Mean rank of each algorithm (columns) within each trial group (rows), in grey levels; a group too
    small for any test to reach α is marked with †."""
    assert study.overall is not None
    order = study.overall.order
    names = list(study.groups)
    k = len(order)
    table = np.full((len(names), k), np.nan)
    for g, name in enumerate(names):
        gr = study.groups[name]
        mean = dict(zip(gr.labels, gr.mean_rank, strict=True))
        table[g] = [mean.get(label, np.nan) for label in order]
    ax.imshow(table, cmap="Greys", vmin=1, vmax=max(k, 2) + 1, aspect="auto")
    for g in range(len(names)):
        for a in range(k):
            if np.isfinite(table[g, a]):
                dark = table[g, a] > 0.55 * (k + 1)
                ax.text(a, g, f"{table[g, a]:.1f}", ha="center", va="center", fontsize=5.5,
                        color="white" if dark else "black")  # fmt: skip
    ax.set_xticks(np.arange(k))
    ax.set_xticklabels(order, rotation=35, ha="right")
    small = [any(n.startswith("too few trials") for n in study.groups[name].notes) for name in names]
    ax.set_yticks(np.arange(len(names)))
    ax.set_yticklabels(
        [
            f"{name} ({len(study.groups[name].trial_names)}){' †' if s else ''}"
            for name, s in zip(names, small, strict=True)
        ]
    )
    ax.grid(False)
    ax.set_title("mean rank per group (trials); † too few trials for a significant difference", fontsize=7)
    return ax


def figure_critical_difference(r: Ranking, palette: Palette, n_total: int) -> Figure:
    with figure_style():
        k = len(r.labels)
        fig = Figure(figsize=(DOUBLE_COLUMN_IN if k > 6 else SINGLE_COLUMN_IN * 1.4, 1.1 + 0.17 * k))
        plot_critical_difference(fig.add_subplot(), r, palette)
        fig.suptitle(_caption(r, n_total), x=0.0, ha="left", fontsize=6, color="#555555")
    return fig


def figure_rank_distribution(r: Ranking, palette: Palette, n_total: int) -> Figure:
    with figure_style():
        fig = Figure(figsize=(SINGLE_COLUMN_IN * 1.4, 0.9 + 0.22 * len(r.labels)))
        plot_rank_distribution(fig.add_subplot(), r, palette)
        fig.suptitle(_caption(r, n_total), x=0.0, ha="left", fontsize=6, color="#555555")
    return fig


def figure_group_ranks(study: RankStudy) -> Figure:
    assert study.overall is not None
    with figure_style():
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 1.4 + 0.2 * len(study.groups)))
        plot_group_ranks(fig.add_subplot(), study)
        fig.suptitle(_caption(study.overall, study.n_trials_total), x=0.0, ha="left", fontsize=6, color=NEUTRAL)
    return fig


def _p(p: float | None) -> str:
    return "—" if p is None else f"{p:.2g}"


def rank_table(r: Ranking, n_total: int, title: str = "Ranking") -> Table:
    """One row per algorithm in mean-rank order: mean rank, rank interval, P(1st), mean RMSE, failures, group."""
    index = {label: i for i, label in enumerate(r.labels)}
    tied = r.tied_with_leader()
    letters = {label: "".join(chr(97 + g) for g, grp in enumerate(r.groups) if label in grp) for label in r.labels}
    rows: list[list[Cell]] = []
    for label in r.order:
        i = index[label]
        finite = r.values_deg[i][np.isfinite(r.values_deg[i])]
        interval = None if r.rank_interval is None else Interval(*map(float, r.rank_interval[i]))
        first = None if r.rank_counts is None else float(r.rank_counts[i, 0] / max(r.n_bootstrap, 1))
        rows.append(
            [
                label,
                float(r.mean_rank[i]),
                interval,
                first,
                float(finite.mean()) if finite.size else None,
                int(r.n_failed[i]),
                letters[label] or "—",
                "yes" if label in tied else "no",
            ]
        )
    f = r.friedman
    friedman = "—" if f["p"] is None else f"χ²({f['df']}) = {f['statistic']:.2f}, p = {f['p']:.3g}"
    return Table(
        title,
        [
            "algorithm",
            "mean rank",
            "rank 95 %",
            "P(rank 1)",
            f"{r.metric.value} RMSE [°]",
            "failed",
            "group",
            "tied with leader",
        ],
        rows,
        note=f"{_caption(r, n_total)}. Friedman {friedman}. Same letter: no significant difference "
        f"(Wilcoxon signed-rank, Holm, α = {r.alpha:g}).",
        stem="ranking",
    )


def group_rank_table(study: RankStudy) -> Table:
    """Mean rank of every algorithm within each group, with the group's Friedman p and best algorithm."""
    assert study.overall is not None
    order = study.overall.order
    rows: list[list[Cell]] = []
    for name, gr in study.groups.items():
        mean = dict(zip(gr.labels, gr.mean_rank, strict=True))
        small = any(n.startswith("too few trials") for n in gr.notes)
        row: list[Cell] = [name, len(gr.trial_names), _p(gr.friedman["p"]), gr.order[0], "yes" if small else "no"]
        rows.append(row + [float(mean[label]) for label in order])
    return Table(
        "Mean rank per trial group",
        ["group", "trials", "Friedman p", "best", "too few trials", *order],
        rows,
        note=_caption(study.overall, study.n_trials_total),
        stem="ranking_groups",
    )


def study_of(results, *, seed: int = 0, n_bootstrap: int = 1000) -> RankStudy | None:
    """The ranking statistics of a report's results (those with a stored grid), or None for fewer than two."""
    from broadbench.search.ranking import RankEntry, rank_study

    entries = [RankEntry(r.label, r.grid, bool(r.six_d)) for r in results if r.grid is not None]
    if len(entries) < 2:
        return None
    return rank_study(
        entries,
        group_names=list(results[0].summary.get("groups") or ()) or None,
        n_bootstrap=n_bootstrap,
        seed=seed,
        n_trials_total=results[0].n_trials_total,
    )
