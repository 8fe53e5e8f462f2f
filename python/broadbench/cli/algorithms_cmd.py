"""``broadbench algorithms``: what the registry holds — variants, capabilities, parameters, versions."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.markup import escape

from broadbench.algorithms import catalog
from broadbench.cli.options import JsonOpt
from broadbench.cli.output import Wide, console, is_wide, print_json, print_table


def register(app: typer.Typer) -> None:
    app.command("algorithms")(algorithms)


def _param_text(p) -> str:
    unit = f" {p.unit}" if p.unit else ""
    if not is_wide():
        return f"{p.name}={p.default:g}{unit}"
    lo, hi = p.bounds
    return f"{p.name}={p.default:g}{unit} [{lo:g}, {hi:g}] {p.scale}"


def algorithms(
    names: Annotated[
        list[str] | None, typer.Argument(help="only these (registered names or module:function plugins)")
    ] = None,
    json: JsonOpt = False,
) -> None:
    """List registered algorithms: variants (6D ones have meaningless heading), parameters, where they run."""
    cat = catalog(names)
    if json:
        print_json(cat.to_json())
        return
    rows = []
    for a in cat.algorithms:
        variants = " ".join(v + ("*" if a.heading_meaningless(v) else "") for v in a.variants)
        rows.append(
            [
                a.name,
                variants,
                a.runs_in + (" (slow)" if a.slow else ""),
                a.version,
                "; ".join(_param_text(p) for p in a.params) or "—",
            ]
        )
    print_table(
        "Registered algorithms",
        [
            "name",
            "variants",
            "runs in",
            Wide("version"),
            "parameters: default \\[bounds] scale" if is_wide() else "parameters: default",
        ],
        rows,
        caption="* 6D variant: heading is relative to an arbitrary start, heading/total errors are shown as —",
    )
    for name, reason in cat.broken.items():
        console.print(f"[yellow]plugin {escape(name)} failed to load:[/yellow] {escape(reason)}", highlight=False)
