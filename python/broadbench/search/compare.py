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
from broadbench.metrics import METRICS, Metric
from broadbench.results import GridResult


@dataclass
class Side:
    label: str
    params: dict[str, float]
    how: str  # "tagp" or "given"
    grid: GridResult  # one setting x trials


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
            "a": {"label": self.a.label, "params": self.a.params, "setting": self.a.how},
            "b": {"label": self.b.label, "params": self.b.params, "setting": self.b.how},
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
    grid_items: list[str] | None = None,
    **options,
) -> Side:
    """One side of a comparison: ``params`` as given, else the TAGP setting of a (stored) grid search."""
    from broadbench.algorithms import get
    from broadbench.execution import run_grid
    from broadbench.search.engine import search
    from broadbench.store import ResultsStore

    algo = get(algorithm)
    variant, _ = algo.resolve(variant, {})
    store = store if store is not None else ResultsStore(":memory:")
    how = "given"
    if params is None:
        summary = search(trials, algorithm, variant, grid_items=grid_items, store=store, n_bootstrap=0, **options)
        params, how = summary.tagp["params"] or {}, "tagp"
    run = run_grid(
        trials,
        algorithm,
        [params],
        variant,
        store=store,
        **{k: v for k, v in options.items() if k in ("jobs", "scheduler", "groups", "n_trials_total")},
    )
    label = algorithm if len(algo.variants) == 1 else f"{algorithm}@{variant}"
    return Side(label, run.grid.settings[0], how, run.grid)
