"""The paper's figures, drawn from stored results.

Every ``plot_*`` function draws on the ``Axes`` it is given and returns it, so it can be tested and
combined without files; the ``figure_*`` functions lay those out on a new ``Figure`` with the
report's style and the "N of 39 trials" note. Figures are created with ``matplotlib.figure.Figure``
(no pyplot), so drawing never touches global state or needs a display.
"""

from __future__ import annotations

import re

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from broadbench import trials_note
from broadbench.metrics import METRICS, Metric
from broadbench.quality import TrialStats, runs
from broadbench.reports.results import AlgorithmResult, common_trial_count
from broadbench.reports.style import (
    DOUBLE_COLUMN_IN,
    HATCH,
    LINESTYLE,
    METRIC_LABEL,
    MOTION_SHADE,
    NEUTRAL,
    SINGLE_COLUMN_IN,
    Palette,
    figure_style,
)
from broadbench.search.summary import format_setting

_METRIC_MARKER = {Metric.TOTAL: "o", Metric.HEADING: "^", Metric.INCLINATION: "s"}
_GREEK = {
    "alpha",
    "beta",
    "gamma",
    "delta",
    "epsilon",
    "zeta",
    "eta",
    "theta",
    "kappa",
    "lambda",
    "mu",
    "nu",
    "xi",
    "rho",
    "sigma",
    "tau",
    "phi",
    "chi",
    "psi",
    "omega",
}


def param_symbol(name: str) -> str:
    """Axis-label form of a parameter name: ``beta`` → β, ``Kp`` → K_p, ``tauAcc`` / ``tau_acc`` → τ_acc,
    ``c_a`` → c_a; anything else stays as it is."""

    def head(text: str) -> str | None:
        if text.lower() in _GREEK:
            return "\\" + text.lower()
        return text if len(text) == 1 else None

    if name.lower() in _GREEK:
        return rf"$\{name.lower()}$"
    first, sep, rest = name.partition("_")
    if sep and rest and head(first):
        subscript = rest.replace("_", r"\_")
        return rf"${head(first)}_\mathrm{{{subscript}}}$"
    for greek in sorted(_GREEK, key=len, reverse=True):
        if name.startswith(greek) and len(name) > len(greek) and name[len(greek)].isupper():
            return rf"$\{greek}_\mathrm{{{name[len(greek) :]}}}$"
    m = re.fullmatch(r"([A-Z])([a-z0-9]{1,2})", name)
    return rf"${m[1]}_\mathrm{{{m[2]}}}$" if m else name


def _param_axis(ax: Axes, axis: str, result: AlgorithmResult, name: str, values: np.ndarray) -> None:
    """Labels a parameter axis with symbol and unit, log-scaled where the parameter is searched in log space."""
    unit, scale = result.param_unit_scale(name)
    getattr(ax, f"set_{axis}label")(f"{param_symbol(name)} [{unit}]" if unit else param_symbol(name))
    if scale == "log" and np.all(values > 0):
        getattr(ax, f"set_{axis}scale")("log")


def _note(fig: Figure, n: int, total: int, title: str = "") -> None:
    # A suptitle, so constrained layout keeps room for it whatever else the figure holds.
    note = f"mean over {trials_note(n, total)}"
    if title:
        fig.suptitle(f"{title}\n{note}", x=0.0, ha="left", fontsize=8)
    else:
        fig.suptitle(note, x=0.0, ha="left", fontsize=6, color="#555555")


# Figure 8 ------------------------------------------------------------------------------------------------------


