"""Data-quality checks and dataset statistics (paper Section 2, Figure 2 and Figure 4; Section 4.1).

:func:`check_trial` looks for the artifacts the paper found in other datasets:

* **gyroscope clipping**: samples with an axis at or near the range limit (``gyr_range_dps``,
  BROAD's IMU was set to ±2000 °/s; "near" is ``clip_fraction`` of it);
* **repeated samples**: a sample identical (all three axes) to the one before, per sensor, and the
  effective sampling rate once they are discarded (artificial upsampling, lost packets). Only
  samples while the gyroscope turns faster than ``moving_dps`` count: at rest a quantized sensor
  repeats values by chance;
* **OMC orientation spikes**: the optical orientation step between consecutive samples exceeds the
  angle the gyroscope turned in that step by more than ``spike_deg`` (swapped markers, interpolated
  gaps); steps a few samples apart form one spike;
* **ground-truth gaps**: runs of NaN rows in ``opt_quat`` (count, longest, fraction), and those
  inside motion phases, which are the ones that matter for errors;
* **gyroscope bias and noise at rest** per axis (°/s, as in Section 4.1): the mean over the rest
  samples and the standard deviation about each rest phase's own mean; also the noise of the
  accelerometer (m/s²) and magnetometer (µT).

:func:`trial_stats` gives Figure 4's data: RMS and 99th percentile of the angular-rate norm (°/s) and
of ``|acc| − 9.81`` (m/s²) during motion.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field
from enum import Enum

import numpy as np

from broadbench.data import Trial
from broadbench.frames import quat_conj, quat_mul, quat_to_rotvec


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index pairs of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


GRAVITY = 9.81
"""The value the paper removes from |acc| for its statistics."""


class Verdict(str, Enum):
    OK = "ok"
    WARNING = "warning"
    BAD = "bad"


@dataclass(frozen=True)
class Limits:
    """Thresholds of the checks and of the verdict."""

    gyr_range_dps: float = 2000.0
    """Gyroscope input range (°/s)."""
    clip_fraction: float = 0.99
    """A sample is clipped at or above this fraction of the range."""
    spike_deg: float = 1.0
    """Optical step minus gyroscope step (degrees in one sample) that counts as a spike."""
    spike_merge: int = 3
    """Flagged steps at most this many samples apart belong to one spike."""
    moving_dps: float = 10.0
    """Repeats are counted among samples turning faster than this (°/s)."""
    repeat_fraction: float = 0.01
    """Repeated gyroscope or accelerometer samples (while turning) above this fraction make a trial bad;
    for the magnetometer, whose internal rate is often lower, it is a note."""
    gap_s: float = 1.0
    """A ground-truth gap longer than this (s) inside a motion phase is a warning."""
    bias_dps: float = 1.0
    """A gyroscope bias above this (°/s, any axis) is a warning."""
    noise_dps: float = 0.3
    """Gyroscope noise above this (°/s, any axis) at rest is a warning."""
    min_rest_s: float = 1.0
    """Rest phases shorter than this are not used for bias and noise."""
    rest_trim_s: float = 0.5
    """Trimmed from both ends of each rest phase (the hand lets go of the body)."""


@dataclass(frozen=True)
class Repeats:
    repeated: int
    """Samples equal to the one before while turning (see ``Limits.moving_dps``)."""
    fraction: float
    """Of the samples while turning."""
    effective_rate_hz: float
    runs: int
    """Separate runs of repeated samples (a lost packet held for several samples is one run)."""
    longest_run: int


@dataclass(frozen=True)
class TrialQuality:
    name: str
    rate_hz: float
    n_samples: int
    max_abs_gyr_dps: float
    clipped_samples: int
    clipped_segments: int
    repeated: dict[str, Repeats]
    omc_spikes: int
    omc_spike_samples: list[int]
    gaps: int
    longest_gap_s: float
    gap_fraction: float
    motion_gaps: int
    longest_motion_gap_s: float
    rest_s: float
    gyr_bias_dps: list[float]
    gyr_noise_dps: list[float]
    acc_noise: list[float]
    mag_noise_ut: list[float]
    verdict: Verdict
    reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["verdict"] = self.verdict.value
        return d


def _repeats(x: np.ndarray, rate: float, moving: np.ndarray) -> Repeats:
    same = np.zeros(len(x), bool)
    same[1:] = (x[1:] == x[:-1]).all(axis=1)
    counted = same & moving
    n, n_moving = int(counted.sum()), int(moving.sum())
    fraction = n / n_moving if n_moving else 0.0
    spans = runs(counted)
    return Repeats(n, fraction, rate * (1 - fraction), len(spans), max((b - a for a, b in spans), default=0))


def omc_spike_steps(opt_quat: np.ndarray, gyr: np.ndarray, rate: float, spike_deg: float) -> np.ndarray:
    """Steps k (from sample k−1 to k) where the optical orientation turns ``spike_deg`` more than the
    gyroscope does; the gyroscope angle is the larger rate of both samples times the period."""
    step = np.degrees(np.linalg.norm(quat_to_rotvec(quat_mul(quat_conj(opt_quat[:-1]), opt_quat[1:])), axis=1))
    w = np.degrees(np.linalg.norm(gyr, axis=1))
    gyro_step = np.maximum(w[:-1], w[1:]) / rate
    with np.errstate(invalid="ignore"):
        flagged = step - gyro_step > spike_deg
    return np.flatnonzero(flagged) + 1


def _events(indices: np.ndarray, merge: int) -> list[int]:
    if len(indices) == 0:
        return []
    starts = [int(indices[0])] + [int(b) for a, b in itertools.pairwise(indices) if b - a > merge]
    return starts


def _rest_stats(x: np.ndarray, rest: np.ndarray, rate: float, limits: Limits) -> tuple[np.ndarray, np.ndarray, int]:
    """Mean over rest samples and the noise std about each rest phase's mean, per axis."""
    trim = int(limits.rest_trim_s * rate)
    chunks = [x[a + trim : b - trim] for a, b in runs(rest) if b - a - 2 * trim >= limits.min_rest_s * rate]
    if not chunks:
        return np.full(3, np.nan), np.full(3, np.nan), 0
    allx = np.concatenate(chunks)
    dev = np.concatenate([c - c.mean(axis=0) for c in chunks])
    return allx.mean(axis=0), np.sqrt(np.mean(dev**2, axis=0)), len(allx)


