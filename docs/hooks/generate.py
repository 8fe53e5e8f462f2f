"""MkDocs hook: pages are generated from the code and the README at build time, so they cannot go stale.

* ``<!-- cli-reference -->`` becomes the reference of every ``broadbench`` command, walked from the click
  commands behind the typer app (a renamed option changes the page).
* ``<!-- readme: HEADING -->`` becomes that ``##`` section of README.md, so a page and the README say the
  same thing; a heading that no longer exists fails the build.
"""

from __future__ import annotations

import re
from pathlib import Path

import typer.main

ROOT = Path(__file__).resolve().parents[2]


def _readme_section(heading: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    sections = re.split(r"^(?=## )", text, flags=re.M)
    for s in sections:
        first, _, body = s.partition("\n")
        if first.strip() == f"## {heading}":
            # The section's own subheadings sit one level below the page title.
            return re.sub(r"^(#{3,}) ", r"\1 ", body.strip())
    raise ValueError(f"README.md has no section '## {heading}' (named in a docs page)")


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
            _command(cmd.commands[sub], [*path, sub], out)


def cli_reference() -> str:
    from broadbench.cli.main import app

    out: list[str] = []
    _command(typer.main.get_command(app), ["broadbench"], out)
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if "<!-- cli-reference -->" in markdown:
        markdown = markdown.replace("<!-- cli-reference -->", cli_reference())
    return re.sub(r"<!-- readme: (.+?) -->", lambda m: _readme_section(m[1].strip()), markdown)