def plot_parameter_curve(ax: Axes, result: AlgorithmResult, color: str) -> Axes:
    """Figure 8a: mean RMSE of the three metrics against a single parameter; the optimum of each marked,
    the TAGP setting (the total-error optimum) as a star."""
    settings, mean = result.mean_curve()
    (name,) = result.param_names
    # Only the varied parameter differs between settings, so sorting by it orders the curve.
    x = np.array([s[name] for s in settings])
    order = np.argsort(x)
    x, mean = x[order], mean[order]
    symbol = param_symbol(name)
    handles = []
    for k, metric in enumerate(METRICS):
        ax.plot(x, mean[:, k], LINESTYLE[metric], color=color)
        params, value = result.objective(metric)
        label = METRIC_LABEL[metric]
        if name in params and np.isfinite(value):
            primary = metric is result.primary
            ax.plot(
                params[name],
                value,
                "*" if primary else "o",
                color=color,
                markeredgecolor="black",
                markeredgewidth=0.6,
                markersize=9 if primary else 5,
                zorder=5,
            )
            label += f": min {value:.2f}° at {symbol} = {params[name]:g}" + (
                " (TAGP)" if metric is Metric.TOTAL else ""
            )
        elif not result.meaningful(metric):
            label += ": — (6D: heading not observable)"
        handles.append(Line2D([], [], color=color, linestyle=LINESTYLE[metric], label=label))
    finite = mean[np.isfinite(mean)]
    if finite.size:
        best = [result.objective(m)[1] for m in METRICS]
        top = np.nanmax(finite)
        # The error grows steeply for small parameters; cap the axis so the minima stay readable.
        cap = 3.0 * max(v for v in [*best, float(np.nanmin(finite))] if np.isfinite(v))
        ax.set_ylim(0, min(top * 1.05, cap))
    _param_axis(ax, "x", result, name, x)
    ax.set_ylabel("mean RMSE [°]")
    ax.set_title(_optimum_title(result))
    # Below the axes: the curves rise steeply at both ends and a legend inside would cover them.
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.2), handlelength=2.5)
    return ax


def plot_parameter_map(ax: Axes, result: AlgorithmResult, cmap: str = "viridis") -> Axes:
    """Figure 8b: mean total RMSE over two parameters as a heat map with contours; TAGP as a star."""
    settings, mean = result.mean_curve()
    x_name, y_name = result.param_names[:2]
    x = np.array([s[x_name] for s in settings])
    y = np.array([s[y_name] for s in settings])
    metric = result.primary
    z = mean[:, METRICS.index(metric)]
    xs, ys = np.unique(x), np.unique(y)
    finite = z[np.isfinite(z)]
    vmin = float(finite.min()) if finite.size else 0.0
    # Colour the valley, not the far-off corners: saturate at twice the optimum.
    vmax = float(min(finite.max(), 2.0 * vmin)) if finite.size else 1.0
    if len(xs) * len(ys) == len(z):
        grid = np.full((len(ys), len(xs)), np.nan)
        grid[np.searchsorted(ys, y), np.searchsorted(xs, x)] = z
        mesh: Collection = ax.pcolormesh(
            xs, ys, grid, shading="nearest", cmap=cmap, vmin=vmin, vmax=vmax, rasterized=True
        )
        if len(xs) > 1 and len(ys) > 1 and finite.size:
            # Contours a few per cent above the optimum show how flat the valley around TAGP is.
            levels = vmin * (1 + np.array([0.02, 0.05, 0.1, 0.2, 0.4, 0.7]))
            levels = levels[levels < vmax]
            contours = ax.contour(xs, ys, grid, levels=levels, colors="white", linewidths=0.5)
            ax.clabel(contours, fmt="%.1f", fontsize=5)
    else:  # scattered settings from a continuous optimizer
        mesh = ax.scatter(x, y, c=z, cmap=cmap, vmin=vmin, vmax=vmax, s=8)
    ax.figure.colorbar(
        mesh,
        ax=ax,
        label=f"mean {METRIC_LABEL[metric]} RMSE [°]",
        extend="max" if finite.size and finite.max() > vmax else "neither",
    )
    params, _value = result.objective(metric)
    if x_name in params and y_name in params:  # the title gives its value; a legend would hide cells
        ax.plot(
            params[x_name],
            params[y_name],
            "*",
            color="white",
            markeredgecolor="black",
            markersize=11,
            markeredgewidth=0.7,
        )
    _param_axis(ax, "x", result, x_name, xs)
    _param_axis(ax, "y", result, y_name, ys)
    ax.grid(False)
    ax.set_title(_optimum_title(result))
    return ax


