"""Entry point: builds the command tree and maps expected errors to one line and exit code 2."""

from __future__ import annotations

import functools
import gc
import importlib
import os
import sys
from typing import Any

import typer
from rich.text import Text
from typer.core import TyperCommand, TyperGroup

import broadbench
from broadbench.cli.options import error_line
from broadbench.cli.output import err_console, set_wide
from broadbench.errors import BroadbenchError

VERBS: dict[str, tuple[str, str]] = {
    "eval": ("eval_cmd", "RMSE (total, heading, inclination) per trial and the mean over trials."),
    "algorithms": (
        "algorithms_cmd",
        "List registered algorithms: variants (6D ones have meaningless heading), parameters, where they run.",
    ),
    "search": (
        "search_cmd",
        "TAGP and ITOP by parameter search, with groups, cross-validated TAGP and a bootstrap CI.",
    ),
    "leaderboard": (
        "search_cmd",
        "Every algorithm over its default grid: TAGP, ITOP, CV TAGP and CI, and TAGP per group.",
    ),
    "compare": ("compare_cmd", "A against B on the same trials, each at its TAGP setting or at a given setting."),
    "rank": (
        "rank_cmd",
        "Per-trial ranks, Friedman test, Holm-corrected pairwise Wilcoxon tests, groups and rank intervals.",
    ),
    "report": (
        "report_cmd",
        "Paper figures 4, 8, 9, 10, generalization, tables (Markdown/CSV/LaTeX) and one self-contained report.html.",
    ),
    "robustness": (
        "robustness_cmd",
        "Each algorithm's TAGP as a sensor fault grows: at its clean TAGP setting and, with --retune, re-tuned.",
    ),
    "data": ("quality_cmd", "The BROAD dataset: list, inspect, download and check."),
    "results": ("results_cmd", "The results store: list, show and export stored evaluations."),
    "plot": ("report_cmd", "Single figures that need a fresh run (the report only reads the store)."),
    "prep": ("prep_cmd", "Build your own benchmark: synchronize, align, annotate and write BROAD-format trials."),
}
"""Verb → (module of broadbench.cli that registers it, the first paragraph of its help). A verb's module,
and the library it needs, is imported only when that verb runs or shows its help: `broadbench --version`
or `search` does not pay for numpy's or scipy's users elsewhere. The root help lists the verbs from here
(a test checks each line against the verb's own help)."""


@functools.cache
def load_verbs(module: str) -> dict[str, Any]:
    """The commands ``broadbench.cli.<module>`` registers, built once per process."""
    app = typer.Typer()
    importlib.import_module(f"broadbench.cli.{module}").register(app)
    commands = dict(typer.main.get_group(app).commands)
    _collecting(commands.values())
    return commands


def _collecting(commands: Any) -> None:
    """Each command's own work (a group's subcommands' too) runs with the cyclic garbage collector on:
    :func:`main` pauses it for start-up only. (Start-up's objects are not frozen out of it here: the
    collector would then count no long-lived objects and walk the command's own ones ever more often.)"""
    for command in commands:
        _collecting(getattr(command, "commands", {}).values())
        if command.callback is not None:
            command.callback = _resuming_gc(command.callback)


def _resuming_gc(callback: Any) -> Any:
    @functools.wraps(callback)
    def work(*args: Any, **kwargs: Any) -> Any:
        if _state["gc_paused"]:
            _state["gc_paused"] = False
            gc.enable()
        return callback(*args, **kwargs)

    return work


class _Verbs(TyperGroup):
    """The root group: every verb is known by name and summary, its module imported on first use."""

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        self._listing = False
        for name, (_, summary) in VERBS.items():
            self.commands.setdefault(name, TyperCommand(name, help=summary))

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        if cmd_name in VERBS and not self._listing:
            self.commands[cmd_name] = load_verbs(VERBS[cmd_name][0])[cmd_name]
        return super().get_command(ctx, cmd_name)

    def format_help(self, ctx: Any, formatter: Any) -> None:
        # The verb list needs only the summaries: no verb module is imported for `broadbench --help`.
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


app = typer.Typer(
    name="broadbench",
    cls=_Verbs,
    help="BROAD benchmark for robust inertial orientation estimation.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
_state = {"debug": False, "gc_paused": False}
# Usage errors (unknown command or option, bad value): click's own, or, from typer 0.22 on, those of the
# copy of click typer vendors, which derive from typer.TyperException (click itself is then not imported).
_USAGE_ERRORS: tuple[type[Any], ...] = (
    (typer.TyperException,) if hasattr(typer, "TyperException") else (importlib.import_module("click").ClickException,)
)


def _print_version(value: bool) -> None:
    # Eager, so it answers before the group asks for a command.
    if value:
        typer.echo(f"broadbench {broadbench.__version__}")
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
    # A command's process is mostly start-up: imports and option parsing allocate ~10⁶ objects that live
    # to the end, and the collector would walk them again and again (and once more at exit) for no
    # garbage. It resumes when the command's own work starts.
    gc.disable()
    _state["gc_paused"] = True
    try:
        code = run()
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (`broadbench data list | head -1`): stop quietly, with no traceback at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 1
    gc.freeze()  # nothing left to collect: interpreter shutdown need not walk every object again
    sys.exit(code)


if __name__ == "__main__":
    main()
