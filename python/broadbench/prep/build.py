"""From raw IMU and OMC recordings to a BROAD-format benchmark: read, synchronize, align, annotate, write.

Raw recordings are HDF5, MAT v5 or NPZ files. An IMU file holds ``imu_gyr`` (rad/s), ``imu_acc``
(m/s²) and ``imu_mag`` (µT), each (N, 3) in sensor coordinates, and ``sampling_rate`` (Hz; in HDF5
an attribute or a dataset). An OMC file holds ``opt_quat`` (M, 4; marker-body-to-OMC-frame, w first,
NaN rows where tracking was lost), ``opt_pos`` (M, 3; m, OMC frame) and its nominal ``sampling_rate``.

A build configuration (JSON) names the trials and how to align them::

    {
      "alignment": {"imu": "raw/align_imu.h5", "omc": "raw/align_omc.h5", "lever_arm": false},
      "groups": [{"name": "slow", "level": 1, "category": "speed"}],
      "trials": [
        {"name": "01_slow_rotation", "description": "slow rotation", "groups": ["slow"],
         "imu": "raw/01_imu.h5", "omc": "raw/01_omc.h5", "intervals": "raw/01_motion.csv"}
      ]
    }

``alignment`` is either an alignment recording (synchronized and aligned first, like BROAD's daily
alignment recordings) or the path of a JSON written by ``broadbench prep align -o``; a trial may
give its own. Relative paths are relative to the configuration file. The IMU data are written as
recorded (bias included, as in BROAD); ``opt_quat`` becomes sensor-to-ENU and ``opt_pos`` is
rotated into ENU.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from broadbench import checks
from broadbench.data import load_trial
from broadbench.errors import DataError
from broadbench.frames import quat_rotate
from broadbench.prep.align import AlignResult, align
from broadbench.prep.annotate import Annotation, annotate_motion
from broadbench.prep.sync import SyncResult, sync
from broadbench.prep.write import FORMATS, TrialRecord, atomic_write, write_dataset, write_trial
from broadbench.readers import read_arrays

_RAW_HINT = "see `broadbench prep build --help` for the raw file fields"


@dataclass(frozen=True)
class ImuRecording:
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    rate: float
    path: Path | None = None


@dataclass(frozen=True)
class OmcRecording:
    quat: np.ndarray
    pos: np.ndarray
    rate: float
    path: Path | None = None


@dataclass(frozen=True)
class SyncedRecording:
    """IMU data with the OMC data resampled to its sample times (still in OMC frames)."""

    imu: ImuRecording
    omc_quat: np.ndarray
    omc_pos: np.ndarray
    sync: SyncResult

    def align(self, lever_arm: bool = False) -> AlignResult:
        return align(
            self.imu.gyr, self.imu.acc, self.imu.mag, self.omc_quat, self.omc_pos, self.imu.rate, lever_arm=lever_arm
        )


def _read_fields(path: Path, names: tuple[str, ...]) -> tuple[dict[str, np.ndarray], float]:
    f = read_arrays(path, "recording", names=(*names, "sampling_rate"), hint=_RAW_HINT)
    f.require(names, hint=_RAW_HINT)
    rate = checks.rate(f.sampling_rate(hint=_RAW_HINT), str(path))
    out = {
        n: checks.rows(f.arrays[n], 4 if n == "opt_quat" else 3, f"field '{n}'", str(path), kind=None, hint=_RAW_HINT)
        for n in names
    }
    checks.same_length(out, str(path))
    return out, rate


def read_imu(path: str | Path) -> ImuRecording:
    path = Path(path)
    f, rate = _read_fields(path, ("imu_gyr", "imu_acc", "imu_mag"))
    for n, a in f.items():
        checks.finite(a, f"field '{n}'", str(path), hint=checks.FINITE_IMU_HINT)
    return ImuRecording(f["imu_gyr"], f["imu_acc"], f["imu_mag"], rate, path)


def read_omc(path: str | Path) -> OmcRecording:
    path = Path(path)
    f, rate = _read_fields(path, ("opt_quat", "opt_pos"))
    return OmcRecording(f["opt_quat"], f["opt_pos"], rate, path)


def synchronize(imu: ImuRecording, omc: OmcRecording) -> SyncedRecording:
    result = sync(imu.gyr, imu.rate, omc.quat, omc.rate)
    quat, pos = result.resample(omc.quat, omc.pos)
    assert pos is not None  # omc.pos was given, so it is resampled
    return SyncedRecording(imu, quat, pos, result)


@dataclass(frozen=True)
class BuiltTrial:
    name: str
    sync: SyncResult
    annotation: Annotation
    n_samples: int
    ground_truth_fraction: float

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "n_samples": self.n_samples,
            "sync": self.sync.as_dict(),
            "annotation": self.annotation.as_dict(),
            "ground_truth_fraction": round(self.ground_truth_fraction, 5),
        }


@dataclass(frozen=True)
class BuildResult:
    root: Path
    alignments: dict[str, AlignResult]
    trials: list[BuiltTrial]
    files: dict[str, list[Path]] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "root": str(self.root),
            "alignments": {k: v.as_dict() for k, v in self.alignments.items()},
            "trials": [t.as_dict() for t in self.trials],
            "files": {k: [str(p) for p in v] for k, v in self.files.items()},
        }


def aligned_record(
    name: str,
    synced: SyncedRecording,
    alignment: AlignResult,
    annotation: Annotation,
    *,
    description: str = "",
    groups: tuple[str, ...] = (),
    extra: dict | None = None,
) -> TrialRecord:
    """The BROAD-format trial of a synchronized recording: sensor-to-ENU truth, positions in ENU."""
    info = (
        f"{name}\n{description}\n\nIMU data as recorded; OMC ground truth synchronized "
        f"(offset {synced.sync.offset_s:.6f} s, drift {synced.sync.drift_ppm:.2f} ppm) and aligned by "
        "broadbench prep: opt_quat is sensor-to-ENU (w first), opt_pos in m in ENU."
    )
    return TrialRecord(
        name=name,
        rate=synced.imu.rate,
        gyr=synced.imu.gyr,
        acc=synced.imu.acc,
        mag=synced.imu.mag,
        opt_quat=alignment.apply(synced.omc_quat),
        opt_pos=quat_rotate(alignment.q_earth_omc, synced.omc_pos),
        movement=annotation.movement,
        description=description,
        groups=tuple(groups),
        info=info,
        extra=extra or {},
    )


def _load_config(config: str | Path | dict) -> tuple[dict, Path, str]:
    if isinstance(config, dict):
        return config, Path.cwd(), "config"
    path = Path(config)
    try:
        return json.loads(path.read_text(encoding="utf-8")), path.parent, str(path)
    except OSError as e:
        raise DataError(f"cannot read the build configuration ({e.strerror})", where=str(path)) from None
    except json.JSONDecodeError as e:
        raise DataError(f"not valid JSON ({e.msg} at line {e.lineno})", where=str(path)) from None


def build(config: str | Path | dict, out_dir: str | Path, formats: tuple[str, ...] = FORMATS) -> BuildResult:
    """Builds a BROAD-format dataset in ``out_dir`` from a configuration (see the module docstring)."""
    cfg, base, where = _load_config(config)

    def resolve(p) -> Path:
        p = Path(p).expanduser()
        return p if p.is_absolute() else base / p

    def key(obj: dict, name: str, ctx: str):
        if not isinstance(obj, dict) or name not in obj:
            raise DataError(f"'{name}' is missing in {ctx}", where=where, hint="see `broadbench prep build --help`")
        return obj[name]

    cache: dict[str, AlignResult] = {}

    def alignment_of(spec, ctx: str) -> tuple[str, AlignResult]:
        if isinstance(spec, str):
            label = str(resolve(spec))
            if label not in cache:
                try:
                    cache[label] = AlignResult.from_dict(json.loads(resolve(spec).read_text(encoding="utf-8")), label)
                except (OSError, json.JSONDecodeError) as e:
                    raise DataError(f"cannot read the alignment ({e})", where=label) from None
            return label, cache[label]
        label = f"{key(spec, 'imu', ctx)} + {key(spec, 'omc', ctx)}"
        if label not in cache:
            rec = synchronize(read_imu(resolve(spec["imu"])), read_omc(resolve(spec["omc"])))
            cache[label] = rec.align(lever_arm=bool(spec.get("lever_arm", False)))
        return label, cache[label]

    trials_cfg = key(cfg, "trials", "the configuration")
    if not isinstance(trials_cfg, list) or not trials_cfg:
        raise DataError("'trials' must be a non-empty list", where=where)
    records, built = [], []
    for i, t in enumerate(trials_cfg):
        ctx = f"trial {i + 1}"
        name = str(key(t, "name", ctx))
        spec = t.get("alignment", cfg.get("alignment"))
        if spec is None:
            raise DataError(
                f"no alignment for trial '{name}'",
                where=where,
                hint="give 'alignment' (a recording or an alignment JSON) globally or per trial",
            )
        label, alignment = alignment_of(spec, ctx)
        synced = synchronize(read_imu(resolve(key(t, "imu", ctx))), read_omc(resolve(key(t, "omc", ctx))))
        intervals = resolve(t["intervals"]) if t.get("intervals") else None
        annotation = annotate_motion(synced.imu.gyr, synced.imu.rate, synced.omc_pos, intervals=intervals)
        extra = {"prep": {"sync": synced.sync.as_dict(), "alignment": label, "annotation": annotation.source}}
        record = aligned_record(
            name,
            synced,
            alignment,
            annotation,
            description=str(t.get("description", "")),
            groups=tuple(t.get("groups", [])),
            extra=extra,
        )
        records.append(record)
        gt = float(np.isfinite(record.opt_quat).all(axis=1).mean())
        built.append(BuiltTrial(name, synced.sync, annotation, len(record.gyr), gt))
    files = write_dataset(out_dir, records, formats=formats, groups=cfg.get("groups"))
    return BuildResult(Path(out_dir), dict(cache), built, files)


def synced_record(name: str, synced: SyncedRecording, annotation: Annotation) -> TrialRecord:
    """A synchronized but not yet aligned recording in BROAD format (input of ``prep align``):
    ``opt_quat`` is still body-to-OMC and ``opt_pos`` in the OMC frame."""
    info = (
        f"{name}\nsynchronized by broadbench prep (offset {synced.sync.offset_s:.6f} s, drift "
        f"{synced.sync.drift_ppm:.2f} ppm), NOT aligned: opt_quat is marker-body-to-OMC-frame, "
        "opt_pos in the OMC frame."
    )
    return TrialRecord(
        name=name,
        rate=synced.imu.rate,
        gyr=synced.imu.gyr,
        acc=synced.imu.acc,
        mag=synced.imu.mag,
        opt_quat=synced.omc_quat,
        opt_pos=synced.omc_pos,
        movement=annotation.movement,
        info=info,
    )


def sync_files(imu_path: str | Path, omc_path: str | Path, out: str | Path | None = None) -> SyncedRecording:
    """Synchronizes two raw recordings; with ``out`` writes the synchronized recording (.hdf5/.mat)."""
    synced = synchronize(read_imu(imu_path), read_omc(omc_path))
    if out is not None:
        ann = annotate_motion(synced.imu.gyr, synced.imu.rate, synced.omc_pos)
        write_trial(synced_record(Path(out).stem, synced, ann), out)
    return synced


def align_file(path: str | Path, lever_arm: bool = False, out: str | Path | None = None) -> AlignResult:
    """Aligns a synchronized recording (``prep sync -o``); with ``out`` writes the result as JSON."""
    t = load_trial(path)
    result = align(t.gyr, t.acc, t.mag, t.opt_quat, t.opt_pos, t.rate, lever_arm=lever_arm)
    if out is not None:
        text = json.dumps(result.as_dict(), indent=2)
        out = Path(out)
        atomic_write(out, lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"))
    return result


@dataclass(frozen=True)
class AnnotateResult:
    annotation: Annotation
    agreement_with_file: float
    """Fraction of samples whose new label equals the file's ``movement``."""

    def as_dict(self) -> dict:
        return self.annotation.as_dict() | {"agreement_with_file": round(self.agreement_with_file, 5)}


def annotate_file(path: str | Path, out: str | Path | None = None, **options) -> AnnotateResult:
    """Annotates a BROAD-format trial (options of :func:`annotate_motion`); with ``out`` writes it with the new
    labels."""
    t = load_trial(path)
    ann = annotate_motion(t.gyr, t.rate, t.opt_pos, **options)
    if out is not None:
        write_trial(
            TrialRecord(
                t.name,
                t.rate,
                t.gyr,
                t.acc,
                t.mag,
                t.opt_quat,
                t.opt_pos,
                ann.movement,
                description=t.description,
                info=t.description,
            ),
            out,
        )
    return AnnotateResult(ann, float(np.mean(ann.movement == t.movement)))