def _optimum_title(result: AlgorithmResult) -> str:
    """Names only the plotted parameters; the full setting is in the leaderboard."""
    shown = result.param_names
    if result.six_d:
        params, value = result.objective(Metric.INCLINATION)
        what = f"(6D): inclination optimum {value:.2f}°"
    else:
        params, value = result.tagp_params, result.tagp.total
        what = f"TAGP {value:.2f}°"
    return f"{result.label} ★ {what} at {format_setting({k: v for k, v in params.items() if k in shown})}"


def plot_parameter_profile(ax: Axes, result: AlgorithmResult, name: str, color: str) -> Axes:
    """Figure 8 for three or more parameters, one per panel: for each stored value of ``name``, the best
    mean RMSE over all stored settings with that value (the other parameters at their best), per metric."""
    settings, mean = result.mean_curve()
    values = np.array([s[name] for s in settings])
    xs = np.unique(values)
    with np.errstate(invalid="ignore"):
        profile = np.array(
            [
                np.nanmin(np.where((values == v)[:, None], mean, np.nan), axis=0)
                if np.isfinite(mean[values == v]).any()
                else np.full(3, np.nan)
                for v in xs
            ]
        )
    # Marks, no lines: settings from an optimiser or a sweep are not neighbours, a line would invent a curve.
    for k, metric in enumerate(METRICS):
        ax.plot(
            xs,
            profile[:, k],
            linestyle="none",
            color=color,
            marker=_METRIC_MARKER[metric],
            markersize=3.5,
            fillstyle="full" if metric is Metric.TOTAL else "none",
            label=METRIC_LABEL[metric],
        )
    params, value = result.objective(result.primary)
    if name in params:
        ax.plot(
            params[name], value, "*", color=color, markeredgecolor="black", markeredgewidth=0.6, markersize=9, zorder=5
        )
    finite = profile[np.isfinite(profile)]
    if finite.size and np.isfinite(value):
        ax.set_ylim(0, min(float(finite.max()) * 1.05, 4.0 * value))
    _param_axis(ax, "x", result, name, xs)
    ax.set_ylabel("best mean RMSE [°]")
    return ax


def figure_parameter(result: AlgorithmResult, palette: Palette) -> Figure:
    names = result.param_names
    color = palette[result.label]
    with figure_style():
        if len(names) > 2:
            return _figure_profiles(result, color)
        one = len(names) == 1
        fig = Figure(figsize=(SINGLE_COLUMN_IN, 3.2 if one else 2.6))
        ax = fig.add_subplot()
        if one:
            plot_parameter_curve(ax, result, color)
        else:
            plot_parameter_map(ax, result)
        _note(fig, result.n_trials, result.n_trials_total)
    return fig


