"""Motion annotation: against BROAD's manual labels, analytic segments, and interval files."""

from __future__ import annotations

import numpy as np
import pytest

from broadbench.errors import DataError
from broadbench.prep import annotate_motion
from broadbench.quality import runs


@pytest.mark.parametrize("number", ["02", "05", "16", "31"])
def test_auto_labels_agree_with_broads_manual_labels(dataset, number):
    # One motion phase (02, 16), four (05) and five with 3 s breaks (31). BROAD's labels were set by
    # hand, so edges differ by fractions of a second: 98 % of samples must agree.
    trial = dataset.trials(number)[0]
    ann = annotate_motion(trial.gyr, trial.rate, trial.opt_pos)
    assert np.mean(ann.movement == trial.movement) > 0.98
    assert len(ann.intervals) == len(runs(trial.movement))


def synthetic_gyr(rate: float, segments: list[tuple[float, float]], total_s: float) -> np.ndarray:
    """Gyroscope noise (0.1 °/s) with 60 °/s rotation about z inside ``segments``."""
    rng = np.random.default_rng(0)
    gyr = rng.normal(scale=np.deg2rad(0.1), size=(int(total_s * rate), 3))
    for a, b in segments:
        gyr[int(a * rate) : int(b * rate), 2] += np.deg2rad(60.0)
    return gyr


def test_short_breaks_merge_and_bumps_vanish():
    rate = 100.0
    # A 1 s break (below min_rest_s = 2) joins two motions; a 0.3 s bump at rest is not motion.
    gyr = synthetic_gyr(rate, [(10, 20), (21, 30), (40, 40.3)], 50)
    ann = annotate_motion(gyr, rate)
    assert len(ann.intervals) == 1
    start, end = ann.intervals[0]
    # The 1 Hz low-pass smears each edge by a fraction of a second.
    assert abs(start - 10) < 0.3 and abs(end - 30) < 0.3


def test_intervals_file_overrides(tmp_path):
    rate = 100.0
    gyr = synthetic_gyr(rate, [(10, 20)], 40)
    csv = tmp_path / "motion.csv"
    csv.write_text("start_s,end_s\n5.0,7.5\n30,35\n")
    ann = annotate_motion(gyr, rate, intervals=csv)
    assert ann.source == "intervals"
    assert ann.intervals == [(5.0, 7.5), (30.0, 35.0)]
    assert ann.movement.sum() == 250 + 500
    js = tmp_path / "motion.json"
    js.write_text('{"motion": [[5.0, 7.5], [30, 35]]}')
    np.testing.assert_array_equal(annotate_motion(gyr, rate, intervals=js).movement, ann.movement)


def test_bad_intervals_name_the_file_and_line(tmp_path):
    gyr = np.zeros((1000, 3))
    bad = tmp_path / "bad.csv"
    bad.write_text("start_s,end_s\n1,2\n3,x\n")
    with pytest.raises(DataError, match=r"bad.csv: line 3 is '3,x', expected two numbers"):
        annotate_motion(gyr, 100.0, intervals=bad)
    late = tmp_path / "late.csv"
    late.write_text("1,20\n")
    with pytest.raises(DataError, match=r"late.csv: interval 1 is \[1.0, 20.0\] s"):
        annotate_motion(gyr, 100.0, intervals=late)
