"""Which stored settings an algorithm's TAGP is taken over: one definition for every verb.

**The definition.** The TAGP setting of an algorithm version on a set of trials is the best common
setting (:func:`~broadbench.search.summary.best_common`, on the metric :meth:`AlgorithmInfo.tune_on`
names) among *every setting stored for that version that was evaluated on each of those trials* —
whichever search, optimiser step or comparison stored it. Without a trial selection the trials are all
those the store holds for that version. Two ways pin it instead: a named search run (``run=ID``: the
settings that run evaluated) or a given setting (``compare --param-a``). When the store holds no setting
on all the selected trials, :func:`tagp_setting` runs the search ``broadbench search`` would run, stores
it, and its :class:`TagpChoice` says so.

``leaderboard``, ``results show``, ``compare`` and ``report`` all take their setting from here, and
every output that names a setting carries :meth:`TagpChoice.to_json` (``tagp_source``) and its
:meth:`TagpChoice.describe` text.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from broadbench.errors import SelectionError
from broadbench.evaluation import MISSING, GridResult
from broadbench.search.summary import N_BOOTSTRAP, SearchSummary, summarize
from broadbench.store import ResultsStore

STORED, RUN, SEARCHED = "stored", "run", "searched"


@dataclass(frozen=True)
class TagpChoice:
    """An algorithm's TAGP setting, the settings it was chosen over and where they come from."""

    summary: SearchSummary  # over exactly the settings × trials of ``grid``
    grid: GridResult
    source: str  # "stored", "run" or "searched" (not stored before: searched now, then as "stored")
    run: int | None = None  # the named run, or the run this call searched

    @property
    def params(self) -> dict[str, float] | None:
        return self.summary.tagp["params"]

    @property
    def n_settings(self) -> int:
        return len(self.grid.settings)

    def describe(self) -> str:
        s = self.summary
        over = f"{self.n_settings} setting{'s' if self.n_settings != 1 else ''}"
        tuned = "" if s.tuned_on.value == "total" else f", tuned on {s.tuned_on.value}"
        if self.source == RUN:
            return f"best of the {over} of search run {self.run}{tuned}"
        text = f"best of all {over} stored for {s.label} version {s.version} on these {s.n_trials} trials{tuned}"
        if self.source == SEARCHED:
            mode = self.summary.search.get("searched_mode", "grid")
            text = f"none stored before: searched now as `broadbench search` would ({mode}, run {self.run}), {text}"
        return text

    def to_json(self) -> dict:
        return {
            "source": self.source,
            "run": self.run,
            "n_settings": self.n_settings,
            "n_trials": self.summary.n_trials,
            "params": self.params,
            "description": self.describe(),
        }


def tagp_setting(
    store: ResultsStore,
    algorithm: str,
    variant: str | None = None,
    trials: list | None = None,
    *,
    run: int | None = None,
    version: str | None = None,
    search_missing: bool = True,
    n_bootstrap: int = N_BOOTSTRAP,
    seed: int = 0,
    **search_options,
) -> TagpChoice:
    """The TAGP setting of ``algorithm`` (``variant``) on ``trials`` (objects with ``name``,
    ``file_hash``, ``groups``; default: every trial stored for it) by the definition above, with its
    summary. ``run`` pins it to one stored search run. ``search_options`` (``jobs``, ``scheduler``,
    ``grid_items``, ``optimize``, ...) go to :func:`~broadbench.search.search` when the store holds no
    setting on all the selected trials (``search_missing=False``: an error instead); ``grid_items``
    always searches that grid and pins the choice to its run.
    """
    searched = None
    if run is None and search_options.get("grid_items"):
        searched = _search(store, algorithm, variant, trials, seed, search_options)
        run = searched.search["run"]
    grid: GridResult | None
    if run is not None:
        grid, variant = _run_grid(store, algorithm, variant, trials, run)
        source = RUN
    else:
        grid = _complete(_stored(store, algorithm, variant, version, trials))
        source = STORED
        if grid is None or not grid.settings:
            if trials is None or not search_missing:
                raise SelectionError(
                    f"no setting of {algorithm}{'@' + variant if variant else ''} is stored for every selected trial",
                    where=str(store.path),
                    hint="run `broadbench search` (or the leaderboard) on these trials first",
                )
            searched = _search(store, algorithm, variant, trials, seed, search_options)
            grid = _complete(_stored(store, algorithm, searched.variant, searched.version, trials))
            source, run = SEARCHED, searched.search["run"]
    assert grid is not None  # a search stores its settings on every selected trial
    info = store.algorithm_info(grid.algorithm, grid.version)
    mode = {"mode": "stored" if source != RUN else "run", "run": run}
    if searched is not None:
        mode["searched_mode"] = searched.search["mode"]
    summary = summarize(grid, store.groups() or None, n_bootstrap=n_bootstrap, seed=seed, search=mode, info=info)
    choice = TagpChoice(summary, grid, source, run)
    summary.tagp_source = choice.to_json()
    return choice


