"""Printing results: rich tables for people, ``--json`` for machines, the trial-count note."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable, Sequence

from rich.console import Console
from rich.table import Table
from rich.text import Text

# Piped output (CI logs, files) gets a wide fixed width so tables with long trial names stay readable.
# No emoji codes: a plugin named mod:ok must not print as "mod🆗".
console = Console(width=None if sys.stdout.isatty() else 200, emoji=False)
err_console = Console(stderr=True, soft_wrap=True, emoji=False)


def fmt(value: float, digits: int = 3) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def print_table(
    title: str,
    columns: Sequence[str],
    rows: Iterable[Sequence],
    *,
    caption: str | None = None,
    footer_rows: Iterable[Sequence] = (),
) -> None:
    # Titles, captions and cells hold names, paths and reasons from users: text, never markup ("[/]" in a
    # failure reason would otherwise raise, and "[red]" vanish).
    table = Table(title=Text(title), caption=Text(caption) if caption else None, show_lines=False)
    for i, c in enumerate(columns):
        table.add_column(c, justify="left" if i == 0 else "right")
    for r in rows:
        table.add_row(*_cells(r))
    footer_rows = list(footer_rows)
    if footer_rows:
        table.add_section()
        for r in footer_rows:
            table.add_row(*_cells(r), style="bold")
    console.print(table)


def _cells(row: Sequence) -> list[Text]:
    return [Text(fmt(v) if isinstance(v, float) else str(v)) for v in row]


def json_safe(obj):
    """The document with every NaN/±Inf as null: bare NaN is not JSON, and every number that is missing
    has a status or count beside it saying why (``status``, ``n_failed``, ``failures``)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "dtype") and getattr(obj, "shape", None) == ():  # NumPy scalars
        return json_safe(obj.item())
    return obj


def print_json(obj) -> None:
    sys.stdout.write(json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n")
