"""Entry point: builds the command tree and maps expected errors to one line and exit code 2."""

from __future__ import annotations

import os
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
from broadbench.cli.output import err_console, set_wide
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
    wide: bool = typer.Option(
        False, "--wide", help="tables with every column, unabbreviated (default: fit 100 columns); any verb takes it"
    ),
) -> None:
    _state["debug"] = debug
    set_wide(wide)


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
    """Runs the CLI; returns the exit code: 0 ok, 2 bad usage, input or data, 1 a bug (one line, the traceback
    with --debug), 130 interrupted. Without --debug nothing prints a traceback."""
    args = list(argv if argv is not None else sys.argv[1:])
    _state["debug"] = "--debug" in args
    # `--wide` is the root's option, but reads naturally after the verb (`broadbench leaderboard --wide`).
    if "--wide" in args[: args.index("--") if "--" in args else len(args)]:
        args = ["--wide", *(a for a in args if a != "--wide")]
    try:
        rc = app(args=args, standalone_mode=False)
        if rc == 130:  # typer swallows Ctrl-C and returns 130
            raise KeyboardInterrupt
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        err_console.print("aborted")
        return 1
    except KeyboardInterrupt:
        err_console.print("interrupted — results stored so far are kept; run the same command to resume")
        return 130
    except _USAGE_ERRORS as e:
        # A missing command: the help is already printed (typer's rich help goes to stdout); exit 2 so a
        # script whose command came out empty notices.
        if type(e).__name__ != "NoArgsIsHelpError":
            e.show()
        return e.exit_code
    except Exception as e:
        if _state["debug"]:
            raise
        return _report(e)
    return rc if isinstance(rc, int) else 0


def _report(e: Exception) -> int:
    """One line for an exception that reached the top: a user error (exit 2) or a bug (exit 1)."""
    if isinstance(e, BrokenPipeError):
        raise e  # not an error to report on a pipe that is gone: main() ends quietly
    code = 2
    if isinstance(e, BroadbenchError):
        text = error_line(e)
    elif isinstance(e, OSError) and e.strerror:
        # A file the user named cannot be read or written (permissions, a full disk, a folder in its place).
        where = next((str(f) for f in (e.filename, e.filename2) if f is not None), None)
        text = f"{where}: {e.strerror}" if where else e.strerror
    elif isinstance(e, MemoryError):
        text = "out of memory — select fewer trials or settings (--trials, a coarser --grid, --optimize)"
    else:
        code = 1
        text = (
            f"internal error ({type(e).__name__}: {' '.join(str(e).split())[:300]}) — "
            "run again with --debug for the traceback, and please report it"
        )
    err_console.print(Text.assemble(("error:", "red"), " ", text), highlight=False)
    return code


def main() -> None:
    try:
        code = run()
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (`broadbench data list | head -1`): stop quietly, with no traceback at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 1
    sys.exit(code)


if __name__ == "__main__":
    main()
