"""One BROAD trial loaded from HDF5 or MAT v5, validated field by field."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from broadbench import checks
from broadbench.data import cache
from broadbench.errors import DataError
from broadbench.readers import read_arrays

IMU_FIELDS = ("imu_gyr", "imu_acc", "imu_mag")
FIELDS = (*IMU_FIELDS, "opt_quat", "opt_pos", "movement")
_WIDTH = {"imu_gyr": 3, "imu_acc": 3, "imu_mag": 3, "opt_quat": 4, "opt_pos": 3}
_FETCH_HINT = "re-download it with `broadbench data fetch` or check the file"


@dataclass(frozen=True, eq=False)
class Trial:
    """A BROAD trial in the project convention (SI units, quaternions w first, sensor-to-ENU).

    ``opt_quat`` rows are NaN where optical tracking was lost; ``movement`` marks the samples that
    count for errors.
    """

    name: str
    rate: float
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    opt_quat: np.ndarray
    opt_pos: np.ndarray
    movement: np.ndarray
    description: str = ""
    groups: tuple[str, ...] = ()
    path: Path | None = None
    file_hash: str = field(default="", repr=False)

    @property
    def n_samples(self) -> int:
        return len(self.gyr)

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.rate

    @cached_property
    def n_scored(self) -> int:
        """Samples an error metric counts: in motion and with ground truth (counted once: every grid cell
        asks, and a trial's arrays do not change)."""
        # Column by column: ``.all(axis=1)`` over 4 columns is a slow reduction, ~3x this on a trial, and
        # a search asks every trial once, after its first chunk, while the kernel waits.
        finite = np.isfinite(self.opt_quat)
        return int(np.count_nonzero(self.movement & finite[:, 0] & finite[:, 1] & finite[:, 2] & finite[:, 3]))

    def unscored_reason(self) -> str | None:
        """Why no error can be computed on this trial, or None when it can."""
        if self.n_scored:
            return None
        if not self.movement.any():
            return f"no scored sample: trial {self.name} has no motion sample (movement is all 0)"
        return f"no scored sample: trial {self.name} has no ground truth (opt_quat is NaN) in any motion sample"

    @property
    def motion_s(self) -> float:
        return float(np.count_nonzero(self.movement)) / self.rate

    @property
    def number(self) -> int | None:
        head = self.name.split("_", 1)[0]
        return int(head) if head.isascii() and head.isdigit() else None

    def first_valid_reference(self) -> np.ndarray:
        valid = np.flatnonzero(np.isfinite(self.opt_quat).all(axis=1))
        if valid.size == 0:
            raise DataError("opt_quat has no valid (non-NaN) sample", where=self._where())
        return self.opt_quat[valid[0]]

    def _where(self) -> str:
        return str(self.path) if self.path else self.name


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _read(path: Path) -> tuple[dict[str, np.ndarray], float, str]:
    f = read_arrays(path, "trial", formats=("hdf5", "mat"), names=(*FIELDS, "sampling_rate", "info"), hint=_FETCH_HINT)
    f.require(FIELDS, hint=_FETCH_HINT)
    arrays = {name: f.arrays[name] for name in FIELDS}
    rate = checks.rate(f.sampling_rate(hint=_FETCH_HINT), str(path), "field 'sampling_rate'", hint=_FETCH_HINT)
    if f.format == "mat":
        # MAT v5 stores every vector as a matrix.
        arrays["movement"] = np.asarray(arrays["movement"]).reshape(-1)
        info = _text(f.arrays.get("info", ""))
    else:
        info = _text(f.attrs.get("info", ""))
    return arrays, rate, info


def _text(value) -> str:
    """The ``info`` text: bytes decoded as UTF-8 (undecodable bytes shown, not fatal), arrays by first item."""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, str):
        return value
    a = np.asarray(value)
    if not a.size:
        return ""
    first = a.reshape(-1)[0].item()
    return first.decode("utf-8", errors="replace") if isinstance(first, bytes) else str(first)


def validate_arrays(arrays: dict[str, np.ndarray], rate: float, where: str) -> dict[str, np.ndarray]:
    """Checks shapes, dtypes and values; returns float64 / bool contiguous copies."""
    checks.rate(rate, where)
    out: dict[str, np.ndarray] = {}
    for name in FIELDS:
        a = np.asarray(arrays[name])
        if name == "movement":
            if a.ndim != 1:
                raise DataError(f"field 'movement' has shape {a.shape}, expected (N,)", where=where)
            if a.dtype != bool and not np.isin(a, (0, 1)).all():
                raise DataError("field 'movement' has values other than 0/1", where=where)
            a = a.astype(bool)
        else:
            a = checks.rows(a, _WIDTH[name], f"field '{name}'", where)
        out[name] = a
    if checks.same_length(out, where) == 0:
        raise DataError("the trial has no samples (every field has 0 rows)", where=where, hint=_FETCH_HINT)
    for name in IMU_FIELDS:
        checks.finite(out[name], f"field '{name}'", where, hint=checks.FINITE_IMU_HINT)
    checks.unit_norm(
        out["opt_quat"],
        "field 'opt_quat'",
        where,
        tol=1e-3,
        skip_nan=True,
        hint="ground truth must be unit quaternions, w first",
    )
    return out


def load_trial(
    path: str | Path, *, name: str | None = None, description: str = "", groups: tuple[str, ...] = ()
) -> Trial:
    """Loads and validates one trial file (``.hdf5``/``.h5`` or ``.mat``)."""
    path = Path(path)
    if not path.is_file():
        raise DataError("file not found", where=str(path), hint=_FETCH_HINT)
    if (cached := cache.load(path)) is not None:
        a, rate, info, sha256 = cached
    else:
        arrays, rate, info = _read(path)
        a = validate_arrays(arrays, rate, str(path))
        sha256 = file_sha256(path)
        cache.store(path, a, rate, info, sha256)
    return Trial(
        name=name or path.stem,
        rate=rate,
        gyr=a["imu_gyr"],
        acc=a["imu_acc"],
        mag=a["imu_mag"],
        opt_quat=a["opt_quat"],
        opt_pos=a["opt_pos"],
        movement=a["movement"],
        description=description or info,
        groups=tuple(groups),
        path=path,
        file_hash=sha256,
    )
