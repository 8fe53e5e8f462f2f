"""Madgwick and Mahony (Rust core) against an independent transcription of x-io's C code, the
fused lane kernels against the scalar path, the Python API / CLI, and edge cases (one sample,
non-contiguous arrays, huge rates, NaN/Inf).

Tolerances and why:
* Rust ``xio`` vs the float32 Python transcription (tests/xio_reference.py): the same IEEE
  operations in the same order, so the float32 states are identical; after the exact-in-f64
  conversion to ENU and back they agree to 1e-15, far below one float32 ulp (6e-8).
* Lane kernels vs the scalar grid path: trajectories are bit-identical, only the metric differs
  (polynomial atan and refined reciprocal estimates vs libm): 1e-8° for f64 lanes. f32 lanes
  compute the metric in f32 (FMA and 28-bit reciprocal estimates in the vector ISAs, plain ops in
  the scalar one; the reference cast to f32): ``F32_METRIC``, 1e-7 relative (two f32 ulps; seen:
  ≤ 4e-8) + 1e-7°, against the scalar path and against the f64 NumPy metric alike.
* Fused kernel vs trajectory + the NumPy acos/atan metric: the bound for any atan approximation,
  1e-6° on RMSE (a thousandth of the 0.001° results are printed to), plus ``F32_METRIC`` for the
  f32 rounding of the lanes' inputs (the approximation alone, on the same inputs, is tested in
  crates/core/src/simd.rs).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from broadbench import _core
from broadbench.algorithms import get
from broadbench.algorithms.complementary import grid_trials, madgwick_grid, mahony_grid, prepared_trials
from broadbench.cli.main import run
from broadbench.errors import DataError, SelectionError
from broadbench.evaluation import evaluate_grid
from broadbench.frames import quat_mul
from broadbench.metrics import error_angles_numpy, trial_rmse
from conftest import cut
from xio_reference import madgwick_xio, mahony_xio

ENU_TO_NWU = np.array([np.sqrt(0.5), 0.0, 0.0, -np.sqrt(0.5)])
F32_METRIC = {"rtol": 1e-7, "atol": 1e-7}
"""RMSE [°] of an f32-lane metric vs another rounding of it (see the module docstring)."""
ISAS = [isa for isa in ("avx512", "avx2", "portable") if isa != "avx512" or _core.cpu_isa() == "avx512"]


@pytest.fixture(scope="module")
def motion(small):
    # 1400 samples (5 s) of fast translation from just before its motion phase, and the same with
    # exactly-zero magnetometer (6D update) and accelerometer (no correction) samples mixed in.
    t = small.load("16_undisturbed_fast_translation_B")
    start = int(np.argmax(t.movement)) - 200
    plain = cut(t, start, 1400)
    mag, acc = plain.mag.copy(), plain.acc.copy()
    mag[300:700] = 0.0
    acc[800:820] = 0.0
    acc[1000] = 0.0
    return {"9D": plain, "zeros": replace(plain, mag=mag, acc=acc)}


def as_nwu(q_enu):
    return quat_mul(ENU_TO_NWU, q_enu)


def native_q0(trial):
    return as_nwu(np.array(_core.initial_orientation(trial.acc[0], trial.mag[0])))


@pytest.mark.parametrize("case", ["9D", "zeros"])
@pytest.mark.parametrize("variant, factor", [("xio", 1.0), ("fixed", 2.0)])
def test_madgwick_equals_xio_transcription(motion, case, variant, factor):
    t = motion[case]
    want = madgwick_xio(t.gyr, t.acc, t.mag, t.rate, 0.12, native_q0(t), np.float32, factor)
    got = as_nwu(get("madgwick").estimate(t, variant, beta=0.12))
    assert np.abs(got - want).max() < 1e-15


def test_madgwick_fixed64_equals_float64_transcription(motion):
    t = motion["zeros"]
    want = madgwick_xio(t.gyr, t.acc, t.mag, t.rate, 0.3, native_q0(t), np.float64, 2.0)
    got = as_nwu(get("madgwick").estimate(t, "fixed64", beta=0.3))
    # Both float64 with the same operation order; the ENU round trip adds ~1e-16.
    assert np.abs(got - want).max() < 1e-14


@pytest.mark.parametrize("case", ["9D", "zeros"])
@pytest.mark.parametrize("kp, ki", [(0.74, 0.0012), (1.5, 0.0), (0.3, 0.004)])
def test_mahony_equals_xio_transcription(motion, case, kp, ki):
    t = motion[case]
    want = mahony_xio(t.gyr, t.acc, t.mag, t.rate, kp, ki, native_q0(t), np.float32)
    got = as_nwu(get("mahony").estimate(t, "xio", Kp=kp, Ki=ki))
    assert np.abs(got - want).max() < 1e-15


def test_mahony_f64_equals_float64_transcription(motion):
    t = motion["zeros"]
    want = mahony_xio(t.gyr, t.acc, t.mag, t.rate, 0.74, 0.0012, native_q0(t), np.float64)
    got = as_nwu(get("mahony").estimate(t, "f64", Kp=0.74, Ki=0.0012))
    assert np.abs(got - want).max() < 1e-14


def test_f32_and_f64_variants_are_close_but_not_equal(small02):
    a = get("madgwick").estimate(small02, "fixed", beta=0.12)
    b = get("madgwick").estimate(small02, "fixed64", beta=0.12)
    ra, rb = (trial_rmse(q, small02.opt_quat, small02.movement) for q in (a, b))
    # Precision alone: well inside the 0.01° reference tolerance, yet visible.
    assert 0 < abs(ra.total - rb.total) < 0.01


@pytest.fixture(scope="module")
def short_trials(small):
    # Two trials of different lengths (the kernels schedule longest first): 4000 and 2400 samples.
    return [small.load("02_undisturbed_slow_rotation_B"), small.load("32_disturbed_attached_magnet_1cm")]


MADGWICK_SETTINGS = [{"beta": b} for b in np.linspace(0.0, 0.5, 37)]  # not a multiple of any lane width
MAHONY_SETTINGS = [{"Kp": kp, "Ki": ki} for kp in (0.0, 0.4, 1.9) for ki in (0.0, 0.0005, 0.003, 0.02)]
VARIANTS = [("madgwick", madgwick_grid, MADGWICK_SETTINGS, v) for v in ("xio", "fixed", "fixed64")] + [
    ("mahony", mahony_grid, MAHONY_SETTINGS, v) for v in ("xio", "f64")
]


@pytest.mark.parametrize("name, kernel, settings, variant", VARIANTS)
@pytest.mark.parametrize("isa", ISAS)
def test_lane_kernels_equal_scalar_path(short_trials, name, kernel, settings, variant, isa):
    scalar = kernel(short_trials, variant, settings, isa="scalar")
    lanes = kernel(short_trials, variant, settings, isa=isa)
    assert lanes.shape == (len(settings), 2, 3)
    tol = F32_METRIC if variant in ("xio", "fixed") else {"rtol": 0, "atol": 1e-8}
    np.testing.assert_allclose(np.rad2deg(lanes), np.rad2deg(scalar), **tol)


@pytest.mark.parametrize("name, kernel, settings, variant", [VARIANTS[0], VARIANTS[3]])
def test_fused_kernel_equals_trajectory_and_numpy_metric(short_trials, name, kernel, settings, variant):
    fused = np.rad2deg(kernel(short_trials, variant, settings))
    algo = get(name)
    for i in (0, 5, len(settings) - 1):
        for j, t in enumerate(short_trials):
            q = algo.estimate(t, variant, **settings[i])
            use = t.movement & np.isfinite(t.opt_quat).all(axis=1)
            e = error_angles_numpy(q[use], t.opt_quat[use])
            np.testing.assert_allclose(
                fused[i, j], np.rad2deg(np.sqrt(np.mean(e**2, axis=0))), rtol=F32_METRIC["rtol"], atol=1e-6
            )


def test_evaluate_grid_mahony_product_order(short_trials):
    kp, ki = [0.5, 1.0], [0.0, 0.001, 0.002]
    g = evaluate_grid(short_trials, "mahony", {"Kp": kp, "Ki": ki}, variant="xio")
    assert g.rmse_deg.shape == (6, 2, 3) and g.settings[1] == {"Kp": 0.5, "Ki": 0.001}
    t = short_trials[1]
    r = trial_rmse(get("mahony").estimate(t, "xio", Kp=1.0, Ki=0.002), t.opt_quat, t.movement)
    np.testing.assert_allclose(g.rmse_deg[5, 1], [r.total, r.heading, r.inclination], **F32_METRIC)


def test_grid_of_one_setting_equals_row_of_larger_grid(short_trials):
    one = madgwick_grid(short_trials, "xio", [{"beta": 0.12}])
    many = madgwick_grid(short_trials, "xio", [{"beta": b} for b in (0.05, 0.12, 0.2)])
    assert one.shape == (1, 2, 3)
    np.testing.assert_array_equal(one[0], many[1])


def test_prepared_trials_equal_arrays_and_serve_both_filters(short_trials):
    """One conversion (``PreparedTrials``) for every chunk and both float32 filters gives the same bits
    as converting the arrays in each call; a handle of the other precision is refused."""
    arrays = grid_trials(short_trials)
    handle = _core.PreparedTrials(arrays, "float32")
    assert len(handle) == 2 and handle.precision == "float32"
    beta = np.array([0.05, 0.12, 0.2])
    np.testing.assert_array_equal(_core.madgwick_grid(handle, beta), _core.madgwick_grid(arrays, beta))
    kp, ki = np.array([0.5, 0.74]), np.array([0.0, 0.0012])
    np.testing.assert_array_equal(_core.mahony_grid(handle, kp, ki), _core.mahony_grid(arrays, kp, ki))
    # The search's chunks pass new lists of the same trials: one conversion serves them all.
    assert prepared_trials(short_trials, "float32") is prepared_trials(list(short_trials), "float32")
    with pytest.raises(ValueError, match="prepared in float32, this variant runs in float64"):
        _core.mahony_grid(handle, kp, ki, variant="f64")


def test_grid_of_100000_settings(small02):
    t = cut(small02, int(np.argmax(small02.movement)) - 10, 40)
    assert t.movement.any() and not t.movement.all()
    gains = np.linspace(0.0, 3.0, 100_000)
    g = mahony_grid([t], "xio", [{"Kp": k, "Ki": 0.001} for k in gains])
    assert g.shape == (100_000, 1, 3) and np.isfinite(g).all()
    for i in (0, 31_337, 99_999):
        r = trial_rmse(get("mahony").estimate(t, "xio", Kp=gains[i], Ki=0.001), t.opt_quat, t.movement)
        np.testing.assert_allclose(np.rad2deg(g[i, 0]), [r.total, r.heading, r.inclination], **F32_METRIC)


def test_one_sample_trial(small02):
    t = cut(small02, 2000, 1)
    for name, params in (("madgwick", {"beta": 0.1}), ("mahony", {"Kp": 0.5})):
        q = get(name).estimate(t, **params)
        assert q.shape == (1, 4) and abs(np.linalg.norm(q[0]) - 1) < 1e-6
    g = madgwick_grid([t, cut(small02, 0, 1)], "xio", [{"beta": 0.1}])
    # The first sample counts (movement, valid reference) only in the motion phase.
    assert g.shape == (1, 2, 3) and np.isfinite(g[0, 0]).all() == bool(t.movement[0])


def test_non_contiguous_arrays_give_the_same_result(motion):
    t = motion["9D"]
    strided = replace(
        t, gyr=np.asfortranarray(t.gyr), acc=np.repeat(t.acc, 2, axis=0)[::2], mag=t.mag.astype(np.float32)
    )
    assert not strided.gyr.flags.c_contiguous and not strided.acc.flags.c_contiguous
    np.testing.assert_array_equal(
        get("madgwick").estimate(strided, beta=0.1),
        get("madgwick").estimate(replace(t, mag=t.mag.astype(np.float32).astype(float)), beta=0.1),
    )
    g = madgwick_grid([strided], "xio", [{"beta": 0.1}])
    assert np.isfinite(g).all()


def test_very_large_rate_keeps_unit_quaternions(motion):
    t = replace(motion["zeros"], rate=1e9)
    for name in ("madgwick", "mahony"):
        q = get(name).estimate(t)
        assert np.isfinite(q).all() and np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-6


@pytest.mark.parametrize("field, value", [("gyr", np.nan), ("acc", np.inf), ("mag", -np.inf)])
def test_non_finite_input_is_a_data_error_before_running(motion, field, value):
    t = motion["9D"]
    bad = getattr(t, field).copy()
    bad[123, 1] = value
    t = replace(t, **{field: bad})
    with pytest.raises(DataError, match=f"imu_{field}.*NaN/Inf at sample 123"):
        get("madgwick").estimate(t)
    with pytest.raises(DataError, match="sample 123"):
        mahony_grid([t], "xio", [{"Kp": 0.5, "Ki": 0.0}])
    # evaluate_grid marks the cell failed with that one-line reason instead of raising.
    g = evaluate_grid([t], "mahony", {"Kp": [0.5], "Ki": [0.0]})
    assert np.isnan(g.rmse_deg).all() and "sample 123" in g.reasons[(0, 0)]
    # The binding checks too, for callers that bypass the wrapper.
    with pytest.raises(ValueError, match=f"{field}: non-finite value .* at sample 123"):
        _core.madgwick(t.gyr, t.acc, t.mag, t.rate, 0.1)


def test_bad_parameters_and_variants_are_selection_errors(small02):
    with pytest.raises(SelectionError, match=r"beta=-0.1"):
        get("madgwick").estimate(small02, beta=-0.1)
    with pytest.raises(SelectionError, match="no variant 'f64'"):
        get("madgwick").estimate(small02, "f64")
    with pytest.raises(SelectionError, match="no parameter 'beta'"):
        get("mahony").estimate(small02, beta=0.1)
    with pytest.raises(ValueError, match="expected xio, fixed or fixed64"):
        _core.madgwick(small02.gyr, small02.acc, small02.mag, small02.rate, 0.1, "float")


def test_registry_declares_params_and_paper_grids():
    m, h = get("madgwick"), get("mahony")
    assert m.variants == ("xio", "fixed", "fixed64") and m.default_variant == "xio"
    assert h.variants == ("xio", "f64") and m.grid_kernel is not None and h.grid_kernel is not None
    beta, kp, ki = m.param("beta"), h.param("Kp"), h.param("Ki")
    assert (beta.unit, beta.default, len(beta.paper_grid)) == ("rad/s", 0.1, 30)
    assert len(kp.paper_grid) * len(ki.paper_grid) == 4100
    assert beta.paper_grid[11] == 0.12 and 0.74 in kp.paper_grid and 0.0012 in ki.paper_grid


def test_cli_eval_madgwick_json(capsys):
    assert run(["eval", "madgwick", "--param", "beta=0.12", "--variant", "xio", "--trials", "2,16", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["label"] == "madgwick:xio" and doc["params"] == {"beta": 0.12} and doc["n_trials"] == 2
    assert set(doc["mean"]) == {"total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"}
    assert all(0 < v < 5 for r in doc["trials"].values() for v in r.values())


@pytest.mark.dataset
def test_readme_algorithms_example_runs(capsys):
    from docs_support import DOCS, markdown_section

    page = DOCS / "algorithms.md"
    section = markdown_section(page, "Algorithms")
    code = section.split("```python", 1)[1].split("```", 1)[0]
    exec(compile(code, str(page), "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("Rmse(total=1.4968") and out[1] == "(6, 2, 3)"
