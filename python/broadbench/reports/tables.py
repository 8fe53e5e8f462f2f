"""The report's tables — leaderboard, per group, per trial — and their Markdown, CSV, LaTeX and HTML forms.

A :class:`Table` holds typed cells (text, degrees as floats, intervals) so that each format rounds
as it should: CSV keeps full precision for machines, the others show two decimals.
"""

from __future__ import annotations

import csv
import html
import io
import math
from dataclasses import dataclass, field

import numpy as np

from broadbench import trials_note
from broadbench.metrics import METRICS
from broadbench.reports.results import AlgorithmResult, common_trial_count, format_params
from broadbench.search.ranking import Ranking


@dataclass(frozen=True)
class Interval:
    lo: float
    hi: float


Cell = str | int | float | Interval | None


@dataclass(frozen=True)
class Table:
    """``digits``: decimals shown in Markdown, LaTeX and HTML; CSV keeps full precision."""

    title: str
    columns: list[str]
    rows: list[list[Cell]]
    note: str = ""
    digits: int = 2
    stem: str = field(default="table")

    def to_markdown(self) -> str:
        out = [
            f"**{self.title}**",
            "",
            "| " + " | ".join(self.columns) + " |",
            "|" + "|".join(":---" if i == 0 else "---:" for i in range(len(self.columns))) + "|",
        ]
        out += ["| " + " | ".join(_text(c, self.digits).replace("|", "\\|") for c in row) + " |" for row in self.rows]
        if self.note:
            out += ["", f"*{self.note}*"]
        return "\n".join(out) + "\n"

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        header: list[str] = []
        interval_cols = {i for i in range(len(self.columns)) if any(isinstance(r[i], Interval) for r in self.rows)}
        for i, c in enumerate(self.columns):
            header += [f"{c} lo", f"{c} hi"] if i in interval_cols else [c]
        writer.writerow(header)
        for row in self.rows:
            cells: list[str] = []
            for i, cell in enumerate(row):
                if i in interval_cols:
                    lo, hi = (cell.lo, cell.hi) if isinstance(cell, Interval) else (None, None)
                    cells += [_raw(lo), _raw(hi)]
                else:
                    cells.append(_raw(cell))
            writer.writerow(cells)
        return buf.getvalue()

    def to_latex(self) -> str:
        spec = "l" + "r" * (len(self.columns) - 1)
        lines = [
            r"\begin{table}",
            r"\centering",
            rf"\caption{{{_latex(self.title)}}}",
            rf"\begin{{tabular}}{{{spec}}}",
            r"\toprule",
            " & ".join(_latex(c) for c in self.columns) + r" \\",
            r"\midrule",
        ]
        lines += [" & ".join(_latex(_text(c, self.digits)) for c in row) + r" \\" for row in self.rows]
        lines.append(r"\bottomrule")
        lines.append(r"\end{tabular}")
        if self.note:
            lines.append(rf"\par\smallskip{{\footnotesize {_latex(self.note)}}}")
        lines.append(r"\end{table}")
        return "\n".join(lines) + "\n"

    def to_html(self) -> str:
        text = [all(isinstance(r[i], str) for r in self.rows) for i in range(len(self.columns))]
        head = "".join(
            ('<th class="text">' if t else "<th>") + f"{html.escape(c)}</th>"
            for c, t in zip(self.columns, text, strict=True)
        )
        body = "".join(
            "<tr>" + "".join(_td(c, self.digits, t) for c, t in zip(row, text, strict=True)) + "</tr>"
            for row in self.rows
        )
        caption = f"<caption>{html.escape(self.title)}</caption>"
        foot = f'<p class="note">{html.escape(self.note)}</p>' if self.note else ""
        return f"<table>{caption}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{foot}"


def _td(value: Cell, digits: int, text_column: bool) -> str:
    # Text (names, settings) reads left-aligned and may wrap; numbers stay right-aligned in one line.
    css = ' class="text"' if text_column else ""
    return f"<td{css}>{html.escape(_text(value, digits))}</td>"


def _is_missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _text(value: Cell, digits: int) -> str:
    if isinstance(value, Interval):
        if _is_missing(value.lo) or _is_missing(value.hi):
            return "—"
        return f"{value.lo:.{digits}f}–{value.hi:.{digits}f}"
    if _is_missing(value):
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _raw(value) -> str:
    if _is_missing(value):
        return ""
    return repr(value) if isinstance(value, float) else str(value)


_LATEX = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "°": r"$^\circ$",
    "—": "---",
    "–": "--",
    "−": "$-$",
    "±": r"$\pm$",
    "≥": r"$\geq$",
    "µ": r"$\mu$",
}


def _latex(text: str) -> str:
    return "".join(_LATEX.get(ch, ch) for ch in text)


# The three tables -------------------------------------------------------------------------------------------


