"""Robustness sweeps: each algorithm's TAGP as one sensor fault grows (:mod:`broadbench.perturb`).

For every level of a sweep the selected trials are perturbed once, then each algorithm runs through
the ordinary engine (:func:`broadbench.execution.run_grid`: store, resume, process pool, Dask,
fused Rust kernels) on the perturbed trials — at its clean TAGP setting (what a user who tuned on
clean data gets) and, when re-tuned, over a grid (what the algorithm can do at best). The store
keys every cell by the perturbed trial's name (spec and seed), so a sweep resumes and a report reads
it back (:func:`load_sweeps`) without recomputing.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from broadbench import N_TRIALS_TOTAL, perturb
from broadbench.algorithms import get
from broadbench.errors import SelectionError
from broadbench.evaluation import GridResult, expand_grid
from broadbench.execution import run_grid, worker_pool
from broadbench.metrics import METRICS, Metric, Rmse
from broadbench.search.grid import parse_grid_item, resolve_grid
from broadbench.search.leaderboard import BUDGET, parse_target, uses_grid
from broadbench.search.summary import best_common
from broadbench.store import ResultsStore, canonical_params

THRESHOLD_DEG = 1.0
"""A curve's *threshold* is the level at which its TAGP first exceeds the clean TAGP by this much."""


@dataclass(frozen=True)
class Sweep:
    """One perturbation kind at several levels, on top of perturbations held at one level."""

    kind: str
    levels: tuple[float, ...]
    fixed: perturb.Spec = ()
    position: int = 0  # where the swept kind sits among the fixed ones (order of application)

    def spec(self, level: float) -> perturb.Spec:
        items = list(self.fixed)
        items.insert(self.position, (self.kind, float(level)))
        return tuple(items)

    @property
    def label(self) -> str:
        return self.kind + (f" ({perturb.spec_text(self.fixed)})" if self.fixed else "")

    @property
    def ordered_levels(self) -> list[float]:
        """Levels from mildest to harshest; a sweep of one kind always starts at 0 (the clean trials)."""
        levels = set(self.levels) | ({0.0} if not self.fixed else set())
        return sorted(levels, key=perturb.kind(self.kind).severity)


def parse_sweep(text: str) -> Sweep:
    """``gyro_bias=0:2:0.25`` or ``gyro_bias=1+mag_hard_iron=0,10,20`` (levels as ``--grid`` reads
    them; at most one kind with several levels)."""
    items = perturb._split(text)
    if not items:
        raise SelectionError(f"--perturb '{text}' names no perturbation", hint="e.g. --perturb gyro_bias=0:2:0.25")
    parsed = []
    for item in items:
        try:
            name, values = parse_grid_item(item)
        except SelectionError as e:
            raise SelectionError(
                e.problem.replace("--grid", "--perturb"), hint="KIND=START:STOP:STEP, KIND=V1,V2,... or KIND=V"
            ) from None
        parsed.append((perturb.kind(name).name, values))
    varying = [i for i, (_, v) in enumerate(parsed) if len(v) > 1]
    if len(varying) > 1:
        raise SelectionError(
            f"--perturb '{text}' sweeps {len(varying)} kinds at once",
            hint="sweep one kind per --perturb; give the others one level",
        )
    at = varying[0] if varying else len(parsed) - 1
    fixed = tuple((n, v[0]) for i, (n, v) in enumerate(parsed) if i != at)
    return Sweep(parsed[at][0], tuple(parsed[at][1]), fixed, at)


def standard_suite() -> list[Sweep]:
    """Every kind with documented suite levels (``Kind.suite``, sources in ``Kind.source``)."""
    return [Sweep(k.name, k.suite) for k in perturb.KINDS.values() if k.suite]


def suite_targets(names: Sequence[str] | None = None) -> tuple[list[str], list[str]]:
    """The standard suite's algorithms (given ``names``, else every default leaderboard target not
    marked slow, each followed by its :data:`SUITE_VARIANTS`) and those of them re-tuned per level: the ones
    with a grid in :data:`STANDARD_RETUNE`."""
    from broadbench.search.leaderboard import default_targets

    if names:
        targets = list(names)
    else:
        targets = []
        for n in default_targets():
            if not get(n).slow:
                targets += [n, *(f"{n}@{v}" for v in SUITE_VARIANTS.get(n, ()))]
    rust = [parse_target(t)[0] for t in targets]
    return targets, [n for n in rust if n in STANDARD_RETUNE]


