"""broadbench.perturb: identity at level 0, analytic effects on synthetic trials, determinism on every path."""

from __future__ import annotations

from dataclasses import replace

import distributed
import numpy as np
import pytest

from broadbench import perturb
from broadbench.algorithms import get
from broadbench.data.trial import Trial
from broadbench.errors import SelectionError
from broadbench.evaluation import evaluate_grid
from broadbench.execution import run_grid
from broadbench.execution.worker import _TRIALS, TrialRef, _load
from broadbench.frames import quat_conj, quat_from_rotvec, quat_mul, quat_rotate, quat_to_rotvec
from broadbench.metrics import error_angles

FIELDS = ("gyr", "acc", "mag", "opt_quat", "opt_pos", "movement")
DEG = np.pi / 180
# One setting per algorithm the issue names; the defaults are what a user starts from.
IDENTITY_ALGORITHMS = {
    ("madgwick", "xio"): {"beta": 0.12},
    ("mahony", "xio"): {"Kp": 0.74, "Ki": 0.0012},
    ("lig", "9D"): {},
    ("guo", "9D"): {},
    ("vqf", "9D"): {},
}


def _same_bits(a: Trial, b: Trial) -> bool:
    return a.rate == b.rate and all(getattr(a, f).tobytes() == getattr(b, f).tobytes() for f in FIELDS)


def synthetic(rotvec_rate=(0.0, 0.0, 0.0), *, rate=100.0, seconds=30.0, rest_s=0.0, name="synthetic") -> Trial:
    """A sensor turning at a constant rate (after ``rest_s`` at rest) from the identity, with exact
    gravity and earth field in the sensor frame and exact ground truth at the sample times."""
    n = round(seconds * rate)
    t = np.arange(n) / rate
    w = np.asarray(rotvec_rate, dtype=float)
    moving = (t >= rest_s).astype(float)
    gyr = moving[:, None] * w
    angle = np.concatenate([[0.0], np.cumsum(moving[:-1])]) / rate  # time turned before sample k
    q = quat_from_rotvec(angle[:, None] * w)
    acc = quat_rotate(quat_conj(q), np.tile([0.0, 0.0, 9.81], (n, 1)))
    mag = quat_rotate(quat_conj(q), np.tile([0.0, 19.0, -46.0], (n, 1)))
    return Trial(name, rate, gyr, acc, mag, q, np.zeros((n, 3)), np.ones(n, dtype=bool))


# -- identity ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(perturb.KINDS))
def test_every_kind_at_level_zero_is_the_identity(trial02, name):
    raw = perturb.KINDS[name].apply(trial02, 0.0, np.random.default_rng(0))
    for f in FIELDS:  # the kind's own arithmetic: equal values (x + 0.0 may turn −0.0 into +0.0)
        np.testing.assert_array_equal(getattr(raw, f), getattr(trial02, f))
    assert raw.rate == trial02.rate
    assert _same_bits(perturb.apply_spec(trial02, ((name, 0.0),), 3), trial02)  # the public path: every bit
    assert perturb.perturb(trial02, f"{name}=0") is trial02  # all-zero spec: the clean trial and its clean cells


@pytest.mark.parametrize(("algorithm", "variant"), list(IDENTITY_ALGORITHMS))
def test_level_zero_gives_bit_identical_rmse(trial02, algorithm, variant):
    setting = IDENTITY_ALGORITHMS[(algorithm, variant)] or {p.name: p.default for p in get(algorithm).params}
    clean = evaluate_grid([trial02], algorithm, [setting], variant).rmse_deg
    zero = [
        replace(perturb.KINDS[k].apply(trial02, 0.0, np.random.default_rng(0)), name=f"zero_{k}") for k in perturb.KINDS
    ]
    got = evaluate_grid(zero, algorithm, [setting], variant).rmse_deg
    assert np.all(np.isfinite(clean))
    assert got.tobytes() == np.repeat(clean, len(zero), axis=1).tobytes()


# -- analytic ---------------------------------------------------------------------------------------------------