def check_arrays(name: str, rate: float, gyr, acc, mag, opt_quat, movement, limits: Limits = Limits()) -> TrialQuality:
    """The quality checks on one trial's arrays (project convention; see the module docstring)."""
    gyr, acc, mag = (np.asarray(a, float) for a in (gyr, acc, mag))
    opt_quat, movement = np.asarray(opt_quat, float), np.asarray(movement, bool)
    n = len(gyr)
    abs_dps = np.degrees(np.abs(gyr))
    clipped = (abs_dps >= limits.clip_fraction * limits.gyr_range_dps).any(axis=1)
    moving = np.linalg.norm(abs_dps, axis=1) > limits.moving_dps
    repeated = {k: _repeats(v, rate, moving) for k, v in (("gyr", gyr), ("acc", acc), ("mag", mag))}
    spikes = _events(omc_spike_steps(opt_quat, gyr, rate, limits.spike_deg), limits.spike_merge)
    nan_runs = runs(~np.isfinite(opt_quat).all(axis=1))
    longest = max((b - a for a, b in nan_runs), default=0) / rate
    # A gap counts for motion where it overlaps a motion phase.
    motion_runs = [(a, b) for a, b in nan_runs if movement[a:b].any()]
    longest_motion = max((int(movement[a:b].sum()) for a, b in motion_runs), default=0) / rate
    bias, noise, n_rest = _rest_stats(np.degrees(gyr), ~movement, rate, limits)
    _, acc_noise, _ = _rest_stats(acc, ~movement, rate, limits)
    _, mag_noise, _ = _rest_stats(mag, ~movement, rate, limits)

    bad, warn, notes = [], [], []
    if clipped.any():
        bad.append(
            f"{int(clipped.sum())} gyroscope samples at ≥ {limits.clip_fraction:.0%} of ±{limits.gyr_range_dps:g} °/s"
        )
    for k in ("gyr", "acc"):
        r = repeated[k]
        if r.fraction > limits.repeat_fraction:
            bad.append(f"{r.fraction:.1%} repeated {k} samples (effective rate {r.effective_rate_hz:.1f} Hz)")
    if repeated["mag"].fraction > limits.repeat_fraction:
        notes.append(
            f"{repeated['mag'].fraction:.1%} repeated mag samples "
            f"(effective rate {repeated['mag'].effective_rate_hz:.1f} Hz)"
        )
    if spikes:
        warn.append(f"{len(spikes)} OMC orientation spike(s) not matched by the gyroscope")
    if longest_motion > limits.gap_s:
        warn.append(f"ground-truth gap of {longest_motion:.2f} s during motion")
    if n_rest == 0:
        warn.append("no rest phase to estimate bias and noise")
    else:
        if np.nanmax(np.abs(bias)) > limits.bias_dps:
            warn.append(f"gyroscope bias {np.nanmax(np.abs(bias)):.2f} °/s at rest")
        if np.nanmax(noise) > limits.noise_dps:
            warn.append(f"gyroscope noise {np.nanmax(noise):.2f} °/s at rest")
    verdict = Verdict.BAD if bad else Verdict.WARNING if warn else Verdict.OK

    def listed(v):
        return [float(x) for x in v]

    return TrialQuality(
        name=name,
        rate_hz=float(rate),
        n_samples=n,
        max_abs_gyr_dps=float(abs_dps.max(initial=0.0)),
        clipped_samples=int(clipped.sum()),
        clipped_segments=len(runs(clipped)),
        repeated=repeated,
        omc_spikes=len(spikes),
        omc_spike_samples=spikes,
        gaps=len(nan_runs),
        longest_gap_s=float(longest),
        gap_fraction=float(sum(b - a for a, b in nan_runs) / max(n, 1)),
        motion_gaps=len(motion_runs),
        longest_motion_gap_s=float(longest_motion),
        rest_s=n_rest / rate,
        gyr_bias_dps=listed(bias),
        gyr_noise_dps=listed(noise),
        acc_noise=listed(acc_noise),
        mag_noise_ut=listed(mag_noise),
        verdict=verdict,
        reasons=bad + warn,
        notes=notes,
    )


