"""What a report is drawn from: per algorithm, the search summary (the ``broadbench search --json`` document) and,
where the store has one, the grid of every setting × trial behind it.

Reports only read these; nothing here runs an algorithm. For a 6D algorithm (gyroscope and
accelerometer only; ``Algorithm.heading_meaningless``) the heading starts from an arbitrary
direction, so its heading and total numbers read as NaN here and show as "—". Its summary is
expected to be tuned on the inclination error instead (:func:`broadbench.reports.build.load_results`
does so), so its TAGP setting, CV and CI are the inclination ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.errors import DataError
from broadbench.metrics import METRICS, Metric, Rmse
from broadbench.results import GridResult

_REQUIRED = ("algorithm", "variant", "n_trials", "n_trials_total", "tagp", "itop", "groups", "trials")


def _num(value) -> float:
    return float("nan") if value is None else float(value)


def _heading_meaningless(algorithm: str, variant: str) -> bool:
    from broadbench.algorithms import get
    from broadbench.errors import SelectionError

    try:
        return get(algorithm, load=False).heading_meaningless(variant)
    except SelectionError:  # not installed here: nothing says its heading is meaningless
        return False


def format_params(params: dict[str, float] | None) -> str:
    """``{"beta": 0.12}`` → ``beta=0.12``; an algorithm without parameters gives ``—``."""
    if not params:
        return "—"
    return ", ".join(f"{k}={v:g}" for k, v in params.items())


@dataclass(frozen=True)
class AlgorithmResult:
    """One searched algorithm: its summary and, optionally, the grid behind it."""

    summary: dict
    grid: GridResult | None = None
    label: str = ""  # how figures and tables name it; default ``algorithm`` or ``algorithm@variant``
    six_d: bool | None = None  # heading meaningless; default: asked of the registered algorithm

    def __post_init__(self):
        missing = [k for k in _REQUIRED if k not in self.summary]
        if missing:
            raise DataError(
                f"search summary lacks {', '.join(missing)}",
                where=str(self.summary.get("algorithm", "summary")),
                hint="re-run `broadbench search` so the store holds a complete summary",
            )
        if not self.label:
            variant = self.summary["variant"]
            label = (
                self.summary["algorithm"] if variant in ("", "default") else f"{self.summary['algorithm']}@{variant}"
            )
            object.__setattr__(self, "label", label)
        if self.six_d is None:
            object.__setattr__(self, "six_d", _heading_meaningless(self.summary["algorithm"], self.summary["variant"]))

    def meaningful(self, metric: Metric) -> bool:
        return not (self.six_d and Metric(metric) is not Metric.INCLINATION)

    @property
    def primary(self) -> Metric:
        """The metric its optimum is read on: total, or inclination for a 6D algorithm."""
        return Metric.INCLINATION if self.six_d else Metric.TOTAL

    def rmse(self, block: dict | None) -> Rmse:
        """A summary block's three RMSE keys, NaN where absent, null or meaningless."""
        block = block or {}
        return Rmse(*(_num(block.get(m.key)) if self.meaningful(m) else float("nan") for m in METRICS))

    @property
    def algorithm(self) -> str:
        return self.summary["algorithm"]

    @property
    def variant(self) -> str:
        return self.summary["variant"]

    @property
    def n_trials(self) -> int:
        return int(self.summary["n_trials"])

    @property
    def n_trials_total(self) -> int:
        return int(self.summary["n_trials_total"])

    @property
    def tagp(self) -> Rmse:
        return self.rmse(self.summary["tagp"])

    @property
    def tagp_params(self) -> dict[str, float]:
        return dict(self.summary["tagp"].get("params") or {})

    @property
    def itop(self) -> Rmse:
        return self.rmse(self.summary["itop"])

    @property
    def param_names(self) -> list[str]:
        """The parameters that vary across the stored settings: what Figure 8 can be drawn against
        (a search that fixes some parameters of a many-parameter filter still has a curve or map)."""
        if self.grid is None or not self.grid.settings:
            return []
        return [k for k in self.grid.settings[0] if len({s.get(k) for s in self.grid.settings}) > 1]

    def objective(self, metric: Metric) -> tuple[dict[str, float], float]:
        """The common setting optimal for one metric and its mean RMSE there."""
        block = (self.summary.get("objectives") or {}).get(Metric(metric).value) or {}
        value = _num(block.get("value_deg")) if self.meaningful(metric) else float("nan")
        return dict(block.get("params") or {}), value

    def groups(self) -> dict[str, tuple[int, Rmse, Rmse]]:
        """Group name → (present trials, TAGP-setting RMSE, per-trial-optimal RMSE)."""
        return {
            name: (int(g.get("n_trials", 0)), self.rmse(g.get("tagp")), self.rmse(g.get("itop")))
            for name, g in self.summary["groups"].items()
        }

    def trial(self, name: str) -> tuple[Rmse, float, dict[str, float]]:
        """One trial: RMSE at the TAGP setting, its own best total RMSE and that setting."""
        entry = self.summary["trials"].get(name) or {}
        return (
            self.rmse(entry.get("tagp")),
            _num(entry.get("best_total_rmse_deg")),
            dict(entry.get("best_params") or {}),
        )

    @property
    def cv_loto(self) -> float:
        return _num((self.summary.get("cv") or {}).get("loto_total_rmse_deg"))

    @property
    def cv_logo(self) -> float:
        return _num((self.summary.get("cv") or {}).get("logo_total_rmse_deg"))

    @property
    def ci95(self) -> tuple[float, float]:
        ci = self.summary.get("ci95_total_rmse_deg") or [None, None]
        return _num(ci[0]), _num(ci[1])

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
