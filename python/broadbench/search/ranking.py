"""Statistics of a whole ranking: which differences between algorithms hold beyond chance.

The unit of replication is the trial (Demšar, JMLR 7, 2006): on every trial the algorithms are ranked
by their RMSE (1 = smallest; ties share the mean rank; a failed cell ranks last, tied with the other
failures on that trial, and is counted), and the statistics are those of the ranks and paired differences:

* **Friedman test** of "all algorithms rank alike", with the tie correction, χ² with k − 1 degrees of
  freedom (the form of ``scipy.stats.friedmanchisquare``, computed from the ranks above so that failed
  cells count as last).
* **Pairwise Wilcoxon signed-rank tests** of every pair's per-trial differences (as ``broadbench
  compare``: trials where either side failed are left out and counted), with **Holm's** step-down
  correction over all pairs — Benavoli, Corani & Mangili (JMLR 17, 2016) recommend it over the
  Nemenyi post-hoc test, whose outcome depends on which other algorithms are in the pool.
* **Groups**: maximal runs of algorithms, in mean-rank order, no two of which differ significantly at α
  (the bars of a critical-difference diagram).
* **Rank distribution**: the trials resampled with replacement (the same resamples as TAGP's bootstrap
  CI, with each algorithm's setting re-tuned per resample), each algorithm's rank among the resampled
  means: how often it ranks 1st, 2nd, ..., and its 95 % rank interval.

With n trials the two-sided exact Wilcoxon test cannot give a p below 2^(1−n) (every difference of
one sign), and after Holm's correction over m pairs not below m·2^(1−n): a group of five trials or fewer
can never reach α = 0.05, nor, with 21 pairs (7 algorithms), one of nine. The result says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.errors import SelectionError
from broadbench.evaluation import GridResult
from broadbench.metrics import METRICS, Metric
from broadbench.search.compare import paired_stats
from broadbench.search.summary import N_BOOTSTRAP, SearchSummary, best_common, bootstrap_weights, resampled_tagp

AT_CHOICES = ("tagp", "itop", "cv")
"""Which per-trial value an algorithm is ranked by: its TAGP setting, each trial's own best setting
(ITOP), or the leave-one-trial-out held-out setting (tuned on the other trials)."""


def per_trial_ranks(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """(A, T) ranks: on each trial 1 for the smallest value, ties averaged, failed cells last."""
    from scipy.stats import rankdata

    filled = np.where(ok, values, np.inf)
    if filled.size == 0:
        return np.zeros(values.shape)
    return rankdata(filled, axis=0, method="average")


def friedman(ranks: np.ndarray) -> dict:
    """Friedman's χ² with the tie correction from (A, T) within-trial ranks; p from χ²(A − 1)."""
    from scipy.stats import chi2

    k, n = ranks.shape
    if k < 2 or n < 2:
        return {"statistic": None, "p": None, "df": max(k - 1, 0), "n_trials": n, "k": k}
    ties = 0.0
    for column in ranks.T:
        _, counts = np.unique(column, return_counts=True)
        ties += float((counts**3 - counts).sum())
    correction = 1.0 - ties / (k * (k * k - 1) * n)
    rank_sums = ranks.sum(axis=1)
    if correction <= 0:  # every trial ties every algorithm: nothing to test
        return {"statistic": None, "p": None, "df": k - 1, "n_trials": n, "k": k}
    statistic = (12.0 / (k * n * (k + 1)) * float((rank_sums**2).sum()) - 3.0 * n * (k + 1)) / correction
    return {"statistic": statistic, "p": float(chi2.sf(statistic, k - 1)), "df": k - 1, "n_trials": n, "k": k}


