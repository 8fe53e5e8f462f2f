"""Controlled sensor faults: seeded, deterministic, composable perturbations of a trial's IMU signals.

A perturbation is a kind (``gyro_bias``, ``mag_hard_iron``, ...) at a level in the kind's unit;
a spec is a sequence of them, applied in order (``gyro_bias=1+mag_hard_iron=20``). Only the IMU
channels change, except where the timeline itself changes (``rate`` keeps the ground truth and
motion mask at the kept samples). Every kind at level 0 returns the input arrays bit for bit.

Randomness (a bias direction, a noise sequence) comes from a generator derived from the seed, the
*base* trial name, the kind and its position in the spec — not from the level, the trial order or
the process — so a sweep scales one fixed fault and every worker (local, process pool, Dask)
rebuilds the same arrays. A perturbed trial is a new :class:`~broadbench.data.trial.Trial` whose
name carries the spec and seed (``02_undisturbed_slow_rotation_B~gyro_bias=0.5~s0``): the engine,
the fused kernels and the store treat it as one more trial, and the store keys its cells by that
name and the base file's hash. A spec whose levels are all zero is the clean trial itself, with its
clean name, so a sweep's level 0 reuses the clean cells.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from broadbench.data.trial import Trial
from broadbench.errors import SelectionError
from broadbench.frames import quat_conj, quat_rotate

SEP = "~"
"""Separates the base trial name, the spec and the seed in a perturbed trial's name; BROAD trial
names never contain it, and the store leaves names containing it out of clean results."""
JOIN = "+"
DEG = np.pi / 180.0
LOST_PACKET_SAMPLES = 3
"""A lost packet holds this many samples, as BROAD's own lost packets do (``broadbench data check``)."""
DISTURBANCE_PERIOD_S = 20.0
DISTURBANCE_TAU_S = 1.0
"""A passing magnet: closest approach once per period (at a seeded phase), field ∝ r⁻³ with
r² = d² + v²(t − t₀)², i.e. (1 + ((t − t₀)/τ)²)^(−3/2) of its peak; τ = d/v."""


@dataclass(frozen=True)
class Kind:
    """One type of sensor fault."""

    name: str
    unit: str
    doc: str
    apply: Callable[[Trial, float, np.random.Generator], Trial]
    harsher: str = "higher"  # "lower": a smaller non-zero level is the harsher fault (a range, a rate); 0 is off
    suite: tuple[float, ...] = ()
    source: str = ""
    native: float = 0.0  # for "lower" kinds: the value level 0 (off) stands for, BROAD's own rate or range

    def severity(self, level: float) -> float:
        """Orders levels from clean to harshest (0 is clean for every kind); for a rate or range it is
        1/level, level 0 counting as BROAD's own value, so interpolation never leaves that range."""
        if self.harsher == "lower":
            return 1.0 / (level or self.native)
        return abs(level)


