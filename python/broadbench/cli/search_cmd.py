"""``broadbench search`` (TAGP/ITOP of one algorithm) and ``broadbench leaderboard`` (all of them)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.algorithms.cplugin import set_cflags
from broadbench.cli.options import CflagsOpt, DataOpt, JsonOpt, TrialsOpt, VariantOpt
from broadbench.cli.output import console, err_console, print_json, print_table
from broadbench.cli.progress import progress_bar
from broadbench.data import Dataset
from broadbench.metrics import METRICS, Metric
from broadbench.search import SearchSummary, search
from broadbench.search.leaderboard import INCLUDE_SLOW_COMMAND, Leaderboard, leaderboard
from broadbench.search.summary import N_BOOTSTRAP
from broadbench.store import DEFAULT_STORE, ResultsStore

StoreOpt = Annotated[Path, typer.Option("--store", help="results database (SQLite); only missing cells are computed")]
GridOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--grid",
        "-g",
        help="NAME=START:STOP:STEP, NAME=V1,V2,... or NAME=log:START:STOP:N "
        "(repeatable; default: the algorithm's grid)",
    ),
]
JobsOpt = Annotated[
    int, typer.Option("--jobs", "-j", help="processes for Python algorithms (Rust kernels use all cores)")
]
SchedulerOpt = Annotated[str | None, typer.Option("--scheduler", help="run on a Dask cluster, tcp://HOST:PORT")]
SeedOpt = Annotated[int, typer.Option("--seed", help="seed of the bootstrap and the optimiser")]
BootstrapOpt = Annotated[int, typer.Option("--bootstrap", help="bootstrap resamples for the TAGP 95% CI")]


def register(app: typer.Typer) -> None:
    app.command("search")(search_)
    app.command("leaderboard")(leaderboard_)


def selection(data, trials, store: Path, jobs: int, scheduler: str | None, json: bool) -> tuple[list, dict]:
    """The selected trials and the engine options every benchmark verb shares."""
    ds = Dataset.open(data)
    selected = ds.trials(trials)
    return selected, {
        "store": ResultsStore(store),
        "jobs": jobs,
        "scheduler": scheduler,
        "progress": progress_bar if not json and err_console.is_terminal else None,
        "groups": ds.groups,
        "n_trials_total": ds.n_total,
    }


def search_(
    algorithm: Annotated[
        str, typer.Argument(help="registered algorithm (see `broadbench algorithms`) or module:function")
    ],
    variant: VariantOpt = None,
    grid: GridOpt = None,
    optimize: Annotated[
        bool, typer.Option("--optimize", help="continuous bounded search (scipy) instead of a grid")
    ] = False,
    refine: Annotated[bool, typer.Option("--refine", help="polish the grid optimum with a local optimiser")] = False,
    budget: Annotated[int | None, typer.Option("--budget", help="settings --optimize/--refine may evaluate")] = None,
    objective: Annotated[
        Metric | None,
        typer.Option("--objective", help="what --optimize/--refine minimise (default: total; inclination for 6D)"),
    ] = None,
    per_trial: Annotated[bool, typer.Option("--per-trial", help="also print the per-trial table")] = False,
    seed: SeedOpt = 0,
    bootstrap: BootstrapOpt = N_BOOTSTRAP,
    store: StoreOpt = Path(DEFAULT_STORE),
    jobs: JobsOpt = 1,
    scheduler: SchedulerOpt = None,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
    cflags: CflagsOpt = None,
) -> None:
    """TAGP and ITOP by parameter search, with groups, cross-validated TAGP and a bootstrap CI."""
    set_cflags(cflags)
    selected, options = selection(data, trials, store, jobs, scheduler, json)
    summary = search(
        selected,
        algorithm,
        variant,
        grid_items=grid,
        optimize=optimize,
        refine=refine,
        budget=budget,
        objective=objective,
        seed=seed,
        n_bootstrap=bootstrap,
        **options,
    )
    print_search(summary, per_trial, json)


def leaderboard_(
    algorithms: Annotated[
        list[str] | None,
        typer.Argument(
            help="ALGO or ALGO@VARIANT (default: every built-in algorithm and every adapter whose library is installed)"
        ),
    ] = None,
    all_variants: Annotated[bool, typer.Option("--all-variants", help="every variant of each algorithm")] = False,
    include_slow: Annotated[
        bool,
        typer.Option(
            "--include-slow",
            help="also run the slow (pure-Python) adapters, at their default parameters (minutes more)",
        ),
    ] = False,
    search_slow: Annotated[
        bool,
        typer.Option("--search-slow", help="also run the slow adapters and search their parameters (much longer)"),
    ] = False,
    budget: Annotated[
        int,
        typer.Option(
            "--budget",
            help="settings for algorithms with several parameters and no paper grid (searched with --optimize)",
        ),
    ] = 40,
    seed: SeedOpt = 0,
    bootstrap: BootstrapOpt = N_BOOTSTRAP,
    store: StoreOpt = Path(DEFAULT_STORE),
    jobs: JobsOpt = 1,
    scheduler: SchedulerOpt = None,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
    cflags: CflagsOpt = None,
) -> None:
    """Every algorithm over its default grid: TAGP, ITOP, CV TAGP and CI, and TAGP per group."""
    set_cflags(cflags)
    selected, options = selection(data, trials, store, jobs, scheduler, json)
    board = leaderboard(
        selected,
        algorithms,
        all_variants=all_variants,
        budget=budget,
        include_slow=include_slow,
        search_slow=search_slow,
        seed=seed,
        n_bootstrap=bootstrap,
        **options,
    )
    if json:
        print_json(board.to_json())
        return
    print_leaderboard(board)


def _label(s: SearchSummary) -> str:
    from broadbench.algorithms import get

    label = s.algorithm if len(get(s.algorithm).variants) == 1 else f"{s.algorithm}@{s.variant}"
    return label + ("*" if s.search.get("heading_meaningful") is False else "")


def format_setting(p: dict | None) -> str:
    """``{"Kp": 0.72, "Ki": 0.0013}`` → ``Kp=0.72, Ki=0.0013``; no parameters → ``(none)``."""
    if p is None:
        return "—"
    return ", ".join(f"{k}={v:g}" for k, v in p.items()) or "(none)"


def _nan(v):
    return float("nan") if v is None else float(v)


def _three(d: dict) -> list[float]:
    return [_nan(d[m.key]) for m in METRICS]


def _caption(s: SearchSummary) -> str:
    text = f"mean over {trials_note(s.n_trials, s.n_trials_total)}; {s.n_settings} settings ({s.search.get('mode')})"
    if s.failures:
        text += f"; {len(s.failures)} setting×trial cells FAILED and are left out (n_failed columns, --json 'failures')"
    if s.search.get("heading_meaningful") is False:
        text += "; 6D: heading and total start from an arbitrary heading, read the inclination numbers"
    return text


def print_search(s: SearchSummary, per_trial: bool, json: bool) -> None:
    """What `search` and `results show` print: the summary, groups, optionally trials, failures; or JSON."""
    if json:
        print_json(s.to_json())
        return
    print_summary(s)
    print_groups(s)
    if per_trial:
        print_trials(s)
    print_failures(s)


def print_summary(s: SearchSummary) -> None:
    cols = ["", "total [°]", "heading [°]", "inclination [°]", "setting", "failed trials"]
    rows = [
        ["TAGP", *_three(s.tagp), format_setting(s.tagp["params"]), s.tagp["n_failed"]],
        ["ITOP", *_three(s.itop), "per trial", s.itop["n_failed"]],
    ]
    for m in METRICS:
        o = s.objectives[m.value]
        vals = [float("nan")] * 3
        vals[METRICS.index(m)] = _nan(o["value_deg"])
        rows.append([f"best common for {m.value}", *vals, format_setting(o["params"]), o["n_failed"]])
    cv = s.cv
    rows.append(
        [
            "leave-one-trial-out TAGP",
            _nan(cv["loto_total_rmse_deg"]),
            "",
            "",
            f"gap {_nan(cv['loto_gap_deg']):+.3f}",
            cv["loto_n_failed"],
        ]
    )
    rows.append(
        [
            "leave-one-group-out TAGP",
            _nan(cv["logo_total_rmse_deg"]),
            "",
            "",
            f"gap {_nan(cv['logo_gap_deg']):+.3f}",
            cv["logo_n_failed"],
        ]
    )
    lo, hi = s.ci95_total_rmse_deg
    rows.append(["TAGP 95% bootstrap CI", f"[{_nan(lo):.3f}, {_nan(hi):.3f}]", "", "", "", ""])
    name = s.algorithm if s.variant == "default" else f"{s.algorithm} ({s.variant})"
    print_table(f"{name}: TAGP and ITOP, RMSE [°]", cols, rows, caption=_caption(s))


def print_groups(s: SearchSummary) -> None:
    cols = [
        "group",
        "trials",
        "TAGP total",
        "TAGP head.",
        "TAGP incl.",
        "ITOP total",
        "ITOP head.",
        "ITOP incl.",
        "failed",
    ]
    rows = []
    for name, g in s.groups.items():
        if not g["n_trials"]:
            rows.append([name, 0, "no present trial selected", "", "", "", "", "", ""])
            continue
        rows.append([name, g["n_trials"], *_three(g["tagp"]), *_three(g["itop"]), g["n_failed"]])
    print_table(
        f"Groups at the TAGP setting ({format_setting(s.tagp['params'])}) and at per-trial optima (ITOP)",
        cols,
        rows,
        caption=f"groups of trials.json; {trials_note(s.n_trials, s.n_trials_total)}",
    )


def print_failures(s: SearchSummary, limit: int = 10) -> None:
    """The first failed cells with their reasons, so a broken plugin is visible without --json."""
    if not s.failures:
        return
    rows = [[f["trial"], format_setting(f["params"]), f["reason"]] for f in s.failures[:limit]]
    print_table(f"Failed cells ({len(s.failures)} in all; first {len(rows)})", ["trial", "setting", "reason"], rows)


def print_trials(s: SearchSummary) -> None:
    cols = ["trial", "total [°]", "heading [°]", "inclination [°]", "best total [°]", "best setting"]
    rows = [
        [n, *_three(t["tagp"]), _nan(t["best_total_rmse_deg"]), format_setting(t["best_params"])]
        for n, t in s.trials.items()
    ]
    print_table(f"Per trial at the TAGP setting ({format_setting(s.tagp['params'])})", cols, rows)


def _group_cell(g: dict, s: SearchSummary) -> str:
    """TAGP (ITOP) of the total, or of the inclination for a 6D entry."""
    key = "total_rmse_deg" if s.tagp.get("tuned_on", "total") == "total" else "inclination_rmse_deg"
    text = f"{_nan(g['tagp'][key]):.2f} ({_nan(g['itop'][key]):.2f})"
    return text if key == "total_rmse_deg" else text + " incl."


def print_leaderboard(board: Leaderboard) -> None:
    ranked = board.ranked
    if not ranked:
        console.print("no algorithms")
        return
    cols = [
        "#",
        "algorithm",
        "TAGP total",
        "TAGP head.",
        "TAGP incl.",
        "ITOP total",
        "LOTO CV",
        "LOGO CV",
        "TAGP 95% CI",
        "TAGP setting",
        "settings",
        "failed",
    ]
    rows = []
    for k, s in enumerate(ranked, 1):
        lo, hi = s.ci95_total_rmse_deg
        six_d = s.tagp.get("tuned_on", "total") != "total"
        # A 6D entry's heading and total mean nothing; its CV and CI are inclination numbers and say so.
        tagp = [float("nan"), float("nan"), _nan(s.tagp["inclination_rmse_deg"])] if six_d else _three(s.tagp)
        tag = " (incl.)" if six_d else ""
        rows.append(
            [
                k,
                _label(s),
                *tagp,
                float("nan") if six_d else _nan(s.itop["total_rmse_deg"]),
                f"{_nan(s.cv['loto_total_rmse_deg']):.3f}{tag}",
                f"{_nan(s.cv['logo_total_rmse_deg']):.3f}{tag}",
                f"[{_nan(lo):.2f}, {_nan(hi):.2f}]{tag}",
                format_setting(s.tagp["params"]),
                f"{s.n_settings} ({s.search.get('mode')})",
                len(s.failures),
            ]
        )
    first = ranked[0]
    print_table(
        "Leaderboard: RMSE [°] with one common setting per algorithm (TAGP), ranked by TAGP total "
        "(6D entries, tuned on inclination, last)",
        cols,
        rows,
        caption=f"mean over {trials_note(first.n_trials, first.n_trials_total)}; failed = setting×trial "
        "cells that failed and are left out; (optimize): ITOP and CV over the settings the "
        "optimiser evaluated; * 6D: only inclination is meaningful",
    )
    gcols = ["group", "trials"] + [_label(s) for s in ranked]
    grows = []
    for name, g in first.groups.items():
        if not g["n_trials"]:
            grows.append([name, 0] + ["none selected"] * len(ranked))
            continue
        grows.append([name, g["n_trials"]] + [_group_cell(s.groups[name], s) for s in ranked])
    print_table(
        "Groups: total RMSE [°] at the TAGP setting (per-trial optimum ITOP in parentheses)",
        gcols,
        grows,
        caption=f"{trials_note(first.n_trials, first.n_trials_total)}",
    )
    if board.not_run:
        console.print(
            f"not run (slow pure-Python adapters): {', '.join(board.not_run)} — `{INCLUDE_SLOW_COMMAND}` adds them"
        )
