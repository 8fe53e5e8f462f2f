"""The benchmark engine: parameter search for TAGP and ITOP (paper Section 4.4), group breakdown,
cross-validated TAGP, bootstrap CI, continuous optimisation, and paired comparison.

``search(trials, "madgwick", variant="xio")`` runs (or loads from the store) a grid and returns a
:class:`SearchSummary`; ``summary_from_store(store, algorithm, variant)`` builds the same summary from
stored rows without recomputing. ``tagp_setting(store, algorithm, variant, trials)`` is the one
definition of which stored settings an algorithm's TAGP is taken over (see :mod:`broadbench.search.tagp`).
"""

from broadbench.search.engine import search, summary_from_store
from broadbench.search.grid import default_values, parse_grid_item, resolve_grid
from broadbench.search.summary import SearchSummary, best_common, bootstrap_tagp, format_setting, summarize
from broadbench.search.tagp import TagpChoice, tagp_setting

__all__ = [
    "SearchSummary",
    "TagpChoice",
    "best_common",
    "bootstrap_tagp",
    "default_values",
    "format_setting",
    "parse_grid_item",
    "resolve_grid",
    "search",
    "summarize",
    "summary_from_store",
    "tagp_setting",
]
