"""Reading named arrays from HDF5, MAT v5 and NPZ files: the one place that dispatches on a file suffix.

Trials (``data``), raw recordings (``prep``) and user estimates (``evaluation``) are all files of
named arrays; each caller checks the arrays it takes with :mod:`broadbench.checks`.
"""

from __future__ import annotations

import csv
import threading
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from broadbench.errors import DataError

NPY_LOCK = threading.Lock()
"""Held while reading .npy/.npz arrays: numpy parses every header with ast.literal_eval, and CPython
3.11's AST recursion counter is not thread-safe ("SystemError: AST constructor recursion depth mismatch"
when two loader threads parse at once). The reads are plain copies, so little parallelism is lost."""

FORMATS = {"hdf5": (".hdf5", ".h5"), "mat": (".mat",), "npz": (".npz",)}
_NAMES = {"hdf5": "HDF5", "mat": "MAT v5", "npz": "NPZ"}


@dataclass(frozen=True)
class ArrayFile:
    """The top-level arrays of a file and, for HDF5, its root attributes."""

    path: Path
    format: str
    arrays: dict[str, np.ndarray]
    attrs: dict[str, object] = field(default_factory=dict)

    def require(self, names: Iterable[str], hint: str | None = None) -> None:
        for name in names:
            if name not in self.arrays:
                raise DataError(f"field '{name}' is missing", where=str(self.path), hint=hint)

    def sampling_rate(self, hint: str | None = None):
        """The ``sampling_rate`` attribute (HDF5) or array, as stored."""
        if "sampling_rate" in self.attrs:
            return self.attrs["sampling_rate"]
        if "sampling_rate" in self.arrays:
            return self.arrays["sampling_rate"]
        raise DataError("field 'sampling_rate' is missing", where=str(self.path), hint=hint)


def format_of(path: Path, formats: Iterable[str], what: str) -> str:
    suffix = path.suffix.lower()
    for fmt in formats:
        if suffix in FORMATS[fmt]:
            return fmt
    allowed = ", ".join(s for fmt in formats for s in FORMATS[fmt][:1])
    raise DataError(f"unknown {what} file type '{suffix}'", where=str(path), hint=f"use {allowed}")


def read_arrays(
    path: str | Path,
    what: str,
    *,
    formats: Iterable[str] = tuple(FORMATS),
    names: Iterable[str] | None = None,
    hint: str | None = None,
) -> ArrayFile:
    """The arrays of one file (only ``names`` when given, all otherwise); ``what`` names the kind of
    file in messages, ``hint`` says what to do when it cannot be read."""
    path = Path(path)
    formats = tuple(formats)
    if not path.is_file():
        raise DataError("file not found", where=str(path), hint=hint)
    fmt = format_of(path, formats, what)
    wanted = set(names) if names is not None else None
    if path.stat().st_size == 0:
        raise DataError("empty file (0 bytes)", where=str(path), hint=hint)
    try:
        if fmt == "hdf5":
            import h5py

            with h5py.File(path, "r") as f:
                for k in wanted or ():
                    if k in f and not isinstance(f[k], h5py.Dataset):
                        raise DataError(f"field '{k}' is an HDF5 group, expected a dataset", where=str(path), hint=hint)
                arrays = {
                    k: f[k][()] for k in f.keys() if isinstance(f[k], h5py.Dataset) and (wanted is None or k in wanted)
                }
                attrs = dict(f.attrs)
            return ArrayFile(path, fmt, arrays, attrs)
        if fmt == "mat":
            import scipy.io
            from scipy.io.matlab import MatReadError

            try:
                mat = scipy.io.loadmat(path)
            except MatReadError as e:  # not a ValueError: "appears to be truncated", a bad header
                raise DataError(f"not a readable MAT v5 file ({e})", where=str(path), hint=hint) from None
            except NotImplementedError:  # scipy reads MAT v4–v7; v7.3 is HDF5 inside
                raise DataError(
                    "MAT v7.3 file, which is HDF5 inside and not read as MAT",
                    where=str(path),
                    hint="use the HDF5 copy (data_hdf5/), or save it in MATLAB as v5/v7 with save(..., '-v7')",
                ) from None
            arrays = {k: v for k, v in mat.items() if not k.startswith("__") and (wanted is None or k in wanted)}
            return ArrayFile(path, fmt, arrays)
        with NPY_LOCK, np.load(path, allow_pickle=False) as z:
            return ArrayFile(path, fmt, {k: z[k] for k in z.files if wanted is None or k in wanted})
    except DataError:
        raise
    except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as e:
        raise DataError(f"not a readable {_NAMES[fmt]} file ({e})", where=str(path), hint=hint) from None


def load_estimates(path: str | Path) -> dict[str, np.ndarray]:
    """Reads one HDF5, MAT or NPZ file with one (N, 4) array per trial name, or a folder of ``<trial>.csv``."""
    path = Path(path)
    if not path.exists():
        raise DataError("file not found", where=str(path), hint="give an HDF5/MAT/NPZ file or a folder of CSV files")
    if path.is_dir():
        files = sorted(path.glob("*.csv"))
        if not files:
            raise DataError("folder has no .csv files", where=str(path), hint="one <trial name>.csv per trial")
        return {f.stem: _read_csv(f) for f in files}
    return read_arrays(path, "estimates").arrays


def _read_csv(path: Path) -> np.ndarray:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError as e:
        raise DataError(
            f"not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start})", where=str(path)
        ) from None
    except OSError as e:
        raise DataError(f"cannot read estimates ({e})", where=str(path)) from None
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
