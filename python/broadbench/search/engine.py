"""``search``: grid search, continuous optimisation (``optimize``) and local polishing (``refine``),
all through the store, all returning the same :class:`SearchSummary`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Any

import numpy as np

from broadbench.algorithms import get
from broadbench.algorithms.spec import Algorithm
from broadbench.data.dataset import Group
from broadbench.errors import SelectionError
from broadbench.execution import Progress, run_grid, worker_pool
from broadbench.metrics import METRICS, Metric
from broadbench.results import GridResult, expand_grid
from broadbench.search.grid import parse_grid_item, resolve_grid, search_bounds
from broadbench.search.summary import N_BOOTSTRAP, SearchSummary, best_common, summarize
from broadbench.store import ResultsStore, canonical_params

DEFAULT_BUDGET = 60
"""Settings an ``optimize`` run may evaluate (each on every selected trial)."""
DEFAULT_REFINE_BUDGET = 20


@dataclass
class _Runner:
    """Evaluates batches of settings through the store and keeps every setting seen, in order."""

    trials: list
    algorithm: str
    variant: str | None
    store: ResultsStore
    options: dict

    def __post_init__(self) -> None:
        self.seen: dict[str, dict[str, float]] = {}
        self.computed = 0
        self.last: GridResult | None = None

    def run(self, settings: list[dict[str, float]], progress: bool = True) -> GridResult:
        options = {**self.options, "progress": self.options["progress"] if progress else None}
        result = run_grid(self.trials, self.algorithm, settings, self.variant, store=self.store, **options)
        self.computed += result.computed
        for s in result.grid.settings:
            self.seen.setdefault(canonical_params(s), s)
        self.last = result.grid
        return result.grid

    def everything(self) -> GridResult:
        # A plain grid search saw exactly its one run: that result is everything.
        if self.last is not None and [canonical_params(s) for s in self.last.settings] == list(self.seen):
            return self.last
        return run_grid(
            self.trials,
            self.algorithm,
            list(self.seen.values()),
            self.variant,
            store=self.store,
            **{**self.options, "progress": None},
        ).grid


def search(
    trials: list,
    algorithm: str,
    variant: str | None = None,
    *,
    grid_items: list[str] | None = None,
    store: ResultsStore | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
    groups: Sequence[Group] = (),
    n_trials_total: int | None = None,
    optimize: bool = False,
    refine: bool = False,
    budget: int | None = None,
    seed: int = 0,
    objective: Metric | str | None = None,
    n_bootstrap: int = N_BOOTSTRAP,
) -> SearchSummary:
    """TAGP, ITOP, objectives, groups, CV and CI of one algorithm variant on ``trials``.

    Default: the grid from ``grid_items`` (``--grid`` syntax) or the algorithm's default grid.
    ``optimize``: a seeded, bounded, budgeted continuous search (Latin hypercube start, then Powell)
    over the parameters named in ``grid_items`` (their ranges are the bounds) or all parameters,
    in log space where ``Param.scale`` is ``"log"``. ``refine``: after the grid, Powell polishes the
    grid optimum inside its neighbouring grid cells. Every evaluated setting enters the summary.
    ``objective`` (what optimize/refine minimise) defaults to the metric TAGP is tuned on.
    """
    algo = get(algorithm)
    variant, _ = algo.resolve(variant, {})
    objective = Metric(objective) if objective else _tune_on(algo, variant)
    if optimize and refine:
        raise SelectionError(
            "optimize and refine exclude each other",
            hint="refine polishes a grid optimum; optimize searches without a grid",
            argument="refine",
        )
    if (optimize or refine) and not algo.params:
        raise SelectionError(f"algorithm '{algorithm}' has no parameters to optimise", hint="run a plain search")
    if budget is not None and budget < 1:
        raise SelectionError(f"budget={budget} must be at least 1", argument="budget")
    options: dict[str, Any] = {
        "jobs": jobs,
        "scheduler": scheduler,
        "progress": progress,
        "groups": list(groups),
        "n_trials_total": n_trials_total,
    }
    runner = _Runner(trials, algorithm, variant, store if store is not None else ResultsStore(":memory:"), options)
    # A 6D estimate starts from an arbitrary heading: its heading and total errors say nothing.
    info: dict = {"objective": objective.value, "heading_meaningful": not algo.heading_meaningless(variant)}
    with ExitStack() as stack:
        if jobs > 1 and scheduler is None and algo.grid_kernel is None:
            # One pool for every step of the search, not one per optimiser step.
            options["pool"] = stack.enter_context(worker_pool(jobs, trials, threads=algo.releases_gil))
        if optimize:
            info.update(
                mode="optimize", **_optimize(runner, algo, grid_items, budget or DEFAULT_BUDGET, seed, objective)
            )
        else:
            grid = resolve_grid(algo, grid_items)
            info.update(mode="grid", grid={k: [min(v), max(v), len(v)] for k, v in grid.items()})
            runner.run(expand_grid(grid))
            if refine:
                info.update(
                    mode="grid+refine", **_refine(runner, algo, grid, budget or DEFAULT_REFINE_BUDGET, objective)
                )
        grid_result = runner.everything()
    grid_result.n_trials_total = n_trials_total or grid_result.n_trials_total
    # Cells of the final grid that this run did not compute came from the store.
    info.update(computed=runner.computed, reused=grid_result.status.size - runner.computed)
    return summarize(
        grid_result,
        list(groups) or None,
        n_bootstrap=n_bootstrap,
        seed=seed,
        search=info,
        tune_on=_tune_on(algo, variant),
    )


def _tune_on(algo: Algorithm | None, variant: str) -> Metric:
    """Total, as the paper tunes; inclination for a 6D estimate, whose heading is arbitrary."""
    return Metric.INCLINATION if algo is not None and algo.heading_meaningless(variant) else Metric.TOTAL


def summary_from_store(
    store: ResultsStore,
    algorithm: str,
    variant: str | None = None,
    *,
    version: str | None = None,
    n_bootstrap: int = N_BOOTSTRAP,
    seed: int = 0,
) -> SearchSummary:
    """The search summary of everything stored for one algorithm variant (nothing is recomputed)."""
    grid = store.load(algorithm, variant, version=version)
    try:
        algo = get(algorithm)
    except SelectionError:  # a plugin not installed here: nothing says its heading is meaningless
        algo = None
    return summarize(
        grid,
        store.groups() or None,
        n_bootstrap=n_bootstrap,
        seed=seed,
        search={"mode": "stored"},
        tune_on=_tune_on(algo, grid.variant),
    )


# -- continuous search ------------------------------------------------------------------------------


class _BudgetSpent(Exception):
    pass


@dataclass(frozen=True)
class _Box:
    """Maps the unit cube to parameter values, log-scaled where the parameter asks for it."""

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    log: tuple[bool, ...]

    def value(self, u) -> dict[str, float]:
        out = {}
        for n, lo, hi, lg, x in zip(self.names, self.lo, self.hi, self.log, np.clip(u, 0, 1), strict=True):
            v = math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))) if lg else lo + x * (hi - lo)
            out[n] = float(f"{min(max(v, lo), hi):.8g}")  # 8 digits: readable keys, far below any RMSE effect
        return out

    def unit(self, setting: dict[str, float]) -> np.ndarray:
        return np.array(
            [
                (math.log(setting[n]) - math.log(lo)) / (math.log(hi) - math.log(lo))
                if lg
                else (setting[n] - lo) / (hi - lo)
                if hi > lo
                else 0.0
                for n, lo, hi, lg in zip(self.names, self.lo, self.hi, self.log, strict=True)
            ]
        )


def _box(algo: Algorithm, bounds: dict[str, tuple[float, float]]) -> _Box:
    names = tuple(bounds)
    log = tuple(algo.param(n).scale == "log" and bounds[n][0] > 0 for n in names)
    return _Box(names, tuple(bounds[n][0] for n in names), tuple(bounds[n][1] for n in names), log)


def _objective(runner: _Runner, box: _Box | _Fixed, metric: Metric, budget: int, trace: list):
    index = METRICS.index(metric)

    def f(u) -> float:
        setting = box.value(u)
        key = canonical_params(setting)
        if key not in {canonical_params(s) for s, _ in trace} and len(trace) >= budget:
            raise _BudgetSpent
        grid = runner.run([setting], progress=False)  # one bar per optimiser step would flood the terminal
        _, mean, n_failed = best_common(grid.rmse_deg[:, :, index], grid.ok)
        # A setting that fails on a trial must never look better than one that does not.
        value = mean if n_failed == 0 and np.isfinite(mean) else 1e6 * (1 + n_failed)
        if key not in {canonical_params(s) for s, _ in trace}:
            trace.append((setting, value))
        return value

    return f


def _powell(f, x0: np.ndarray, budget: int) -> None:
    from scipy.optimize import minimize

    try:
        minimize(
            f,
            x0,
            method="Powell",
            bounds=[(0.0, 1.0)] * len(x0),
            options={"maxfev": budget, "xtol": 1e-4, "ftol": 1e-6},
        )
    except _BudgetSpent:
        pass


def _optimize(
    runner: _Runner, algo: Algorithm, grid_items: list[str] | None, budget: int, seed: int, metric: Metric
) -> dict:
    from scipy.stats import qmc

    if grid_items:
        bounds = {}
        for item in grid_items:
            name, values = parse_grid_item(item)
            p = algo.param(name)
            bounds[name] = (p.check(min(values)), p.check(max(values)))
    else:
        bounds = {p.name: search_bounds(p) for p in algo.params}
    box = _box(algo, bounds)
    trace: list = []
    n_start = max(1, min(budget // 2, 5 * len(box.names)))
    # The algorithm's defaults open the design, so a small budget never reports worse than the defaults.
    defaults = np.clip(box.unit({p.name: p.default for p in algo.params if p.name in box.names}), 0.0, 1.0)
    start = np.vstack([defaults, qmc.LatinHypercube(d=len(box.names), seed=seed).random(n_start - 1)])
    # The start design is evaluated as one batch so that pools and clusters run it in parallel.
    runner.run([box.value(u) for u in start])
    f = _objective(runner, box, metric, budget, trace)
    for u in start:
        f(u)
    best = min(trace, key=lambda sv: sv[1])[0]
    _powell(f, box.unit(best), budget - len(trace))
    return {
        "method": "latin-hypercube + Powell (scipy)",
        "budget": budget,
        "seed": seed,
        "n_evaluated": len(trace),
        "bounds": {n: [lo, hi] for n, lo, hi in zip(box.names, box.lo, box.hi, strict=True)},
        "log_scaled": [n for n, lg in zip(box.names, box.log, strict=True) if lg],
    }


def _refine(runner: _Runner, algo: Algorithm, grid: dict[str, list[float]], budget: int, metric: Metric) -> dict:
    current = runner.everything()
    s, _, _ = best_common(current.rmse_deg[:, :, METRICS.index(metric)], current.ok)
    if s is None:
        raise SelectionError("refine found no grid setting without failures to start from", argument="refine")
    start = current.settings[s]
    bounds = {}
    for name, values in grid.items():
        if len(values) < 2:
            continue  # a fixed value stays fixed
        k = values.index(start[name])
        bounds[name] = (values[max(k - 1, 0)], values[min(k + 1, len(values) - 1)])
    if not bounds:
        return {"method": "none (no parameter with more than one grid value)", "start": start}
    box = _box(algo, bounds)
    fixed = {k: v for k, v in start.items() if k not in bounds}
    trace: list = []
    f = _objective(runner, _Fixed(box, fixed), metric, budget, trace)
    _powell(f, box.unit(start), budget)
    return {
        "method": "Powell (scipy) inside the neighbouring grid cells",
        "budget": budget,
        "start": start,
        "n_evaluated": len(trace),
        "bounds": {n: [lo, hi] for n, lo, hi in zip(box.names, box.lo, box.hi, strict=True)},
    }


@dataclass(frozen=True)
class _Fixed:
    """A box that also carries the parameters held at their grid-optimum values."""

    box: _Box
    fixed: dict

    def value(self, u) -> dict[str, float]:
        return {**self.fixed, **self.box.value(u)}
