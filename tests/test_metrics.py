"""The paper's error metrics: analytic cases, properties, and three implementations agreeing.

Implementations: the Rust kernel (atan2 form), the NumPy reference (the paper's acos/atan formulas)
and scipy's Rotation (total angle only). Tolerance 1e-6 rad between them: acos of a float near 1
loses about half its digits (√eps ≈ 1.5e-8), far below what any benchmark number shows.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from broadbench.frames import quat_from_axis_angle, quat_mul
from broadbench.metrics import Metric, error_angles, trial_rmse

IMPLS = ["rust", "numpy"]
TOL = 1e-6

unit_quats = (
    arrays(np.float64, (8, 4), elements=st.floats(-1, 1, allow_nan=False))
    .filter(lambda a: (np.linalg.norm(a, axis=1) > 1e-3).all())
    .map(lambda a: a / np.linalg.norm(a, axis=1, keepdims=True))
)
angles = st.floats(0.0, np.pi - 1e-6)


@pytest.mark.parametrize("impl", IMPLS)
@given(q=unit_quats, r=unit_quats)
@settings(max_examples=60, deadline=None)
def test_sign_invariance_and_bounds(impl, q, r):
    e = error_angles(q, r, impl=impl)
    for other in (error_angles(-q, r, impl=impl), error_angles(q, -r, impl=impl)):
        np.testing.assert_allclose(other, e, atol=TOL)
    total, heading, incl = e.T
    assert (np.maximum(heading, incl) <= total + TOL).all()
    assert (total <= heading + incl + TOL).all()
    assert ((0 <= e) & (e <= np.pi + TOL)).all()


@pytest.mark.parametrize("impl", IMPLS)
@given(angle=angles, r=unit_quats)
@settings(max_examples=40, deadline=None)
def test_vertical_rotation_is_pure_heading(impl, angle, r):
    q = quat_mul(quat_from_axis_angle([0, 0, 1], angle), r)  # rotated in the earth frame
    total, heading, incl = error_angles(q, r, impl=impl).T
    np.testing.assert_allclose(total, angle, atol=TOL)
    np.testing.assert_allclose(heading, angle, atol=TOL)
    np.testing.assert_allclose(incl, 0.0, atol=TOL)


@pytest.mark.parametrize("impl", IMPLS)
@given(angle=angles, direction=st.floats(0, 2 * np.pi), r=unit_quats)
@settings(max_examples=40, deadline=None)
def test_horizontal_rotation_has_no_heading_error(impl, angle, direction, r):
    q = quat_mul(quat_from_axis_angle([np.cos(direction), np.sin(direction), 0], angle), r)
    _total, heading, incl = error_angles(q, r, impl=impl).T
    np.testing.assert_allclose(heading, 0.0, atol=TOL)
    np.testing.assert_allclose(incl, angle, atol=TOL)


@given(q=unit_quats, r=unit_quats)
@settings(max_examples=60, deadline=None)
def test_rust_matches_numpy_reference_and_scipy(q, r):
    fast = error_angles(q, r, impl="rust")
    np.testing.assert_allclose(fast, error_angles(q, r, impl="numpy"), atol=TOL)
    rel = Rotation.from_quat(np.roll(q, -1, axis=1)) * Rotation.from_quat(np.roll(r, -1, axis=1)).inv()
    np.testing.assert_allclose(fast[:, 0], rel.magnitude(), atol=TOL)


def test_w_zero_heading_is_half_turn():
    q = np.array([[0.0, 0.0, 0.0, 1.0]])
    ref = np.array([[1.0, 0.0, 0.0, 0.0]])
    for impl in IMPLS:
        np.testing.assert_allclose(error_angles(q, ref, impl=impl)[0], [np.pi, np.pi, 0.0], atol=TOL)


def test_atan2_form_is_accurate_near_zero_error():
    """A 1e-9 rad error: the acos formula returns 0 or ~2e-8; the kernel keeps the digits."""
    q = quat_from_axis_angle([1, 0, 0], 1e-9)[None]
    ref = np.array([[1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(error_angles(q, ref)[0], [1e-9, 0.0, 1e-9], rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("impl, tol_deg", [("rust", 1e-9), ("numpy", 1e-5)])
def test_trial_rmse_on_real_trial(impl, tol_deg, small02):
    """A constant 3° heading offset on ground truth gives exactly 3° total and heading RMSE.

    The acos formula of the reference turns the ~1e-7 norm deviations of BROAD's quaternions into
    ~1e-6° of spurious inclination; the atan2 kernel stays at rounding level.
    """
    off = quat_from_axis_angle([0, 0, 1], np.deg2rad(3.0))
    est = quat_mul(off, np.nan_to_num(small02.opt_quat, nan=0.0) + np.isnan(small02.opt_quat[:, :1]) * [1, 0, 0, 0])
    r = trial_rmse(est, small02.opt_quat, small02.movement, impl=impl)
    assert r[Metric.TOTAL] == pytest.approx(3.0, abs=tol_deg)
    assert r.heading == pytest.approx(3.0, abs=tol_deg) and r.inclination == pytest.approx(0.0, abs=tol_deg)


def test_rmse_ignores_rest_and_nan_reference():
    ref = np.tile([1.0, 0, 0, 0], (4, 1))
    ref[3] = np.nan
    est = np.stack([quat_from_axis_angle([0, 0, 1], a) for a in (0.1, 0.3, 2.0, 1.0)])
    movement = np.array([True, True, False, True])
    for impl in IMPLS:
        r = trial_rmse(est, ref, movement, impl=impl)
        assert r.total == pytest.approx(np.rad2deg(np.sqrt((0.1**2 + 0.3**2) / 2)), rel=1e-9)


def test_rust_kernel_rejects_bad_shapes():
    with pytest.raises(Exception, match=r"expected \(N, 4\)"):
        error_angles(np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(Exception, match="samples"):
        trial_rmse(np.zeros((3, 4)), np.zeros((3, 4)), np.ones(2, bool))
