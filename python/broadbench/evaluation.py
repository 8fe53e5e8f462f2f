"""Scoring orientation trajectories against BROAD ground truth: per trial and mean over trials.

Works for registered algorithms (``evaluate_algorithm``) and for estimates computed elsewhere
(``load_estimates`` + ``evaluate_estimates``).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.data.trial import Trial
from broadbench.errors import DataError
from broadbench.frames import EarthFrame, earth_frame_to_enu
from broadbench.metrics import Rmse, trial_rmse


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


def check_estimate(q: np.ndarray, trial: Trial, where: str) -> np.ndarray:
    q = np.asarray(q)
    if q.ndim != 2 or q.shape[1] != 4:
        raise DataError(f"estimate for {trial.name} has shape {q.shape}, expected ({trial.n_samples}, 4)", where=where)
    if len(q) != trial.n_samples:
        raise DataError(
            f"estimate for {trial.name} has {len(q)} samples, the trial has {trial.n_samples}",
            where=where,
            hint="estimates need one quaternion per IMU sample",
        )
    if not np.issubdtype(q.dtype, np.number):
        raise DataError(f"estimate for {trial.name} has dtype {q.dtype}, expected float", where=where)
    q = q.astype(np.float64)
    if not np.isfinite(q).all():
        k = int(np.argmax(~np.isfinite(q).all(axis=1)))
        raise DataError(f"estimate for {trial.name} has NaN/Inf at sample {k}", where=where)
    norms = np.linalg.norm(q, axis=1)
    if np.abs(norms - 1).max() > 1e-2:
        k = int(np.argmax(np.abs(norms - 1)))
        raise DataError(
            f"estimate for {trial.name} is not a unit quaternion at sample {k} (norm {norms[k]:.4f})",
            where=where,
            hint="give unit quaternions, w first",
        )
    return q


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
                hint="name each array after its trial, or select trials with --trials",
            )
        q = check_estimate(estimates[trial.name], trial, where)
        q = earth_frame_to_enu(q, frame, heading_offset_deg)
        scores[trial.name] = trial_rmse(q, trial.opt_quat, trial.movement)
    return EvalResult(label, scores)


def evaluate_algorithm(trials: list[Trial], name: str, variant: str | None = None, **params: float) -> EvalResult:
    from broadbench.algorithms import get

    algorithm = get(name)
    variant, values = algorithm.resolve(variant, params)
    scores = {t.name: trial_rmse(algorithm.estimate(t, variant, **values), t.opt_quat, t.movement) for t in trials}
    label = name if variant == algorithm.default_variant and len(algorithm.variants) == 1 else f"{name}:{variant}"
    return EvalResult(label, scores, params=values)


def load_estimates(path: str | Path) -> dict[str, np.ndarray]:
    """Reads one HDF5, MAT or NPZ file with one (N, 4) array per trial name, or a folder of ``<trial>.csv``."""
    path = Path(path)
    if not path.exists():
        raise DataError("file not found", where=str(path), hint="give an HDF5/MAT/NPZ file or a folder of CSV files")
    try:
        if path.is_dir():
            files = sorted(path.glob("*.csv"))
            if not files:
                raise DataError("folder has no .csv files", where=str(path), hint="one <trial name>.csv per trial")
            return {f.stem: _read_csv(f) for f in files}
        suffix = path.suffix.lower()
        if suffix in (".hdf5", ".h5"):
            import h5py

            with h5py.File(path, "r") as f:
                return {k: f[k][()] for k in f.keys() if isinstance(f[k], h5py.Dataset)}
        if suffix == ".mat":
            import scipy.io

            return {k: v for k, v in scipy.io.loadmat(path).items() if not k.startswith("__")}
        if suffix == ".npz":
            with np.load(path) as f:
                return {k: f[k] for k in f.files}
    except DataError:
        raise
    except (OSError, ValueError, KeyError, EOFError) as e:
        raise DataError(f"cannot read estimates ({e})", where=str(path)) from None
    raise DataError(
        f"unknown estimates file type '{path.suffix}'", where=str(path), hint="use .hdf5, .mat, .npz or a CSV folder"
    )


def _read_csv(path: Path) -> np.ndarray:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # header line
    try:
        return np.array([[float(v) for v in r] for r in rows if r], dtype=np.float64)
    except ValueError as e:
        raise DataError(f"non-numeric value ({e})", where=str(path)) from None


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


Status = str
"""A grid cell's status: ``"ok"``, ``"failed"`` (the algorithm raised, returned NaN/Inf, a wrong shape
or a non-unit quaternion) or ``"missing"`` (not evaluated, e.g. a partial store)."""
OK, FAILED, MISSING = "ok", "failed", "missing"


@dataclass
class GridResult:
    """RMSE of every parameter setting on every trial: ``rmse_deg[s, t, m]`` with m in METRICS order.

    ``status[s, t]`` says whether the cell holds a score; cells that are not ``"ok"`` hold NaN and
    their reason is in ``reasons[(s, t)]``, so no aggregate can silently skip a failed trial.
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
            for s, t in zip(*np.nonzero(~ok), strict=True):
                self.reasons.setdefault((int(s), int(t)), "RMSE is NaN/Inf")
        self.status = np.asarray(self.status, dtype=object)
        if self.runtime_s is None:
            self.runtime_s = np.full(self.status.shape, np.nan)
        # A non-ok cell never carries a number that an aggregate could pick up.
        self.rmse_deg[~self.ok] = np.nan

    @property
    def ok(self) -> np.ndarray:
        """(S, T) bool: the cells that hold a valid score."""
        return self.status == OK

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
                "reason": self.reasons.get((s, t), ""),
            }
            for s, t in zip(*(a.tolist() for a in np.nonzero(~self.ok)), strict=True)
        ]


def expand_grid(grid: dict[str, list[float]] | list[dict[str, float]]) -> list[dict[str, float]]:
    """A dict of value lists becomes its Cartesian product (first name varies slowest)."""
    if isinstance(grid, list):
        return [dict(s) for s in grid]
    import itertools

    names = list(grid)
    return [dict(zip(names, map(float, combo), strict=True)) for combo in itertools.product(*(grid[n] for n in names))]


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
        rmse = np.asarray(algo.grid_kernel(trials, variant, settings), dtype=float)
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
    reasons.update({(int(s), int(t)): "grid kernel returned NaN/Inf" for s, t in zip(*np.nonzero(bad), strict=True)})
    return rmse, status, reasons


def evaluate_grid(trials: list[Trial], algorithm: str, grid, variant: str | None = None) -> GridResult:
    """Every setting of ``grid`` on every trial, in this process. Uses the algorithm's fused kernel when
    it has one, else runs ``estimate`` per setting and trial and scores the trajectory. A cell that
    fails is marked failed with its reason; the other cells are unaffected.

    For stored, resumable, parallel or distributed runs use :func:`broadbench.execution.run_grid`.
    """
    from broadbench.algorithms import get

    algo = get(algorithm)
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
        algorithm,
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
