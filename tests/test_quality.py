"""Quality checks and dataset statistics.

* Injected artifacts in a real trial are found exactly (clipping, repeats, spikes, gaps).
* Rest noise and bias of clean trials match the paper's Section 4.1 sensor characterization (from a
  49 min rest recording; a trial has about a minute of rest, hence a 25 % tolerance).
* Figure 4's statistics over the present trials reproduce the paper's published ranges (Section 3.1).
"""

from __future__ import annotations

import numpy as np
import pytest

from broadbench.frames import quat_from_axis_angle, quat_mul
from broadbench.quality import Limits, Verdict, check_arrays, check_trial, trial_stats


@pytest.fixture(scope="module")
def clean(small02):
    """The 14 s of trial 02 in tests/data/broad, 3.5 s of rest and then slow rotation: no clipping,
    repeats or spikes there."""
    t = small02
    s = slice(0, t.n_samples)
    arrays = {k: getattr(t, k)[s].copy() for k in ("gyr", "acc", "mag", "opt_quat", "movement")}
    return t.rate, arrays


def run(rate, a):
    return check_arrays("x", rate, a["gyr"], a["acc"], a["mag"], a["opt_quat"], a["movement"])


def test_clean_segment_is_ok(clean):
    q = run(*clean)
    assert q.verdict == Verdict.OK
    assert (q.clipped_samples, q.omc_spikes, q.gaps, q.repeated["gyr"].repeated) == (0, 0, 0, 0)


def test_injected_artifacts_are_found_exactly(clean):
    rate, base = clean
    a = {k: v.copy() for k, v in base.items()}
    n = len(a["gyr"])
    moving = np.degrees(np.linalg.norm(a["gyr"], axis=1)) > 20
    i_clip, i_rep, i_gap = int(0.2 * n), int(0.4 * n), int(0.6 * n)
    i_spikes = [int(0.3 * n), int(0.5 * n), int(0.8 * n)]
    assert moving[i_rep]  # repeats count while turning; spikes anywhere

    a["gyr"][i_clip : i_clip + 40, 1] = np.deg2rad(2000.0)  # clipped at the ±2000 °/s range
    a["gyr"][i_rep + 1 : i_rep + 11] = a["gyr"][i_rep]  # 10 repeated packets
    a["acc"][i_rep + 1 : i_rep + 11] = a["acc"][i_rep]
    for i in i_spikes:  # single-sample 5° jumps of the optical orientation
        a["opt_quat"][i] = quat_mul(a["opt_quat"][i], quat_from_axis_angle([1, 0, 0], np.deg2rad(5)))
    a["opt_quat"][i_gap : i_gap + 400] = np.nan  # a 1.4 s tracking gap

    q = run(rate, a)
    assert q.clipped_samples == 40 and q.clipped_segments == 1
    assert q.repeated["gyr"].repeated == 10 and q.repeated["acc"].repeated == 10
    assert (q.repeated["gyr"].runs, q.repeated["gyr"].longest_run) == (1, 10)
    assert q.omc_spikes == 3 and q.omc_spike_samples == i_spikes
    assert q.gaps == 1 and q.motion_gaps == 1 and q.longest_gap_s == pytest.approx(400 / rate)
    assert q.verdict == Verdict.BAD
    assert any("gyroscope samples" in r for r in q.reasons)
    assert any("3 OMC orientation spike" in r for r in q.reasons)
    assert any("gap of 1.40 s during motion" in r for r in q.reasons)


def test_repeats_at_rest_are_not_counted(clean):
    # At rest a quantized sensor repeats values by chance; only repeats while turning count.
    rate, base = clean
    a = {k: v.copy() for k, v in base.items()}
    still = np.flatnonzero(np.degrees(np.linalg.norm(a["gyr"], axis=1)) < 2)
    k = int(still[10])
    a["gyr"][k + 1] = a["gyr"][k]
    assert run(rate, a).repeated["gyr"].repeated == 0


