"""The result model every layer shares: scores of trajectories (:class:`EvalResult`) and of parameter
grids (:class:`GridResult`, with a status per cell), and grid expansion.

It sits below the data, algorithms and runners, so that the store, execution, search and reports
exchange results without importing the code that computes them.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.metrics import Rmse


@dataclass
class EvalResult:
    """Per-trial RMSE and their mean; ``n_trials_total`` is the full dataset's 39."""

    label: str
    trials: dict[str, Rmse]
    n_trials_total: int = N_TRIALS_TOTAL
    params: dict[str, float] = field(default_factory=dict)

    @property
    def n_trials(self) -> int:
        return len(self.trials)

    @property
    def mean(self) -> Rmse:
        return Rmse.mean(list(self.trials.values()))

    def to_json(self) -> dict:
        return {
            "label": self.label,
            "params": self.params,
            "n_trials": self.n_trials,
            "n_trials_total": self.n_trials_total,
            "trials": {name: r.as_dict() for name, r in self.trials.items()},
            "mean": self.mean.as_dict(),
        }


Status = str
"""A grid cell's status: ``"ok"``, ``"failed"`` (the algorithm raised, returned NaN/Inf, a wrong shape
or a non-unit quaternion) or ``"missing"`` (not evaluated, e.g. a partial store)."""
OK, FAILED, MISSING = "ok", "failed", "missing"
NOT_EVALUATED = "not evaluated yet"


@dataclass
class GridResult:
    """RMSE of every parameter setting on every trial: ``rmse_deg[s, t, m]`` with m in METRICS order.

    ``status[s, t]`` says whether the cell holds a score; cells that are not ``"ok"`` hold NaN and
    :meth:`reason` says why, so no aggregate can silently skip a failed trial. ``reasons[(s, t)]`` holds
    the failed cells' reasons; a ``"missing"`` cell's is implied (a grid is mostly missing before a run).
    ``trial_groups`` maps each trial to its trials.json groups (what group tables need).
    """

    algorithm: str
    variant: str
    settings: list[dict[str, float]]
    trial_names: list[str]
    rmse_deg: np.ndarray
    status: np.ndarray = None  # type: ignore[assignment]  # None: derived from rmse_deg in __post_init__
    reasons: dict[tuple[int, int], str] = field(default_factory=dict)
    runtime_s: np.ndarray = None  # type: ignore[assignment]  # None: zeros, set in __post_init__
    version: str = ""
    trial_groups: dict[str, tuple[str, ...]] = field(default_factory=dict)
    n_trials_total: int = N_TRIALS_TOTAL

    def __post_init__(self) -> None:
        # A copy: masking failed cells below must not write into the caller's array.
        self.rmse_deg = np.array(self.rmse_deg, dtype=float).reshape(len(self.settings), len(self.trial_names), 3)
        if self.status is None:
            ok = np.isfinite(self.rmse_deg).all(axis=2)
            self.status = np.where(ok, OK, FAILED).astype(object)
            for cell in cells_of(~ok):
                self.reasons.setdefault(cell, "RMSE is NaN/Inf")
        self.status = np.asarray(self.status, dtype=object)
        if self.runtime_s is None:
            self.runtime_s = np.full(self.status.shape, np.nan)
        # A non-ok cell never carries a number that an aggregate could pick up.
        self.rmse_deg[~self.ok] = np.nan

    @property
    def ok(self) -> np.ndarray:
        """(S, T) bool: the cells that hold a valid score."""
        return self.status == OK

    def reason(self, s: int, t: int) -> str:
        """Why cell ``(s, t)`` holds no score ("" for an ok cell)."""
        if (s, t) in self.reasons:
            return self.reasons[s, t]
        return NOT_EVALUATED if self.status[s, t] == MISSING else ""

    @property
    def n_not_ok(self) -> int:
        return int((~self.ok).sum())

    def failures(self) -> list[dict]:
        """Every non-ok cell with its setting, trial, status and reason."""
        return [
            {
                "params": self.settings[s],
                "trial": self.trial_names[t],
                "status": str(self.status[s, t]),
                "reason": self.reason(s, t),
            }
            for s, t in cells_of(~self.ok)
        ]


def cells_of(mask: np.ndarray) -> Iterator[tuple[int, int]]:
    """The ``(s, t)`` of every true cell of a 2-D mask as Python ints, the keys of :attr:`GridResult.reasons`."""
    return zip(*(a.tolist() for a in np.nonzero(mask)), strict=True)


def expand_grid(grid: dict[str, list[float]] | list[dict[str, float]]) -> list[dict[str, float]]:
    """A dict of value lists becomes its Cartesian product (first name varies slowest)."""
    if isinstance(grid, list):
        return [dict(s) for s in grid]
    names = list(grid)
    return [dict(zip(names, map(float, combo), strict=True)) for combo in itertools.product(*(grid[n] for n in names))]
