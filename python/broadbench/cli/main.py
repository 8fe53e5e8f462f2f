"""Entry point: builds the command tree and maps expected errors to one line and exit code 2."""

from __future__ import annotations

import sys
from typing import Any

import click
import typer
from rich.text import Text

from broadbench import __version__
from broadbench.cli import (
    algorithms_cmd,
    compare_cmd,
    data_cmd,
    eval_cmd,
    prep_cmd,
    quality_cmd,
    rank_cmd,
    report_cmd,
    results_cmd,
    robustness_cmd,
    search_cmd,
)
from broadbench.cli.options import error_line
from broadbench.cli.output import err_console
from broadbench.errors import BroadbenchError

app = typer.Typer(
    name="broadbench",
    help="BROAD benchmark for robust inertial orientation estimation.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
_state = {"debug": False}
# Usage errors (unknown command or option, bad value): click's own, and the copy of click that typer ≥ 0.22
# vendors, whose exceptions derive from typer.TyperException instead.
_USAGE_ERRORS: tuple[type[Any], ...] = (click.ClickException,) + (
    (typer.TyperException,) if hasattr(typer, "TyperException") else ()
)


def _print_version(value: bool) -> None:
    # Eager, so it answers before the group asks for a command.
    if value:
        typer.echo(f"broadbench {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="show tracebacks instead of one-line errors"),
    version: bool = typer.Option(
        False, "--version", help="print the version and exit", is_eager=True, callback=_print_version
    ),
) -> None:
    _state["debug"] = debug


app.add_typer(data_cmd.app, name="data")
eval_cmd.register(app)
algorithms_cmd.register(app)
search_cmd.register(app)
results_cmd.register(app)
compare_cmd.register(app)
rank_cmd.register(app)
report_cmd.register(app)
robustness_cmd.register(app)
quality_cmd.register()
app.add_typer(prep_cmd.app, name="prep")


def run(argv: list[str] | None = None) -> int:
    """Runs the CLI; returns the exit code (0 ok, 2 bad input or data, 1 interrupted)."""
    _state["debug"] = "--debug" in (argv if argv is not None else sys.argv[1:])
    try:
        rc = app(args=argv, standalone_mode=False)
        if rc == 130:  # typer swallows Ctrl-C and returns 130
            raise KeyboardInterrupt
    except BroadbenchError as e:
        if _state["debug"]:
            raise
        err_console.print(Text.assemble(("error:", "red"), " ", error_line(e)), highlight=False)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        err_console.print("aborted")
        return 1
    except KeyboardInterrupt:
        err_console.print("interrupted — results stored so far are kept; run the same command to resume")
        return 130
    except _USAGE_ERRORS as e:
        e.show()
        return e.exit_code
    return rc if isinstance(rc, int) else 0


def main() -> None:
    sys.exit(run())


if __name__ == "__main__":
    main()
