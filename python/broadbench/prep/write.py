"""Writing trials in BROAD format: HDF5 (datasets plus ``sampling_rate`` and ``info`` attributes),
MAT v5 (the same names as variables) and a ``trials.json`` index with groups.

The layout is BROAD's: ``<root>/data_hdf5/<name>.hdf5`` and ``<root>/data_mat/<name>.mat``, each
folder with its own ``trials.json``, so :meth:`broadbench.data.Dataset.open` reads the result like
BROAD itself. Every file is written to a temporary name in its folder and renamed into place, so a
crash never leaves a half-written trial.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from broadbench.data.dataset import FORMAT_DIRS
from broadbench.data.trial import Trial, validate_arrays
from broadbench.errors import DataError

FORMATS = tuple(FORMAT_DIRS)
_SUFFIX = {"hdf5": ".hdf5", "mat": ".mat"}


@dataclass(frozen=True, eq=False)
class TrialRecord(Trial):
    """A trial to write: a :class:`~broadbench.data.Trial` (the project convention: opt_quat
    sensor-to-ENU, opt_pos in ENU) plus what only the files hold."""

    info: str = ""
    """The files' ``info`` text (defaults to the description)."""
    extra: dict = field(default_factory=dict)
    """Additional trials.json keys for this trial (e.g. the preprocessing parameters)."""

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "imu_gyr": self.gyr,
            "imu_acc": self.acc,
            "imu_mag": self.mag,
            "opt_quat": self.opt_quat,
            "opt_pos": self.opt_pos,
            "movement": self.movement,
        }


def atomic_write(path: Path, write) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_trial(record: TrialRecord, path: str | Path) -> Path:
    """Writes one trial as ``.hdf5`` or ``.mat`` (by suffix) after validating it like the loader does."""
    path = Path(path)
    a = validate_arrays(record.arrays(), record.rate, record.name)
    info = record.info or record.description
    suffix = path.suffix.lower()
    if suffix in (".hdf5", ".h5"):
        import h5py

        def write(tmp: Path) -> None:
            with h5py.File(tmp, "w") as f:
                for name, value in a.items():
                    f.create_dataset(name, data=value, compression="gzip")
                f.attrs["sampling_rate"] = np.float64(record.rate)
                f.attrs["info"] = info
    elif suffix == ".mat":
        import scipy.io

        def write(tmp: Path) -> None:
            mdict: dict[str, object] = dict(a)
            # BROAD's MAT files hold movement as a uint8 column and the rate as a 1×1 matrix.
            mdict["movement"] = a["movement"].astype(np.uint8)[:, None]
            mdict["sampling_rate"] = np.array([[record.rate]])
            mdict["info"] = info
            with open(tmp, "wb") as f:
                scipy.io.savemat(f, mdict, do_compression=True, oned_as="column")
    else:
        raise DataError(f"unknown trial file type '{suffix}'", where=str(path), hint="use .hdf5 or .mat")
    return atomic_write(path, write)


def write_index(folder: str | Path, records: list[TrialRecord], groups: list[dict] | None = None) -> Path:
    """Writes ``trials.json``: every group used (``all_trials`` first, like BROAD) and each trial's
    description and groups."""
    folder = Path(folder)
    defined = {g["name"]: dict(g) for g in (groups or [])}
    ordered = [{"name": "all_trials", "level": 0, "category": ""}] + [
        {"name": g["name"], "level": int(g.get("level", 1)), "category": g.get("category", "")}
        for g in (groups or [])
        if g["name"] != "all_trials"
    ]
    for r in records:
        for g in r.groups:
            if g not in defined and g != "all_trials":
                defined[g] = {"name": g}
                ordered.append({"name": g, "level": 1, "category": ""})
    trials = {}
    for r in records:
        trial_groups = ["all_trials"] + [g for g in r.groups if g != "all_trials"]
        trials[r.name] = {"description": r.description, "groups": trial_groups, **r.extra}
    text = json.dumps({"groups": ordered, "trials": trials}, indent=2, allow_nan=False)
    return atomic_write(folder / "trials.json", lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"))


def write_dataset(
    root: str | Path,
    records: list[TrialRecord],
    *,
    formats: tuple[str, ...] = FORMATS,
    groups: list[dict] | None = None,
) -> dict[str, list[Path]]:
    """Writes trials and their index in BROAD's folder layout; returns the files per format."""
    root = Path(root)
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise DataError(f"unknown format '{unknown[0]}'", where="formats", hint="use hdf5 and/or mat")
    written: dict[str, list[Path]] = {}
    for fmt in formats:
        folder = root / FORMAT_DIRS[fmt]
        written[fmt] = [write_trial(r, folder / f"{r.name}{_SUFFIX[fmt]}") for r in records]
        write_index(folder, records, groups)
    return written