def _figure_profiles(result: AlgorithmResult, color: str) -> Figure:
    names = result.param_names
    cols = min(len(names), 4)
    rows = -(-len(names) // cols)
    fig = Figure(figsize=(DOUBLE_COLUMN_IN, 0.8 + 1.9 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, name in zip(axes, names, strict=False):  # the last row can have spare axes, hidden below
        plot_parameter_profile(ax, result, name, color)
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    what = "inclination optimum" if result.six_d else "TAGP"
    # The full setting of a many-parameter optimum is too long for a title; the leaderboard has it.
    _note(
        fig,
        result.n_trials,
        result.n_trials_total,
        f"{result.label} ★ {what} {result.objective(result.primary)[1]:.2f}° (its setting: see the leaderboard)",
    )
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=3)
    return fig


# Figure 9 ------------------------------------------------------------------------------------------------------


def _group_label(name: str, n: int) -> str:
    return f"{name.replace('_', ' ')} ({n})" if n else f"{name.replace('_', ' ')} (none present)"


def plot_group_errors(
    ax: Axes, results: list[AlgorithmResult], metric: Metric, palette: Palette, *, show_labels: bool = True
) -> Axes:
    """Figure 9, one metric: per group the mean RMSE at the TAGP setting (bars) and with each trial at
    its own optimal setting (black dots, ITOP-style); groups top to bottom in trials.json order."""
    names = list(results[0].groups())
    n_alg = len(results)
    height = 0.8 / n_alg
    positions = np.arange(len(names))
    for j, r in enumerate(results):
        groups = r.groups()
        offset = (j - (n_alg - 1) / 2) * height
        tagp = np.array([groups[g][1][metric] if g in groups else np.nan for g in names])
        itop = np.array([groups[g][2][metric] if g in groups else np.nan for g in names])
        ax.barh(positions + offset, tagp, height=height * 0.92, color=palette[r.label], label=r.label)
        # White with a black rim (the paper's dots are black): visible on every bar colour, black included.
        ax.plot(
            itop,
            positions + offset,
            "o",
            markerfacecolor="white",
            markeredgecolor="black",
            markersize=3,
            markeredgewidth=0.6,
            linestyle="",
        )
    counts = {g: n for g, (n, _, _) in results[0].groups().items()}
    ax.set_yticks(positions)
    if show_labels:
        ax.set_yticklabels([_group_label(g, counts[g]) for g in names])
        for tick, g in zip(ax.get_yticklabels(), names, strict=True):
            if counts[g] == 0:
                tick.set_color("#999999")
    # An explicit range, not invert_yaxis(): that toggles, and the panels share their y axis.
    ax.set_ylim(len(names) - 0.5, -0.5)
    ax.set_xlabel(f"{METRIC_LABEL[metric]} RMSE [°]")
    ax.grid(axis="y", visible=False)
    return ax


def plot_group_difference(ax: Axes, a: AlgorithmResult, b: AlgorithmResult, *, show_labels: bool = False) -> Axes:
    """Figure 9's centre lines: per group the TAGP-setting RMSE of ``a`` minus that of ``b`` for the three
    metrics (negative: ``a`` is better)."""
    ga, gb = a.groups(), b.groups()
    names = list(ga)
    positions = np.arange(len(names))
    height = 0.8 / len(METRICS)
    for k, metric in enumerate(METRICS):
        diff = np.array([ga[g][1][metric] - gb[g][1][metric] if g in gb else np.nan for g in names])
        ax.barh(
            positions + (k - 1) * height,
            diff,
            height=height * 0.92,
            color="white",
            edgecolor=NEUTRAL,
            hatch=HATCH[metric],
            linewidth=0.6,
            label=METRIC_LABEL[metric],
        )
    ax.axvline(0, color="black", linewidth=0.6)
    ax.set_yticks(positions)
    if show_labels:
        ax.set_yticklabels([_group_label(g, ga[g][0]) for g in names])
    ax.set_ylim(len(names) - 0.5, -0.5)
    ax.set_title(f"{a.label} − {b.label}\n(< 0: {a.label} better)")
    ax.set_xlabel("difference [°]")
    ax.grid(axis="y", visible=False)
    return ax


def figure_groups(
    results: list[AlgorithmResult], palette: Palette, pair: tuple[AlgorithmResult, AlgorithmResult] | None = None
) -> Figure:
    n_groups = len(results[0].groups())
    with figure_style():
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 1.2 + 0.09 * n_groups * max(2, len(results))))
        axes = fig.subplots(1, 3 + (pair is not None), sharey=True)
        for k, (ax, metric) in enumerate(zip(axes, METRICS, strict=False)):  # a 4th axis is the pair panel
            plot_group_errors(ax, results, metric, palette, show_labels=k == 0)
        handles: list[Artist] = [Patch(color=palette[r.label], label=f"{r.label} at TAGP") for r in results]
        handles.append(
            Line2D(
                [],
                [],
                marker="o",
                markerfacecolor="white",
                markeredgecolor="black",
                linestyle="",
                markersize=3.5,
                markeredgewidth=0.6,
                label="per-trial optimal settings",
            )
        )
        if pair is not None:
            plot_group_difference(axes[3], *pair)
            handles += [
                Patch(facecolor="white", edgecolor=NEUTRAL, hatch=HATCH[m], label=f"difference, {METRIC_LABEL[m]}")
                for m in METRICS
            ]
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4))
        n, total = common_trial_count(results)
        _note(fig, n, total)
    return fig


def _tick(r: AlgorithmResult) -> str:
    """6D algorithms say why their total and heading numbers are missing."""
    return f"{r.label}\n(6D: inclination only)" if r.six_d else r.label


# Figure 10 -----------------------------------------------------------------------------------------------------


