"""``broadbench robustness``: TAGP of algorithms under growing sensor faults (:mod:`broadbench.perturb`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.cli.options import DataOpt, JsonOpt, TrialsOpt
from broadbench.cli.output import console, print_json, print_table
from broadbench.cli.search_cmd import JobsOpt, SchedulerOpt, StoreOpt, selection
from broadbench.errors import SelectionError
from broadbench.store import DEFAULT_STORE

SUITES = ("standard",)


def register(app: typer.Typer) -> None:
    app.command("robustness")(robustness_)


def robustness_(
    algorithms: Annotated[
        list[str] | None,
        typer.Argument(help="ALGO or ALGO@VARIANT (with --suite: default every algorithm not marked slow)"),
    ] = None,
    perturb_: Annotated[
        list[str] | None,
        typer.Option(
            "--perturb",
            help="KIND=START:STOP:STEP or KIND=V1,V2,... (repeatable; KIND=L+KIND2=LEVELS holds KIND at L); "
            "kinds: gyro_bias, gyro_noise, mag_hard_iron, rate, time_offset, ... (docs/robustness.md)",
        ),
    ] = None,
    suite: Annotated[
        str | None, typer.Option("--suite", help="'standard': the documented set of kinds and levels")
    ] = None,
    retune: Annotated[
        bool, typer.Option("--retune", help="also re-tune each algorithm at every level over its default grid")
    ] = False,
    grid: Annotated[
        list[str] | None,
        typer.Option("--grid", "-g", help="ALGO:NAME=VALUES, the re-tuning grid of one parameter (repeatable)"),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="seed of the perturbations (directions, noise)")] = 0,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="also write tables (md, csv, tex) and figures here")
    ] = None,
    store: StoreOpt = Path(DEFAULT_STORE),
    jobs: JobsOpt = 1,
    scheduler: SchedulerOpt = None,
    data: DataOpt = None,
    trials: TrialsOpt = None,
    json: JsonOpt = False,
) -> None:
    """Each algorithm's TAGP as a sensor fault grows: at its clean TAGP setting and, with --retune, re-tuned."""
    from broadbench.search.robustness import parse_sweep, robustness, standard_suite, suite_targets

    if suite is not None and suite not in SUITES:
        raise SelectionError(f"unknown suite '{suite}'", hint="use --suite standard")
    sweeps = [parse_sweep(p) for p in perturb_ or []]
    retune_on: bool | list[str] = retune
    retune_grids = _grids(grid)
    if suite:
        sweeps += standard_suite()
        targets, rust = suite_targets(algorithms)
        retune_on = True if retune else rust
        retune_grids = {**_suite_grids(), **retune_grids}
    else:
        targets = algorithms or []
    selected, options = selection(data, trials, store, jobs, scheduler, json)
    result = robustness(selected, targets, sweeps, seed=seed, retune=retune_on, retune_grids=retune_grids, **options)
    if output is not None:
        from broadbench.reports.robustness import write_robustness

        write_robustness(result, output)
    if json:
        print_json(result.to_json())
        return
    print_robustness(result)


def _suite_grids() -> dict[str, list[str]]:
    from broadbench.search.robustness import STANDARD_RETUNE

    return dict(STANDARD_RETUNE)


def _grids(items: list[str] | None) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for item in items or []:
        # Plugin names hold ":" (module:function) and ranges do (0.01:0.3:0.01): split at "=" first.
        left, eq, values = item.partition("=")
        name, sep, param = left.rpartition(":")
        if not (eq and sep and name and param):
            raise SelectionError(
                f"--grid '{item}' is not ALGO:NAME=VALUES", hint="e.g. --grid madgwick:beta=0.01:0.3:0.01"
            )
        out.setdefault(name, []).append(f"{param}={values}")
    return out


def print_robustness(result) -> None:
    from broadbench.reports.robustness import robustness_tables

    for table in robustness_tables(result):
        rows = [["—" if v is None else v for v in row] for row in table.rows]
        print_table(table.title, table.columns, rows, caption=table.note, repeat=2)
    console.print(
        f"{trials_note(result.n_trials, result.n_trials_total)}; cells computed {result.computed}, "
        f"reused {result.reused}",
        highlight=False,
    )
