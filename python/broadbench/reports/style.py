"""One look for every figure: a colour-blind-safe palette, one colour per algorithm, one mark per metric.

Colour always means *algorithm* (the same colour in every figure of a report); the three error metrics
are told apart by line style and hatch, never by colour, so the two encodings cannot be confused.
The palette is Okabe & Ito's (distinguishable under the common colour-vision deficiencies), with
Paul Tol's *muted* set as overflow when a report holds more than eight algorithms.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import matplotlib

from broadbench.metrics import Metric

if TYPE_CHECKING:
    from matplotlib.typing import LineStyleType, RcKeyType

OKABE_ITO = {
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "bluish_green": "#009E73",
    "reddish_purple": "#CC79A7",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "black": "#000000",
    "yellow": "#F0E442",
}
_TOL_MUTED = ("#332288", "#88CCEE", "#44AA99", "#117733", "#999933", "#DDCC77", "#CC6677", "#882255", "#AA4499")

# Built-in algorithms keep their colour whatever else a report contains, so figures of different
# reports can be compared side by side; the paper's four (Madgwick, Mahony, LIG, GUO) get the strongest.
_FIXED = {
    "madgwick": OKABE_ITO["blue"],
    "mahony": OKABE_ITO["vermillion"],
    "lig": OKABE_ITO["bluish_green"],
    "guo": OKABE_ITO["reddish_purple"],
    "vqf": OKABE_ITO["sky_blue"],
    "triad": OKABE_ITO["orange"],
    "strapdown": OKABE_ITO["black"],
    "fusion": _TOL_MUTED[7],  # wine
}
# Yellow last: it is the weakest on white.
_FREE = (
    tuple(c for c in OKABE_ITO.values() if c not in _FIXED.values() and c != OKABE_ITO["yellow"])
    + tuple(c for c in _TOL_MUTED if c not in _FIXED.values())
    + (OKABE_ITO["yellow"],)
)

LINESTYLE: dict[Metric, LineStyleType] = {Metric.TOTAL: "-", Metric.HEADING: "--", Metric.INCLINATION: "-."}
HATCH = {Metric.TOTAL: "", Metric.HEADING: "////", Metric.INCLINATION: ".."}
METRIC_LABEL = {Metric.TOTAL: "total", Metric.HEADING: "heading", Metric.INCLINATION: "inclination"}
NEUTRAL = "#7F7F7F"
MOTION_SHADE = "#E8E8E8"

SINGLE_COLUMN_IN = 3.5  # 89 mm, the usual single-column width of journals
DOUBLE_COLUMN_IN = 7.2  # 183 mm

RC: dict[RcKeyType, Any] = {  # rcParams values are of many types
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
    "legend.frameon": False,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.color": "#DDDDDD",
    "grid.linewidth": 0.5,
    "axes.axisbelow": True,
    "lines.linewidth": 1.2,
    "hatch.linewidth": 0.6,
    "savefig.dpi": 300,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.02,
    "pdf.fonttype": 42,  # TrueType in PDFs, so journals' checkers accept the fonts
    "svg.fonttype": "path",  # glyphs as paths: the SVG renders identically with no fonts installed
    "figure.constrained_layout.use": True,
}


def algorithm_base(label: str) -> str:
    """``madgwick@xio`` → ``madgwick``: a built-in's variants start from its fixed colour."""
    return label.split("@", 1)[0]


class Palette:
    """Colour of each algorithm label of one report: fixed for built-ins, then the free safe colours in
    order, then (past 17 algorithms, where no palette stays colour-blind safe) matplotlib's tab20."""

    def __init__(self, labels: Iterable[str] = ()):
        self._colors: dict[str, str] = {}
        labels = list(dict.fromkeys(labels))
        # Built-ins first, so that their colour never depends on which other algorithms a report holds.
        for label in labels:
            fixed = _FIXED.get(algorithm_base(label))
            if fixed is not None and fixed not in self._colors.values():
                self._colors[label] = fixed
        for label in labels:
            if label not in self._colors:
                self[label]

    def __getitem__(self, label: str) -> str:
        if label not in self._colors:
            used = set(self._colors.values())
            fixed = _FIXED.get(algorithm_base(label))
            candidates = ((fixed,) if fixed else ()) + _FREE + tuple(_FIXED.values()) + _overflow()
            self._colors[label] = next((c for c in candidates if c not in used), NEUTRAL)
        return self._colors[label]

    @property
    def colors(self) -> dict[str, str]:
        return dict(self._colors)


def _overflow() -> tuple[str, ...]:
    from matplotlib.colors import to_hex

    return tuple(to_hex(c).upper() for c in matplotlib.colormaps["tab20"].colors)  # type: ignore[attr-defined]  # a ListedColormap


@contextmanager
def figure_style() -> Iterator[None]:
    """The report's rcParams for creating, drawing and saving a figure."""
    with matplotlib.rc_context(RC):
        yield
