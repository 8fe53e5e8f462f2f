"""One BROAD trial loaded from HDF5 or MAT v5, validated field by field."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from broadbench.data import cache
from broadbench.errors import DataError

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

    @property
    def n_scored(self) -> int:
        """Samples an error metric counts: in motion and with ground truth."""
        return int(np.count_nonzero(self.movement & np.isfinite(self.opt_quat).all(axis=1)))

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
        return int(head) if head.isdigit() else None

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


RATE_RANGE_HZ = (1.0, 100_000.0)
"""Sampling rates accepted (BROAD: 285.7 Hz): outside, a rate is a unit mix-up (kHz, a period in s), not a rate."""


def scalar_field(value, field: str, where: str, hint: str = _FETCH_HINT) -> float:
    """One number from a field that must hold exactly one (HDF5 attribute or dataset, MAT 1×1 matrix)."""
    a = np.asarray(value)
    if a.dtype.kind not in "iuf" or a.size != 1:
        shown = f"{a.reshape(-1)[0].item()!r}" if a.size == 1 else f"{a.size} values"
        raise DataError(f"field '{field}' is {shown} (dtype {a.dtype}), expected one number", where=where, hint=hint)
    return float(a.reshape(-1)[0])


def check_rate(rate: float, where: str) -> float:
    lo, hi = RATE_RANGE_HZ
    if not (np.isfinite(rate) and lo <= rate <= hi):
        raise DataError(
            f"sampling_rate is {rate:g} Hz, outside {lo:g}–{hi:g} Hz", where=where, hint="give the rate in Hz"
        )
    return rate


def _text(value) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    a = np.asarray(value)
    return str(a.reshape(-1)[0]) if a.size else ""


def _read_hdf5(path: Path) -> tuple[dict[str, np.ndarray], float, str]:
    import h5py

    where = str(path)
    try:
        with h5py.File(path, "r") as f:
            arrays = {}
            for name in FIELDS:
                if name not in f:
                    raise DataError(f"field '{name}' is missing", where=where, hint=_FETCH_HINT)
                if not isinstance(f[name], h5py.Dataset):
                    raise DataError(
                        f"field '{name}' is an HDF5 group, expected a dataset", where=where, hint=_FETCH_HINT
                    )
                arrays[name] = f[name][()]
            if "sampling_rate" not in f.attrs:
                raise DataError("attribute 'sampling_rate' is missing", where=where, hint=_FETCH_HINT)
            rate = scalar_field(f.attrs["sampling_rate"], "sampling_rate", where)
            return arrays, rate, _text(f.attrs.get("info", ""))
    except DataError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as e:
        raise DataError(f"not a readable HDF5 file ({e})", where=where, hint=_FETCH_HINT) from None


def loadmat(path: Path, hint: str = _FETCH_HINT) -> dict:
    """``scipy.io.loadmat`` with one-line errors: an empty file, MAT v7.3 (HDF5 inside), anything unreadable."""
    import scipy.io
    from scipy.io.matlab import MatReadError

    where = str(path)
    if path.stat().st_size == 0:
        raise DataError("empty file (0 bytes)", where=where, hint=hint)
    try:
        return scipy.io.loadmat(path)
    except NotImplementedError:  # scipy reads MAT v4–v7; v7.3 is HDF5 inside
        raise DataError(
            "MAT v7.3 file, which is HDF5 inside and not read as MAT",
            where=where,
            hint="use the HDF5 copy (data_hdf5/), or save it in MATLAB as v5/v7 with save(..., '-v7')",
        ) from None
    except (OSError, ValueError, TypeError, EOFError, MatReadError) as e:
        raise DataError(f"not a readable MAT v5 file ({e})", where=where, hint=hint) from None


def _read_mat(path: Path) -> tuple[dict[str, np.ndarray], float, str]:
    where = str(path)
    mat = loadmat(path)
    for name in (*FIELDS, "sampling_rate"):
        if name not in mat:
            raise DataError(f"field '{name}' is missing", where=where, hint=_FETCH_HINT)
    arrays = {name: mat[name] for name in FIELDS}
    arrays["movement"] = np.asarray(arrays["movement"]).reshape(-1)
    return arrays, scalar_field(mat["sampling_rate"], "sampling_rate", where), _text(mat.get("info", np.array([""])))


def validate_arrays(arrays: dict[str, np.ndarray], rate: float, where: str) -> dict[str, np.ndarray]:
    """Checks shapes, dtypes and values; returns float64 / bool contiguous copies."""
    check_rate(rate, where)
    n = None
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
            if a.ndim != 2 or a.shape[1] != _WIDTH[name]:
                raise DataError(f"field '{name}' has shape {a.shape}, expected (N, {_WIDTH[name]})", where=where)
            if not np.issubdtype(a.dtype, np.floating):
                raise DataError(f"field '{name}' has dtype {a.dtype}, expected floating point", where=where)
            a = np.ascontiguousarray(a, dtype=np.float64)
        if n is None:
            n = len(a)
        elif len(a) != n:
            raise DataError(f"field '{name}' has {len(a)} samples, expected {n} like imu_gyr", where=where)
        out[name] = a
    if n == 0:
        raise DataError("the trial has no samples (every field has 0 rows)", where=where, hint=_FETCH_HINT)
    for name in IMU_FIELDS:
        bad = ~np.isfinite(out[name]).all(axis=1)
        if bad.any():
            raise DataError(
                f"field '{name}' has NaN/Inf at sample {int(np.argmax(bad))}",
                where=where,
                hint="IMU channels must be finite; repair or drop those samples",
            )
    q = out["opt_quat"]
    finite = np.isfinite(q).all(axis=1)
    norms = np.linalg.norm(q[finite], axis=1)
    if norms.size and np.abs(norms - 1.0).max() > 1e-3:
        k = int(np.flatnonzero(finite)[np.argmax(np.abs(norms - 1.0))])
        raise DataError(
            f"field 'opt_quat' is not a unit quaternion at sample {k} (norm {np.linalg.norm(q[k]):.4f})",
            where=where,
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
        suffix = path.suffix.lower()
        if suffix in (".hdf5", ".h5"):
            arrays, rate, info = _read_hdf5(path)
        elif suffix == ".mat":
            arrays, rate, info = _read_mat(path)
        else:
            raise DataError(f"unknown trial file type '{suffix}'", where=str(path), hint="use .hdf5 or .mat")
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
