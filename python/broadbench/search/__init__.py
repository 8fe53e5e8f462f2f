"""The benchmark engine: parameter search for TAGP and ITOP (paper Section 4.4), group breakdown,
cross-validated TAGP, bootstrap CI, continuous optimisation, and paired comparison.

``search(trials, "madgwick", variant="xio")`` runs (or loads from the store) a grid and returns a
:class:`SearchSummary`; ``summary_from_store(store, algorithm, variant)`` builds the same summary from
stored rows without recomputing.
"""

from broadbench.search.engine import search, summary_from_store
from broadbench.search.grid import default_values, parse_grid_item, resolve_grid
from broadbench.search.summary import SearchSummary, best_common, bootstrap_tagp, summarize

__all__ = [
    "SearchSummary",
    "best_common",
    "bootstrap_tagp",
    "default_values",
    "parse_grid_item",
    "resolve_grid",
    "search",
    "summarize",
    "summary_from_store",
]
