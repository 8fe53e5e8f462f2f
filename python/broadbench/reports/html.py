"""One self-contained ``report.html``: every figure inlined as an SVG data URI, tables as HTML, styles
inline, no script and no external reference, so it opens offline and can be mailed as one file."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass

from broadbench.reports.tables import Table

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2rem auto; max-width: 72rem;
       padding: 0 1rem; color: #222; line-height: 1.45; }
h1 { font-size: 1.6rem; margin-bottom: 0.2rem; } h2 { font-size: 1.2rem; margin-top: 2.2rem;
     border-bottom: 1px solid #ddd; padding-bottom: 0.2rem; }
.caveat { color: #8a4b00; font-weight: 600; }
figure { margin: 1.2rem 0; } figure img { max-width: 100%; height: auto; display: block; }
figcaption { font-size: 0.9rem; color: #444; margin-top: 0.3rem; max-width: 60rem; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.6rem 0; font-variant-numeric: tabular-nums; }
caption { text-align: left; font-weight: 600; padding-bottom: 0.3rem; }
th, td { padding: 0.2rem 0.55rem; text-align: right; border-bottom: 1px solid #eee; white-space: nowrap; }
th:first-child, td:first-child { text-align: left; }
thead th { border-bottom: 2px solid #888; white-space: normal; vertical-align: bottom; max-width: 7rem; }
td.text, th.text { text-align: left; white-space: normal; min-width: 6rem; max-width: 22rem; }
.scroll { overflow-x: auto; } .note { font-size: 0.85rem; color: #555; margin-top: 0; }
dl.prov { display: grid; grid-template-columns: max-content 1fr; gap: 0.15rem 1rem; font-size: 0.9rem; }
dl.prov dt { font-weight: 600; } dl.prov dd { margin: 0; font-family: ui-monospace, monospace; word-break: break-all; }
details { margin: 0.6rem 0; } summary { cursor: pointer; font-weight: 600; }
.missing { color: #777; font-style: italic; }
nav { font-size: 0.9rem; margin: 0.4rem 0 1rem; } nav a { color: #0072B2; text-decoration: none; }
"""


@dataclass(frozen=True)
class FigureBlock:
    """A figure of the report: its SVG bytes, a caption, an id for links, and its width in inches."""

    key: str
    title: str
    caption: str
    svg: bytes
    width_in: float = 7.2


@dataclass(frozen=True)
class TrialErrors:
    """One algorithm's per-trial error plots (at its TAGP setting), linked from its leaderboard row."""

    algorithm: str
    variant: str
    label: str
    params: str
    figures: list[FigureBlock]

    @property
    def anchor(self) -> str:
        return "errors-" + re.sub(r"[^A-Za-z0-9_-]+", "-", self.label)


@dataclass(frozen=True)
class Section:
    """A section of its own after the figures (e.g. Robustness): a heading, a paragraph, tables, figures."""

    key: str
    title: str
    text: str
    tables: list[Table]
    figures: list[FigureBlock]


def _short(title: str) -> str:
    """``Figure 8 — madgwick: mean RMSE …`` → ``Figure 8 — madgwick``; ``Figure 9 — errors …`` → ``Figure 9``."""
    return title.split(":")[0] if ":" in title else title.split(" — ")[0]


def svg_data_uri(svg: bytes) -> str:
    return "data:image/svg+xml;base64," + base64.b64encode(svg).decode("ascii")


def _figure(f: FigureBlock) -> str:
    esc = html.escape
    # Single-column figures drawn at print size look tiny on screen: show all at ~1.5x, within the page.
    return (
        f'<figure id="{esc(f.key)}"><img src="{svg_data_uri(f.svg)}" alt="{esc(f.title)}" '
        f'style="width: min(100%, {f.width_in * 150:.0f}px)">'
        f"<figcaption><strong>{esc(f.title)}.</strong> {esc(f.caption)}</figcaption></figure>"
    )


def render_html(
    *,
    title: str,
    caveat: str,
    provenance: list[tuple[str, str]],
    leaderboard: Table,
    figures: list[FigureBlock],
    tables: list[Table],
    hashes: list[tuple[str, str]],
    skipped: list[str],
    trial_errors: Sequence[TrialErrors] = (),
    trial_errors_note: str = "",
    sections: Sequence[Section] = (),
) -> str:
    esc = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        # No network: the report must render identically offline, so it may load nothing at all.
        '<meta http-equiv="Content-Security-Policy" '
        "content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">",
        f"<title>{esc(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
        f"<h1>{esc(title)}</h1>",
        f'<p class="caveat">{esc(caveat)}</p>',
        '<nav><a href="#leaderboard">Leaderboard</a> · '
        + " · ".join(f'<a href="#{esc(f.key)}">{esc(_short(f.title))}</a>' for f in figures)
        + ' · <a href="#per-trial">Per-trial errors</a>'
        + "".join(f' · <a href="#{esc(x.key)}">{esc(x.title)}</a>' for x in sections)
        + ' · <a href="#tables">Tables</a> · <a href="#provenance">Provenance</a></nav>',
        '<h2 id="leaderboard">Leaderboard</h2>',
        '<div class="scroll">'
        + leaderboard.to_html({(e.algorithm, e.variant): f"#{e.anchor}" for e in trial_errors})
        + "</div>",
        '<h2 id="figures">Figures</h2>',
    ]
    parts += [_figure(f) for f in figures]
    for s in skipped:
        parts.append(f'<p class="missing">{esc(s)}</p>')
    parts.append('<h2 id="per-trial">Per-trial errors</h2>')
    if trial_errors_note:
        parts.append(f'<p class="{"note" if trial_errors else "missing"}">{esc(trial_errors_note)}</p>')
    for e in trial_errors:
        # One section per algorithm, folded: each holds a plot per trial (the leaderboard links here).
        parts.append(
            f'<details id="{esc(e.anchor)}" open><summary>{esc(e.label)} at its TAGP setting ({esc(e.params)})'
            f"</summary>"
        )
        parts += [_figure(f) for f in e.figures]
        parts.append("</details>")
    for x in sections:
        parts.append(f'<h2 id="{esc(x.key)}">{esc(x.title)}</h2>')
        parts.append(f"<p>{esc(x.text)}</p>")
        parts += [f'<div class="scroll">{t.to_html()}</div>' for t in x.tables]
        parts += [_figure(f) for f in x.figures]
    parts.append('<h2 id="tables">Tables</h2>')
    for k, t in enumerate(tables):
        # The first (per group) open; the long per-trial table folded.
        parts.append(
            f"<details{' open' if k == 0 else ''}><summary>{esc(t.title)}</summary>"
            f'<div class="scroll">{t.to_html()}</div></details>'
        )
    parts.append('<h2 id="provenance">Provenance</h2><dl class="prov">')
    parts += [f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in provenance]
    parts.append("</dl>")
    parts.append(
        '<details><summary>Data files (SHA-256)</summary><div class="scroll"><table><thead><tr>'
        "<th>trial</th><th>SHA-256 of the trial file</th></tr></thead><tbody>"
    )
    parts += [f"<tr><td>{esc(n)}</td><td>{esc(h)}</td></tr>" for n, h in hashes]
    parts.append("</tbody></table></div></details>")
    parts += ["</body>", "</html>"]
    return "\n".join(parts) + "\n"
