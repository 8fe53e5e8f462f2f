"""Fusion (Rust core) against imufusion 1.3.3, the library it is transcribed from, and its fused grid
against single runs.

Equality is exact: the Rust filter performs imufusion's float32 operations in the same order on the
same float32 inputs (the conversions rad/s → deg/s and m/s² → g in float64 before the cast, as the
reference does them), and its few libm calls (sinf in the settings, atan2f/sincosf for the 6D
heading reset) go to the same C library. The settings include ones where acceleration and magnetic
rejection and recovery act (small angles, short timeouts, a gain that ends start-up at once) and
Fusion's defaults; the test proves through imufusion's own flags that those paths are taken.
"""

from __future__ import annotations

import sys

import imufusion
import numpy as np
import pytest

from broadbench.algorithms import get
from broadbench.algorithms.adapters._common import adapter_version
from broadbench.algorithms.fusion import ORDER, STANDARD_GRAVITY, imufusion_reference, imufusion_settings
from broadbench.errors import DataError, SelectionError
from broadbench.evaluation import evaluate_grid
from broadbench.metrics import trial_rmse
from broadbench.store.meta import kind_of
from conftest import cut

DEFAULTS = {p.name: p.default for p in get("fusion").params}
SETTINGS = {
    "defaults": DEFAULTS,
    # imufusion's AhrsSettings() defaults: no rejection at all.
    "no-rejection": {**DEFAULTS, "acceleration_rejection": 0.0, "magnetic_rejection": 0.0, "rejection_timeout": 0.0},
    "leaderboard": {
        "gain": 0.146,
        "acceleration_rejection": 90.0,
        "magnetic_rejection": 70.8,
        "rejection_timeout": 243.0,
    },
    # Rejection and recovery after the 3 s start-up.
    "recovery": {"gain": 2.0, "acceleration_rejection": 1.0, "magnetic_rejection": 0.5, "rejection_timeout": 0.1},
    # A gain above the start-up gain of 10 ends start-up after one sample.
    "no-startup": {"gain": 12.0, "acceleration_rejection": 2.0, "magnetic_rejection": 3.0, "rejection_timeout": 0.3},
}
REJECTING = ("recovery", "no-startup")


def flags(trial, variant: str, params: dict) -> dict[str, int]:
    """How many samples imufusion itself spends ignoring a sensor and in recovery."""
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion_settings(imufusion, trial.rate, params))
    gyr = np.rad2deg(trial.gyr).astype(np.float32)
    acc = (trial.acc / STANDARD_GRAVITY).astype(np.float32)
    count = dict.fromkeys(("acc_ignored", "acc_recovery", "mag_ignored", "mag_recovery"), 0)
    for g, a, m in zip(gyr, acc, trial.mag.astype(np.float32), strict=True):
        ahrs.update(g, a, m) if variant == "9D" else ahrs.update_no_magnetometer(g, a)
        s, f = ahrs.get_internal_states(), ahrs.get_flags()
        count["acc_ignored"] += s.accelerometer_ignored
        count["acc_recovery"] += f.acceleration_recovery
        count["mag_ignored"] += s.magnetometer_ignored
        count["mag_recovery"] += f.magnetic_recovery
    return count


def assert_equals_imufusion(trial, variant: str, params: dict) -> None:
    got = get("fusion").estimate(trial, variant, **params)
    ref = imufusion_reference(trial, variant, params)
    assert got.dtype == ref.dtype and got.shape == ref.shape
    differ = np.flatnonzero((got != ref).any(axis=1))
    assert differ.size == 0, f"{trial.name} {variant} {params}: {differ.size} samples differ, first {differ[:1]}"


@pytest.mark.parametrize("variant", ["9D", "6D"])
@pytest.mark.parametrize("setting", SETTINGS)
def test_bit_identical_to_imufusion_on_the_fixture_trials(small, variant, setting):
    for trial in small.trials():
        assert_equals_imufusion(trial, variant, SETTINGS[setting])


def test_the_references_float32_rows_are_what_imufusion_makes_of_float64(small02):
    # The reference (and so the port) casts once per trial what imufusion casts per call.
    params = SETTINGS["recovery"]
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion_settings(imufusion, small02.rate, params))
    direct = np.empty((small02.n_samples, 4))
    for k in range(small02.n_samples):
        ahrs.update(np.degrees(small02.gyr[k]), small02.acc[k] / STANDARD_GRAVITY, small02.mag[k])
        direct[k] = ahrs.get_quaternion()
    np.testing.assert_array_equal(imufusion_reference(small02, "9D", params), direct)


