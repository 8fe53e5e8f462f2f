"""Paired comparison of two algorithms on the same trials: differences, wins and a Wilcoxon test.

Each side is one setting (its TAGP setting, or a given one) scored on every trial; the difference is
A − B per trial, so negative means A has the smaller error. Trials where either side failed are left
out and counted. The p-value is the two-sided Wilcoxon signed-rank test (scipy.stats.wilcoxon, exact
for small samples); with fewer than one non-zero difference there is no test and it is null.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from broadbench.data.dataset import Group
from broadbench.errors import SelectionError
from broadbench.metrics import METRICS, Metric
from broadbench.results import GridResult
from broadbench.search.tagp import TagpChoice, select_settings, tagp_setting


@dataclass
class Side:
    label: str
    params: dict[str, float]
    how: str  # "tagp" or "given"
    grid: GridResult  # one setting x trials
    choice: TagpChoice | None = None  # where a TAGP setting comes from

    @property
    def source(self) -> str:
        return self.choice.describe() if self.choice is not None else "given"

    def to_json(self) -> dict:
        return {
            "label": self.label,
            "params": self.params,
            "setting": self.how,
            "tagp_source": self.choice.to_json() if self.choice is not None else {"source": "given"},
        }


@dataclass
class Comparison:
    a: Side
    b: Side
    metric: Metric
    trials: dict
    overall: dict
    groups: dict
    n_trials_total: int

    def to_json(self) -> dict:
        return {
            "a": self.a.to_json(),
            "b": self.b.to_json(),
            "metric": self.metric.value,
            "difference": "a - b (negative: a is better)",
            "n_trials_total": self.n_trials_total,
            "overall": self.overall,
            "groups": self.groups,
            "trials": self.trials,
        }


def paired_stats(diff: np.ndarray) -> dict:
    """Wins, losses, ties, mean/median difference and the Wilcoxon signed-rank p-value of A − B."""
    from scipy.stats import wilcoxon

    diff = np.asarray(diff, dtype=float)
    out = {
        "n_trials": int(diff.size),
        "a_wins": int((diff < 0).sum()),
        "b_wins": int((diff > 0).sum()),
        "ties": int((diff == 0).sum()),
        "mean_diff_deg": float(diff.mean()) if diff.size else None,
        "median_diff_deg": float(np.median(diff)) if diff.size else None,
        "wilcoxon_p": None,
    }
    if np.count_nonzero(diff) >= 1:
        out["wilcoxon_p"] = float(wilcoxon(diff, zero_method="wilcox", alternative="two-sided").pvalue)
    return out


def compare(a: Side, b: Side, groups: list[Group] | None = None, metric: Metric | str = Metric.TOTAL) -> Comparison:
    metric = Metric(metric)
    m = METRICS.index(metric)
    if a.grid.trial_names != b.grid.trial_names:
        raise ValueError("both sides must be scored on the same trials in the same order")
    names = a.grid.trial_names
    va, vb = a.grid.rmse_deg[0, :, m], b.grid.rmse_deg[0, :, m]
    both = a.grid.ok[0] & b.grid.ok[0]
    trials = {
        n: {
            "a_deg": float(va[j]) if both[j] else None,
            "b_deg": float(vb[j]) if both[j] else None,
            "diff_deg": float(va[j] - vb[j]) if both[j] else None,
            "status": "ok" if both[j] else "failed",
        }
        for j, n in enumerate(names)
    }
    overall = {**paired_stats((va - vb)[both]), "n_failed": int((~both).sum())}
    trial_groups = a.grid.trial_groups
    group_names = [g.name for g in groups] if groups else sorted({g for gs in trial_groups.values() for g in gs})
    table = {}
    for g in group_names:
        idx = np.array([j for j, n in enumerate(names) if g in trial_groups.get(n, ())], dtype=int)
        if idx.size == 0:
            table[g] = {"n_trials": 0, "note": "no present trial of this group is selected"}
            continue
        ok = both[idx]
        table[g] = {**paired_stats((va - vb)[idx][ok]), "n_failed": int((~ok).sum())}
    return Comparison(a, b, metric, trials, overall, table, a.grid.n_trials_total)


def side(
    trials: list,
    algorithm: str,
    variant: str | None = None,
    params: dict[str, float] | None = None,
    *,
    store=None,
    run: int | None = None,
    grid_items: list[str] | None = None,
    **options,
) -> Side:
    """One side of a comparison: ``params`` as given, else the TAGP setting on ``trials``
    (:func:`~broadbench.search.tagp_setting`: every setting stored on them, or the search ``run``; a
    search as ``broadbench search`` runs it when the store holds none, or of ``grid_items``)."""
    from broadbench.algorithms import get
    from broadbench.execution import run_grid
    from broadbench.store import AlgorithmInfo, ResultsStore

    store = store if store is not None else ResultsStore(":memory:")
    if params is None:
        choice = tagp_setting(
            store, algorithm, variant, trials, run=run, grid_items=grid_items, n_bootstrap=0, **options
        )
        if choice.params is None:
            raise SelectionError(
                f"{choice.summary.label} has no setting that did not fail on some selected trial",
                hint="compare at a given setting with --param-a/--param-b",
            )
        one = select_settings(choice.grid, [choice.grid.settings.index(choice.params)])
        return Side(choice.summary.label, one.settings[0], "tagp", one, choice)
    algo = get(algorithm)
    variant, _ = algo.resolve(variant, {})
    ran = run_grid(
        trials,
        algorithm,
        [params],
        variant,
        store=store,
        **{k: v for k, v in options.items() if k in ("jobs", "scheduler", "groups", "n_trials_total")},
    )
    return Side(AlgorithmInfo.of(algo).label(variant), ran.grid.settings[0], "given", ran.grid)