def leaderboard_table(results: list[AlgorithmResult], ranking: Ranking | None = None) -> Table:
    """One row per algorithm, best TAGP first; with a :class:`~broadbench.search.ranking.Ranking` of the
    same results, also each one's bootstrap rank interval and whether it is statistically tied with the
    leader (not significantly different from the best mean rank)."""
    ordered = sorted(results, key=lambda r: (np.nan_to_num(r.tagp.total, nan=np.inf), r.label))
    tied = ranking.tied_with_leader() if ranking is not None else set()
    intervals = (
        dict(zip(ranking.labels, ranking.rank_interval, strict=True))
        if ranking is not None and ranking.rank_interval is not None
        else {}
    )

    def rank_cells(r: AlgorithmResult) -> list:
        if ranking is None:
            return []
        interval = intervals.get(r.label)
        return [
            Interval(*map(float, interval)) if interval is not None else None,
            ("yes" if r.label in tied else "no") if r.label in ranking.labels else "—",
        ]

    rows: list[list[Cell]] = [
        [
            r.algorithm,
            r.variant,
            format_params(r.tagp_params),
            r.tagp.total,
            r.tagp.heading,
            r.tagp.inclination,
            r.itop.total,
            r.cv_loto,
            r.cv_logo,
            Interval(*r.ci95),
            *rank_cells(r),
        ]
        for r in ordered
    ]
    n, total = common_trial_count(results)
    return Table(
        "Leaderboard: TAGP and ITOP (mean RMSE over trials)",
        [
            "algorithm",
            "variant",
            "TAGP setting",
            "TAGP total [°]",
            "TAGP heading [°]",
            "TAGP inclination [°]",
            "ITOP total [°]",
            "CV TAGP LOTO [°]",
            "CV TAGP LOGO [°]",
            "TAGP 95 % CI [°]",
            *(["rank (95 % interval)", "tied with leader"] if ranking is not None else []),
        ],
        rows,
        note=f"Mean over {trials_note(n, total)}. CV TAGP: the setting tuned on the other trials "
        "(LOTO: leave one trial out; LOGO: leave one group out) scored on the held-out ones. "
        "CI: percentile bootstrap over trials."
        + (
            " Rank interval: bootstrap over trials, settings re-tuned; tied with leader: not significantly "
            f"different from the best mean rank (Wilcoxon, Holm, α = {ranking.alpha:g})."
            if ranking is not None
            else ""
        )
        + _six_d_note(results),
        stem="leaderboard",
    )


def group_table(results: list[AlgorithmResult]) -> Table:
    """Per group and algorithm: present trials, mean RMSE at the TAGP setting and with per-trial optimal settings."""
    rows: list[list[Cell]] = []
    for g, (n, _, _) in results[0].groups().items():
        if n == 0:  # one line says it, instead of a row of dashes per algorithm
            rows.append([g, 0, "no present trial", *[None] * (2 * len(METRICS))])
            continue
        for r in results:
            _, tagp, itop = r.groups().get(g, (0, r.rmse(None), r.rmse(None)))  # NaN: shown as a dash
            rows.append([g, n, r.label, *(tagp[m] for m in METRICS), *(itop[m] for m in METRICS)])
    n, total = common_trial_count(results)
    return Table(
        "Per group: mean RMSE at the TAGP setting and with per-trial optimal settings",
        ["group", "trials", "algorithm"]
        + [f"TAGP {m.value} [°]" for m in METRICS]
        + [f"per-trial optimum {m.value} [°]" for m in METRICS],
        rows,
        note=f"Groups as in trials.json, each averaged over its present trials ({trials_note(n, total)}); "
        "— where no trial of the group is present." + _six_d_note(results),
        stem="groups",
    )


def trial_table(results: list[AlgorithmResult]) -> Table:
    """Per trial and algorithm: RMSE at the TAGP setting, and the trial's own best total RMSE and setting."""
    rows: list[list[Cell]] = []
    for t in results[0].summary["trials"]:
        for r in results:
            tagp, best, setting = r.trial(t)
            rows.append([t, r.label] + [tagp[m] for m in METRICS] + [best, format_params(setting)])
    n, total = common_trial_count(results)
    return Table(
        "Per trial: RMSE at the TAGP setting and at the trial's own best setting",
        ["trial", "algorithm"] + [f"TAGP {m.value} [°]" for m in METRICS] + ["own best [°]", "own best setting"],
        rows,
        note=f"{trials_note(n, total)}. Own best: the trial's smallest total RMSE over the stored settings "
        "(6D: inclination)." + _six_d_note(results),
        stem="trials",
    )


def _six_d_note(results: list[AlgorithmResult]) -> str:
    six = [r.label for r in results if r.six_d]
    if not six:
        return ""
    return (
        f" {', '.join(six)}: 6D (no magnetometer), heading relative to an arbitrary start, so heading and total "
        "errors are shown as — and its TAGP setting, CV and CI are tuned on the inclination error."
    )
