"""Rest/motion annotation, stored as BROAD's ``movement`` array (True: the sample counts for errors).

BROAD's labels were set by hand from plots (paper Section 3.1). The automatic labels threshold the
gyroscope rate norm, low-passed at 1 Hz so single noisy samples and vibration do not count; with
OMC positions also the translation speed, since a pure translation barely rotates. Rest shorter than
``min_rest_s`` between motions counts as motion, and motion shorter than ``min_motion_s`` (a bump
at rest) as rest. On the present BROAD trials these defaults agree with the manual labels on 99.4 %
of the samples on average (96.6 % at worst, a phone-vibration trial).

An intervals file overrides the automatic labels: CSV rows ``start_s,end_s`` (a header line is
allowed) or JSON ``{"motion": [[start_s, end_s], ...]}``, times in seconds from the first IMU sample.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from broadbench import checks
from broadbench.errors import DataError
from broadbench.prep.signals import fill_gaps, lowpass, valid_rows
from broadbench.quality import runs

RATE_CUTOFF_HZ = 1.0


@dataclass(frozen=True)
class Annotation:
    """Movement labels and the motion intervals (s) they form."""

    movement: np.ndarray
    rate: float
    source: str
    intervals: list[tuple[float, float]] = field(default_factory=list)

    @property
    def motion_s(self) -> float:
        return float(np.count_nonzero(self.movement)) / self.rate

    def as_dict(self) -> dict:
        return {
            "source": self.source,
            "n_samples": len(self.movement),
            "motion_s": round(self.motion_s, 3),
            "intervals": [[round(a, 4), round(b, 4)] for a, b in self.intervals],
        }


def _intervals_of(movement: np.ndarray, rate: float) -> list[tuple[float, float]]:
    return [(a / rate, b / rate) for a, b in runs(movement)]


def annotate_motion(
    gyr,
    rate: float,
    omc_pos=None,
    *,
    threshold_dps: float = 3.0,
    speed_m_s: float = 0.02,
    min_rest_s: float = 2.0,
    min_motion_s: float = 1.0,
    intervals: list[tuple[float, float]] | str | Path | None = None,
) -> Annotation:
    """Rest/motion labels from the gyroscope (and OMC positions at the IMU times, if given).

    ``intervals`` (a list of ``(start_s, end_s)`` or a file, see the module docstring) replaces the
    automatic labels.
    """
    gyr = checks.rows(gyr, 3, "", "gyr", kind=None)
    n = len(gyr)
    if intervals is not None:
        where = str(intervals) if isinstance(intervals, (str, Path)) else "intervals"
        spans = read_intervals(intervals) if isinstance(intervals, (str, Path)) else list(intervals)
        movement = np.zeros(n, bool)
        t_end = n / rate
        for i, (a, b) in enumerate(spans):
            if not (0 <= a < b <= t_end + 1e-9):
                raise DataError(
                    f"interval {i + 1} is [{a}, {b}] s, expected 0 ≤ start < end ≤ {t_end:.3f} s",
                    where=where,
                    hint="times are seconds from the first IMU sample",
                )
            movement[int(np.ceil(a * rate - 1e-9)) : int(np.ceil(b * rate - 1e-9))] = True
        return Annotation(movement, rate, "intervals", _intervals_of(movement, rate))

    speed = np.rad2deg(lowpass(np.linalg.norm(gyr, axis=1), rate, RATE_CUTOFF_HZ))
    moving = speed > threshold_dps
    if omc_pos is not None:
        pos = checks.rows(omc_pos, 3, "", "omc_pos", n=n, kind=None)
        checks.length(pos, n, "", "omc_pos", like="gyr")
        ok = valid_rows(pos)
        if ok.any():
            v = np.linalg.norm(np.gradient(lowpass(fill_gaps(pos, ok), rate, RATE_CUTOFF_HZ), axis=0), axis=1) * rate
            moving |= ok & (v > speed_m_s)
    for a, b in runs(~moving):
        # Rest at the very start or end is kept whatever its length: it is the recording's rest phase.
        if 0 < a and b < n and (b - a) < min_rest_s * rate:
            moving[a:b] = True
    for a, b in runs(moving):
        if (b - a) < min_motion_s * rate:
            moving[a:b] = False
    return Annotation(moving, rate, "auto", _intervals_of(moving, rate))


def read_intervals(path: str | Path) -> list[tuple[float, float]]:
    """Motion intervals ``(start_s, end_s)`` from a CSV or JSON file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise DataError(f"cannot read intervals ({e.strerror})", where=str(path)) from None
    hint = 'use CSV rows "start_s,end_s" or JSON {"motion": [[start_s, end_s], ...]}'
    if path.suffix.lower() == ".json":
        try:
            raw = json.loads(text)
            raw = raw["motion"] if isinstance(raw, dict) else raw
            return [(float(a), float(b)) for a, b in raw]
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            raise DataError(f"not an intervals file ({e})", where=str(path), hint=hint) from None
    spans = []
    for line_no, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        try:
            a, b = (float(v) for v in row[:2])
        except ValueError:
            if line_no == 1:  # header
                continue
            raise DataError(
                f"line {line_no} is {','.join(row)!r}, expected two numbers", where=str(path), hint=hint
            ) from None
        spans.append((a, b))
    return spans
