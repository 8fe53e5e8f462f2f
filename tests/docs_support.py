"""Where the documented examples live: the pages in docs/ (and the README's quick start), read by heading
with the docs hook's own reader, so the tests run exactly the text the site shows."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "hooks"))
import generate  # noqa: E402  (the mkdocs hook, importable from its folder)

markdown_section = generate.markdown_section

__all__ = ["DOCS", "ROOT", "generate", "markdown_section"]
