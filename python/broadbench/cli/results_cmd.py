"""``broadbench results``: what the results store holds, its summaries, and table exports."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench.cli.options import JsonOpt, VariantOpt
from broadbench.cli.output import Wide, console, print_json, print_table
from broadbench.cli.search_cmd import BootstrapOpt, SeedOpt, StoreOpt, print_search
from broadbench.errors import DataError, SelectionError
from broadbench.search import summary_from_store
from broadbench.search.summary import N_BOOTSTRAP
from broadbench.store import DEFAULT_STORE, ResultsStore

app = typer.Typer(help="The results store: list, show and export stored evaluations.", no_args_is_help=True)


def _open(store: Path) -> ResultsStore:
    if not store.is_file():
        raise DataError(
            "results store not found", where=str(store), hint="run `broadbench search` first, or give --store PATH"
        )
    return ResultsStore(store, read_only=True)  # these verbs only read: a store on a read-only medium works


@app.command("list")
def list_(store: StoreOpt = Path(DEFAULT_STORE), json: JsonOpt = False) -> None:
    """Stored algorithm variants with their numbers of settings, trials, rows and failed rows."""
    entries = _open(store).entries()
    if json:
        print_json([e.as_dict() for e in entries])
        return
    print_table(
        f"Results in {store}",
        ["algorithm", "variant", "dims", "kind", Wide("version"), "settings", "trials", Wide("rows"), "failed"],
        [
            [e.label, e.variant, e.dims, e.kind, e.version, e.n_settings, e.n_trials, e.n_rows, e.n_failed]
            for e in entries
        ],
        caption="from the metadata stored with the results"
        + ("" if all(e.recorded for e in entries) else "; kind 'plugin', dims '9D': not recorded, inferred"),
    )


@app.command("runs")
def runs(
    algorithm: Annotated[str | None, typer.Argument(help="only this algorithm's runs")] = None,
    store: StoreOpt = Path(DEFAULT_STORE),
    json: JsonOpt = False,
) -> None:
    """Stored search runs, by id: name one with `results show --run ID` or `compare --run-a ID`."""
    stored = _open(store).runs(algorithm)
    if json:
        print_json(
            [
                {
                    "id": r.id,
                    "algorithm": r.algorithm,
                    "variant": r.variant,
                    "version": r.version,
                    "mode": r.mode,
                    "n_settings": len(r.settings),
                    "trials": [name for name, _ in r.trials],
                    "created_at": r.created_at,
                }
                for r in stored
            ]
        )
        return
    print_table(
        f"Search runs in {store}",
        ["run", "algorithm", "variant", "version", "mode", "settings", "trials"],
        [[r.id, r.algorithm, r.variant, r.version, r.mode, len(r.settings), len(r.trials)] for r in stored],
    )


@app.command("show")
def show(
    algorithm: Annotated[str, typer.Argument(help="stored algorithm")],
    variant: VariantOpt = None,
    version: Annotated[str | None, typer.Option("--version", help="algorithm version (default: current)")] = None,
    run: Annotated[
        int | None, typer.Option("--run", help="only the settings of this search run (`broadbench results runs`)")
    ] = None,
    per_trial: Annotated[bool, typer.Option("--per-trial", help="also print the per-trial table")] = False,
    seed: SeedOpt = 0,
    bootstrap: BootstrapOpt = N_BOOTSTRAP,
    store: StoreOpt = Path(DEFAULT_STORE),
    json: JsonOpt = False,
) -> None:
    """The search summary (TAGP, ITOP, groups, CV, CI) over every setting stored for one algorithm variant on
    all its stored trials (the leaderboard's and compare's definition), or over one search run."""
    summary = summary_from_store(
        _open(store), algorithm, variant, version=version, run=run, n_bootstrap=bootstrap, seed=seed
    )
    print_search(summary, per_trial, json)


@app.command("export")
def export(
    output: Annotated[Path, typer.Argument(help="file to write")],
    csv: Annotated[bool, typer.Option("--csv", help="write CSV")] = False,
    parquet: Annotated[bool, typer.Option("--parquet", help="write Parquet (needs pyarrow)")] = False,
    algorithm: Annotated[str | None, typer.Option("--algorithm", help="only this algorithm")] = None,
    variant: VariantOpt = None,
    store: StoreOpt = Path(DEFAULT_STORE),
    json: JsonOpt = False,
) -> None:
    """Every stored row as a flat table (one row per setting x trial)."""
    if csv == parquet:
        raise SelectionError(
            "choose exactly one of --csv and --parquet", hint="e.g. broadbench results export out.csv --csv"
        )
    db = _open(store)
    n = db.export_csv(output, algorithm, variant) if csv else db.export_parquet(output, algorithm, variant)
    if json:
        print_json({"path": str(output), "rows": n, "format": "csv" if csv else "parquet"})
    else:
        console.print(f"wrote {n} rows to {output}", markup=False)


def register(app_: typer.Typer) -> None:
    app_.add_typer(app, name="results")