SUITE_VARIANTS = {"vqf": ("9D-no-rest-bias",)}
"""Variants the standard suite runs beside an algorithm's default one. VQF with rest bias estimation
off (``restBiasEstEnabled=False``, motion bias estimation on) is issue 17's "VQF without rest bias
estimation" (2.142° clean on trials 02, 05, 10, 24, 29, 33 at vqf's defaults, as ours): beside VQF 9D it
shows what rest bias estimation does against a gyroscope bias."""


STANDARD_RETUNE = {
    "madgwick": ["beta=0.01:0.3:0.01"],
    "mahony": ["Kp=0.1:2.0:0.1", "Ki=0,0.0012"],
    "lig": ["c_a=0.5,0.755,0.9"],
    "guo": ["sigma_acc=0.001,0.0037,0.014"],
    "fusion": ["gain=0.05,0.15,0.5", "acceleration_rejection=90", "magnetic_rejection=70", "rejection_timeout=240"],
}
"""Re-tuning grids of the standard suite for the built-in (Rust) filters: Madgwick's paper grid (30) and a
coarser Mahony grid (Kp step 0.1 × Ki off or at the paper's 0.0012; the fused lane kernels run these in
about a second per level), and three values of the parameter LIG, GUO and Fusion are most sensitive to
(their kernels run one setting at a time, ~30× slower per setting), the others at their defaults — Fusion's
rejections at the wide angles and long timeout its TAGP search settles on instead, since its defaults (10°,
10°, 5 s) reject far more than any setting the search keeps — so the suite fits in minutes on two cores."""


# -- results -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Point:
    """One level: the mean RMSE over trials at one setting and how many trials failed there."""

    level: float
    rmse: Rmse
    params: dict[str, float]
    n_failed: int = 0
    n_settings: int = 1

    def to_json(self) -> dict:
        return {
            "level": self.level,
            **{k: _f(v) for k, v in self.rmse.as_dict().items()},
            "params": self.params,
            "n_failed": self.n_failed,
            "n_settings": self.n_settings,
        }


@dataclass
class Curve:
    """One algorithm under one sweep: ``fixed`` at its clean TAGP setting, ``retuned`` (if run)
    at the best common setting of each level, in order of severity; ``clean`` is the clean trials at
    the clean TAGP setting (a sweep of one kind also starts with it as its level 0)."""

    algorithm: str
    variant: str
    label: str
    sweep: Sweep
    seed: int
    tuned_on: Metric
    clean: Point
    fixed: list[Point]
    retuned: list[Point] | None = None
    n_trials: int = 0
    n_trials_total: int = N_TRIALS_TOTAL

    @property
    def six_d(self) -> bool:
        return self.tuned_on is not Metric.TOTAL

    def threshold(self, points: list[Point] | None = None) -> float | None:
        """The level at which the tuned-on metric first exceeds the clean value by THRESHOLD_DEG,
        interpolated linearly between the two swept levels around it; None if it never does."""
        points = self.fixed if points is None else points
        # A re-tuned curve is measured against its own clean value (re-tuned at level 0).
        base = points[0] if points and points[0].level == 0 and not self.sweep.fixed else self.clean
        m = self.tuned_on
        limit = base.rmse[m] + THRESHOLD_DEG
        kind = perturb.kind(self.sweep.kind)
        prev = base
        for p in points:
            if p is base:
                continue
            if not np.isfinite(p.rmse[m]) or p.rmse[m] > limit:
                if not np.isfinite(p.rmse[m]) or not np.isfinite(prev.rmse[m]):
                    return p.level
                frac = (limit - prev.rmse[m]) / (p.rmse[m] - prev.rmse[m])
                # Between the two levels in severity: a rate or range interpolates in 1/level, 0 being off.
                lo, hi = kind.severity(prev.level), kind.severity(p.level)
                at = lo + frac * (hi - lo)
                return float(1.0 / at if kind.harsher == "lower" else at)
            prev = p
        return None

    def to_json(self) -> dict:
        return {
            "algorithm": self.algorithm,
            "variant": self.variant,
            "label": self.label,
            "perturbation": self.sweep.kind,
            "unit": perturb.kind(self.sweep.kind).unit,
            "fixed_perturbations": perturb.spec_text(self.sweep.fixed),
            "seed": self.seed,
            "tuned_on": self.tuned_on.value,
            "n_trials": self.n_trials,
            "n_trials_total": self.n_trials_total,
            "clean_params": self.clean.params,
            "threshold_level": self.threshold(),
            "threshold_level_retuned": self.threshold(self.retuned) if self.retuned else None,
            "fixed": [p.to_json() for p in self.fixed],
            "retuned": [p.to_json() for p in self.retuned] if self.retuned else None,
        }