def holm(pvalues: list[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values, in the input order; ``None`` (no test) stays ``None`` and
    does not count towards the number of hypotheses."""
    tested = {i: p for i, p in enumerate(pvalues) if p is not None}
    m = len(tested)
    adjusted: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for position, (i, p) in enumerate(sorted(tested.items(), key=lambda item: item[1])):
        # Monotone: an adjusted p is never below the one of a smaller raw p.
        running = max(running, min(1.0, (m - position) * p))
        adjusted[i] = running
    return adjusted


def smallest_wilcoxon_p(n_trials: int) -> float:
    """The smallest two-sided p the exact signed-rank test can give on ``n_trials`` paired differences."""
    return 1.0 if n_trials <= 0 else min(1.0, 2.0 ** (1 - n_trials))


@dataclass(frozen=True)
class PairTest:
    a: str
    b: str
    stats: dict  # paired_stats of a − b: wins, ties, mean/median difference, wilcoxon_p, n_failed
    p_holm: float | None
    significant: bool

    def to_json(self) -> dict:
        return {"a": self.a, "b": self.b, **self.stats, "p_holm": self.p_holm, "significant": self.significant}


def not_significant_groups(order: list[str], significant: dict[frozenset, bool]) -> list[list[str]]:
    """Maximal runs of ``order`` (mean-rank order) in which no pair differs significantly."""
    runs: list[list[str]] = []
    for i in range(len(order)):
        j = i
        while j + 1 < len(order) and not any(significant[frozenset((order[x], order[j + 1]))] for x in range(i, j + 1)):
            j += 1
        if j > i and not (runs and runs[-1][-1] == order[j]):  # a run ending where the last ended is inside it
            runs.append(order[i : j + 1])
    return runs


@dataclass
class Ranking:
    """The statistics of one ranking; ``to_json()`` is the ``broadbench rank --json`` contract."""

    labels: list[str]
    trial_names: list[str]
    metric: Metric
    at: str
    alpha: float
    values_deg: np.ndarray  # (A, T), NaN where failed
    ranks: np.ndarray  # (A, T)
    n_failed: np.ndarray  # (A,)
    friedman: dict
    pairs: list[PairTest]
    groups: list[list[str]]
    rank_counts: np.ndarray | None = None  # (A, A): resamples in which label a had rank r + 1
    rank_interval: np.ndarray | None = None  # (A, 2)
    n_bootstrap: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def mean_rank(self) -> np.ndarray:
        return self.ranks.mean(axis=1) if self.ranks.size else np.full(len(self.labels), np.nan)

    @property
    def order(self) -> list[str]:
        """Labels by mean rank (best first); ties keep the input order."""
        return [self.labels[i] for i in np.argsort(self.mean_rank, kind="stable")]

    def tied_with_leader(self) -> set[str]:
        """Labels whose difference to the best mean rank is not significant at α (the leader included)."""
        if not self.labels:
            return set()
        leader = self.order[0]
        tied = {leader}
        for pair in self.pairs:
            if leader in (pair.a, pair.b) and not pair.significant:
                tied.add(pair.b if pair.a == leader else pair.a)
        return tied

    def to_json(self) -> dict:
        index = {label: i for i, label in enumerate(self.labels)}
        mean_rank = self.mean_rank
        tied = self.tied_with_leader()
        algorithms = []
        for label in self.order:
            i = index[label]
            entry = {
                "label": label,
                "mean_rank": float(mean_rank[i]),
                "mean_rmse_deg": _finite_mean(self.values_deg[i]),
                "n_failed": int(self.n_failed[i]),
                "tied_with_leader": label in tied,
            }
            if self.rank_counts is not None and self.rank_interval is not None:
                entry["rank_frequency"] = (self.rank_counts[i] / max(self.n_bootstrap, 1)).tolist()
                entry["rank_interval95"] = [float(v) for v in self.rank_interval[i]]
            algorithms.append(entry)
        return {
            "metric": self.metric.value,
            "at": self.at,
            "alpha": self.alpha,
            "n_trials": len(self.trial_names),
            "trials": list(self.trial_names),
            "algorithms": algorithms,
            "friedman": self.friedman,
            "pairs": [p.to_json() for p in self.pairs],
            "groups": self.groups,
            "smallest_possible_p": smallest_wilcoxon_p(len(self.trial_names)),
            "smallest_possible_p_holm": min(1.0, len(self.pairs) * smallest_wilcoxon_p(len(self.trial_names))),
            "n_bootstrap": self.n_bootstrap,
            "per_trial_ranks": {
                t: {label: float(self.ranks[i, j]) for label, i in index.items()}
                for j, t in enumerate(self.trial_names)
            },
            "notes": self.notes,
        }


def _finite_mean(row: np.ndarray) -> float | None:
    finite = row[np.isfinite(row)]
    return float(finite.mean()) if finite.size else None


def rank_algorithms(
    labels: list[str],
    trial_names: list[str],
    values_deg: np.ndarray,
    ok: np.ndarray,
    *,
    metric: Metric | str = Metric.TOTAL,
    at: str = "tagp",
    alpha: float = 0.05,
) -> Ranking:
    """Ranks, Friedman test, Holm-corrected pairwise Wilcoxon tests and groups for (A, T) per-trial values."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    values_deg = np.asarray(values_deg, dtype=float)
    ok = np.asarray(ok, dtype=bool) & np.isfinite(values_deg)
    if values_deg.shape != (len(labels), len(trial_names)) or ok.shape != values_deg.shape:
        raise ValueError(f"values must be (algorithms, trials) = ({len(labels)}, {len(trial_names)})")
    ranks = per_trial_ranks(values_deg, ok)
    pairs_raw = []
    for i in range(len(labels)):
        for j in range(i + 1, len(labels)):
            both = ok[i] & ok[j]
            stats = {**paired_stats((values_deg[i] - values_deg[j])[both]), "n_failed": int((~both).sum())}
            pairs_raw.append((labels[i], labels[j], stats))
    adjusted = holm([s["wilcoxon_p"] for _, _, s in pairs_raw])
    pairs = [
        PairTest(a, b, s, p, p is not None and p < alpha) for (a, b, s), p in zip(pairs_raw, adjusted, strict=True)
    ]
    ranking = Ranking(
        labels=list(labels),
        trial_names=list(trial_names),
        metric=Metric(metric),
        at=at,
        alpha=alpha,
        values_deg=np.where(ok, values_deg, np.nan),
        ranks=ranks,
        n_failed=(~ok).sum(axis=1),
        friedman=friedman(ranks),
        pairs=pairs,
        groups=[],
    )
    significant = {frozenset((p.a, p.b)): p.significant for p in pairs}
    ranking.groups = not_significant_groups(ranking.order, significant)
    n_pairs = len(pairs)
    smallest = smallest_wilcoxon_p(len(trial_names))
    if n_pairs and min(1.0, n_pairs * smallest) >= alpha:
        ranking.notes.append(
            f"too few trials: with {len(trial_names)} the smallest Wilcoxon p is {smallest:.3g}, "
            f"{min(1.0, n_pairs * smallest):.3g} after Holm over {n_pairs} pairs (≥ α = {alpha:g}), "
            "so no difference can be significant here"
        )
    if int(ranking.n_failed.sum()):
        ranking.notes.append(f"{int(ranking.n_failed.sum())} failed cells ranked last on their trials")
    return ranking


def rank_distribution(resampled_means: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """From (A, B) per-resample mean errors: (A, A) counts of each rank and the (A, 2) ``level`` rank interval.

    In each resample the algorithms are ranked by their mean (ties averaged, a resample without a mean
    ranks the algorithm last); counts of a shared rank r.5 go to the better of the two ranks it lies between.
    """
    from scipy.stats import rankdata

    A, B = resampled_means.shape
    filled = np.where(np.isfinite(resampled_means), resampled_means, np.inf)
    ranks = rankdata(filled, axis=0, method="average") if B else np.zeros((A, 0))
    counts = np.zeros((A, A), dtype=int)
    for a in range(A):
        idx, n = np.unique(np.floor(ranks[a]).astype(int) - 1, return_counts=True)
        counts[a, idx] = n
    alpha = (1 - level) / 2
    interval = np.quantile(ranks, [alpha, 1 - alpha], axis=1).T if B else np.full((A, 2), np.nan)
    return counts, interval


@dataclass(frozen=True)
class RankEntry:
    """One ranked algorithm: how it is named and every stored setting × trial behind it."""

    label: str
    grid: GridResult
    six_d: bool = False  # heading meaningless: ranked on the inclination only

    @property
    def tuned_on(self) -> Metric:
        return Metric.INCLINATION if self.six_d else Metric.TOTAL


@dataclass
class RankStudy:
    """``broadbench rank``: the main ranking, the 6D one (inclination only), and one per trial group."""

    overall: Ranking | None
    six_d: Ranking | None
    groups: dict[str, Ranking]
    group_sizes: dict[str, int]
    excluded_trials: list[str]
    n_trials_total: int

    def to_json(self) -> dict:
        return {
            "n_trials_total": self.n_trials_total,
            "overall": self.overall.to_json() if self.overall else None,
            "six_d": self.six_d.to_json() if self.six_d else None,
            "groups": {g: r.to_json() for g, r in self.groups.items()},
            "excluded_trials": self.excluded_trials,
        }


def _columns(entry: RankEntry, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """The entry's (S, T, 3) RMSE and (S, T) ok on ``names``, in that order."""
    index = {n: j for j, n in enumerate(entry.grid.trial_names)}
    cols = [index[n] for n in names]
    return entry.grid.rmse_deg[:, cols], entry.grid.ok[:, cols]


def per_trial_values(entry: RankEntry, names: list[str], metric: Metric, at: str) -> tuple[np.ndarray, np.ndarray]:
    """(T,) values of ``metric`` and ok: at the TAGP setting, each trial's optimum, or the held-out setting."""
    R, ok = _columns(entry, names)
    m = METRICS.index(metric)
    tune = R[:, :, METRICS.index(entry.tuned_on)]
    if at == "tagp":
        s, _, _ = best_common(tune, ok)
        return (R[s, :, m], ok[s]) if s is not None else (np.full(len(names), np.nan), np.zeros(len(names), bool))
    if at == "itop":
        has = np.asarray(ok.any(axis=0))
        return np.where(has, np.min(np.where(ok, R[:, :, m], np.inf), axis=0), np.nan), has
    if at == "cv":
        values, good = np.full(len(names), np.nan), np.zeros(len(names), bool)
        for t in range(len(names)):
            rest = np.delete(np.arange(len(names)), t)
            s, _, _ = best_common(tune[:, rest], ok[:, rest])
            if s is not None and ok[s, t]:
                values[t], good[t] = R[s, t, m], True
        return values, good
    raise ValueError(f"at must be one of {', '.join(AT_CHOICES)}, got {at!r}")


def _resampled(entry: RankEntry, names: list[str], metric: Metric, at: str, weights: np.ndarray) -> np.ndarray:
    """(B,) the entry's mean ``metric`` in each resample, its setting re-tuned per resample for TAGP."""
    if at == "tagp":
        R, ok = _columns(entry, names)
        return resampled_tagp(R[:, :, METRICS.index(entry.tuned_on)], ok, weights, R[:, :, METRICS.index(metric)])
    values, ok = per_trial_values(entry, names, metric, at)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (weights @ np.where(ok, values, 0.0)) / (weights @ ok.astype(float))


def _ranking(
    entries: list[RankEntry], names: list[str], metric: Metric, at: str, alpha: float, weights: np.ndarray | None
) -> Ranking:
    pairs = [per_trial_values(e, names, metric, at) for e in entries]
    ranking = rank_algorithms(
        [e.label for e in entries],
        names,
        np.array([v for v, _ in pairs]).reshape(len(entries), len(names)),
        np.array([k for _, k in pairs]).reshape(len(entries), len(names)),
        metric=metric,
        at=at,
        alpha=alpha,
    )
    if weights is not None and len(entries) > 1:
        means = np.array([_resampled(e, names, metric, at, weights) for e in entries])
        ranking.rank_counts, ranking.rank_interval = rank_distribution(means)
        ranking.n_bootstrap = weights.shape[0]
    return ranking


def rank_study(
    entries: list[RankEntry],
    trial_names: list[str] | None = None,
    *,
    metric: Metric | str = Metric.TOTAL,
    at: str = "tagp",
    alpha: float = 0.05,
    group_names: list[str] | None = None,
    n_bootstrap: int = N_BOOTSTRAP,
    seed: int = 0,
    n_trials_total: int = N_TRIALS_TOTAL,
) -> RankStudy:
    """Ranks the entries on the trials they all hold (of ``trial_names``, default all), then within each
    group of ``group_names`` (default: every group the trials belong to, by name).

    6D entries join the main ranking when it is on the inclination; otherwise they are ranked among
    themselves on the inclination. The rank distribution uses ``n_bootstrap`` resamples drawn as for
    TAGP's CI (``seed``), so with the same seed it matches ``broadbench search``'s bootstrap.
    """
    metric = Metric(metric)
    if at not in AT_CHOICES:
        raise ValueError(f"at must be one of {', '.join(AT_CHOICES)}, got {at!r}")
    if not entries:
        return RankStudy(None, None, {}, {}, [], n_trials_total)
    wanted = list(trial_names) if trial_names is not None else list(entries[0].grid.trial_names)
    held = [set(e.grid.trial_names) for e in entries]
    names = [n for n in wanted if all(n in h for h in held)]
    excluded = [n for n in wanted if n not in names]
    weights = bootstrap_weights(len(names), n_bootstrap, seed) if n_bootstrap > 0 and names else None
    main = [e for e in entries if not e.six_d or metric is Metric.INCLINATION]
    six = [e for e in entries if e.six_d and metric is not Metric.INCLINATION]
    overall = _ranking(main, names, metric, at, alpha, weights) if main else None
    six_d = _ranking(six, names, Metric.INCLINATION, at, alpha, weights) if six else None
    trial_groups = entries[0].grid.trial_groups
    group_list = group_names if group_names is not None else sorted({g for gs in trial_groups.values() for g in gs})
    by_group, sizes = {}, {}
    for g in group_list:
        members = [n for n in names if g in trial_groups.get(n, ())]
        sizes[g] = len(members)
        if members and main:
            # Each group ranks on its own trials; its bootstrap is left out (the CI of a 2-trial mean says little).
            by_group[g] = _ranking(main, members, metric, at, alpha, None)
    return RankStudy(overall, six_d, by_group, sizes, excluded, n_trials_total)


def entries_from_store(store, targets: list[str] | None = None, trials: list | None = None) -> list[RankEntry]:
    """Each ``ALGO`` / ``ALGO@VARIANT`` (default: all the store holds) over the settings its TAGP is taken
    over (:func:`~broadbench.search.tagp_setting`: every setting stored on all its stored trials), named and
    6D-flagged by the metadata stored with it — the setting and label every other verb uses."""
    from broadbench.search.leaderboard import parse_target
    from broadbench.search.tagp import tagp_setting

    if targets:
        wanted = [parse_target(t) for t in targets]
    else:
        wanted = list(dict.fromkeys((e.algorithm, e.variant) for e in store.entries()))
        if not wanted:
            raise SelectionError(
                f"the results store {store.path} is empty", hint="run `broadbench leaderboard` or `search` first"
            )
    chosen = []
    for name, variant in wanted:
        choice = tagp_setting(store, name, variant, trials, search_missing=False, n_bootstrap=0)
        chosen.append((choice.summary, choice.grid))
    return _entries(chosen)


def _entries(chosen: list[tuple[SearchSummary, GridResult]]) -> list[RankEntry]:
    entries = [RankEntry(summary.label, grid, summary.six_d) for summary, grid in chosen]
    if len({e.label for e in entries}) < len(entries):
        raise SelectionError("an algorithm is named twice", hint="name each ALGO@VARIANT once")
    return entries


def rank_leaderboard(board, trials: list, *, n_bootstrap: int = N_BOOTSTRAP, seed: int = 0) -> RankStudy:
    """The ranking statistics of a leaderboard's entries on its trials (the leaderboard's rank interval and
    "tied with the leader"), over the settings each entry's TAGP was chosen over — what
    :func:`entries_from_store` would read back from the store — with the same resamples as its TAGP CIs."""
    entries = _entries(list(zip(board.summaries, board.grids, strict=True)))
    return rank_study(
        entries,
        [t.name for t in trials],
        n_bootstrap=n_bootstrap,
        seed=seed,
        group_names=[],
        n_trials_total=board.summaries[0].n_trials_total if board.summaries else N_TRIALS_TOTAL,
    )
