"""``broadbench search`` (TAGP/ITOP of one algorithm) and ``broadbench leaderboard`` (all of them)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.algorithms.cplugin import set_cflags
from broadbench.cli.options import CflagsOpt, DataOpt, JsonOpt, TrialsOpt, VariantOpt
from broadbench.cli.output import (
    Spare,
    Wide,
    console,
    err_console,
    is_wide,
    print_json,
    print_table,
    short_name,
    short_value,
)
from broadbench.cli.progress import progress_bar
from broadbench.data import Dataset
from broadbench.execution.engine import MAX_JOBS, check_jobs, check_scheduler, check_timeout
from broadbench.metrics import METRICS, Metric
from broadbench.search import SearchSummary, format_setting, search
from broadbench.search.leaderboard import INCLUDE_SLOW_COMMAND, Leaderboard, leaderboard
from broadbench.search.ranking import RankStudy, rank_leaderboard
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
MAX_BOOTSTRAP = 10_000
"""The bootstrap holds resamples × candidate settings means (10⁴ × the 4100 Mahony settings: 330 MB)."""
JobsOpt = Annotated[
    int,
    typer.Option(
        "--jobs",
        "-j",
        help=f"processes for Python algorithms, 1–{MAX_JOBS} (4 per core; Rust kernels use all cores)",
    ),
]
SchedulerOpt = Annotated[str | None, typer.Option("--scheduler", help="run on a Dask cluster, tcp://HOST:PORT")]
TimeoutOpt = Annotated[
    float | None,
    typer.Option(
        "--timeout",
        help="seconds a Python algorithm may take per setting×trial cell; an overrun cell is stopped and stored "
        "as failed",
    ),
]
SeedOpt = Annotated[int, typer.Option("--seed", min=0, help="seed of the bootstrap and the optimiser (≥ 0)")]
RankBootstrapOpt = Annotated[
    int,
    typer.Option(
        "--bootstrap",
        min=0,
        max=MAX_BOOTSTRAP,
        help=f"bootstrap resamples of the rank distribution, 0–{MAX_BOOTSTRAP} (0 turns it off)",
    ),
]
BootstrapOpt = Annotated[
    int,
    typer.Option(
        "--bootstrap", min=1, max=MAX_BOOTSTRAP, help=f"bootstrap resamples for the TAGP 95% CI, 1–{MAX_BOOTSTRAP}"
    ),
]
GROUP_COLUMNS = 4  # algorithms in the leaderboard's compact group table: ~18 columns each fit 100


def register(app: typer.Typer) -> None:
    app.command("search")(search_)
    app.command("leaderboard")(leaderboard_)


def selection(
    data, trials, store: Path, jobs: int, scheduler: str | None, json: bool, timeout: float | None = None
) -> tuple[list, dict]:
    """The selected trials and the engine options every benchmark verb shares."""
    check_jobs(jobs)
    check_timeout(timeout)
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)
    ds = Dataset.open(data)
    selected = ds.trials(trials)
    return selected, {
        "store": ResultsStore(store),
        "jobs": jobs,
        "scheduler": scheduler,
        "progress": progress_bar if not json and err_console.is_terminal else None,
        "groups": ds.groups,
        "n_trials_total": ds.n_total,
        "timeout_s": timeout,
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
    timeout: TimeoutOpt = None,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
    cflags: CflagsOpt = None,
) -> None:
    """TAGP and ITOP by parameter search, with groups, cross-validated TAGP and a bootstrap CI."""
    set_cflags(cflags)
    selected, options = selection(data, trials, store, jobs, scheduler, json, timeout)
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
    timeout: TimeoutOpt = None,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
    cflags: CflagsOpt = None,
) -> None:
    """Every algorithm over its default grid: TAGP, ITOP, CV TAGP and CI, and TAGP per group."""
    set_cflags(cflags)
    selected, options = selection(data, trials, store, jobs, scheduler, json, timeout)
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
    study = rank_leaderboard(board, selected, n_bootstrap=bootstrap, seed=seed)
    if json:
        print_json({**board.to_json(), "ranking": _rank_columns(study)})
        return
    print_leaderboard(board, study)


def _label(s: SearchSummary) -> str:
    return s.label + ("*" if s.six_d else "")


def setting_text(p: dict | None) -> str:
    """A setting as compact tables show it (unless --wide): sigma_gyr=0.00720 → σgyr=0.0072."""
    return format_setting(p, name=short_name, value=short_value)


def _nan(v):
    return float("nan") if v is None else float(v)


def _three(d: dict) -> list[float]:
    return [_nan(d[m.key]) for m in METRICS]


def _caption(s: SearchSummary) -> str:
    text = f"mean over {trials_note(s.n_trials, s.n_trials_total)}; TAGP setting: {s.tagp_source['description']}"
    if s.failures:
        text += f"; {len(s.failures)} setting×trial cells FAILED and are left out (n_failed columns, --json 'failures')"
    if s.six_d:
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
    cols = ["", "total [°]", "heading [°]", "inclination [°]", "setting", Wide("failed trials")]
    rows = [
        ["TAGP", *_three(s.tagp), setting_text(s.tagp["params"]), s.tagp["n_failed"]],
        ["ITOP", *_three(s.itop), "per trial", s.itop["n_failed"]],
    ]
    for m in METRICS:
        o = s.objectives[m.value]
        vals = [float("nan")] * 3
        vals[METRICS.index(m)] = _nan(o["value_deg"])
        rows.append([f"best common for {m.value}", *vals, setting_text(o["params"]), o["n_failed"]])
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
    print_table(f"{s.label}: TAGP and ITOP, RMSE [°]", cols, rows, caption=_caption(s))


def print_groups(s: SearchSummary) -> None:
    cols = [
        "group",
        "trials",
        "TAGP total",
        "TAGP head.",
        "TAGP incl.",
        "ITOP total",
        Wide("ITOP head."),
        Wide("ITOP incl."),
        "failed",
    ]
    rows = []
    for name, g in s.groups.items():
        if not g["n_trials"]:
            rows.append([name, 0, "no present trial selected", "", "", "", "", "", ""])
            continue
        rows.append([name, g["n_trials"], *_three(g["tagp"]), *_three(g["itop"]), g["n_failed"]])
    print_table(
        f"Groups at the TAGP setting ({setting_text(s.tagp['params'])}) and at per-trial optima (ITOP)",
        cols,
        rows,
        caption=f"groups of trials.json; {trials_note(s.n_trials, s.n_trials_total)}",
    )


def print_failures(s: SearchSummary, limit: int = 10) -> None:
    """The first failed cells with their reasons, so a broken plugin is visible without --json."""
    if not s.failures:
        return
    rows = [[f["trial"], setting_text(f["params"]), f["reason"]] for f in s.failures[:limit]]
    print_table(f"Failed cells ({len(s.failures)} in all; first {len(rows)})", ["trial", "setting", "reason"], rows)


def print_trials(s: SearchSummary) -> None:
    cols = ["trial", "total [°]", "heading [°]", "inclination [°]", "best total [°]", Wide("best setting")]
    rows = [
        [n, *_three(t["tagp"]), _nan(t["best_total_rmse_deg"]), setting_text(t["best_params"])]
        for n, t in s.trials.items()
    ]
    print_table(f"Per trial at the TAGP setting ({setting_text(s.tagp['params'])})", cols, rows)


def _group_cell(g: dict, s: SearchSummary) -> str:
    """TAGP (ITOP) of the total, or of the inclination for a 6D entry."""
    key = s.tuned_on.key
    text = f"{_nan(g['tagp'][key]):.2f} ({_nan(g['itop'][key]):.2f})"
    return text + " incl." if s.six_d else text


def _rank_columns(study: RankStudy) -> dict[str, dict]:
    """Label → mean rank, bootstrap 95 % rank interval and whether it is statistically tied with the
    leader of its ranking (6D entries are ranked among themselves, on the inclination)."""
    out = {}
    for r in (study.overall, study.six_d):
        if r is None:
            continue
        tied = r.tied_with_leader()
        for i, label in enumerate(r.labels):
            interval = None if r.rank_interval is None else [float(v) for v in r.rank_interval[i]]
            out[label] = {
                "mean_rank": float(r.mean_rank[i]),
                "rank_interval95": interval,
                "tied_with_leader": label in tied,
            }
    return out


def print_leaderboard(board: Leaderboard, study: RankStudy | None = None) -> None:
    ranked = board.ranked
    if not ranked:
        console.print("no algorithms")
        return
    ranks = _rank_columns(study) if study is not None else {}

    def rank_cell(s: SearchSummary) -> str:
        r = ranks.get(s.label)
        if r is None or r["rank_interval95"] is None:
            return "—"
        lo, hi = r["rank_interval95"]
        return f"{lo:g}–{hi:g}{'=' if r['tied_with_leader'] else ''}"

    cols = [
        "#",
        "algorithm",
        "rank 95%",
        "TAGP total",
        "TAGP head.",
        "TAGP incl.",
        Wide("ITOP total"),
        Spare("LOTO CV"),
        Wide("LOGO CV"),
        "TAGP 95% CI",
        "TAGP setting",
        Wide("settings"),
        "failed",
    ]
    rows = []
    for k, s in enumerate(ranked, 1):
        lo, hi = s.ci95_total_rmse_deg
        six_d = s.six_d
        # A 6D entry's heading and total mean nothing; its CV and CI are inclination numbers and say so.
        tagp = [float("nan"), float("nan"), _nan(s.tagp["inclination_rmse_deg"])] if six_d else _three(s.tagp)
        tag = " (incl.)" if six_d else ""
        rows.append(
            [
                k,
                _label(s),
                rank_cell(s),
                *tagp,
                float("nan") if six_d else _nan(s.itop["total_rmse_deg"]),
                f"{_nan(s.cv['loto_total_rmse_deg']):.3f}{tag}",
                f"{_nan(s.cv['logo_total_rmse_deg']):.3f}{tag}",
                f"[{_nan(lo):.2f}, {_nan(hi):.2f}]{tag}",
                setting_text(s.tagp["params"]),
                f"{s.n_settings} stored ({s.search['mode']} run {s.search['run']})",
                len(s.failures),
            ]
        )
    first = ranked[0]
    print_table(
        "Leaderboard: RMSE [°] with one common setting per algorithm (TAGP), ranked by TAGP total "
        "(6D entries, tuned on inclination, last)",
        cols,
        rows,
        caption=f"mean over {trials_note(first.n_trials, first.n_trials_total)}; TAGP setting: the best of every "
        "setting stored for the algorithm version on these trials (settings: how many, and this call's search); "
        "failed = setting×trial cells that failed and are left out; * 6D: only inclination is meaningful; "
        "rank 95%: bootstrap interval of the rank over trials (settings re-tuned), '=': not significantly "
        "different from the leader (Wilcoxon, Holm, α = 0.05; `broadbench rank` for the statistics)",
    )
    # One column per algorithm: a compact table keeps the best few (the others with --wide).
    shown = ranked if is_wide() else ranked[:GROUP_COLUMNS]
    gcols = ["group", "trials"] + [_label(s) for s in shown]
    grows = []
    for name, g in first.groups.items():
        if not g["n_trials"]:
            grows.append([name, 0] + ["—"] * len(shown))
            continue
        grows.append([name, g["n_trials"]] + [_group_cell(s.groups[name], s) for s in shown])
    left_out = f"; the {len(ranked) - len(shown)} others with --wide" if len(shown) < len(ranked) else ""
    print_table(
        "Groups: total RMSE [°] at the TAGP setting (per-trial optimum ITOP in parentheses)",
        gcols,
        grows,
        caption=f"{trials_note(first.n_trials, first.n_trials_total)}; — no trial of the group selected{left_out}",
    )
    if board.not_run:
        console.print(
            f"not run (slow pure-Python adapters): {', '.join(board.not_run)} — `{INCLUDE_SLOW_COMMAND}` adds them"
        )
