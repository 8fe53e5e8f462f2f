"""TAGP, ITOP, per-objective optima, groups, cross-validated TAGP and a bootstrap CI from a GridResult.

Definitions (paper Section 4.4, on the trials at hand):

* **TAGP**: the smallest mean-over-trials total RMSE with one common setting; heading and inclination
  are reported at that same setting.
* **ITOP**: for each metric, the mean over trials of each trial's smallest RMSE of that metric
  (each trial and metric tuned on its own, as the published reference does); a trial's
  ``best_params`` is its total-RMSE optimum.
* **objectives**: the common setting that minimises the mean of each metric on its own.
* **cv**: leave-one-trial-out and leave-one-group-out TAGP: tune the common setting on the other
  trials, score the held-out ones, average over trials; the gap is CV minus TAGP.
* **ci95**: percentile bootstrap over trials (resampled with replacement, TAGP re-tuned per resample).

For a 6D estimate (``summarize(..., tune_on="inclination")``) the setting, CV and CI are chosen on the
inclination instead, since its heading starts from an arbitrary direction.

Failed cells (status not ``ok``) never enter an average silently. A setting that failed on a trial
only competes if no setting has fewer failures, and every aggregate carries ``n_failed``: the number of
trials left out of it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from broadbench.data.dataset import Group
from broadbench.errors import DataError
from broadbench.metrics import METRICS, Metric
from broadbench.results import GridResult
from broadbench.store.meta import AlgorithmInfo

LOGO_CATEGORIES = ("motion", "disturbance")
"""Leave-one-group-out holds out one group of these categories at a time: in BROAD they partition
the trials into scenario types (rotation, translation, combined, tapping, ..., mixed)."""
N_BOOTSTRAP = 1000
MAX_LISTED_FAILURES = 200
"""The JSON lists this many failed cells (all are counted in ``n_failed_cells`` and kept in the store)."""


@dataclass
class SearchSummary:
    """The result of a search; ``to_json()`` is the ``broadbench search --json`` contract.

    The blocks (``tagp``, ``itop``, ...) hold every key :func:`summarize` writes; ``label`` is how tables
    and figures name the algorithm variant (:meth:`AlgorithmInfo.label`) and ``tagp_source`` says which
    settings the TAGP setting was chosen over (:mod:`broadbench.search.tagp`).
    """

    algorithm: str
    variant: str
    version: str
    n_trials: int
    n_trials_total: int
    n_settings: int
    tagp: dict
    itop: dict
    objectives: dict
    groups: dict
    trials: dict
    cv: dict
    ci95_total_rmse_deg: list
    failures: list = field(default_factory=list)
    search: dict = field(default_factory=dict)
    label: str = ""
    tagp_source: dict = field(default_factory=dict)

    @property
    def tuned_on(self) -> Metric:
        """Total, or inclination for a 6D variant (whose heading and total mean nothing)."""
        return Metric(self.tagp["tuned_on"])

    @property
    def six_d(self) -> bool:
        return self.tuned_on is not Metric.TOTAL

    def to_json(self) -> dict:
        return {
            "algorithm": self.algorithm,
            "variant": self.variant,
            "version": self.version,
            "label": self.label,
            "n_trials": self.n_trials,
            "n_trials_total": self.n_trials_total,
            "n_settings": self.n_settings,
            "tagp": self.tagp,
            "tagp_source": self.tagp_source,
            "itop": self.itop,
            "objectives": self.objectives,
            "groups": self.groups,
            "trials": self.trials,
            "cv": self.cv,
            "ci95_total_rmse_deg": self.ci95_total_rmse_deg,
            "ci95_metric": self.tagp["tuned_on"],
            "n_failed_cells": len(self.failures),
            "failures": self.failures[:MAX_LISTED_FAILURES],
            "search": self.search,
        }

    @classmethod
    def from_json(cls, doc: dict) -> SearchSummary:
        """A summary from its JSON document (``search --json``, or a published result in that form)."""
        missing = [k for k in _REQUIRED if k not in doc]
        if missing:
            raise DataError(
                f"search summary lacks {', '.join(missing)}",
                where=str(doc.get("algorithm", "summary")),
                hint="give the complete `broadbench search --json` document",
            )
        tagp = {"tuned_on": Metric.TOTAL.value, "n_failed": 0, **doc["tagp"]}
        return cls(
            doc["algorithm"],
            doc["variant"],
            doc.get("version", ""),
            doc["n_trials"],
            doc["n_trials_total"],
            doc.get("n_settings", 0),
            tagp,
            doc["itop"],
            doc.get("objectives", {}),
            doc["groups"],
            doc["trials"],
            doc.get("cv", {}),
            doc.get("ci95_total_rmse_deg", [None, None]),
            doc.get("failures", []),
            doc.get("search", {}),
            doc.get("label") or doc["algorithm"],
            doc.get("tagp_source", {}),
        )


_REQUIRED = ("algorithm", "variant", "n_trials", "n_trials_total", "tagp", "itop", "groups", "trials")


def format_setting(
    params: dict[str, float] | None,
    *,
    name: Callable[[str], str] = str,
    value: Callable[[float], str] = "{:g}".format,
) -> str:
    """``{"Kp": 0.72, "Ki": 0.0013}`` → ``Kp=0.72, Ki=0.0013``; no parameters → ``(none)``; no setting
    (every one failed) → ``—``. The one spelling of a setting in every table, caption and figure;
    ``name``/``value`` abbreviate for a narrow table."""
    if params is None:
        return "—"
    return ", ".join(f"{name(k)}={value(v)}" for k, v in params.items()) or "(none)"


def _f(x) -> float | None:
    """JSON-safe float: NaN (nothing to average) becomes null."""
    return None if x is None or not np.isfinite(x) else float(x)


def _three(values) -> dict:
    return {m.key: _f(v) for m, v in zip(METRICS, values, strict=True)}


def _nanmean(a: np.ndarray, axis: int) -> np.ndarray:
    counts = np.isfinite(a).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, np.nansum(a, axis=axis) / np.maximum(counts, 1), np.nan)


def best_common(values: np.ndarray, ok: np.ndarray) -> tuple[int | None, float, int]:
    """(setting index, mean over trials, n failed trials) of the common setting with the smallest mean
    among the settings with the fewest failed trials. ``values``/``ok`` are (S, T)."""
    if values.shape[1] == 0:
        return None, float("nan"), 0
    n_failed = (~ok).sum(axis=1)
    fewest = n_failed.min()
    if fewest == values.shape[1]:
        return None, float("nan"), int(fewest)
    means = np.where(n_failed == fewest, _nanmean(np.where(ok, values, np.nan), axis=1), np.inf)
    s = int(np.argmin(means))
    return s, float(means[s]), int(fewest)


def _partition(trial_groups: dict[str, tuple[str, ...]], groups: list[Group]) -> dict[str, list[str]]:
    """Held-out folds for leave-one-group-out; a trial in none of the LOGO groups is its own fold."""
    names = [g.name for g in groups if g.category in LOGO_CATEGORIES]
    folds: dict[str, list[str]] = {}
    for trial, member_of in trial_groups.items():
        key = next((g for g in names if g in member_of), trial)
        folds.setdefault(key, []).append(trial)
    return folds


def _cross_validated(values: np.ndarray, ok: np.ndarray, folds: list[list[int]]) -> tuple[float, int]:
    """Mean over held-out trials of their RMSE at the setting tuned on the other trials."""
    scores, n_failed = [], 0
    for held in folds:
        rest = np.delete(np.arange(values.shape[1]), held)
        s, _, _ = best_common(values[:, rest], ok[:, rest])
        for t in held:
            if s is not None and ok[s, t]:
                scores.append(values[s, t])
            else:
                n_failed += 1
    return (float(np.mean(scores)) if scores else float("nan")), n_failed


def bootstrap_weights(n_trials: int, n: int = N_BOOTSTRAP, seed: int = 0) -> np.ndarray:
    """(n, T) multiplicities of each trial in ``n`` resamples with replacement; the same ``seed`` gives
    the same resamples, so the TAGP CI and the rank distribution of a ranking come from one bootstrap."""
    rng = np.random.default_rng(seed)
    weights = np.zeros((n, n_trials))
    np.add.at(weights, (np.repeat(np.arange(n), n_trials), rng.integers(0, n_trials, size=n * n_trials)), 1.0)
    return weights


_RESAMPLE_BLOCK = 128
"""Resamples per block of :func:`resampled_tagp`: a big grid's (resamples × settings) means are ~30 MB at
once, fresh memory whose page faults cost more than the products; a block's few MB are reused."""