def _bias_direction(seed: int, trial: Trial) -> np.ndarray:
    p = perturb.perturb(trial, "gyro_bias=1", seed)
    b = (p.gyr - trial.gyr)[0]
    return b / np.linalg.norm(b)


def _seed_where(trial: Trial, want) -> int:
    return next(s for s in range(500) if want(_bias_direction(s, trial)))


def _strapdown_angles(trial: Trial) -> np.ndarray:
    return error_angles(get("strapdown").estimate(trial), trial.opt_quat)


def _after(trial: Trial) -> np.ndarray:
    """Strapdown's estimate k is the state after integrating sample k: time (k + 1)/rate."""
    return np.arange(1, trial.n_samples + 1) / trial.rate


@pytest.mark.parametrize("axis", ["vertical", "horizontal"])
def test_gyro_bias_on_a_motionless_stretch_grows_as_b_t(axis):
    trial = synthetic(seconds=20.0)
    b = 0.5  # °/s
    vertical = axis == "vertical"
    # A seed whose (seeded, random) direction is within ~8° of the axis asked for.
    seed = _seed_where(trial, (lambda u: abs(u[2]) > 0.99) if vertical else (lambda u: abs(u[2]) < 0.02))
    angles = _strapdown_angles(perturb.perturb(trial, f"gyro_bias={b}", seed))
    t = _after(trial)
    grows, stays = (angles[:, 1], angles[:, 2]) if vertical else (angles[:, 2], angles[:, 1])
    # A rotation by θ = b·t about u from the identity:
    # e_h = 2·atan(|u_z|·tan(θ/2)), e_i = 2·acos√(cos²(θ/2) + u_z²·sin²(θ/2)).
    u = _bias_direction(seed, trial)
    half = b * DEG * t / 2
    np.testing.assert_allclose(angles[:, 0], 2 * half, rtol=1e-6, atol=1e-9)  # total: exactly b·t
    np.testing.assert_allclose(angles[:, 1], 2 * np.arctan(abs(u[2]) * np.tan(half)), rtol=1e-6, atol=1e-9)
    incl = 2 * np.arccos(np.sqrt(np.cos(half) ** 2 + (u[2] * np.sin(half)) ** 2))
    np.testing.assert_allclose(angles[:, 2], incl, rtol=1e-6, atol=1e-7)
    # The slope the issue asks for: b on the axis the bias lies along (within its ≤ 8° off that axis).
    assert np.polyfit(t, grows, 1)[0] / DEG == pytest.approx(b, rel=0.011)
    assert stays.max() < 0.15 * grows.max()


def test_white_gyro_noise_on_a_static_trial_is_a_random_walk():
    """Strapdown of white noise σ at rate f: each axis' angle is a random walk, E|θ(t)|² = 3σ²·t/f."""
    trial = synthetic(seconds=10.0)
    sigma = 1.0  # °/s
    sq = np.array([_strapdown_angles(perturb.perturb(trial, f"gyro_noise={sigma}", s))[:, 0] ** 2 for s in range(200)])
    t = _after(trial)
    expected = 3 * (sigma * DEG) ** 2 * t / trial.rate
    # 200 draws of a χ²(3)-shaped variable: the mean's relative σ is √(2/3)/√200 ≈ 6 %; 20 % is > 3σ.
    for k in (250, 500, 999):
        assert sq[:, k].mean() == pytest.approx(expected[k], rel=0.2)
    growth = np.polyfit(t[100:], sq.mean(axis=0)[100:], 1)[0]
    assert growth == pytest.approx(3 * (sigma * DEG) ** 2 / trial.rate, rel=0.2)