def check_trial(trial: Trial, limits: Limits = Limits()) -> TrialQuality:
    return check_arrays(trial.name, trial.rate, trial.gyr, trial.acc, trial.mag, trial.opt_quat, trial.movement, limits)


@dataclass(frozen=True)
class TrialStats:
    """Figure 4's data for one trial, over its motion samples."""

    name: str
    groups: tuple[str, ...]
    motion_s: float
    gyr_rms_dps: float
    gyr_p99_dps: float
    acc_rms: float
    acc_p99: float

    def as_dict(self) -> dict:
        d = asdict(self)
        d["groups"] = list(self.groups)
        return d


def trial_stats(trial: Trial) -> TrialStats:
    """RMS and 99th percentile of ‖ω‖ (°/s) and of ``|acc| − 9.81`` (m/s², percentile of its magnitude)."""
    m = trial.movement
    w = np.degrees(np.linalg.norm(trial.gyr[m], axis=1))
    a = np.linalg.norm(trial.acc[m], axis=1) - GRAVITY
    if not m.any():
        nan = float("nan")
        return TrialStats(trial.name, trial.groups, 0.0, nan, nan, nan, nan)
    return TrialStats(
        trial.name,
        tuple(trial.groups),
        trial.motion_s,
        float(np.sqrt(np.mean(w**2))),
        float(np.percentile(w, 99)),
        float(np.sqrt(np.mean(a**2))),
        float(np.percentile(np.abs(a), 99)),
    )


@dataclass(frozen=True)
class QualityReport:
    """Checks of several trials; ``n_total`` is the size of the full dataset (for the trial-count note)."""

    trials: list[TrialQuality]
    n_total: int

    @property
    def counts(self) -> dict[str, int]:
        return {v.value: sum(t.verdict == v for t in self.trials) for v in Verdict}

    def as_dict(self) -> dict:
        return {
            "n_trials": len(self.trials),
            "n_trials_total": self.n_total,
            "verdicts": self.counts,
            "trials": [t.as_dict() for t in self.trials],
        }


def check_trials(trials: list[Trial], limits: Limits = Limits(), n_total: int | None = None) -> QualityReport:
    return QualityReport([check_trial(t, limits) for t in trials], n_total or len(trials))


@dataclass(frozen=True)
class StatsReport:
    trials: list[TrialStats]
    n_total: int

    def ranges(self) -> dict[str, dict[str, list[float]]]:
        """Min and max of each statistic over the slow, fast and disturbed trials (Figure 4's groups)."""
        out = {}
        for group in ("slow", "fast", "disturbed"):
            members = [s for s in self.trials if group in s.groups]
            if members:
                out[group] = {
                    k: [min(getattr(s, k) for s in members), max(getattr(s, k) for s in members)]
                    for k in ("gyr_rms_dps", "gyr_p99_dps", "acc_rms", "acc_p99")
                }
        return out

    def as_dict(self) -> dict:
        return {
            "n_trials": len(self.trials),
            "n_trials_total": self.n_total,
            "ranges": self.ranges(),
            "trials": [s.as_dict() for s in self.trials],
        }


def dataset_stats(trials: list[Trial], n_total: int | None = None) -> StatsReport:
    return StatsReport([trial_stats(t) for t in trials], n_total or len(trials))