@pytest.mark.parametrize("variant", ["9D", "6D"])
@pytest.mark.parametrize("setting", REJECTING)
def test_the_rejecting_settings_reject_and_recover(small, variant, setting):
    # Without this the equality above could pass on paths that never left the start-up ramp.
    count = flags(small.load("16_undisturbed_fast_translation_B"), variant, SETTINGS[setting])
    assert count["acc_ignored"] > 0 and count["acc_recovery"] > 0, count
    if variant == "9D":
        assert count["mag_ignored"] > 0 and count["mag_recovery"] > 0, count


@pytest.mark.parametrize("variant", ["9D", "6D"])
def test_bit_identical_to_imufusion_on_full_trials(dataset, variant):
    for name in (
        "02_undisturbed_slow_rotation_B",
        "16_undisturbed_fast_translation_B",
        "32_disturbed_attached_magnet_1cm",
    ):
        trial = dataset.load(name)
        for setting in SETTINGS.values():
            assert_equals_imufusion(trial, variant, setting)


def test_the_fused_grid_equals_single_runs_and_the_metric(small):
    trials = [cut(t, 0, 2000) for t in small.trials()]
    settings = list(SETTINGS.values())
    for variant in ("9D", "6D"):
        grid = evaluate_grid(trials, "fusion", settings, variant=variant)
        assert (grid.status == "ok").all()
        for i, s in enumerate(grid.settings):
            for j, t in enumerate(trials):
                r = trial_rmse(imufusion_reference(t, variant, s), t.opt_quat, t.movement)
                np.testing.assert_array_equal(grid.rmse_deg[i, j], [r.total, r.heading, r.inclination])


def test_runs_without_imufusion_installed(small02, monkeypatch):
    expected = get("fusion").estimate(small02, "6D")
    monkeypatch.setitem(sys.modules, "imufusion", None)  # makes `import imufusion` fail
    np.testing.assert_array_equal(get("fusion").estimate(small02, "6D"), expected)
    with pytest.raises(SelectionError, match="needs the Python package 'imufusion'"):
        imufusion_reference(small02, "6D", DEFAULTS)


def test_registered_as_a_rust_builtin_under_a_new_version():
    algo = get("fusion")
    assert kind_of(algo) == "builtin" and algo.runs_in == "rust" and algo.grid_kernel is not None
    assert algo.variants == ("9D", "6D") and tuple(p.name for p in algo.params) == ORDER
    assert algo.heading_meaningless("6D") and not algo.heading_meaningless("9D")
    # Results of the imufusion adapter stay apart from the port's in the store.
    assert algo.version != adapter_version("imufusion", 1)


def test_the_library_ignores_the_convention_keyword_the_reference_sets():
    assert imufusion.AhrsSettings(convention=imufusion.CONVENTION_ENU).convention == imufusion.CONVENTION_NWU
    s = imufusion_settings(imufusion, 285.0, DEFAULTS)
    assert s.convention == imufusion.CONVENTION_ENU and s.sample_rate == pytest.approx(285.0)


def test_rejection_timeout_is_in_seconds_in_the_library():
    # The unit the parameter documents: a constant 46° accelerometer error is rejected for exactly
    # rejection_timeout seconds at the configured sample rate, then recovery forces it back in.
    for rate, timeout in ((100.0, 1.0), (50.0, 2.0)):
        params = {"gain": 0.5, "acceleration_rejection": 10.0, "magnetic_rejection": 0.0, "rejection_timeout": timeout}
        ahrs = imufusion.Ahrs()
        ahrs.set_settings(imufusion_settings(imufusion, rate, params))
        for _ in range(int(4 * rate)):  # past the 3 s start-up ramp
            ahrs.update_no_magnetometer(np.zeros(3), np.array([0.0, 0.0, 1.0]))
        tilted = np.array([0.0, np.sin(0.8), np.cos(0.8)])
        ignored = 0
        while True:
            ahrs.update_no_magnetometer(np.zeros(3), tilted)
            if not ahrs.get_internal_states().accelerometer_ignored:
                break
            ignored += 1
        assert ignored == int(rate * timeout)


def test_error_is_plausible(trial02):
    r = trial_rmse(get("fusion").estimate(trial02, "9D"), trial02.opt_quat, trial02.movement)
    assert r.total < 5.0 and r.inclination < 2.0, r  # measured 1.71° / 0.71°
    r6 = trial_rmse(get("fusion").estimate(trial02, "6D"), trial02.opt_quat, trial02.movement)
    assert r6.inclination < 2.0, r6


def test_bad_input_is_rejected(small02):
    from dataclasses import replace

    gyr = small02.gyr.copy()
    gyr[7, 1] = np.nan
    with pytest.raises(DataError, match="imu_gyr"):
        get("fusion").estimate(replace(small02, gyr=gyr), "9D")
    with pytest.raises(SelectionError, match="no variant '3D'"):
        get("fusion").estimate(small02, "3D")
    with pytest.raises(SelectionError, match=r"gain=0.0 is outside"):
        get("fusion").estimate(small02, "9D", gain=0.0)
