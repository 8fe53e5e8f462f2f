"""Options shared by several verbs, so each has one name and one meaning everywhere."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from broadbench.errors import BroadbenchError, SelectionError

DataOpt = Annotated[
    Path | None, typer.Option("--data", help="BROAD folder (default: $BROADBENCH_DATA, then the user data dir)")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON document instead of tables")]
TrialsOpt = Annotated[str | None, typer.Option("--trials", help="selection: names, numbers, 24-31, globs, group:NAME")]
ParamOpt = Annotated[list[str] | None, typer.Option("--param", "-p", help="parameter NAME=VALUE (repeatable)")]
VariantOpt = Annotated[str | None, typer.Option("--variant", help="algorithm variant")]
CflagsOpt = Annotated[
    str | None,
    typer.Option("--cflags", help="compiler flags for C plugins (*.c/*.cpp; default: $BROADBENCH_CFLAGS, else -O2)"),
]

FLAGS = {
    "budget": "--budget",
    "grid_items": "--grid",
    "jobs": "--jobs",
    "optimize": "--optimize",
    "refine": "--refine",
    "scheduler": "--scheduler",
    "trials": "--trials",
}
"""The option each library argument is given by, for errors that name an argument (``BroadbenchError.argument``)."""


def error_line(e: BroadbenchError) -> str:
    """The one line an expected error prints: the library's message, plus the option it is about."""
    flag = FLAGS.get(e.argument or "")
    return f"{e.one_line()} (option {flag})" if flag else e.one_line()


def parse_params(items: list[str] | None) -> dict[str, float]:
    params = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            params[name.strip()] = float(value)
        except ValueError:
            raise SelectionError(f"--param '{item}' is not NAME=NUMBER", hint="e.g. --param beta=0.12") from None
    return params