@dataclass
class RobustnessResult:
    curves: list[Curve]
    n_trials: int
    n_trials_total: int
    seed: int
    computed: int = 0
    reused: int = 0
    sources: dict[str, str] = field(default_factory=dict)

    def sweeps(self) -> list[Sweep]:
        return list(dict.fromkeys(c.sweep for c in self.curves))

    def to_json(self) -> dict:
        return {
            "n_trials": self.n_trials,
            "n_trials_total": self.n_trials_total,
            "seed": self.seed,
            "threshold_deg": THRESHOLD_DEG,
            "cells": {"computed": self.computed, "reused": self.reused},
            "clean_setting_source": self.sources,
            "curves": [c.to_json() for c in self.curves],
        }


def _f(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _tune_on(algorithm: str, variant: str) -> Metric:
    try:
        six_d = get(algorithm).heading_meaningless(variant)
    except SelectionError:  # a plugin not installed here
        six_d = False
    return Metric.INCLINATION if six_d else Metric.TOTAL


def _mask(rmse: Rmse, six_d: bool) -> Rmse:
    # A 6D filter's heading starts from an arbitrary direction: only its inclination means anything.
    return Rmse(float("nan"), float("nan"), rmse.inclination) if six_d else rmse


def point_at(grid: GridResult, setting: dict[str, float], level: float, six_d: bool) -> Point:
    """The mean over the grid's trials at one stored setting."""
    keys = [canonical_params(s) for s in grid.settings]
    i = keys.index(canonical_params(setting))
    ok = grid.ok[i]
    mean = grid.rmse_deg[i][ok].mean(axis=0) if ok.any() else np.full(3, np.nan)  # failures are counted, never averaged
    return Point(level, _mask(Rmse(*map(float, mean)), six_d), dict(grid.settings[i]), int((~ok).sum()))


def best_point(grid: GridResult, level: float, tuned_on: Metric) -> Point:
    """The best common setting of the grid on the tuned-on metric (a re-tuned TAGP)."""
    m = METRICS.index(tuned_on)
    s, _, n_failed = best_common(grid.rmse_deg[:, :, m], grid.ok)
    if s is None:
        return Point(level, Rmse(float("nan"), float("nan"), float("nan")), {}, n_failed, len(grid.settings))
    p = point_at(grid, grid.settings[s], level, tuned_on is not Metric.TOTAL)
    return Point(p.level, p.rmse, p.params, p.n_failed, len(grid.settings))


# -- running ----------------------------------------------------------------------------------------


def clean_setting(
    trials: list, algorithm: str, variant: str | None, *, store: ResultsStore, **options
) -> tuple[dict[str, float], str, int]:
    """An algorithm's TAGP setting on ``trials``, by the one definition every verb uses
    (:func:`broadbench.search.tagp_setting`); when the store holds none, the leaderboard's search for it
    runs first (slow algorithms at their defaults). Returns (setting, where it came from, cells computed)."""
    from broadbench.search.tagp import SEARCHED, tagp_setting

    algo = get(algorithm)
    variant, _ = algo.resolve(variant, {})
    how: dict[str, Any]
    if algo.slow and algo.params:
        how = {"grid_items": [f"{p.name}={p.default!r}" for p in algo.params]}
    else:
        optimize = not uses_grid(algo)
        how = {"optimize": optimize, "budget": BUDGET if optimize else None}
    choice = tagp_setting(store, algo.name, variant, trials, n_bootstrap=0, **how, **options)
    if choice.params is None and algo.params:
        raise SelectionError(f"{algorithm}:{variant} failed on every trial at every stored setting")
    computed = choice.grid.status.size if choice.source == SEARCHED else 0
    return dict(choice.params or {}), choice.describe(), computed


def _with_clean(algo, variant: str, clean: dict[str, float], items: list[str]) -> list[dict[str, float]]:
    """The clean setting first, then the re-tuning grid (``--grid`` items; none: the default grid)
    resolved to full settings, each setting once
    (a grid point equal to the clean setting must not be a second row of the same cells)."""
    out = {canonical_params(clean): clean}
    for s in expand_grid(resolve_grid(algo, items or None)):
        full = algo.resolve(variant, s)[1]
        out.setdefault(canonical_params(full), full)
    return list(out.values())


def robustness(
    trials: list,
    targets: Sequence[str],
    sweeps: Sequence[Sweep],
    *,
    seed: int = 0,
    retune: bool | Sequence[str] = False,
    retune_grids: dict[str, list[str]] | None = None,
    store: ResultsStore | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: Any = None,
    groups=(),
    n_trials_total: int | None = None,
    timeout_s: float | None = None,
) -> RobustnessResult:
    """Every target (``ALGO`` or ``ALGO@VARIANT``) under every sweep, on ``trials`` perturbed with ``seed``.

    ``retune``: True re-tunes every target per level over ``retune_grids[name]`` (``--grid`` items) or
    its default grid; a list re-tunes only the algorithms named in it.
    """
    if not targets:
        raise SelectionError("no algorithm to sweep", hint="name one, e.g. broadbench robustness madgwick@xio")
    if not sweeps:
        raise SelectionError("no perturbation to sweep", hint="give --perturb KIND=LEVELS or --suite standard")
    store = store if store is not None else ResultsStore(":memory:")
    total = n_trials_total or max(N_TRIALS_TOTAL, len(trials))
    options: dict[str, Any] = {
        "jobs": jobs,
        "scheduler": scheduler,
        "progress": progress,
        "groups": list(groups),
        "n_trials_total": total,
        "timeout_s": timeout_s,
    }
    pairs = []
    for target in targets:
        name, variant = parse_target(target)
        algo = get(name)
        pairs.append((algo, algo.resolve(variant, {})[0]))
    computed = reused = 0
    clean: dict[tuple[str, str], dict[str, float]] = {}
    sources = {}
    for algo, variant in pairs:
        clean[(algo.name, variant)], sources[f"{algo.name}@{variant}"], n = clean_setting(
            trials, algo.name, variant, store=store, **options
        )
        computed += n
    retuned = {a.name for a, _ in pairs} if retune is True else set(retune or ())
    grids = {
        (algo.name, variant): _with_clean(
            algo, variant, clean[(algo.name, variant)], (retune_grids or {}).get(algo.name, [])
        )
        for algo, variant in pairs
        if algo.name in retuned and algo.params
    }
    # (fixed, re-tuned) point of every target per perturbed spec, the clean one (()) measured once for every sweep.
    measured: dict[perturb.Spec, dict[tuple[str, str], tuple[Point, Point]]] = {}
    curves = []
    for sweep in sweeps:
        points: dict = {(a.name, v): ([], []) for a, v in pairs}
        for level in [None, *sweep.ordered_levels]:  # None: the clean trials
            spec = () if level is None else sweep.spec(level)
            at = () if perturb.is_clean(spec) else spec
            if at not in measured:
                measured[at] = {}
                ptrials = perturb.perturb_all(trials, at, seed)  # once per (trial, level), for every algorithm
                with ExitStack() as stack:
                    # One pool per level for the Python algorithms (its workers start on the first task only).
                    pool = stack.enter_context(worker_pool(jobs, ptrials)) if jobs > 1 and not scheduler else None
                    for algo, variant in pairs:
                        key = (algo.name, variant)
                        tuned_on = _tune_on(algo.name, variant)
                        settings = grids.get(key, [clean[key]])
                        r = run_grid(ptrials, algo.name, settings, variant, store=store, pool=pool, **options)
                        computed, reused = computed + r.computed, reused + r.reused
                        measured[at][key] = (
                            point_at(r.grid, clean[key], level or 0.0, tuned_on is not Metric.TOTAL),
                            best_point(r.grid, level or 0.0, tuned_on),
                        )
            for key, (fixed, best) in points.items():
                fixed.append(measured[at][key][0])
                best.append(measured[at][key][1])
        for algo, variant in pairs:
            fixed, best = points[(algo.name, variant)]
            curves.append(
                Curve(
                    algo.name,
                    variant,
                    _label(algo.name, variant),
                    sweep,
                    seed,
                    _tune_on(algo.name, variant),
                    fixed[0],
                    fixed[1:],
                    best[1:] if (algo.name, variant) in grids else None,
                    len(trials),
                    total,
                )
            )
    return RobustnessResult(curves, len(trials), total, seed, computed, reused, sources)


def _label(algorithm: str, variant: str) -> str:
    try:
        single = len(get(algorithm).variants) == 1
    except SelectionError:
        single = variant in ("", "default")
    return algorithm if single else f"{algorithm}@{variant}"


# -- reading back -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Ref:
    """A trial as the store keys it (what :meth:`ResultsStore.lookup` needs)."""

    name: str
    file_hash: str
    groups: tuple[str, ...] = ()


def load_sweeps(store: ResultsStore, clean_params: dict[tuple[str, str], dict[str, float]]) -> RobustnessResult | None:
    """The sweeps a store holds, rebuilt from its rows alone (nothing runs): per (algorithm, variant)
    in ``clean_params`` and sweep, the curve at that setting (its clean TAGP setting, as the report
    chose it) and, where the levels hold several settings, the re-tuned curve. None when the store
    holds no sweep of these algorithms."""
    # (algorithm, variant, version) → (kinds, seed) → spec → {perturbed trial: (base, hash)}, and the settings.
    found: dict = {}
    for row in store.perturbed_rows():
        if (row["algorithm"], row["variant"]) not in clean_params or not _is_current(row["algorithm"], row["version"]):
            continue
        parsed = perturb.parse_name(row["trial"])
        if parsed is None:  # perturbed_rows holds perturbed trials only
            continue
        entry = found.setdefault((row["algorithm"], row["variant"], row["version"]), {})
        sweep = entry.setdefault((_kinds(parsed.spec), parsed.seed), ({}, set()))
        sweep[0].setdefault(parsed.spec, {})[row["trial"]] = (parsed.base, row["file_hash"])
        sweep[1].add(row["params"])
    curves = []
    n_total = store.n_trials_total()
    for (name, variant, version), by_sweep in sorted(found.items()):
        setting = clean_params[(name, variant)]
        tuned_on = _tune_on(name, variant)
        six_d = tuned_on is not Metric.TOTAL
        for (kinds, seed), (by_spec, keys) in sorted(by_sweep.items(), key=lambda kv: str(kv[0])):
            if canonical_params(setting) not in keys:
                continue  # swept at another setting than the clean TAGP one: not this curve
            sweep = _sweep_of(kinds, list(by_spec))
            # The trials every level holds; the clean level is scored on the same ones.
            bases = sorted(set.intersection(*({b for b, _ in t.values()} for t in by_spec.values())))
            if not bases:
                continue
            hashes = {b: h for t in by_spec.values() for b, h in t.values()}
            settings = [json.loads(k) for k in sorted(keys)]

            at = (store, name, variant, version, settings, bases, hashes, seed)
            clean = _level_grid(*at, ())
            levels = [(lv, _level_grid(*at, sweep.spec(lv))) for lv in sweep.ordered_levels]
            fixed = [point_at(g, setting, lv, six_d) for lv, g in levels]
            retuned = [best_point(g, lv, tuned_on) for lv, g in levels] if len(settings) > 1 else None
            curves.append(
                Curve(
                    name,
                    variant,
                    _label(name, variant),
                    sweep,
                    seed,
                    tuned_on,
                    point_at(clean, setting, 0.0, six_d),
                    fixed,
                    retuned,
                    len(bases),
                    n_total,
                )
            )
    if not curves:
        return None
    return RobustnessResult(curves, min(c.n_trials for c in curves), n_total, curves[0].seed)


def _level_grid(store, name, variant, version, settings, bases, hashes, seed, spec: perturb.Spec) -> GridResult:
    """The stored settings × the base trials perturbed by ``spec`` (the clean trials when it is all zero)."""
    names = [b if perturb.is_clean(spec) else perturb.perturbed_name(b, spec, seed) for b in bases]
    refs = [_Ref(n, hashes[b]) for n, b in zip(names, bases, strict=True)]
    return store.lookup(name, variant, version, settings, refs)


def _kinds(spec: perturb.Spec) -> tuple[str, ...]:
    return tuple(k for k, _ in spec)


def _sweep_of(kinds: tuple[str, ...], specs: list[perturb.Spec]) -> Sweep:
    """The sweep behind stored specs of the same kinds: the one kind whose level varies (else the last)."""
    varying = [i for i in range(len(kinds)) if len({s[i][1] for s in specs}) > 1]
    at = varying[0] if varying else len(kinds) - 1
    fixed = tuple(specs[0][i] for i in range(len(kinds)) if i != at)
    return Sweep(kinds[at], tuple(sorted({s[at][1] for s in specs})), fixed, at)


def _is_current(algorithm: str, version: str) -> bool:
    try:
        return get(algorithm).version == version
    except SelectionError:  # a plugin not installed here: its stored version is the only one
        return True
