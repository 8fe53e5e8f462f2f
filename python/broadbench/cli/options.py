"""Options shared by several verbs, so each has one name and one meaning everywhere."""

from __future__ import annotations

import math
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
    "timeout_s": "--timeout",
    "trials": "--trials",
}
"""The option each library argument is given by, for errors that name an argument (``BroadbenchError.argument``)."""


def error_line(e: BroadbenchError) -> str:
    """The one line an expected error prints: the library's message, plus the option it is about."""
    flag = FLAGS.get(e.argument or "")
    return f"{e.one_line()} (option {flag})" if flag else e.one_line()


def finite(value: float | None) -> float | None:
    """Option callback: NaN and ±Inf are not a setting (they would pass every comparison-based check)."""
    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"{value} is not a finite number")
    return value


def positive(value: float | None) -> float | None:
    """Option callback: a finite number above zero (a threshold, a range, a duration)."""
    value = finite(value)
    if value is not None and value <= 0:
        raise typer.BadParameter(f"{value} is not above zero")
    return value


def non_negative(value: float | None) -> float | None:
    value = finite(value)
    if value is not None and value < 0:
        raise typer.BadParameter(f"{value} is below zero")
    return value


def parse_params(items: list[str] | None, option: str = "--param") -> dict[str, float]:
    params: dict[str, float] = {}
    for item in items or []:
        name, sep, value = (part.strip() for part in item.partition("="))
        try:
            if not sep or not name:
                raise ValueError
            number = float(value)
        except ValueError:
            raise SelectionError(f"{option} '{item}' is not NAME=NUMBER", hint=f"e.g. {option} beta=0.12") from None
        if name in params:
            raise SelectionError(
                f"{option} gives '{name}' twice ({params[name]:g} and {number:g})", hint="give it once"
            )
        params[name] = number
    return params
