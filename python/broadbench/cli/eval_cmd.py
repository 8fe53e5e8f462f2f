"""``broadbench eval``: score registered algorithms or a user's own estimates."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.algorithms import get
from broadbench.algorithms.cplugin import set_cflags
from broadbench.cli.options import CflagsOpt, DataOpt, JsonOpt, ParamOpt, TrialsOpt, VariantOpt, finite, parse_params
from broadbench.cli.output import is_wide, print_json, print_table
from broadbench.data import Dataset
from broadbench.errors import DataError, SelectionError
from broadbench.evaluation import EvalResult, evaluate_algorithm, evaluate_estimates, load_estimates
from broadbench.execution import run_grid
from broadbench.frames import EarthFrame
from broadbench.metrics import METRICS, Metric, Rmse


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_)


def eval_(
    algorithms: Annotated[
        list[str] | None, typer.Argument(help="registered algorithms (see `broadbench algorithms`)")
    ] = None,
    param: ParamOpt = None,
    variant: VariantOpt = None,
    estimates: Annotated[
        Path | None,
        typer.Option("--estimates", help="HDF5/MAT/NPZ with one (N,4) array per trial, or a folder of <trial>.csv"),
    ] = None,
    frame: Annotated[EarthFrame, typer.Option("--frame", help="earth frame of --estimates")] = EarthFrame.ENU,
    heading_offset: Annotated[
        float, typer.Option("--heading-offset", callback=finite, help="rotate --estimates about the vertical by DEG")
    ] = 0.0,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
    cflags: CflagsOpt = None,
) -> None:
    """RMSE (total, heading, inclination) per trial and the mean over trials."""
    set_cflags(cflags)
    if not algorithms and estimates is None:
        raise SelectionError(
            "nothing to evaluate", hint="name an algorithm (e.g. `broadbench eval madgwick`) or give --estimates FILE"
        )
    params = parse_params(param)
    ds = Dataset.open(data)
    selected = ds.trials(trials)
    for t in selected:  # its RMSE would be NaN, and so the mean: refused, with the reason
        if (why := t.unscored_reason()) is not None:
            raise DataError(why, where=str(t.path or t.name), hint="leave it out with --trials")
    results: list[EvalResult] = []
    for name in algorithms or []:
        results.append(_evaluate(selected, name, variant, params))
    if estimates is not None:
        results.append(
            evaluate_estimates(
                selected,
                load_estimates(estimates),
                label=estimates.name,
                where=str(estimates),
                frame=frame,
                heading_offset_deg=heading_offset,
            )
        )
    for r in results:
        r.n_trials_total = ds.n_total
    if json:
        print_json(results[0].to_json() if len(results) == 1 else [r.to_json() for r in results])
        return
    print_results_table(results)


def _evaluate(trials: list, name: str, variant: str | None, params: dict[str, float]) -> EvalResult:
    algo = get(name)
    if algo.runs_in != "plugin":
        return evaluate_algorithm(trials, name, variant, **params)
    # A plugin runs in a worker process, as in `search`: one that raises, exits, crashes or runs out of
    # memory fails in one line naming it and the reason, and never takes this process down.
    grid = run_grid(trials, name, [params], variant).grid
    failures = grid.failures()
    if failures:
        first = failures[0]
        raise DataError(
            f"algorithm {name} failed on trial {first['trial']}: {first['reason']}",
            hint=f"{len(failures)} of {len(trials)} trials failed; `broadbench search` stores and lists every failure",
        )
    label = name if len(algo.variants) == 1 else f"{name}:{grid.variant}"
    scores = {t: Rmse(*map(float, grid.rmse_deg[0, j])) for j, t in enumerate(grid.trial_names)}
    return EvalResult(label, scores, params=grid.settings[0])


def print_results_table(results: list[EvalResult]) -> None:
    # Three columns per algorithm fit 100 columns for two algorithms; beyond that only the total, unless --wide.
    metrics = METRICS if len(results) <= 2 or is_wide() else [m for m in METRICS if m is Metric.TOTAL]
    columns = ["trial"] + [f"{r.label}\n{m.value}" for r in results for m in metrics]
    names = list(results[0].trials)
    rows = [[n] + [r.trials[n][m] for r in results for m in metrics] for n in names]
    n = results[0].n_trials
    footer = [[f"mean ({n} of {results[0].n_trials_total})"] + [r.mean[m] for r in results for m in metrics]]
    print_table(
        "RMSE [°] over motion phases (total / heading / inclination)"
        if len(metrics) == 3
        else "total RMSE [°] over motion phases (heading and inclination with --wide)",
        columns,
        rows,
        footer_rows=footer,
        caption=f"mean over {trials_note(n, results[0].n_trials_total)}",
    )
