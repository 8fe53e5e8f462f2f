"""Scoring orientation trajectories against BROAD ground truth: per trial and mean over trials.

Works for algorithms (``evaluate_algorithm``, ``evaluate_grid``: an :class:`~broadbench.algorithms.Algorithm`
or a registered name) and for estimates computed elsewhere (``load_estimates`` + ``evaluate_estimates``).
The result types live in :mod:`broadbench.results`, the array checks in :mod:`broadbench.checks`, the
file reading in :mod:`broadbench.readers`; their names are importable from here too.
"""

from __future__ import annotations

import time

import numpy as np

from broadbench.algorithms import Algorithm, get
from broadbench.checks import check_estimate
from broadbench.data.trial import Trial
from broadbench.errors import DataError
from broadbench.frames import EarthFrame, earth_frame_to_enu
from broadbench.metrics import trial_rmse
from broadbench.readers import load_estimates
from broadbench.results import FAILED, MISSING, OK, EvalResult, GridResult, Status, cells_of, expand_grid

__all__ = [
    "FAILED",
    "MISSING",
    "OK",
    "EvalResult",
    "GridResult",
    "Status",
    "check_estimate",
    "evaluate_algorithm",
    "evaluate_cell",
    "evaluate_estimates",
    "evaluate_grid",
    "expand_grid",
    "load_estimates",
]


def _algorithm(algorithm: Algorithm | str) -> Algorithm:
    return algorithm if isinstance(algorithm, Algorithm) else get(algorithm)


def evaluate_estimates(
    trials: list[Trial],
    estimates: dict[str, np.ndarray],
    *,
    label: str = "estimates",
    where: str = "estimates",
    frame: EarthFrame | str = EarthFrame.ENU,
    heading_offset_deg: float = 0.0,
) -> EvalResult:
    """Scores user estimates; every selected trial must have one."""
    scores = {}
    for trial in trials:
        if trial.name not in estimates:
            raise DataError(
                f"no estimate for trial {trial.name}",
                where=where,
                hint="name each array after its trial, or select only the trials it holds",
                argument="trials",
            )
        q = check_estimate(estimates[trial.name], trial, where)
        q = earth_frame_to_enu(q, frame, heading_offset_deg)
        scores[trial.name] = trial_rmse(q, trial.opt_quat, trial.movement)
    return EvalResult(label, scores)


def evaluate_algorithm(
    trials: list[Trial], algorithm: Algorithm | str, variant: str | None = None, **params: float
) -> EvalResult:
    algorithm = _algorithm(algorithm)
    name = algorithm.name
    variant, values = algorithm.resolve(variant, params)
    scores = {t.name: trial_rmse(algorithm.estimate(t, variant, **values), t.opt_quat, t.movement) for t in trials}
    label = name if variant == algorithm.default_variant and len(algorithm.variants) == 1 else f"{name}:{variant}"
    return EvalResult(label, scores, params=values)


def _reason(e: BaseException) -> str:
    text = " ".join(f"{type(e).__name__}: {e}".split())
    return text if len(text) <= 300 else text[:297] + "..."


def evaluate_cell(algo, variant: str, values: dict[str, float], trial: Trial) -> tuple[np.ndarray, Status, str, float]:
    """One setting on one trial: (rmse_deg[3], status, reason, runtime_s); never raises for algorithm errors."""
    start = time.perf_counter()
    try:
        q = check_estimate(algo.estimator(trial, variant, dict(values)), trial, where=f"algorithm {algo.name}")
        r = trial_rmse(q, trial.opt_quat, trial.movement)
        rmse = np.array([r.total, r.heading, r.inclination])
        status, reason = (OK, "") if np.isfinite(rmse).all() else (FAILED, "RMSE is NaN/Inf (no valid motion sample?)")
    except Exception as e:  # noqa: BLE001 - an algorithm may fail in any way; the run goes on and records why
        rmse, status, reason = np.full(3, np.nan), FAILED, _reason(e)
    return rmse, status, reason, time.perf_counter() - start


def _kernel_block(algo, variant: str, trials: list[Trial], settings: list[dict]) -> tuple[np.ndarray, np.ndarray, dict]:
    """Runs the fused kernel; a kernel error is retried trial by trial so that one bad trial fails alone."""
    shape = (len(settings), len(trials), 3)
    status = np.full(shape[:2], OK, dtype=object)
    reasons: dict[tuple[int, int], str] = {}
    try:
        rmse = algo.grid_kernel(trials, variant, settings)
        if isinstance(rmse, tuple):  # (rmse, reasons of the cells that failed)
            rmse, failed = rmse
            for cell, reason in failed.items():
                status[cell] = FAILED
                reasons[cell] = reason
        rmse = np.asarray(rmse, dtype=float)
        if rmse.shape != shape:
            raise ValueError(f"grid_kernel returned shape {rmse.shape}, expected {shape}")
    except Exception as e:  # noqa: BLE001 - a (plugin) kernel may fail in any way; retried per trial below
        if len(trials) == 1:
            status[:] = FAILED
            reasons.update({(s, 0): _reason(e) for s in range(len(settings))})
            return np.full(shape, np.nan), status, reasons
        rmse = np.empty(shape)
        for j, t in enumerate(trials):
            r, st, rs = _kernel_block(algo, variant, [t], settings)
            rmse[:, j], status[:, j] = r[:, 0], st[:, 0]
            reasons.update({(s, j): v for (s, _), v in rs.items()})
        return rmse, status, reasons
    rmse = np.rad2deg(rmse)
    bad = ~np.isfinite(rmse).all(axis=2) & (status == OK)
    status[bad] = FAILED
    reasons.update(dict.fromkeys(cells_of(bad), "grid kernel returned NaN/Inf"))
    return rmse, status, reasons


def evaluate_grid(trials: list[Trial], algorithm: Algorithm | str, grid, variant: str | None = None) -> GridResult:
    """Every setting of ``grid`` on every trial, in this process. Uses the algorithm's fused kernel when
    it has one, else runs ``estimate`` per setting and trial and scores the trajectory. A cell that
    fails is marked failed with its reason; the other cells are unaffected.

    For stored, resumable, parallel or distributed runs use :func:`broadbench.execution.run_grid`.
    """
    algo = _algorithm(algorithm)
    settings = expand_grid(grid)
    variant, _ = algo.resolve(variant, {})
    resolved = [algo.resolve(variant, s)[1] for s in settings]
    runtime = np.full((len(resolved), len(trials)), np.nan)
    if algo.grid_kernel is not None:
        start = time.perf_counter()
        rmse, status, reasons = _kernel_block(algo, variant, trials, resolved)
        runtime[:] = (time.perf_counter() - start) / max(runtime.size, 1)
    else:
        rmse = np.empty((len(resolved), len(trials), 3))
        status = np.empty((len(resolved), len(trials)), dtype=object)
        reasons = {}
        for i, s in enumerate(resolved):
            for j, t in enumerate(trials):
                rmse[i, j], status[i, j], reason, runtime[i, j] = evaluate_cell(algo, variant, s, t)
                if reason:
                    reasons[(i, j)] = reason
    return GridResult(
        algo.name,
        variant,
        resolved,
        [t.name for t in trials],
        rmse,
        status,
        reasons,
        runtime,
        version=algo.version,
        trial_groups={t.name: tuple(t.groups) for t in trials},
    )