def _unit_vector(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def _with(t: Trial, channel: str, values: np.ndarray) -> Trial:
    """``t`` with one IMU channel (``gyr``, ``acc`` or ``mag``) replaced."""
    fields: dict[str, Any] = {channel: values}
    return replace(t, **fields)


def _bias(channel: str, scale: float) -> Callable:
    def apply(t: Trial, level: float, rng: np.random.Generator) -> Trial:
        return _with(t, channel, getattr(t, channel) + (level * scale) * _unit_vector(rng))

    return apply


def _noise(channel: str, scale: float) -> Callable:
    def apply(t: Trial, level: float, rng: np.random.Generator) -> Trial:
        x = getattr(t, channel)
        return _with(t, channel, x + (level * scale) * rng.standard_normal(x.shape))

    return apply


def _matrix(channel: str, make: Callable[[float, np.random.Generator], np.ndarray]) -> Callable:
    def apply(t: Trial, level: float, rng: np.random.Generator) -> Trial:
        m = make(level, rng)
        return _with(t, channel, np.ascontiguousarray(getattr(t, channel) @ m.T))

    return apply


def _scale_matrix(level: float, rng: np.random.Generator) -> np.ndarray:
    # Each axis off by the same |error|, with a seeded sign: the level is the error, not its bound.
    return np.diag(1.0 + (level / 100.0) * rng.choice([-1.0, 1.0], size=3))


def _misalignment_matrix(level: float, rng: np.random.Generator) -> np.ndarray:
    """Row i: the direction axis i really measures, tilted by ``level`` degrees off e_i in a seeded direction."""
    rows = np.eye(3)
    for i in range(3):
        d = rng.standard_normal(3)
        d -= d[i] * rows[i]
        d /= np.linalg.norm(d)
        rows[i] = np.cos(level * DEG) * rows[i] + np.sin(level * DEG) * d
    return rows


def _soft_iron_matrix(level: float, rng: np.random.Generator) -> np.ndarray:
    """I + (level/100)·S, S symmetric with eigenvalues ±1 in a seeded frame: ‖M − I‖₂ = level %."""
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    s = q @ np.diag(rng.choice([-1.0, 1.0], size=3)) @ q.T
    return np.eye(3) + (level / 100.0) * s


def _bias_drift(t: Trial, level: float, rng: np.random.Generator) -> Trial:
    steps = rng.standard_normal(t.gyr.shape) * np.sqrt(1.0 / (t.rate * 60.0))
    return replace(t, gyr=t.gyr + (level * DEG) * np.cumsum(steps, axis=0))


def _filled_truth(q: np.ndarray) -> np.ndarray:
    """Ground truth with tracking gaps filled by the nearest earlier (else later) valid sample."""
    valid = np.isfinite(q).all(axis=1)
    if valid.all():
        return q
    idx = np.where(valid, np.arange(len(q)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(valid))
    idx[: first + 1] = first
    return q[idx]


def _mag_disturbance(t: Trial, level: float, rng: np.random.Generator) -> Trial:
    """A magnet fixed in the room that the sensor passes once per period: an earth-fixed field of
    peak ``level`` µT in a seeded direction, seen through the true orientation."""
    direction = _unit_vector(rng)
    time = np.arange(t.n_samples) / t.rate
    phase = rng.uniform(0.0, DISTURBANCE_PERIOD_S)
    centres = np.arange(phase, time[-1] + DISTURBANCE_PERIOD_S if len(time) else 0.0, DISTURBANCE_PERIOD_S)
    envelope = np.zeros(t.n_samples)
    for c in centres:
        envelope += (1.0 + ((time - c) / DISTURBANCE_TAU_S) ** 2) ** -1.5
    field_earth = (level * envelope)[:, None] * direction
    field_sensor = quat_rotate(quat_conj(_filled_truth(t.opt_quat)), field_earth)
    return replace(t, mag=t.mag + field_sensor)


def decimation_factor(rate: float, target_hz: float) -> int:
    """The integer factor that brings ``rate`` nearest to ``target_hz`` (1: keep every sample)."""
    if target_hz <= 0:
        return 1
    return max(1, round(rate / target_hz))


def _decimate(t: Trial, level: float, rng: np.random.Generator) -> Trial:
    """Anti-aliased decimation by the nearest integer factor q: a linear-phase (so, centred, zero-phase)
    FIR low-pass at 0.8 × the new Nyquist frequency evaluated at every q-th sample of the IMU, and the
    ground truth and motion mask at the same samples."""
    from numpy.lib.stride_tricks import sliding_window_view
    from scipy.signal import firwin

    q = decimation_factor(t.rate, level)
    if q == 1:
        return t
    taps = firwin(20 * q + 1, 0.8 / q)  # symmetric, DC gain 1: constants pass unchanged
    half = len(taps) // 2
    keep = slice(0, None, q)

    def low(x: np.ndarray) -> np.ndarray:
        # Odd extension at the ends keeps a constant and a ramp intact (no start-up transient).
        head = 2 * x[0] - x[half:0:-1]
        tail = 2 * x[-1] - x[-2 : -half - 2 : -1]
        windows = sliding_window_view(np.concatenate([head, x, tail]), len(taps), axis=0)[keep]
        return np.ascontiguousarray(windows @ taps)

    return replace(
        t,
        rate=t.rate / q,
        gyr=low(t.gyr),
        acc=low(t.acc),
        mag=low(t.mag),
        opt_quat=np.ascontiguousarray(t.opt_quat[keep]),
        opt_pos=np.ascontiguousarray(t.opt_pos[keep]),
        movement=np.ascontiguousarray(t.movement[keep]),
    )


def _time_offset(t: Trial, level: float, rng: np.random.Generator) -> Trial:
    """The IMU lags the ground truth by ``level`` ms: each IMU channel at t − Δt (linear
    interpolation; before the first sample the first is held)."""
    k = np.arange(t.n_samples, dtype=float)
    at = k - level * 1e-3 * t.rate

    def shift(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.column_stack([np.interp(at, k, x[:, i]) for i in range(x.shape[1])]))

    return replace(t, gyr=shift(t.gyr), acc=shift(t.acc), mag=shift(t.mag))


def _packet_loss(t: Trial, level: float, rng: np.random.Generator) -> Trial:
    """``level`` % of samples held: lost packets start at random samples, each holds the last
    received sample for LOST_PACKET_SAMPLES samples, on all three sensors (as BROAD's own do)."""
    start = rng.random(t.n_samples) < level / 100.0 / LOST_PACKET_SAMPLES
    start[0] = False
    held = np.zeros(t.n_samples, dtype=bool)
    for d in range(LOST_PACKET_SAMPLES):
        held[d:] |= start[: t.n_samples - d]
    idx = np.where(held, 0, np.arange(t.n_samples))
    np.maximum.accumulate(idx, out=idx)
    return replace(t, gyr=t.gyr[idx], acc=t.acc[idx], mag=t.mag[idx])


def _clip(channel: str, scale: float) -> Callable:
    def apply(t: Trial, level: float, rng: np.random.Generator) -> Trial:
        if level == 0:  # 0 means no range limit
            return t
        r = level * scale
        return _with(t, channel, np.clip(getattr(t, channel), -r, r))

    return apply


_DATASHEETS = "typical consumer (e.g. BMI160, MPU-9250, LSM9DS1) and industrial (e.g. ADIS16470, Xsens MTi) datasheets"
KINDS: dict[str, Kind] = {
    k.name: k
    for k in (
        Kind(
            "gyro_bias",
            "°/s",
            "constant gyroscope bias of this magnitude in a seeded random direction",
            _bias("gyr", DEG),
            suite=(0.0, 0.5, 1.0, 2.0),
            source="paper §4.1: turn-on bias 0.17 °/s mean, 0.50 °/s max (left in the data); consumer zero-rate "
            "offset after calibration ~0.5–2 °/s",
        ),
        Kind(
            "gyro_bias_drift",
            "°/s/√min",
            "gyroscope bias random walk on each axis, σ of the change over one minute",
            _bias_drift,
            suite=(0.0, 0.1, 0.3),
            source="paper §4.1: bias instability 4–6.5 °/h (≈0.001–0.002 °/s); uncompensated consumer MEMS drift "
            "with temperature ~0.1–0.3 °/s within minutes",
        ),
        Kind(
            "gyro_noise",
            "°/s",
            "white noise added to each gyroscope axis, σ",
            _noise("gyr", DEG),
            suite=(0.0, 0.1, 0.3, 1.0),
            source="paper §4.1: 0.09–0.12 °/s measured; " + _DATASHEETS + ": ~0.05–0.3 °/s RMS at ~100 Hz bandwidth",
        ),
        Kind(
            "acc_noise",
            "m/s²",
            "white noise added to each accelerometer axis, σ",
            _noise("acc", 1.0),
            suite=(0.0, 0.1, 0.3),
            source="paper §4.1: 0.044–0.074 m/s²; consumer accelerometers ~0.02–0.2 m/s² RMS",
        ),
        Kind(
            "mag_noise",
            "µT",
            "white noise added to each magnetometer axis, σ",
            _noise("mag", 1.0),
            suite=(0.0, 1.0, 3.0),
            source="paper §4.1: 0.68–0.71 µT; consumer magnetometers ~0.3–3 µT RMS",
        ),
        Kind(
            "gyro_scale",
            "%",
            "gyroscope scale-factor error, this size on each axis with a seeded sign",
            _matrix("gyr", _scale_matrix),
            suite=(0.0, 1.0, 3.0),
            source=_DATASHEETS + ": sensitivity tolerance ±1–3 % (consumer), ±0.1–0.5 % (industrial)",
        ),
        Kind(
            "gyro_misalignment",
            "°",
            "each gyroscope axis tilted by this angle in a seeded direction (non-orthogonal axes)",
            _matrix("gyr", _misalignment_matrix),
            suite=(0.0, 1.0, 3.0),
            source=_DATASHEETS + ": cross-axis sensitivity ±1–3 % (≈0.6–1.7°), plus mounting error",
        ),
        Kind(
            "acc_bias",
            "m/s²",
            "constant accelerometer bias of this magnitude in a seeded random direction",
            _bias("acc", 1.0),
            suite=(0.0, 0.2, 0.5),
            source=_DATASHEETS + ": zero-g offset ±20–80 mg (0.2–0.8 m/s², consumer), ≤ 2 mg (industrial)",
        ),
        Kind(
            "acc_scale",
            "%",
            "accelerometer scale-factor error, this size on each axis with a seeded sign",
            _matrix("acc", _scale_matrix),
            source=_DATASHEETS + ": sensitivity tolerance ±1–3 %",
        ),
        Kind(
            "acc_misalignment",
            "°",
            "each accelerometer axis tilted by this angle in a seeded direction",
            _matrix("acc", _misalignment_matrix),
            source=_DATASHEETS + ": cross-axis sensitivity ±1–2 %",
        ),
        Kind(
            "mag_hard_iron",
            "µT",
            "constant magnetometer offset of this magnitude in a seeded random direction",
            _bias("mag", 1.0),
            suite=(0.0, 5.0, 20.0),
            source="uncalibrated or badly calibrated platforms: offsets of 5–50 µT are common (earth field ≈ 50 µT)",
        ),
        Kind(
            "mag_soft_iron",
            "%",
            "magnetometer distortion I + S, S symmetric with eigenvalues ±level % in a seeded frame",
            _matrix("mag", _soft_iron_matrix),
            suite=(0.0, 10.0, 30.0),
            source="nearby ferrous material: field ellipsoids 5–30 % off a sphere before soft-iron calibration",
        ),
        Kind(
            "mag_disturbance",
            "µT",
            f"a room-fixed magnet passed every {DISTURBANCE_PERIOD_S:g} s (peak field, seeded direction and phase, "
            f"r⁻³ envelope of width {DISTURBANCE_TAU_S:g} s)",
            _mag_disturbance,
            suite=(0.0, 20.0, 50.0),
            source="BROAD's magnet trials (peaks of tens to hundreds of µT); furniture and appliances 10–50 µT",
        ),
        Kind(
            "rate",
            "Hz",
            "anti-aliased decimation to the nearest integer fraction of the rate (0: keep the rate)",
            _decimate,
            harsher="lower",
            suite=(0.0, 100.0, 50.0, 25.0),
            source="paper §4.1: 286 Hz; wearables and phones log at 25–100 Hz",
            native=2000.0 / 7.0,
        ),
        Kind(
            "time_offset",
            "ms",
            "the IMU lags the ground truth by this time (negative: leads)",
            _time_offset,
            suite=(0.0, 10.0, 30.0),
            source="BROAD synchronized to < 1 sample (3.5 ms); unsynchronized wireless systems 10–50 ms",
        ),
        Kind(
            "packet_loss",
            "%",
            f"this share of samples held at the last received one, in lost packets of {LOST_PACKET_SAMPLES} samples",
            _packet_loss,
            suite=(0.0, 5.0, 20.0),
            source="BROAD's own trials: < 1 % held (`broadbench data check`); wireless links in busy rooms 5–20 %",
        ),
        Kind(
            "gyro_range",
            "°/s",
            "gyroscope clipped at ± this rate on each axis (0: no limit)",
            _clip("gyr", DEG),
            harsher="lower",
            suite=(0.0, 500.0, 250.0),
            source="paper §4.1: ±2000 °/s, BROAD peaks up to 1116 °/s; consumer ranges ±125–2000 °/s",
            native=2000.0,
        ),
        Kind(
            "acc_range",
            "m/s²",
            "accelerometer clipped at ± this value on each axis (0: no limit; 2 g = 19.6 m/s²)",
            _clip("acc", 1.0),
            harsher="lower",
            suite=(0.0, 39.2, 19.6),
            source="paper §4.1: ±16 g, BROAD peaks up to 67 m/s²; consumer ranges ±2–16 g",
            native=16 * 9.81,
        ),
    )
}


def kind(name: str) -> Kind:
    try:
        return KINDS[name]
    except KeyError:
        raise SelectionError(f"unknown perturbation '{name}'", hint="known: " + ", ".join(KINDS)) from None


Spec = tuple[tuple[str, float], ...]
"""(kind, level) pairs, applied in order."""


def format_level(level: float) -> str:
    return f"{float(level):.10g}"


def spec_text(spec: Spec) -> str:
    return JOIN.join(f"{k}={format_level(v)}" for k, v in spec)


def parse_spec(text: str) -> Spec:
    """``gyro_bias=1+mag_hard_iron=20`` → ``(("gyro_bias", 1.0), ("mag_hard_iron", 20.0))``."""
    out = []
    for item in _split(text):
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            level = float(value)
        except ValueError:
            raise SelectionError(
                f"perturbation '{item}' is not KIND=LEVEL",
                hint="e.g. gyro_bias=0.5 (see `broadbench robustness --help`)",
            ) from None
        if not np.isfinite(level):
            raise SelectionError(f"perturbation '{item}' has a level that is not finite")
        out.append((kind(name.strip()).name, level))
    return tuple(out)


def _split(text: str) -> list[str]:
    # "+" joins perturbations; a "+" inside a number (1e+05) is followed by a digit, not a name.
    return [p for p in re.split(r"\+(?=[A-Za-z_])", text.strip()) if p]


def is_clean(spec: Spec) -> bool:
    return all(level == 0 for _, level in spec)


def _rng(seed: int, base: str, name: str, position: int) -> np.random.Generator:
    digest = hashlib.sha256(f"{int(seed)}|{base}|{name}|{position}".encode()).digest()
    return np.random.default_rng(np.random.SeedSequence(int.from_bytes(digest[:16], "little")))


def apply_spec(trial: Trial, spec: Spec, seed: int = 0) -> Trial:
    """The perturbed arrays (name, path and hash unchanged); level 0 of every kind is the identity."""
    out = trial
    for position, (name, level) in enumerate(spec):
        k = kind(name)
        # Each kind is the identity at 0 up to the sign of zero (x + 0.0 turns −0.0 into +0.0): skipping
        # it makes level 0 exact to the bit.
        if level != 0:
            out = k.apply(out, float(level), _rng(seed, base_name(trial.name), name, position))
    return out


def perturbed_name(base: str, spec: Spec, seed: int) -> str:
    return f"{base}{SEP}{spec_text(spec)}{SEP}s{int(seed)}"


def perturb(trial: Trial, spec: Spec | str, seed: int = 0) -> Trial:
    """A new trial: ``spec`` applied to ``trial`` with ``seed``, named after both; the clean trial
    itself when every level is zero (its cells are the clean ones)."""
    spec = parse_spec(spec) if isinstance(spec, str) else tuple(spec)
    if is_clean(spec):
        return trial
    if SEP in trial.name:
        raise SelectionError(f"trial {trial.name} is already perturbed", hint="compose perturbations in one spec")
    return replace(apply_spec(trial, spec, seed), name=perturbed_name(trial.name, spec, seed))


@dataclass(frozen=True)
class Parsed:
    base: str
    spec: Spec
    seed: int


def parse_name(name: str) -> Parsed | None:
    """What a perturbed trial's name says; None for a clean trial name."""
    if SEP not in name:
        return None
    parts = name.split(SEP)
    if len(parts) != 3 or not re.fullmatch(r"s-?\d+", parts[2]):
        raise SelectionError(f"'{name}' is not a perturbed trial name", hint="expected BASE~KIND=LEVEL[+...]~sSEED")
    return Parsed(parts[0], parse_spec(parts[1]), int(parts[2][1:]))


def base_name(name: str) -> str:
    return name.split(SEP, 1)[0]


def from_name(base: Trial, name: str) -> Trial:
    """Rebuilds a perturbed trial from its clean base and its name (what a remote worker does)."""
    parsed = parse_name(name)
    if parsed is None:
        return base
    if parsed.base != base.name:
        raise SelectionError(f"trial {name} is not a perturbation of {base.name}")
    return perturb(base, parsed.spec, parsed.seed)


def perturb_all(trials: Sequence[Trial], spec: Spec | str, seed: int = 0) -> list[Trial]:
    return [perturb(t, spec, seed) for t in trials]
