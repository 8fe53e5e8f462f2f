"""``broadbench rank``: which differences of the whole ranking hold beyond chance (from the store)."""

from __future__ import annotations

import string
from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.cli.options import DataOpt, JsonOpt, TrialsOpt
from broadbench.cli.output import console, fmt, print_json, print_table
from broadbench.cli.search_cmd import BootstrapOpt, SeedOpt, StoreOpt
from broadbench.errors import DataError, SelectionError
from broadbench.metrics import Metric
from broadbench.search.ranking import AT_CHOICES, Ranking, RankStudy, entries_from_store, rank_study
from broadbench.search.summary import N_BOOTSTRAP
from broadbench.store import DEFAULT_STORE, ResultsStore


def register(app: typer.Typer) -> None:
    app.command("rank")(rank_)


def rank_(
    algorithms: Annotated[
        list[str] | None, typer.Argument(help="stored algorithms, ALGO or ALGO@VARIANT (default: all stored)")
    ] = None,
    metric: Annotated[Metric, typer.Option("--metric", help="which RMSE to rank by")] = Metric.TOTAL,
    at: Annotated[
        str, typer.Option("--at", help="setting: tagp (common), itop (each trial's best), cv (held-out)")
    ] = "tagp",
    alpha: Annotated[float, typer.Option("--alpha", help="significance level of the Holm-corrected tests")] = 0.05,
    pairs: Annotated[bool, typer.Option("--pairs", help="also print every pairwise test")] = False,
    seed: SeedOpt = 0,
    bootstrap: BootstrapOpt = N_BOOTSTRAP,
    store: StoreOpt = Path(DEFAULT_STORE),
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
) -> None:
    """Per-trial ranks, Friedman test, Holm-corrected pairwise Wilcoxon tests, groups and rank intervals."""
    if at not in AT_CHOICES:
        raise SelectionError(f"--at {at!r} is not one of {', '.join(AT_CHOICES)}")
    if not 0 < alpha < 1:
        raise SelectionError(f"--alpha {alpha} is not in (0, 1)", hint="e.g. --alpha 0.05")
    if bootstrap < 0:
        raise SelectionError(f"--bootstrap {bootstrap} is negative", hint="0 turns the rank distribution off")
    if not store.is_file():
        raise DataError("results store not found", where=str(store), hint="run `broadbench leaderboard` first")
    db = ResultsStore(store)
    names = None
    if trials is not None:
        from broadbench.data import Dataset

        names = [e.name for e in Dataset.open(data).select(trials, present_only=True)]
    study = rank_study(
        entries_from_store(db, algorithms),
        names,
        metric=metric,
        at=at,
        alpha=alpha,
        group_names=[g.name for g in db.groups()] or None,
        n_bootstrap=bootstrap,
        seed=seed,
        n_trials_total=db.n_trials_total(),
    )
    if json:
        print_json(study.to_json())
        return
    print_study(study, pairs)


def group_letters(r: Ranking) -> dict[str, str]:
    """Compact-letter display: algorithms sharing a letter are not significantly different."""
    letters: dict[str, str] = {label: "" for label in r.labels}
    for letter, group in zip(string.ascii_lowercase, r.groups, strict=False):
        for label in group:
            letters[label] += letter
    return letters


def print_ranking(r: Ranking, title: str, n_trials_total: int) -> None:
    letters = group_letters(r)
    tied = r.tied_with_leader()
    index = {label: i for i, label in enumerate(r.labels)}
    mean_rank = r.mean_rank
    rows = []
    for position, label in enumerate(r.order, 1):
        i = index[label]
        row = [f"{position}{'=' if label in tied and len(tied) > 1 else ''}", label, float(mean_rank[i])]
        if r.rank_interval is not None and r.rank_counts is not None:
            lo, hi = r.rank_interval[i]
            row += [f"{lo:g}–{hi:g}", f"{r.rank_counts[i, 0] / max(r.n_bootstrap, 1):.2f}"]
        row += [fmt(_mean(r.values_deg[i])), int(r.n_failed[i]), letters[label] or "—"]
        rows.append(row)
    columns = ["#", "algorithm", "mean rank"]
    if r.rank_interval is not None:
        columns += ["rank 95%", "P(1st)"]
    columns += [f"{r.metric.value} [°]", "failed", "group"]
    f = r.friedman
    friedman_text = "—" if f["p"] is None else f"χ²({f['df']}) = {f['statistic']:.1f}, p = {f['p']:.2g}"
    print_table(
        title,
        columns,
        rows,
        caption=(
            f"{trials_note(len(r.trial_names), n_trials_total)}; at the {r.at} setting. Friedman {friedman_text}. "
            f"Same letter: no significant difference (Wilcoxon, Holm, α = {r.alpha:g}); '=' tied with the leader."
            + "".join(f" {n}." for n in r.notes)
        ),
    )


def _mean(row) -> float:
    import numpy as np

    finite = row[np.isfinite(row)]
    return float(finite.mean()) if finite.size else float("nan")


def print_pairs(r: Ranking) -> None:
    rows = [
        [
            f"{p.a} − {p.b}",
            p.stats["n_trials"],
            p.stats["a_wins"],
            p.stats["b_wins"],
            "—" if p.stats["wilcoxon_p"] is None else f"{p.stats['wilcoxon_p']:.2g}",
            "—" if p.p_holm is None else f"{p.p_holm:.2g}",
            "yes" if p.significant else "no",
        ]
        for p in r.pairs
    ]
    print_table(
        "Pairwise Wilcoxon signed-rank tests",
        ["pair", "trials", "A wins", "B wins", "p", "p (Holm)", "significant"],
        rows,
    )


def print_study(study: RankStudy, pairs: bool) -> None:
    if study.overall is None:
        console.print("nothing to rank")
        return
    r = study.overall
    print_ranking(r, f"Ranking by {r.metric.value} RMSE", study.n_trials_total)
    if pairs:
        print_pairs(r)
    if study.six_d is not None:
        print_ranking(study.six_d, "6D variants, ranked by inclination RMSE", study.n_trials_total)
    if study.groups:
        rows = []
        for g, gr in study.groups.items():
            tied = sorted(gr.tied_with_leader() - {gr.order[0]})
            p = gr.friedman["p"]
            rows.append(
                [
                    g,
                    len(gr.trial_names),
                    gr.order[0],
                    ", ".join(tied) if len(tied) <= 2 else f"{', '.join(tied[:2])} +{len(tied) - 2} more",
                    "—" if p is None else f"{p:.2g}",
                    "too small" if any(n.startswith("too few trials") for n in gr.notes) else "",
                ]
            )
        print_table(
            "Per trial group",
            ["group", "trials", "best", "tied with best", "Friedman p", "note"],
            rows,
            caption="'too small': with this few trials no pairwise test can reach α after Holm's correction",
        )
    if study.excluded_trials:
        console.print(f"left out (not stored for every algorithm): {', '.join(study.excluded_trials)}")
