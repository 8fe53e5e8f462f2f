"""GUO and LIG (Rust core) against their NumPy references, the fused grid against single runs, and
the filters' defining properties.

Tolerances: the Rust and NumPy code perform the same operations in a different order, so they
agree to rounding (~1e-15 per step); 1e-9 over thousands of samples leaves room for the
accumulation without hiding a wrong formula (which shows up at 1e-3 and more)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from broadbench import _core
from broadbench.algorithms import get
from broadbench.algorithms.kalman import GUO_ORDER, LIG_ORDER, guo_measurement, guo_numpy, guo_xi, lig_numpy
from broadbench.errors import SelectionError
from broadbench.evaluation import evaluate_grid
from broadbench.frames import quat_conj, quat_rotate
from broadbench.metrics import error_angles_numpy, trial_rmse
from conftest import cut

GUO_SETTING = {"sigma_gyr": 0.02, "sigma_acc": 0.05, "sigma_mag": 0.2}
LIG_SETTING = {
    "c_a": 0.7,
    "c_b": 0.995,
    "sigma_gyr": 0.01,
    "sigma_acc": 0.3,
    "sigma_mag": 1.0,
    "sigma_lin": 0.4,
    "sigma_dist": 0.3,
}


@pytest.fixture(scope="module")
def slices(small):
    # A slow rotation and a magnet trial (disturbed field), 2500 and 2400 samples (~9 s).
    return [
        cut(small.load(name), 0, 2500)
        for name in ("02_undisturbed_slow_rotation_B", "32_disturbed_attached_magnet_1cm")
    ]


def test_guo_equals_numpy_reference(slices):
    for t in slices:
        q0 = _core.initial_orientation(t.acc[0], t.mag[0])
        ref = guo_numpy(t.gyr, t.acc, t.mag, t.rate, q0, *(GUO_SETTING[n] for n in GUO_ORDER))
        np.testing.assert_allclose(get("guo").estimate(t, **GUO_SETTING), ref, atol=1e-9, rtol=0)


def test_lig_equals_numpy_reference(slices):
    for t in slices:
        q0 = _core.initial_orientation(t.acc[0], t.mag[0])
        ref = lig_numpy(t.gyr, t.acc, t.mag, t.rate, q0, *(LIG_SETTING[n] for n in LIG_ORDER))
        np.testing.assert_allclose(get("lig").estimate(t, **LIG_SETTING), ref, atol=1e-9, rtol=0)


@pytest.mark.parametrize("name, setting", [("guo", GUO_SETTING), ("lig", LIG_SETTING)])
def test_fused_grid_equals_single_runs(slices, name, setting):
    other = {k: v * 2 for k, v in setting.items() if k.startswith("sigma")}
    grid = evaluate_grid(slices, name, [setting, {**setting, **other}])
    for i, s in enumerate(grid.settings):
        for j, t in enumerate(slices):
            r = trial_rmse(get(name).estimate(t, **s), t.opt_quat, t.movement)
            np.testing.assert_allclose(grid.rmse_deg[i, j], [r.total, r.heading, r.inclination], atol=1e-9)


def test_grid_kernels_give_the_same_numbers_on_one_thread(slices):
    from broadbench.algorithms.kalman import kernel_trials

    for kernel, setting, order in ((_core.guo_grid, GUO_SETTING, GUO_ORDER), (_core.lig_grid, LIG_SETTING, LIG_ORDER)):
        settings_array = np.array([[setting[n] for n in order]])
        np.testing.assert_array_equal(
            kernel(kernel_trials(slices), settings_array, threads=1), kernel(kernel_trials(slices), settings_array)
        )


def test_lig_depends_only_on_noise_ratios(slices):
    # Documented invariance (P₀ is built from the same σ): a common scale of every σ changes nothing.
    scaled = {k: v * 7.0 if k.startswith("sigma") else v for k, v in LIG_SETTING.items()}
    grid = evaluate_grid(slices, "lig", [LIG_SETTING, scaled])
    np.testing.assert_allclose(grid.rmse_deg[0], grid.rmse_deg[1], atol=1e-8)
    assert not np.allclose(
        evaluate_grid(slices, "lig", [{**LIG_SETTING, "sigma_acc": 3.0}]).rmse_deg[0], grid.rmse_deg[0], atol=1e-3
    )  # while a single σ does matter


@pytest.mark.parametrize("name, setting", [("guo", GUO_SETTING), ("lig", LIG_SETTING)])
def test_real_trial_output_is_unit_and_plausible(small02, name, setting):
    q = get(name).estimate(small02, **setting)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    r = trial_rmse(q, small02.opt_quat, small02.movement)
    assert r.total < 6.0 and r.inclination < 4.0, r  # slow rotation, undisturbed: a few degrees at most


unit_quats = (
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: np.asarray(v) / np.linalg.norm(v))
)


@settings(max_examples=200, deadline=None)
@given(unit_quats)
def test_xi_maps_onto_the_tangent_space(q):
    xi = guo_xi(q)
    np.testing.assert_allclose(xi @ xi.T, np.eye(4) - np.outer(q, q), atol=1e-12)
    np.testing.assert_allclose(xi.T @ xi, np.eye(3), atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(unit_quats, st.floats(-80, 80))
def test_measurement_quaternion_is_exact_for_any_dip(q, dip_deg):
    # Sensors that see gravity and a field of any dip: the dynamic reference needs no dip angle.
    field = 45.0 * np.array([0.0, np.cos(np.radians(dip_deg)), -np.sin(np.radians(dip_deg))])
    acc, mag = quat_rotate(quat_conj(q), [0.0, 0.0, 9.81]), quat_rotate(quat_conj(q), field)
    qy, _ = guo_measurement(acc, mag, q)
    assert error_angles_numpy(qy[None], q[None])[0, 0] < 1e-6
    assert qy @ q > 0


def test_ahrs_fkf_is_not_a_usable_cross_check(small02):
    # What the module docstring says about ahrs 0.4.0's FKF: its output norm shrinks towards ¼.
    import ahrs.filters

    t = cut(small02, 0, 2000)
    fkf = ahrs.filters.FKF(gyr=t.gyr, acc=t.acc, mag=t.mag, frequency=t.rate).Q
    assert abs(np.linalg.norm(fkf[-1]) - 0.25) < 0.05
    assert np.allclose(np.linalg.norm(get("guo").estimate(t), axis=1), 1.0)


def test_bad_input_is_rejected(small02):
    with pytest.raises(SelectionError, match=r"c_a=1.0 is outside"):
        get("lig").estimate(small02, c_a=1.0)
    with pytest.raises(ValueError, match="sigma_acc=0: must be finite and > 0"):
        _core.guo(small02.gyr, small02.acc, small02.mag, small02.rate, 0.01, 0.0, 0.01)
    with pytest.raises(ValueError, match=r"settings: has shape \(1, 2\), expected \(N, 3\)"):
        _core.guo_grid([], np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"gyr: has shape"):
        _core.lig(small02.gyr[:, :2].copy(), small02.acc, small02.mag, small02.rate, *LIG_SETTING.values())


def test_present_trials_reproduce_the_papers_ordering(dataset):
    # Paper (39 trials): C (LIG) 3.98 < A (Madgwick, β=0.12) 4.96 by ~1°, D (GUO) ≈ B (Mahony, Kp=0.74,
    # Ki=0.0012) 7.49. On the present trials the subset differs, so: LIG at least 0.5° below Madgwick,
    # GUO within 1.5° of Mahony (measured: 3.78 < 4.89, 8.82 vs 8.18).
    from broadbench.evaluation import evaluate_algorithm

    trials = dataset.trials(None)
    total = {
        name: evaluate_algorithm(trials, name, variant, **p).mean.total
        for name, variant, p in [
            ("lig", None, {}),
            ("guo", None, {}),
            ("madgwick", "xio", {"beta": 0.12}),
            ("mahony", "xio", {"Kp": 0.74, "Ki": 0.0012}),
        ]
    }
    assert total["lig"] < total["madgwick"] - 0.5, total
    assert abs(total["guo"] - total["mahony"]) < 1.5, total