def test_decimating_a_constant_rate_rotation_is_exact():
    """300 Hz decimated to 50 Hz is the same motion recorded at 50 Hz: gyroscope and truth exactly (a
    constant passes the DC-gain-1 filter), acc/mag to the filter's passband ripple."""
    w = np.array([0.3, -0.2, 0.9])  # rad/s: acc/mag turn at 0.16 Hz, far inside the 20 Hz passband
    trial = synthetic(w, rate=300.0, seconds=20.0)
    low = perturb.perturb(trial, "rate=50", 0)
    native = synthetic(w, rate=50.0, seconds=20.0)
    assert perturb.decimation_factor(300.0, 50.0) == 6 and low.rate == 50.0 and low.n_samples == native.n_samples
    np.testing.assert_array_equal(low.opt_quat, trial.opt_quat[::6])  # truth and mask at the kept samples
    np.testing.assert_array_equal(low.movement, trial.movement[::6])
    np.testing.assert_allclose(low.opt_quat, native.opt_quat, rtol=0, atol=1e-14)
    np.testing.assert_allclose(low.gyr, native.gyr, rtol=0, atol=1e-14)
    np.testing.assert_allclose(low.acc, native.acc, rtol=0, atol=1e-3 * 9.81)
    np.testing.assert_allclose(_strapdown_angles(low), _strapdown_angles(native), rtol=0, atol=1e-12)


def _signed_yaw_error(trial: Trial) -> np.ndarray:
    q = get("strapdown").estimate(trial)
    return quat_to_rotvec(quat_mul(q, quat_conj(trial.opt_quat)))[:, 2]


