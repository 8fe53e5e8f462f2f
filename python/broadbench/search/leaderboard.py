"""The leaderboard: every algorithm searched over its default grid on the same trials, ranked by TAGP."""

from __future__ import annotations

from dataclasses import dataclass, field

from broadbench.algorithms import algorithm_names, get
from broadbench.errors import SelectionError
from broadbench.results import GridResult
from broadbench.search.summary import N_BOOTSTRAP, SearchSummary
from broadbench.store import ResultsStore, kind_of


def builtin_algorithms() -> list[str]:
    """broadbench's own algorithms (not adapters of third-party packages, not plugins)."""
    return [name for name in algorithm_names() if kind_of(get(name)) == "builtin"]


INCLUDE_SLOW_COMMAND = "broadbench leaderboard --include-slow"


def default_targets(include_slow: bool = False) -> list[str]:
    """What the leaderboard compares by default: the built-in algorithms and every adapter whose
    library is installed (an adapter of a missing library would only fail on every trial) — without
    the slow ones (pure-Python filters, ~100× slower than the rest) unless ``include_slow``."""
    return [name for name in _installed() if include_slow or not get(name).slow]


def slow_targets() -> list[str]:
    """The installed algorithms a default leaderboard leaves out for their speed."""
    return [name for name in _installed() if get(name).slow]


def _installed() -> list[str]:
    import importlib.util

    return [
        name
        for name in algorithm_names()
        if kind_of(a := get(name)) == "builtin"
        or (kind_of(a) == "adapter" and importlib.util.find_spec(a.source.split(".")[0]) is not None)
    ]


def parse_target(target: str) -> tuple[str, str | None]:
    """``ALGO`` or ``ALGO@VARIANT`` (``@`` because plugin references already use ``module:function``)."""
    name, _, variant = target.partition("@")
    if not name:
        raise SelectionError(f"'{target}' names no algorithm", hint="use ALGO or ALGO@VARIANT, e.g. madgwick@xio")
    return name, variant or None


@dataclass
class Leaderboard:
    summaries: list[SearchSummary]
    not_run: list[str] = field(default_factory=list)  # slow algorithms left out; INCLUDE_SLOW_COMMAND adds them
    # Each summary's settings × trials (TagpChoice.grid), so that ranking them reads nothing back from the store.
    grids: list[GridResult] = field(default_factory=list, repr=False)

    @property
    def ranked(self) -> list[SearchSummary]:
        def key(s: SearchSummary):
            # 6D entries (tuned on inclination, heading arbitrary) cannot be ranked on the total: they go last.
            v = s.tagp[s.tuned_on.key]
            return (s.six_d, s.tagp["n_failed"], float("inf") if v is None else v)

        return sorted(self.summaries, key=key)

    def to_json(self) -> dict:
        first = self.summaries[0] if self.summaries else None
        return {
            "n_trials": first.n_trials if first else 0,
            "n_trials_total": first.n_trials_total if first else 0,
            "entries": [{"rank": k + 1, **s.to_json()} for k, s in enumerate(self.ranked)],
            "not_run": {"algorithms": self.not_run, "command": INCLUDE_SLOW_COMMAND if self.not_run else None},
        }


BUDGET = 40


def uses_grid(algorithm) -> bool:
    """The leaderboard searches the paper's grid where the paper has one, and a one-parameter default grid;
    an algorithm with several parameters and no paper grid gets the continuous search (``optimize``)."""
    return len(algorithm.params) <= 1 or all(p.paper_grid for p in algorithm.params)


def leaderboard(
    trials: list,
    targets: list[str] | None = None,
    *,
    all_variants: bool = False,
    budget: int = BUDGET,
    include_slow: bool = False,
    search_slow: bool = False,
    store: ResultsStore | None = None,
    n_bootstrap: int = N_BOOTSTRAP,
    seed: int = 0,
    **search_options,
) -> Leaderboard:
    """Searches each target (``ALGO`` or ``ALGO@VARIANT``; default: :func:`default_targets`) on ``trials``,
    over its default grid or with ``budget`` settings of continuous search (see :func:`uses_grid`).
    Algorithms marked slow (pure-Python filters, ~100× slower than the rest) join the default targets with
    ``include_slow`` and are then scored at their default parameters, unless ``search_slow`` (which implies
    ``include_slow``); each entry's ``search.mode`` says which of the three it got.

    Each entry is then the summary over every setting stored for it on ``trials``
    (:func:`~broadbench.search.tagp_setting`), so the leaderboard names the setting ``results show``,
    ``compare`` and ``report`` name; ``search.run`` is the search this call ran."""
    from broadbench.search.engine import search
    from broadbench.search.tagp import tagp_setting

    store = store if store is not None else ResultsStore(":memory:")
    pairs: list[tuple[str, str | None]] = []
    include_slow = include_slow or search_slow
    for target in targets or default_targets(include_slow):
        name, variant = parse_target(target)
        algo = get(name)
        if variant is None and all_variants:
            pairs += [(name, v) for v in algo.variants]
        else:
            pairs.append((name, variant))
    summaries, grids = [], []
    for name, variant in pairs:
        algo = get(name)
        options = {**search_options, "store": store, "seed": seed, "n_bootstrap": 0}  # the CI comes below
        if algo.slow and algo.params and not search_slow:
            ran = search(trials, name, variant, grid_items=[f"{p.name}={p.default!r}" for p in algo.params], **options)
            ran.search["mode"] = "defaults"
        else:
            optimize = not uses_grid(algo)
            ran = search(trials, name, variant, optimize=optimize, budget=budget if optimize else None, **options)
        choice = tagp_setting(store, name, ran.variant, trials, n_bootstrap=n_bootstrap, seed=seed)
        choice.summary.search = {**ran.search, "n_bootstrap": n_bootstrap, "seed": seed}
        summaries.append(choice.summary)
        grids.append(choice.grid)
    return Leaderboard(summaries, [] if targets or include_slow else slow_targets(), grids)