def plot_tagp(ax: Axes, results: list[AlgorithmResult], palette: Palette) -> Axes:
    """Figure 10: TAGP of every algorithm, total beside its heading and inclination parts, best first."""
    ordered = sorted(results, key=lambda r: (np.nan_to_num(r.tagp.total, nan=np.inf), r.label))
    width = 0.8 / len(METRICS)
    for i, r in enumerate(ordered):
        for k, metric in enumerate(METRICS):
            value = r.tagp[metric]
            x = i + (k - 1) * width
            solid = metric is Metric.TOTAL
            ax.bar(
                x,
                value,
                width=width * 0.92,
                color=palette[r.label] if solid else "white",
                edgecolor=palette[r.label],
                hatch=HATCH[metric],
                linewidth=0.8,
            )
            if np.isfinite(value):
                ax.annotate(
                    f"{value:.2f}",
                    (x, value),
                    textcoords="offset points",
                    xytext=(0, 1.5),
                    ha="center",
                    va="bottom",
                    fontsize=5.5,
                )
    ax.set_xticks(np.arange(len(ordered)))
    ax.set_xticklabels(
        [_tick(r) for r in ordered],
        rotation=30 if len(ordered) > 4 else 0,
        ha="right" if len(ordered) > 4 else "center",
    )
    ax.set_ylabel("TAGP: mean RMSE [°]")
    ax.grid(axis="x", visible=False)
    ax.legend(
        handles=[
            Patch(
                facecolor=NEUTRAL if m is Metric.TOTAL else "white",
                edgecolor=NEUTRAL,
                hatch=HATCH[m],
                label=METRIC_LABEL[m],
            )
            for m in METRICS
        ],
        loc="lower center",
        bbox_to_anchor=(0.5, 1.0),
        ncols=3,
    )  # above: bars of any height stay clear
    ax.margins(y=0.08)
    return ax


def figure_tagp(results: list[AlgorithmResult], palette: Palette) -> Figure:
    with figure_style():
        fig = Figure(figsize=(max(SINGLE_COLUMN_IN, 0.9 + 0.75 * len(results)), 2.4))
        plot_tagp(fig.add_subplot(), results, palette)
        _note(fig, *common_trial_count(results))
    return fig


# Generalization ------------------------------------------------------------------------------------------------


def _generalization_handles() -> list[Line2D]:
    return [
        Line2D([], [], marker="o", color=NEUTRAL, linestyle="", label="TAGP ± bootstrap 95 % CI"),
        Line2D(
            [],
            [],
            marker="s",
            markerfacecolor="white",
            markeredgecolor=NEUTRAL,
            linestyle="",
            label="CV: leave one trial out",
        ),
        Line2D(
            [],
            [],
            marker="D",
            markerfacecolor="white",
            markeredgecolor=NEUTRAL,
            linestyle="",
            label="CV: leave one group out",
        ),
        Line2D(
            [],
            [],
            marker="o",
            markerfacecolor="white",
            markeredgecolor="black",
            markersize=3.5,
            markeredgewidth=0.6,
            linestyle="",
            label="ITOP (per-trial optimal settings)",
        ),
    ]


def plot_generalization(ax: Axes, results: list[AlgorithmResult], palette: Palette, *, legend: bool = True) -> Axes:
    """TAGP (with its bootstrap 95 % CI over trials) against cross-validated TAGP: tuned on the other trials
    (leave one trial out) or the other groups (leave one group out); ITOP as the lower bound."""
    ordered = sorted(results, key=lambda r: (r.six_d, r.tagp[r.primary], r.label))
    for i, r in enumerate(ordered):
        color = palette[r.label]
        lo, hi = r.ci95
        tagp = r.tagp[r.primary]
        yerr = np.array([[tagp - lo], [hi - tagp]]) if np.isfinite(lo) and np.isfinite(hi) else None
        ax.errorbar(i - 0.15, tagp, yerr=yerr, fmt="o", color=color, capsize=2.5, markersize=5, elinewidth=1)
        ax.plot(
            i + 0.0, r.cv_loto, "s", markerfacecolor="white", markeredgecolor=color, markersize=5, markeredgewidth=1.1
        )
        ax.plot(
            i + 0.15,
            r.cv_logo,
            "D",
            markerfacecolor="white",
            markeredgecolor=color,
            markersize=4.5,
            markeredgewidth=1.1,
        )
        ax.plot(
            i - 0.3,
            r.itop[r.primary],
            "o",
            markerfacecolor="white",
            markeredgecolor="black",
            markersize=3.5,
            markeredgewidth=0.6,
        )
    ax.set_xticks(np.arange(len(ordered)))
    ax.set_xticklabels(
        [_tick(r) for r in ordered],
        rotation=30 if len(ordered) > 4 else 0,
        ha="right" if len(ordered) > 4 else "center",
    )
    ax.set_xlim(-0.6, len(ordered) - 0.4)
    ax.set_ylabel("mean total RMSE [°]" if not any(r.six_d for r in ordered) else "mean RMSE [°] (6D: inclination)")
    ax.grid(axis="x", visible=False)
    if legend:
        ax.legend(handles=_generalization_handles(), loc="best")
    ax.margins(y=0.1)
    return ax


