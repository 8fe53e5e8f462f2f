"""The unit of work that runs anywhere: in this process, a pool worker or a Dask worker.

A chunk names its trials by file path and hash, so a remote worker loads them itself (and caches
them); it imports the module that registers the algorithm, so plugins work on fresh workers too.
A perturbed trial (:mod:`broadbench.perturb`) travels as its base file and its name, from which the
worker rebuilds the same arrays.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from broadbench import perturb
from broadbench.data.trial import Trial, load_trial
from broadbench.evaluation import FAILED, evaluate_grid

_TRIALS: dict[tuple[str, str, str], Trial] = {}
_MAX_CACHED = 64


@dataclass(frozen=True)
class TrialRef:
    """A trial by file path; a trial that has no file (built in memory) travels whole instead."""

    name: str
    path: str
    file_hash: str
    groups: tuple[str, ...]
    description: str = ""
    trial: Trial | None = None

    @classmethod
    def of(cls, trial: Trial) -> TrialRef:
        return cls(
            trial.name,
            str(trial.path or ""),
            trial.file_hash,
            tuple(trial.groups),
            trial.description,
            None if trial.path else trial,
        )


@dataclass(frozen=True)
class Chunk:
    """Some settings of one algorithm variant on some trials."""

    algorithm: str
    variant: str
    module: str
    settings: tuple[tuple[tuple[str, float], ...], ...]
    trials: tuple[TrialRef, ...]

    @property
    def n_cells(self) -> int:
        return len(self.settings) * len(self.trials)


@dataclass(frozen=True)
class ChunkResult:
    """Row-major over (setting, trial): ``(n, 3)`` RMSE in degrees, statuses, reasons, runtimes (arrays,
    not lists: a kernel chunk has ~10⁴ cells and lands in arrays, in the store and the run's grid)."""

    chunk: Chunk
    rmse_deg: np.ndarray
    status: list[str]
    reason: list[str]
    runtime_s: np.ndarray


def prime(trials: list[Trial]) -> None:
    """Caches already loaded trials in this process, so forked pool workers inherit them instead of
    reading and hashing the files again."""
    for t in trials:
        if t.path:
            _TRIALS[(str(t.path), t.file_hash, t.name)] = t
    while len(_TRIALS) > _MAX_CACHED:
        _TRIALS.pop(next(iter(_TRIALS)))


def _load(ref: TrialRef) -> Trial:
    if ref.trial is not None:
        return ref.trial
    key = (ref.path, ref.file_hash, ref.name)
    if key not in _TRIALS:
        if len(_TRIALS) >= _MAX_CACHED:
            _TRIALS.pop(next(iter(_TRIALS)))
        base = perturb.base_name(ref.name)
        trial = load_trial(ref.path, name=base, description=ref.description, groups=ref.groups)
        _TRIALS[key] = perturb.from_name(trial, ref.name)
    return _TRIALS[key]


def run_chunk(chunk: Chunk, trials: list[Trial] | None = None) -> ChunkResult:
    """Evaluates a chunk; ``trials`` are the already loaded trials when running in-process."""
    if chunk.module and chunk.module != "__main__":
        importlib.import_module(chunk.module)
    loaded = trials if trials is not None else [_load(r) for r in chunk.trials]
    grid = evaluate_grid(loaded, chunk.algorithm, [dict(s) for s in chunk.settings], chunk.variant)
    status = grid.status.copy()
    reasons = dict(grid.reasons)
    for j, trial in enumerate(loaded):
        if (why := trial.unscored_reason()) is not None:  # NaN RMSE from nothing to score: say so
            status[:, j] = FAILED
            reasons.update({(i, j): why for i in range(len(chunk.settings))})
    for j, (ref, trial) in enumerate(zip(chunk.trials, loaded, strict=True)):
        if trial.file_hash != ref.file_hash:  # the file changed under a running sweep: its scores belong to no key
            status[:, j] = FAILED
            reasons.update(
                {(i, j): f"trial file {ref.path} changed during the run" for i in range(len(chunk.settings))}
            )
    S, T = status.shape
    reason = [""] * (S * T)
    for (i, j), text in reasons.items():
        reason[i * T + j] = text
    return ChunkResult(chunk, grid.rmse_deg.reshape(S * T, 3), status.ravel().tolist(), reason, grid.runtime_s.ravel())