def resampled_tagp(
    values: np.ndarray, ok: np.ndarray, weights: np.ndarray, report: np.ndarray | None = None
) -> np.ndarray:
    """(n,) TAGP of each resample: the common setting re-tuned on ``values`` (S, T) per resample, and
    the resampled mean of ``report`` (default: ``values``) at that setting; NaN for a resample made
    only of failed trials."""
    n_failed = (~ok).sum(axis=1)
    candidates = n_failed == n_failed.min()
    ok_t = ok[candidates].astype(float).T  # (T, S')
    values_t = np.where(ok, values, 0.0)[candidates].T
    at_all = None if report is None else np.where(ok, report, 0.0)[candidates]  # (S', T)
    out = np.empty(len(weights))
    for lo in range(0, len(weights), _RESAMPLE_BLOCK):
        w = weights[lo : lo + _RESAMPLE_BLOCK]
        w_ok = w @ ok_t  # (n, S')
        with np.errstate(invalid="ignore", divide="ignore"):
            means = (w @ values_t) / w_ok
            finite = np.isfinite(means)
            best = np.argmin(np.where(finite, means, np.inf), axis=1)
            rows = np.arange(len(best))
            if at_all is None:
                chosen = means[rows, best]
            else:
                chosen = (w * at_all[best]).sum(axis=1) / w_ok[rows, best]  # each resample at its setting
        out[lo : lo + len(w)] = np.where(finite.any(axis=1), chosen, np.nan)
    return out