def figure_generalization(results: list[AlgorithmResult], palette: Palette) -> Figure:
    with figure_style():
        fig = Figure(figsize=(max(SINGLE_COLUMN_IN, 0.9 + 0.75 * len(results)), 3.0))
        plot_generalization(fig.add_subplot(), results, palette, legend=False)
        # Below the axes and their (possibly rotated) labels: whiskers may reach any height.
        fig.legend(handles=_generalization_handles(), loc="outside lower center", ncols=2)
        _note(fig, *common_trial_count(results))
    return fig


# Figure 4 ------------------------------------------------------------------------------------------------------

_KIND_STYLE = {"slow": ("o", "#0072B2"), "fast": ("^", "#D55E00"), "disturbed": ("s", "#009E73")}
_KIND_LABEL = {"slow": "undisturbed slow", "fast": "undisturbed fast", "disturbed": "disturbed"}


def motion_kind(groups) -> str:
    """Figure 4's three classes: disturbed trials (medium speed) apart, the others by speed."""
    groups = set(groups)
    return "disturbed" if "disturbed" in groups else "fast" if "fast" in groups else "slow"


def plot_motion_characteristics(ax: Axes, stats: list[TrialStats], *, annotate: bool = True) -> Axes:
    """Figure 4: RMS angular-rate norm against RMS |acc| − 9.81 m/s² during motion, one mark per trial
    (:func:`broadbench.quality.trial_stats`)."""
    for kind, (marker, color) in _KIND_STYLE.items():
        pts = [st for st in stats if motion_kind(st.groups) == kind]
        if pts:
            ax.scatter(
                [st.gyr_rms_dps for st in pts],
                [st.acc_rms for st in pts],
                marker=marker,
                s=18,
                facecolor=color,
                edgecolor="black",
                linewidth=0.4,
                alpha=0.9,
                label=f"{_KIND_LABEL[kind]} ({len(pts)})",
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    _plain_log_ticks(ax.xaxis, (10, 20, 30, 50, 100, 200, 300, 500, 1000))
    _plain_log_ticks(ax.yaxis, (0.2, 0.5, 1, 2, 5, 10, 20, 50))
    if annotate:
        _label_points(ax, [(st.gyr_rms_dps, st.acc_rms, st.name.split("_", 1)[0]) for st in stats])
    ax.set_xlabel("RMS of angular rate norm [°/s]")
    ax.set_ylabel("RMS of |acc| − 9.81 m/s² [m/s²]")
    ax.legend(loc="upper left")
    return ax


def _plain_log_ticks(axis, ticks) -> None:
    from matplotlib.ticker import FixedLocator, NullFormatter, StrMethodFormatter

    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(StrMethodFormatter("{x:g}"))
    axis.set_minor_formatter(NullFormatter())


def _label_points(ax: Axes, points: list[tuple[float, float, str]]) -> None:
    """Small labels beside points, each at the first of a few spots clear of other points and labels."""
    ax.autoscale_view()
    to_pt = 72 / ax.figure.dpi
    markers = [ax.transData.transform((x, y)) * to_pt for x, y, _ in points]
    labels: list[np.ndarray] = []
    spots = ((3, 2), (3, -7), (-10, 2), (-10, -7), (3, 7), (-10, 7), (3, -12))
    for (x, y, text), own in zip(points, markers, strict=True):
        for dx, dy in spots:
            centre = own + np.array((dx + 3.5, dy + 2))  # a two-digit label is ~7 × 4 pt
            clear_of_markers = all(
                abs(centre[0] - m[0]) > 6 or abs(centre[1] - m[1]) > 4.5 for m in markers if m is not own
            )
            clear_of_labels = all(abs(centre[0] - c[0]) > 8 or abs(centre[1] - c[1]) > 5 for c in labels)
            if clear_of_markers and clear_of_labels:
                break
        labels.append(centre)
        ax.annotate(text, (x, y), textcoords="offset points", xytext=(dx, dy), fontsize=5, color="#444444")


def figure_dataset(stats: list[TrialStats], n_total: int) -> Figure:
    with figure_style():
        fig = Figure(figsize=(SINGLE_COLUMN_IN, 2.8))
        plot_motion_characteristics(fig.add_subplot(), stats)
        fig.suptitle(
            f"motion phases of {trials_note(len(stats), n_total)}", x=0.0, ha="left", fontsize=6, color="#555555"
        )
    return fig


# Per-trial error over time -------------------------------------------------------------------------------------


def plot_error_timeseries(
    ax: Axes, time_s: np.ndarray, error_deg: np.ndarray, movement: np.ndarray, rate: float, metric: Metric, color: str
) -> Axes:
    """One error angle over time, motion phases shaded (only those count for the RMSE)."""
    for start, stop in runs(movement):
        ax.axvspan(start / rate, stop / rate, color=MOTION_SHADE, linewidth=0, zorder=0)
    # Rasterized: a trial has ~10⁵ samples, far too many vector segments for a light PDF/SVG.
    ax.plot(time_s, error_deg, color=color, linewidth=0.7, rasterized=True)
    counted = np.asarray(movement, bool) & np.isfinite(error_deg)
    rmse = float(np.sqrt(np.mean(error_deg[counted] ** 2))) if counted.any() else float("nan")
    symbol = {Metric.TOTAL: "e", Metric.HEADING: r"e_\mathrm{h}", Metric.INCLINATION: r"e_\mathrm{i}"}[Metric(metric)]
    ax.set_ylabel(f"${symbol}$ [°]")
    ax.text(
        0.995,
        0.95,
        f"{METRIC_LABEL[Metric(metric)]} RMSE {rmse:.2f}° (motion)",
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=6.5,
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1},
    )
    ax.set_ylim(bottom=0)
    ax.set_xlim(time_s[0], time_s[-1])
    return ax