def test_time_offset_on_a_constant_rate_lags_by_omega_dt():
    omega = 90 * DEG
    trial = synthetic((0.0, 0.0, omega), rate=100.0, seconds=6.0, rest_s=2.0)
    clean = _signed_yaw_error(trial)
    steady = slice(int(3.0 * trial.rate), None)
    for dt_ms in (20.0, 25.0, -15.0):  # whole samples and a half-sample offset (linear interpolation)
        lagged = _signed_yaw_error(perturb.perturb(trial, f"time_offset={dt_ms}", 0))
        # IMU late by Δt: the estimate trails the truth by ω·Δt more than the clean run once turning.
        np.testing.assert_allclose(lagged[steady] - clean[steady], -omega * dt_ms * 1e-3, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(lagged[: int(1.9 * trial.rate)], clean[: int(1.9 * trial.rate)])


def test_vqf_rest_bias_estimation_absorbs_a_constant_gyro_bias(trial02):
    """Issue 17's finding on a real trial: a 1 °/s bias leaves VQF with rest bias estimation where it was,
    while VQF without it (``9D-no-rest-bias``: restBiasEstEnabled off, motion bias estimation on) degrades.
    The bias lies near the vertical: motion bias estimation does not observe that component, the
    magnetometer pulls the heading back only at tauMag, so the error is largest there."""
    seed = _seed_where(trial02, lambda u: abs(u[2]) > 0.9)
    biased = replace(perturb.perturb(trial02, "gyro_bias=1", seed), name="biased")
    for variant, grows in (("9D", False), ("9D-no-motion-bias", False), ("9D-no-rest-bias", True)):
        rmse = evaluate_grid([trial02, biased], "vqf", [{}], variant).rmse_deg[0, :, 0]
        assert (rmse[1] - rmse[0] > 0.5) if grows else abs(rmse[1] - rmse[0]) < 0.05, (variant, rmse)


def test_hard_iron_and_gyro_bias_have_the_stated_size_and_keep_their_direction_across_levels(trial02):
    a = perturb.perturb(trial02, "mag_hard_iron=20", 4)
    b = perturb.perturb(trial02, "mag_hard_iron=5", 4)
    off_a, off_b = (a.mag - trial02.mag)[0], (b.mag - trial02.mag)[0]
    assert np.linalg.norm(off_a) == pytest.approx(20.0)
    np.testing.assert_allclose(off_a / 4, off_b, rtol=1e-12)  # one fault, scaled: sweeps are smooth
    np.testing.assert_array_equal(a.gyr, trial02.gyr)  # only the named channel changes
    np.testing.assert_array_equal(a.opt_quat, trial02.opt_quat)


def test_packet_loss_holds_the_stated_share_in_packets_of_three(trial02):
    p = perturb.perturb(trial02, "packet_loss=10", 0)
    held = np.all(p.gyr[1:] == p.gyr[:-1], axis=1) & ~np.all(trial02.gyr[1:] == trial02.gyr[:-1], axis=1)
    assert held.mean() == pytest.approx(0.10, abs=0.01)  # binomial starts; overlapping packets merge


def test_saturation_clips_at_the_range(trial02):
    p = perturb.perturb(trial02, "gyro_range=250", 0)
    assert np.abs(p.gyr).max() == pytest.approx(250 * DEG)
    inside = np.abs(trial02.gyr) < 250 * DEG
    np.testing.assert_array_equal(p.gyr[inside], trial02.gyr[inside])


# -- names, specs, errors -----------------------------------------------------------------------------------------


def test_name_carries_spec_and_seed_and_rebuilds_the_arrays(trial02):
    p = perturb.perturb(trial02, "gyro_bias=0.5+mag_hard_iron=20", 7)
    assert p.name == "02_undisturbed_slow_rotation_B~gyro_bias=0.5+mag_hard_iron=20~s7"
    assert p.path == trial02.path and p.file_hash == trial02.file_hash and p.groups == trial02.groups
    parsed = perturb.parse_name(p.name)
    assert parsed == perturb.Parsed(trial02.name, (("gyro_bias", 0.5), ("mag_hard_iron", 20.0)), 7)
    assert _same_bits(perturb.from_name(trial02, p.name), p)


@pytest.mark.parametrize(
    ("text", "match"),
    [("gyro_bais=1", "unknown perturbation 'gyro_bais'"), ("gyro_bias", "not KIND=LEVEL"), ("gyro_bias=x", "not KIND")],
)
def test_bad_specs_are_one_line_errors(text, match):
    with pytest.raises(SelectionError, match=match):
        perturb.parse_spec(text)


# -- determinism ------------------------------------------------------------------------------------------------


SPEC = "gyro_bias=0.7+gyro_noise=0.2+mag_soft_iron=10+packet_loss=3"


def test_same_seed_same_arrays_other_seed_differs_order_free(dataset):
    trials = dataset.trials("2,24")
    one = perturb.perturb_all(trials, SPEC, 5)
    again = perturb.perturb_all(trials[::-1], SPEC, 5)[::-1]  # trial order does not matter
    assert all(_same_bits(a, b) for a, b in zip(one, again, strict=True))
    other = perturb.perturb_all(trials, SPEC, 6)
    assert not any(np.array_equal(a.gyr, b.gyr) for a, b in zip(one, other, strict=True))


def test_a_worker_rebuilds_the_same_arrays_from_the_name(dataset):
    p = perturb.perturb(dataset.load("24"), SPEC, 5)
    _TRIALS.clear()  # a fresh worker: nothing inherited, the trial is loaded by path and perturbed by name
    ref = TrialRef.of(p)
    assert ref.trial is None and ref.path  # travels as file + name, not as arrays
    assert _same_bits(_load(ref), p)


def test_process_pool_and_local_runs_agree_on_perturbed_trials(dataset):
    trials = perturb.perturb_all(dataset.trials("2,24"), SPEC, 5)
    grid = {"tauAcc": [1.0, 3.0]}
    local = run_grid(trials, "vqf", grid, "9D").grid
    pooled = run_grid(trials, "vqf", grid, "9D", jobs=2).grid
    assert pooled.rmse_deg.tobytes() == local.rmse_deg.tobytes()


def test_dask_workers_rebuild_the_same_perturbed_trials(dataset, tmp_path):
    trials = perturb.perturb_all(dataset.trials("2,24"), SPEC, 5)
    grid = {"tauAcc": [1.0, 3.0]}
    local = run_grid(trials, "vqf", grid, "9D").grid
    with distributed.LocalCluster(
        processes=True, n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = run_grid(trials, "vqf", grid, "9D", scheduler=cluster.scheduler_address).grid
        with distributed.Client(cluster.scheduler_address) as client:
            arrays = client.submit(lambda r: _load(r).gyr, TrialRef.of(trials[1]), pure=False).result()
    assert remote.rmse_deg.tobytes() == local.rmse_deg.tobytes()
    assert arrays.tobytes() == trials[1].gyr.tobytes()
