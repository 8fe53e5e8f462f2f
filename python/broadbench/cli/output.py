"""Printing results: rich tables for people, ``--json`` for machines, the trial-count note.

Tables fit a 100-column terminal by default: columns marked :class:`Wide` are left out, and so are
:class:`Spare` ones the terminal has no room for; long parameter names are abbreviated; and ``broadbench --wide``
(or ``VERB --wide``) prints every column in full.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import textwrap
from collections.abc import Iterable, Sequence

from rich.cells import cell_len
from rich.console import Console
from rich.table import Table
from rich.text import Text

COMPACT_WIDTH = 100
FOLD_WIDTH = 24  # a one-word cell longer than this may fold when nothing else makes a table fit
# Wide piped output (CI logs, files) gets room for every column: a line is as long as its table needs.
WIDE_WIDTH = 320

# A terminal reports its own width and COLUMNS overrides it; a pipe without COLUMNS gets the compact width.
_DEFAULT_WIDTH = None if sys.stdout.isatty() or "COLUMNS" in os.environ else COMPACT_WIDTH
# No emoji codes: a plugin named mod:ok must not print as "mod🆗".
console = Console(width=_DEFAULT_WIDTH, emoji=False)
err_console = Console(stderr=True, soft_wrap=True, emoji=False)
_state = {"wide": False}


class Wide(str):
    """A column name printed only with ``--wide``."""


class Spare(str):
    """A column name printed when the compact table has room for it (always with ``--wide``); spare columns
    are left out from the right until the table fits the terminal."""


def set_wide(wide: bool) -> None:
    """``--wide``: every column, settings unabbreviated, and (piped) lines as long as the tables need."""
    _state["wide"] = wide
    if not console.is_terminal:
        console.width = WIDE_WIDTH if wide else _DEFAULT_WIDTH  # type: ignore[assignment]


def is_wide() -> bool:
    return _state["wide"]


def short_name(name: str) -> str:
    """A parameter name for a compact table: ``sigma_gyr`` → ``σgyr``, ``acceleration_rejection`` → ``acc_rej``."""
    if is_wide():
        return name
    name = re.sub(r"^sigma_", "σ", name)
    return "_".join(part[:3] for part in name.split("_")) if len(name) > 10 else name


def short_value(value: float) -> str:
    return f"{value:g}" if is_wide() else f"{value:.3g}"


def fmt(value: float, digits: int = 3) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _cell(v) -> str:
    return fmt(v) if isinstance(v, float) else str(v)


def print_table(
    title: str,
    columns: Sequence[str],
    rows: Iterable[Sequence],
    *,
    caption: str | None = None,
    footer_rows: Iterable[Sequence] = (),
    repeat: int = 1,
) -> None:
    """Prints a table; unless ``--wide``, :class:`Wide` columns are left out, and so are :class:`Spare` ones
    the terminal has no room for (a row cut at the right edge would lose its last cells silently); the caption
    names what was left out. A table that still does not fit folds its overlong one-word cells, and then is
    printed in parts, one below the other, each repeating the first ``repeat`` columns (its row labels; with
    ``repeat`` 0 it is printed whole)."""
    rows, footer_rows = list(rows), list(footer_rows)
    keep = [i for i, c in enumerate(columns) if is_wide() or not isinstance(c, Wide)]
    spare = [i for i in keep if isinstance(columns[i], Spare)]
    texts = [title, caption or "", *columns, *(_cell(v) for r in rows + footer_rows for v in r)]

    def table_of(cols: list[int], part_title: str = title, part_caption: str | None = None, fold=False) -> Table:
        hidden = [c.replace("\n", " ") for i, c in enumerate(columns) if i not in keep]
        note = "; ".join(filter(None, [caption, "--wide adds " + ", ".join(hidden) if hidden else ""]))
        part = note if part_caption is None else part_caption
        return _table(part_title, columns, cols, rows, footer_rows, part, fold)

    table = table_of(keep)
    while not is_wide() and spare and not _fits(table, texts):
        keep.remove(spare.pop())
        table = table_of(keep)
    fits = is_wide() or _fits(table, texts)
    fold = not fits
    if fold:
        # A cell too long for any terminal (a plugin's file path) folds onto more lines rather than being cut.
        table = table_of(keep, fold=True)
        fits = _fits(table, texts)
    if fits or not repeat or len(keep) <= repeat:
        console.print(table)
        return
    # Still too wide for this terminal (narrower than the 100 columns the tables are made for): the terminal
    # would crop every line at its right edge, so the columns go into parts that each fit.
    parts: list[list[int]] = []
    for i in keep[repeat:]:
        if parts and _fits(table_of(keep[:repeat] + parts[-1] + [i], fold=fold), texts):
            parts[-1].append(i)
        else:
            parts.append([i])
    for k, part in enumerate(parts, 1):
        last = k == len(parts)
        console.print(table_of(keep[:repeat] + part, f"{title} (part {k} of {len(parts)})", None if last else "", fold))


def _fits(table: Table, texts: list[str]) -> bool:
    """Whether rich lays the table out within the console without cutting a cell ("…") or cropping its lines
    at the right edge (rich's own measurement of a table can be either side of that: a header never wraps)."""
    rendered = "".join(segment.text for segment in console.render(table, console.options))
    width = max((cell_len(line) for line in rendered.splitlines()), default=0)
    return width <= console.width and rendered.count("…") <= sum(t.count("…") for t in texts)


def _table(
    title: str, columns: Sequence[str], keep: list[int], rows: list, footer_rows: list, caption: str, fold: bool = False
):
    body = [[_cell(r[i]) for i in keep] for r in rows]
    footer = [[_cell(r[i]) for i in keep] for r in footer_rows]
    # Titles, captions and cells hold names, paths and reasons from users: text, never markup ("[/]" in a
    # failure reason would otherwise raise, and "[red]" vanish).
    table = Table(title=Text(title), caption=Text(caption) if caption else None, show_lines=False)
    for k, i in enumerate(keep):
        cells = [r[k] for r in body + footer]
        widest = max(map(len, cells), default=1)
        # rich keeps a header whole, so a compact table wraps it to its column's content (TAGP / total).
        header = columns[i] if is_wide() else textwrap.fill(columns[i], max(widest, 1), break_long_words=False)
        # One-word cells (numbers, names) never wrap, so a narrow terminal cannot split or cut them; rich
        # narrows the columns of several words (settings, groups, notes) instead, down to their longest word.
        single = all(len(c.split()) <= 1 for c in cells)
        longest = max((len(w) for c in cells for w in c.split()), default=1)
        folds = fold and single and widest > FOLD_WIDTH
        table.add_column(
            header,
            justify="left" if k == 0 else "right",
            no_wrap=single and not folds,
            overflow="fold" if folds else "ellipsis",
            min_width=None if single else min(longest, FOLD_WIDTH) if fold else longest,
        )
    for r in body:
        table.add_row(*map(Text, r))
    if footer:
        table.add_section()
        for r in footer:
            table.add_row(*map(Text, r), style="bold")
    return table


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
