"""MkDocs hook: what the pages say about the code is generated from it at build time, so it cannot go stale.

The pages themselves are the Markdown files in docs/ (and the tests run their examples as written).

* ``<!-- cli-reference -->`` becomes the reference of every ``broadbench`` command, walked from the click
  commands behind the typer app (a renamed option changes the page).
* ``<!-- readme: HEADING -->`` becomes that section of README.md (the quick start, which the README keeps), so
  the home page and the README say the same thing; a heading that no longer exists fails the build.
"""

from __future__ import annotations

import re
from pathlib import Path

import typer.main

ROOT = Path(__file__).resolve().parents[2]


def markdown_section(path: Path, heading: str) -> str:
    """The text under the heading ``heading`` (any level, matched exactly) of the Markdown file ``path``, up to the
    next heading of the same or a higher level; lines inside code fences are never headings (``# file.py``)."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    fenced, start, level = False, None, 0
    for i, line in enumerate(lines):
        if line.startswith(("```", "~~~")):
            fenced = not fenced
        m = None if fenced else re.match(r"(#{1,6}) (.*?)\s*$", line)
        if m and start is not None and len(m[1]) <= level:
            return "".join(lines[start:i]).strip()
        if m and start is None and m[2] == heading:
            start, level = i + 1, len(m[1])
    if start is None:
        raise ValueError(f"{path.name} has no heading '{heading}'")
    return "".join(lines[start:]).strip()


# typer ≥ 0.22 vendors its own copy of click, so commands and parameters are read by what they have, not their class.
def _option_line(p) -> str:
    help_text = (p.help or "").replace("|", "\\|").replace("\n", " ")
    if p.param_type_name == "argument":
        optional = "" if p.required else ", optional"
        repeat = ", repeatable" if p.nargs == -1 else ""
        return f"| `{(p.metavar or p.name).upper()}` | argument{optional}{repeat} | {help_text} |"
    names = ", ".join(f"`{o}`" for o in p.opts + p.secondary_opts)
    default = getattr(p.default, "value", p.default)  # an Enum's value, as typed on the command line
    kind = "flag" if p.is_flag else ("repeatable" if p.multiple else "")
    if not p.is_flag and default not in (None, [], ()):
        kind = (kind + ", " if kind else "") + f"default `{default}`"
    return f"| {names} | {kind} | {help_text} |"


def _command(cmd, path: list[str], out: list[str]) -> None:
    if getattr(cmd, "hidden", False):
        return
    name = " ".join(path)
    if path[1:]:
        out.append(f"{'#' * min(len(path), 4)} `{name}`\n")
    doc = (cmd.help or "").strip()
    if doc:
        out.append(doc + "\n")
    params = [p for p in cmd.params if not getattr(p, "hidden", False) and p.name != "help"]
    if params:
        out.append("| name | kind | meaning |\n|---|---|---|")
        out += [_option_line(p) for p in params]
        out.append("")
    if hasattr(cmd, "commands"):
        for sub in sorted(cmd.commands):
            # get_command, not commands[sub]: the root loads a verb's module only when asked for it.
            _command(cmd.get_command(None, sub), [*path, sub], out)


def cli_reference() -> str:
    from broadbench.cli.main import app

    out: list[str] = []
    _command(typer.main.get_command(app), ["broadbench"], out)
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if "<!-- cli-reference -->" in markdown:
        markdown = markdown.replace("<!-- cli-reference -->", cli_reference())
    return re.sub(r"<!-- readme: (.+?) -->", lambda m: markdown_section(ROOT / "README.md", m[1].strip()), markdown)
