"""``broadbench compare A B``: paired per-trial differences, wins and a Wilcoxon test."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.cli.options import DataOpt, JsonOpt, TrialsOpt, parse_params
from broadbench.cli.output import print_json, print_table
from broadbench.cli.search_cmd import JobsOpt, SchedulerOpt, StoreOpt, format_setting, selection
from broadbench.metrics import Metric
from broadbench.search.compare import Comparison, compare, side
from broadbench.search.leaderboard import parse_target
from broadbench.store import DEFAULT_STORE


def register(app: typer.Typer) -> None:
    app.command("compare")(compare_)


def compare_(
    a: Annotated[str, typer.Argument(help="first algorithm, ALGO or ALGO@VARIANT")],
    b: Annotated[str, typer.Argument(help="second algorithm, ALGO or ALGO@VARIANT")],
    param_a: Annotated[
        list[str] | None, typer.Option("--param-a", help="A's setting NAME=VALUE (default: its TAGP)")
    ] = None,
    param_b: Annotated[
        list[str] | None, typer.Option("--param-b", help="B's setting NAME=VALUE (default: its TAGP)")
    ] = None,
    metric: Annotated[Metric, typer.Option("--metric", help="which RMSE to compare")] = Metric.TOTAL,
    store: StoreOpt = Path(DEFAULT_STORE),
    jobs: JobsOpt = 1,
    scheduler: SchedulerOpt = None,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
) -> None:
    """A against B on the same trials, each at its TAGP setting (default grid) or at a given setting."""
    selected, options = selection(data, trials, store, jobs, scheduler, json)
    sides = [
        side(selected, *parse_target(t), parse_params(p) if p else None, **options)
        for t, p in ((a, param_a), (b, param_b))
    ]
    result = compare(sides[0], sides[1], options["groups"], metric)
    if json:
        print_json(result.to_json())
        return
    print_comparison(result)


def print_comparison(c: Comparison) -> None:
    cols = ["", "trials", "A wins", "B wins", "ties", "mean A−B [°]", "median A−B [°]", "Wilcoxon p", "failed"]

    def row(name: str, d: dict) -> list:
        if not d.get("n_trials") and "note" in d:
            return [name, 0, "none selected", "", "", "", "", "", ""]
        p = d["wilcoxon_p"]
        return [
            name,
            d["n_trials"],
            d["a_wins"],
            d["b_wins"],
            d["ties"],
            float("nan") if d["mean_diff_deg"] is None else d["mean_diff_deg"],
            float("nan") if d["median_diff_deg"] is None else d["median_diff_deg"],
            "—" if p is None else f"{p:.3g}",
            d.get("n_failed", 0),
        ]

    rows = [row(g, d) for g, d in c.groups.items() if g != "all_trials"]
    print_table(
        f"A = {c.a.label} ({format_setting(c.a.params)}, {c.a.how}) vs B = {c.b.label} ({format_setting(c.b.params)}, "
        f"{c.b.how}): {c.metric.value} RMSE",
        cols,
        rows,
        footer_rows=[row("all selected trials", c.overall)],
        caption="paired per trial, negative = A better; "
        f"{trials_note(c.overall['n_trials'] + c.overall['n_failed'], c.n_trials_total)}",
    )
