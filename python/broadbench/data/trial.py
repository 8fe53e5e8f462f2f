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


def _read_hdf5(path: Path) -> tuple[dict[str, np.ndarray], float, str]:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            arrays = {}
            for name in FIELDS:
                if name not in f:
                    raise DataError(f"field '{name}' is missing", where=str(path), hint=_FETCH_HINT)
                arrays[name] = f[name][()]
            if "sampling_rate" not in f.attrs:
                raise DataError("attribute 'sampling_rate' is missing", where=str(path), hint=_FETCH_HINT)
            rate = float(np.asarray(f.attrs["sampling_rate"]).reshape(-1)[0])
            info = f.attrs.get("info", "")
            return arrays, rate, info.decode() if isinstance(info, bytes) else str(info)
    except DataError:
        raise
    except (OSError, KeyError, ValueError) as e:
        raise DataError(f"not a readable HDF5 file ({e})", where=str(path), hint=_FETCH_HINT) from None


def _read_mat(path: Path) -> tuple[dict[str, np.ndarray], float, str]:
    import scipy.io

    try:
        mat = scipy.io.loadmat(path)
    except (OSError, ValueError, TypeError, EOFError) as e:
        raise DataError(f"not a readable MAT v5 file ({e})", where=str(path), hint=_FETCH_HINT) from None
    for name in (*FIELDS, "sampling_rate"):
        if name not in mat:
            raise DataError(f"field '{name}' is missing", where=str(path), hint=_FETCH_HINT)
    arrays = {name: mat[name] for name in FIELDS}
    arrays["movement"] = np.asarray(arrays["movement"]).reshape(-1)
    info = mat.get("info", np.array([""]))
    return arrays, float(np.asarray(mat["sampling_rate"]).reshape(-1)[0]), str(np.asarray(info).reshape(-1)[0])


def validate_arrays(arrays: dict[str, np.ndarray], rate: float, where: str) -> dict[str, np.ndarray]:
    """Checks shapes, dtypes and values; returns float64 / bool contiguous copies."""
    if not (np.isfinite(rate) and rate > 0):
        raise DataError(f"sampling_rate is {rate}, expected a positive rate in Hz", where=where)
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