def bootstrap_tagp(
    values: np.ndarray, ok: np.ndarray, n: int = N_BOOTSTRAP, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """Percentile CI of TAGP when the trials are resampled with replacement (TAGP re-tuned each time)."""
    T = values.shape[1]
    if T == 0 or n <= 0:
        return float("nan"), float("nan")
    tagp = resampled_tagp(values, ok, bootstrap_weights(T, n, seed))
    alpha = (1 - level) / 2
    lo, hi = np.nanquantile(tagp, [alpha, 1 - alpha])
    return float(lo), float(hi)


def summarize(
    grid: GridResult,
    groups: list[Group] | None = None,
    *,
    n_bootstrap: int = N_BOOTSTRAP,
    seed: int = 0,
    search: dict | None = None,
    info: AlgorithmInfo | None = None,
    tune_on: Metric | str | None = None,
    tagp_source: dict | None = None,
) -> SearchSummary:
    """Everything ``broadbench search`` reports, computed from one grid (nothing is re-evaluated).

    ``tune_on`` is the metric the common setting, each trial's ``best_params``, the CV and the CI are
    chosen on: total (the paper's TAGP), or inclination for a 6D estimate, whose heading — and so
    total — starts from an arbitrary direction; by default the algorithm's ``info.tune_on``, which
    also gives the label. The contract keys keep their names; ``tagp.tuned_on``, ``cv.metric`` and
    ``ci95_metric`` say which metric they hold.
    """
    info = info or AlgorithmInfo(grid.algorithm, grid.version, variants=(grid.variant,))
    R, ok = grid.rmse_deg, grid.ok
    S, T = ok.shape
    settings = grid.settings
    names = grid.trial_names
    tune_on = Metric(tune_on) if tune_on is not None else info.tune_on(grid.variant)
    primary = R[:, :, METRICS.index(tune_on)]

    common = {m: best_common(R[:, :, i], ok) for i, m in enumerate(METRICS)}
    s_tagp, _, fail_tagp = common[tune_on]
    at_tagp = R[s_tagp] if s_tagp is not None else np.full((T, 3), np.nan)
    tagp = {
        **_three(_nanmean(at_tagp, axis=0)),
        "params": settings[s_tagp] if s_tagp is not None else None,
        "n_failed": fail_tagp,
        "tuned_on": tune_on.value,
    }
    objectives = {
        m.value: {"params": settings[s] if s is not None else None, "value_deg": _f(v), "n_failed": nf}
        for m, (s, v, nf) in common.items()
    }

    masked = np.where(ok[:, :, None], R, np.nan)
    trial_min = np.full((T, 3), np.nan)
    has_ok = ok.any(axis=0)
    trial_min[has_ok] = np.nanmin(masked[:, has_ok], axis=0)
    best_s = np.where(has_ok, np.argmin(np.where(ok, primary, np.inf), axis=0), -1)
    itop = {**_three(_nanmean(trial_min, axis=0)), "n_failed": int((~has_ok).sum())}

    trials = {}
    for j, name in enumerate(names):
        trials[name] = {
            "tagp": _three(at_tagp[j]),
            "best_params": settings[best_s[j]] if best_s[j] >= 0 else None,
            "best_total_rmse_deg": _f(trial_min[j, 0]),
            "status": "ok" if s_tagp is not None and ok[s_tagp, j] else "failed",
        }

    group_list = groups if groups else _groups_of(grid.trial_groups)
    group_table: dict[str, dict] = {}
    for g in group_list:
        members = [j for j, n in enumerate(names) if g.name in grid.trial_groups.get(n, ())]
        if not members:
            group_table[g.name] = {
                "n_trials": 0,
                "tagp": None,
                "itop": None,
                "n_failed": 0,
                "note": "no present trial of this group is selected",
            }
            continue
        group_table[g.name] = {
            "n_trials": len(members),
            "tagp": _three(_nanmean(at_tagp[members], axis=0)),
            "itop": _three(_nanmean(trial_min[members], axis=0)),
            "n_failed": int(sum(1 for j in members if s_tagp is None or not ok[s_tagp, j])),
        }

    index = {n: j for j, n in enumerate(names)}
    folds = _partition({n: grid.trial_groups.get(n, ()) for n in names}, group_list)
    loto, loto_failed = _cross_validated(primary, ok, [[j] for j in range(T)])
    logo, logo_failed = _cross_validated(primary, ok, [[index[n] for n in f] for f in folds.values()])
    tuned = tagp[tune_on.key]
    cv = {
        "loto_total_rmse_deg": _f(loto),
        "logo_total_rmse_deg": _f(logo),
        "loto_gap_deg": _f(loto - tuned) if tuned is not None else None,
        "logo_gap_deg": _f(logo - tuned) if tuned is not None else None,
        "loto_n_failed": loto_failed,
        "logo_n_failed": logo_failed,
        "logo_folds": sorted(folds),
        "metric": tune_on.value,
    }
    lo, hi = bootstrap_tagp(primary, ok, n_bootstrap, seed)
    return SearchSummary(
        grid.algorithm,
        grid.variant,
        grid.version,
        T,
        grid.n_trials_total,
        S,
        tagp,
        itop,
        objectives,
        group_table,
        trials,
        cv,
        [_f(lo), _f(hi)],
        failures=grid.failures(),
        search={"n_bootstrap": n_bootstrap, "seed": seed, **(search or {})},
        label=info.label(grid.variant),
        tagp_source=dict(tagp_source or {}),
    )


def _groups_of(trial_groups: dict[str, tuple[str, ...]]) -> list[Group]:
    seen: dict[str, Group] = {}
    for member_of in trial_groups.values():
        for g in member_of:
            seen.setdefault(g, Group(g))
    return list(seen.values())
