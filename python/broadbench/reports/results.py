"""What a report is drawn from: per algorithm, its typed search summary
(:class:`~broadbench.search.SearchSummary`), the grid of every setting × trial behind it and the
algorithm's metadata as the store keeps it (:class:`~broadbench.store.AlgorithmInfo`: units and scales of
its parameters), so a report needs the store alone.

Reports only read these; nothing here runs an algorithm. A 6D summary (tuned on inclination,
:meth:`AlgorithmInfo.tune_on`) has a heading that starts from an arbitrary direction, so its heading and
total numbers read as NaN here and show as "—"; its TAGP setting, CV and CI are the inclination ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.errors import DataError
from broadbench.metrics import METRICS, Metric, Rmse
from broadbench.results import GridResult
from broadbench.search.summary import SearchSummary
from broadbench.store import AlgorithmInfo


def _num(value) -> float:
    return float("nan") if value is None else float(value)


@dataclass(frozen=True)
class AlgorithmResult:
    """One searched algorithm: its summary and, optionally, the grid behind it and its metadata."""

    summary: SearchSummary
    grid: GridResult | None = None
    info: AlgorithmInfo | None = None  # parameter units and scales; None: plain axes

    @property
    def label(self) -> str:
        """How figures and tables name it (:meth:`AlgorithmInfo.label`, carried by the summary)."""
        return self.summary.label

    @property
    def six_d(self) -> bool:
        return self.summary.six_d

    def meaningful(self, metric: Metric) -> bool:
        return not (self.six_d and Metric(metric) is not Metric.INCLINATION)

    @property
    def primary(self) -> Metric:
        """The metric its optimum is read on: total, or inclination for a 6D algorithm."""
        return self.summary.tuned_on

    def rmse(self, block: dict | None) -> Rmse:
        """A summary block's three RMSE keys, NaN where null (or the block is: nothing to average) or meaningless."""
        if block is None:
            return Rmse(*[float("nan")] * 3)
        return Rmse(*(_num(block[m.key]) if self.meaningful(m) else float("nan") for m in METRICS))

    @property
    def algorithm(self) -> str:
        return self.summary.algorithm

    @property
    def variant(self) -> str:
        return self.summary.variant

    @property
    def n_trials(self) -> int:
        return self.summary.n_trials

    @property
    def n_trials_total(self) -> int:
        return self.summary.n_trials_total

    @property
    def tagp(self) -> Rmse:
        return self.rmse(self.summary.tagp)

    @property
    def tagp_params(self) -> dict[str, float]:
        """The TAGP setting; empty when every setting failed somewhere (or there are no parameters)."""
        return dict(self.summary.tagp["params"] or {})

    @property
    def tagp_over(self) -> str:
        """Which settings the TAGP setting was chosen over, briefly: ``30 stored`` or ``run 4 (30)``."""
        src = self.summary.tagp_source
        if not src:
            return "—"
        return f"run {src['run']} ({src['n_settings']})" if src["source"] == "run" else f"{src['n_settings']} stored"

    @property
    def itop(self) -> Rmse:
        return self.rmse(self.summary.itop)

    @property
    def param_names(self) -> list[str]:
        """The parameters that vary across the stored settings: what Figure 8 can be drawn against
        (a search that fixes some parameters of a many-parameter filter still has a curve or map)."""
        if self.grid is None or not self.grid.settings:
            return []
        return [k for k in self.grid.settings[0] if len({s.get(k) for s in self.grid.settings}) > 1]

    def objective(self, metric: Metric) -> tuple[dict[str, float], float]:
        """The common setting optimal for one metric and its mean RMSE there."""
        block = self.summary.objectives[Metric(metric).value]
        value = _num(block["value_deg"]) if self.meaningful(metric) else float("nan")
        return dict(block["params"] or {}), value

    def groups(self) -> dict[str, tuple[int, Rmse, Rmse]]:
        """Group name → (present trials, TAGP-setting RMSE, per-trial-optimal RMSE)."""
        return {
            name: (g["n_trials"], self.rmse(g["tagp"]), self.rmse(g["itop"])) for name, g in self.summary.groups.items()
        }

    @property
    def trial_names(self) -> list[str]:
        return list(self.summary.trials)

    def trial(self, name: str) -> tuple[Rmse, float, dict[str, float] | None]:
        """One trial: RMSE at the TAGP setting, its own best total RMSE and that setting (None: a trial
        this algorithm was not scored on, or failed everywhere)."""
        entry = self.summary.trials.get(name)
        if entry is None:
            return self.rmse(None), float("nan"), None
        return self.rmse(entry["tagp"]), _num(entry["best_total_rmse_deg"]), entry["best_params"]

    @property
    def cv_loto(self) -> float:
        return _num(self.summary.cv["loto_total_rmse_deg"])

    @property
    def cv_logo(self) -> float:
        return _num(self.summary.cv["logo_total_rmse_deg"])

    @property
    def ci95(self) -> tuple[float, float]:
        lo, hi = self.summary.ci95_total_rmse_deg
        return _num(lo), _num(hi)

    def param_unit_scale(self, name: str) -> tuple[str, str]:
        """(unit, scale) of a parameter from the stored metadata; ("", "linear") when it says nothing."""
        p = self.info.param(name) if self.info is not None else None
        return (p.unit, p.scale) if p is not None else ("", "linear")

    def mean_curve(self) -> tuple[list[dict[str, float]], np.ndarray]:
        """Settings and the mean-over-trials RMSE (S, 3) in degrees; a setting missing on any trial is NaN."""
        if self.grid is None:
            raise DataError(f"no stored grid for {self.label}", hint="run `broadbench search` for it first")
        mean = self.grid.rmse_deg.mean(axis=1)
        mean[:, [not self.meaningful(m) for m in METRICS]] = np.nan
        return self.grid.settings, mean


def common_trial_count(results: list[AlgorithmResult]) -> tuple[int, int]:
    """Trials and dataset size behind a figure that combines several algorithms (the smallest, to be safe)."""
    if not results:
        return 0, N_TRIALS_TOTAL
    return min(r.n_trials for r in results), max(r.n_trials_total for r in results)
