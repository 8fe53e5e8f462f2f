"""``broadbench report`` (figures, tables and report.html from the results store) and
``broadbench plot trial`` (one trial's error over time)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from broadbench import trials_note
from broadbench.cli.options import DataOpt, JsonOpt, ParamOpt, VariantOpt, parse_params
from broadbench.cli.output import console, print_json
from broadbench.cli.search_cmd import BootstrapOpt, SeedOpt
from broadbench.errors import SelectionError
from broadbench.search.summary import N_BOOTSTRAP

StoreOpt = Annotated[Path, typer.Option("--store", help="results store (SQLite) written by `broadbench search`")]


plot_app = typer.Typer(
    help="Single figures that need a fresh run (the report only reads the store).", no_args_is_help=True
)


def register(app: typer.Typer) -> None:
    app.command("report")(report)
    app.add_typer(plot_app, name="plot")


def _command_line() -> str:
    return shlex.join(["broadbench", *sys.argv[1:]])


def report(
    output: Annotated[Path, typer.Option("--output", "-o", help="folder for report.html, figures/ and tables/")],
    store: StoreOpt = Path("broadbench-results.sqlite"),
    algorithms: Annotated[
        list[str] | None,
        typer.Option(
            "--algorithms", "-a", help="ALGO or ALGO@VARIANT, repeatable or comma-separated (default: all stored)"
        ),
    ] = None,
    formats: Annotated[
        str, typer.Option("--formats", help="figure files to write: any of pdf,svg,png")
    ] = "pdf,svg,png",
    seed: SeedOpt = 0,
    bootstrap: BootstrapOpt = N_BOOTSTRAP,
    data: DataOpt = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", min=1, help="processes drawing the figures (default: one per core)")
    ] = None,
    json: JsonOpt = False,
) -> None:
    """Paper figures 4, 8, 9, 10, generalization, tables (Markdown/CSV/LaTeX) and one self-contained report.html."""
    from broadbench.reports import build_report

    names = [a.strip() for item in algorithms or [] for a in item.split(",") if a.strip()]
    fmts = tuple(f.strip().lower() for f in formats.split(",") if f.strip())
    if not fmts:
        raise SelectionError("--formats is empty", hint="e.g. --formats pdf,svg,png")
    result = build_report(
        store,
        names or None,
        output,
        data=data,
        command=_command_line(),
        formats=fmts,
        seed=seed,
        n_bootstrap=bootstrap,
        jobs=jobs,
    )
    if json:
        print_json(result.to_json())
        return
    console.print(
        f"wrote [bold]{escape(str(result.html))}[/bold]: {len(result.figures)} figures, {len(result.tables)} tables "
        f"for {escape(', '.join(result.algorithms))} ({trials_note(result.n_trials, result.n_trials_total)})",
        highlight=False,
    )
    for s in result.skipped:
        console.print(f"  skipped: {s}", highlight=False, markup=False)


@plot_app.command("trial")
def plot_trial_cmd(
    trial: Annotated[str, typer.Argument(help="trial name or number")],
    algorithm: Annotated[str, typer.Argument(help="ALGO or ALGO@VARIANT (see `broadbench algorithms`)")],
    param: ParamOpt = None,
    variant: VariantOpt = None,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="figure file: .pdf, .svg or .png (default <trial>_<algorithm>.png)"),
    ] = None,
    store: Annotated[
        Path | None,
        typer.Option("--store", help="start from the TAGP setting stored here (--param overrides single values)"),
    ] = None,
    data: DataOpt = None,
    json: JsonOpt = False,
) -> None:
    """e(t), e_h(t) and e_i(t) of one algorithm setting on one trial, motion phases shaded."""
    from broadbench.data import Dataset
    from broadbench.reports.trial import plot_trial
    from broadbench.search import tagp_setting
    from broadbench.store import ResultsStore

    ds = Dataset.open(data)
    selected = ds.trials(trial)
    if len(selected) != 1:
        raise SelectionError(
            f"'{trial}' selects {len(selected)} trials, plot one at a time", hint="give a single trial name or number"
        )
    if "@" in algorithm:  # ALGO@VARIANT, as `broadbench search` and the leaderboard spell it
        algorithm, _, at_variant = algorithm.rpartition("@")
        if variant is not None and variant != at_variant:
            raise SelectionError(f"variant given twice: @{at_variant} and --variant {variant}", hint="give one")
        variant = at_variant
    params = parse_params(param)
    if store is not None:
        if not store.is_file():
            raise SelectionError("results store not found", where=str(store), hint="give the --store of a search")
        # The setting every verb names (all stored settings on all stored trials); only the setting, no CI.
        choice = tagp_setting(ResultsStore(store), algorithm, variant, search_missing=False, n_bootstrap=0)
        params = {**(choice.params or {}), **params}
    result = plot_trial(selected[0], algorithm, variant, params, output)
    if json:
        print_json(result.to_json())
        return
    r = result.rmse
    console.print(
        f"wrote [bold]{escape(str(result.path))}[/bold]: RMSE total {r.total:.2f}°, heading {r.heading:.2f}°, "
        f"inclination {r.inclination:.2f}° over motion phases",
        highlight=False,
    )