def test_spike_threshold_is_respected(clean):
    rate, base = clean
    a = {k: v.copy() for k, v in base.items()}
    i = int(0.3 * len(a["gyr"]))
    a["opt_quat"][i] = quat_mul(a["opt_quat"][i], quat_from_axis_angle([0, 1, 0], np.deg2rad(2.5)))
    assert check_arrays("x", rate, *(a[k] for k in ("gyr", "acc", "mag", "opt_quat", "movement"))).omc_spikes == 1
    loose = Limits(spike_deg=5.0)
    assert (
        check_arrays("x", rate, *(a[k] for k in ("gyr", "acc", "mag", "opt_quat", "movement")), loose).omc_spikes == 0
    )


def test_held_packets_in_broad_match_a_plain_loop(dataset):
    # Trial 03 holds all sensors for a few samples now and then while turning (a lost packet
    # replaced by the last one). Reference: a plain loop over the samples.
    t = dataset.trials("03")[0]
    q = check_trial(t)
    limit = np.deg2rad(Limits().moving_dps)
    for sensor in ("gyr", "acc"):
        x = getattr(t, sensor)
        count, spans, current, longest = 0, 0, 0, 0
        for k in range(1, len(x)):
            if np.linalg.norm(t.gyr[k]) > limit and (x[k] == x[k - 1]).all():
                count, current = count + 1, current + 1
                spans += current == 1
                longest = max(longest, current)
            else:
                current = 0
        r = q.repeated[sensor]
        assert count > 0
        assert (r.repeated, r.runs, r.longest_run) == (count, spans, longest)


# Paper Section 4.1: noise std per axis (x, y, z) of gyroscope (°/s), accelerometer, magnetometer.
PAPER_NOISE = {
    "gyr_noise_dps": [0.10, 0.09, 0.12],
    "acc_noise": [0.044, 0.050, 0.074],
    "mag_noise_ut": [0.71, 0.70, 0.68],
}


@pytest.mark.parametrize("number", ["02", "07", "16"])
def test_rest_noise_and_bias_match_the_paper(dataset, number):
    q = check_trial(dataset.trials(number)[0])
    for key, paper in PAPER_NOISE.items():
        np.testing.assert_allclose(getattr(q, key), paper, rtol=0.25, err_msg=key)
    # Turn-on bias: 0.17 °/s on average per axis, 0.50 °/s at most (rounded) in the paper.
    assert np.max(np.abs(q.gyr_bias_dps)) <= 0.55


def test_statistics_reproduce_the_papers_ranges(dataset):
    trials = dataset.trials("all")
    stats = [trial_stats(t) for t in trials]
    slow = [s for s in stats if "slow" in s.groups]
    fast = [s for s in stats if "fast" in s.groups]
    assert slow and fast
    # Section 3.1 (all 39 trials): ‖ω‖ RMS slow 22–124 °/s, fast 151–490 °/s, p99 up to 1116 °/s;
    # |acc| − 9.81 RMS slow 0.5–1.6, fast 1.6–23 m/s², p99 up to 67 m/s². The extremes are in
    # present trials (07, 18); the paper rounds, hence the tolerances.
    assert all(22 - 0.5 <= s.gyr_rms_dps <= 124 + 0.5 for s in slow)
    assert all(151 - 0.5 <= s.gyr_rms_dps <= 490 + 0.5 for s in fast)
    assert max(s.gyr_rms_dps for s in stats) == pytest.approx(490, abs=0.5)
    assert max(s.gyr_p99_dps for s in stats) == pytest.approx(1116, abs=0.5)
    assert all(0.5 - 0.05 <= s.acc_rms <= 1.6 + 0.05 for s in slow)
    assert all(1.6 - 0.05 <= s.acc_rms <= 23 + 0.5 for s in fast)
    assert max(s.acc_rms for s in stats) == pytest.approx(23, abs=0.5)
    assert max(s.acc_p99 for s in stats) == pytest.approx(67, abs=0.5)


def test_statistics_match_a_direct_computation(dataset):
    t = dataset.trials("05")[0]
    s = trial_stats(t)
    w = np.degrees(np.linalg.norm(t.gyr, axis=1))[t.movement]
    assert s.gyr_rms_dps == pytest.approx(np.sqrt(np.mean(w**2)))
    assert s.motion_s == pytest.approx(t.movement.sum() / t.rate)
