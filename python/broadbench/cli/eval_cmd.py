"""``broadbench eval``: score registered algorithms or a user's own estimates."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.algorithms.cplugin import set_cflags
from broadbench.cli.options import CflagsOpt, DataOpt, JsonOpt, ParamOpt, TrialsOpt, VariantOpt, parse_params
from broadbench.cli.output import print_json, print_table
from broadbench.data import Dataset
from broadbench.errors import SelectionError
from broadbench.evaluation import EvalResult, evaluate_algorithm, evaluate_estimates, load_estimates
from broadbench.frames import EarthFrame
from broadbench.metrics import METRICS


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
        float, typer.Option("--heading-offset", help="rotate --estimates about the vertical by DEG")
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
    ds = Dataset.open(data)
    selected = ds.trials(trials)
    results: list[EvalResult] = []
    params = parse_params(param)
    for name in algorithms or []:
        results.append(evaluate_algorithm(selected, name, variant, **params))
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


def print_results_table(results: list[EvalResult]) -> None:
    columns = ["trial"] + [f"{r.label}\n{m.value}" for r in results for m in METRICS]
    names = list(results[0].trials)
    rows = [[n] + [r.trials[n][m] for r in results for m in METRICS] for n in names]
    n = results[0].n_trials
    footer = [[f"mean ({n} of {results[0].n_trials_total})"] + [r.mean[m] for r in results for m in METRICS]]
    print_table(
        "RMSE [°] over motion phases (total / heading / inclination)",
        columns,
        rows,
        footer_rows=footer,
        caption=f"mean over {trials_note(n, results[0].n_trials_total)}",
    )