def figure_trial_errors(
    trial, angles_rad: np.ndarray, label: str, params: dict[str, float], color: str, *, six_d: bool = False
) -> Figure:
    """e(t), e_h(t), e_i(t) of one trial, stacked, with motion phases shaded; for a 6D estimate the
    heading and total panels are greyed and say why they mean nothing."""
    time_s = np.arange(len(angles_rad)) / trial.rate
    degrees = np.rad2deg(angles_rad)
    with figure_style():
        # Fixed margins instead of the constrained layout: a report draws ~100 of these alike, and the
        # layout's extra passes over every tick label were a fifth of each drawing.
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 4.2), layout="none")  # type: ignore[arg-type]  # documented; the stub lacks it
        fig.subplots_adjust(left=0.075, right=0.995, bottom=0.1, top=0.93, hspace=0.12)
        axes = fig.subplots(3, 1, sharex=True)
        for k, (ax, metric) in enumerate(zip(axes, METRICS, strict=True)):
            meaningless = six_d and metric is not Metric.INCLINATION
            plot_error_timeseries(
                ax, time_s, degrees[:, k], trial.movement, trial.rate, metric, NEUTRAL if meaningless else color
            )
            if meaningless:
                ax.text(
                    0.005,
                    0.95,
                    "6D: no magnetometer, heading not observable (it drifts from its start)",
                    transform=ax.transAxes,
                    ha="left",
                    va="top",
                    fontsize=6.5,
                    color="#8a4b00",
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1},
                )
        axes[-1].set_xlabel("time [s]")
        axes[0].set_title(f"trial {trial.name} — {label} ({format_setting(params)}); shaded: motion phases", loc="left")
    return fig