def _search(store, algorithm, variant, trials, seed, options) -> SearchSummary:
    from broadbench.search.engine import search

    if trials is None:
        raise SelectionError(f"searching {algorithm} needs trials", hint="give the trials to search on")
    return search(trials, algorithm, variant, store=store, seed=seed, n_bootstrap=0, **options)


def _stored(store: ResultsStore, algorithm: str, variant, version, trials) -> GridResult | None:
    try:
        return store.load(algorithm, variant, version=version, trials=trials)
    except SelectionError:
        if trials is None or version is not None or not _installed(algorithm):
            raise
        return None  # nothing stored for the installed version: search it


def _installed(algorithm: str) -> bool:
    from broadbench.algorithms import get

    try:
        get(algorithm)
    except SelectionError:
        return False
    return True


def _complete(grid: GridResult | None) -> GridResult | None:
    """Only the settings evaluated (ok or failed) on every one of the grid's trials."""
    if grid is None:
        return None
    return select_settings(grid, np.flatnonzero(~(grid.status == MISSING).any(axis=1)))


def select_settings(grid: GridResult, rows) -> GridResult:
    """The grid of only these settings (row indices), cells and reasons kept."""
    rows = [int(i) for i in rows]
    index = {i: k for k, i in enumerate(rows)}
    return GridResult(
        grid.algorithm,
        grid.variant,
        [grid.settings[i] for i in rows],
        grid.trial_names,
        grid.rmse_deg[rows],
        grid.status[rows],
        {(index[s], t): r for (s, t), r in grid.reasons.items() if s in index},
        grid.runtime_s[rows],
        version=grid.version,
        trial_groups=grid.trial_groups,
        n_trials_total=grid.n_trials_total,
    )


def _run_grid(store: ResultsStore, algorithm: str, variant, trials, run: int) -> tuple[GridResult, str]:
    stored = store.run(run)
    if stored.algorithm != algorithm or (variant is not None and stored.variant != variant):
        raise SelectionError(
            f"search run {run} is of {stored.algorithm}@{stored.variant}, not {algorithm}@{variant or stored.variant}",
            hint="name a run of this algorithm (`broadbench results runs`)",
        )
    selected = trials if trials is not None else store.stored_trials(stored.trials)
    ran = set(stored.trials)
    absent = [t.name for t in selected if (t.name, t.file_hash) not in ran]
    if absent:
        raise SelectionError(
            f"search run {run} did not evaluate trial {absent[0]}"
            + (f" (and {len(absent) - 1} more)" if absent[1:] else ""),
            hint="select the run's trials, or choose without --run",
        )
    info = store.algorithm_info(algorithm, stored.version)
    settings = [info.ordered(s) for s in stored.settings]
    return store.lookup(algorithm, stored.variant, stored.version, settings, selected), stored.variant
