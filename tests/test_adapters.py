"""Adapters convert units and frames at the boundary: each equals calling its library directly
(plus the stated conversion), and the conversion is right because the error against BROAD's
ground truth is small on real trials. A wrong frame costs ≥ 45° (a quarter turn about the vertical
for NWU vs ENU, a half turn for NED), so the thresholds below (a few degrees, ~2–4× what the
filters reach) cannot pass with a wrong conversion."""

from __future__ import annotations

import ahrs.filters
import numpy as np
import pytest
import riann
import vqf

from broadbench.algorithms import get
from broadbench.algorithms.adapters import ahrs_filters, riann_nn
from broadbench.algorithms.adapters._common import require
from broadbench.errors import SelectionError
from broadbench.frames import EarthFrame, quat_conj
from broadbench.metrics import trial_rmse


def rmse(q, trial):
    return trial_rmse(q, trial.opt_quat, trial.movement)


@pytest.fixture(scope="module")
def trial24(dataset):
    return dataset.load("24_disturbed_tapping_A")


# --- vqf -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "variant, key, kwargs",
    [
        ("9D", "quat9D", {}),
        ("6D", "quat6D", {}),
        ("9D-no-rest-bias", "quat9D", {"restBiasEstEnabled": False}),
        ("9D-no-mag-rejection", "quat9D", {"magDistRejectionEnabled": False}),
        ("6D-no-motion-bias", "quat6D", {"motionBiasEstEnabled": False}),
    ],
)
def test_vqf_equals_the_library(small02, variant, key, kwargs):
    mag = small02.mag if key == "quat9D" else None
    direct = vqf.VQF(1 / small02.rate, tauAcc=1.5, tauMag=20.0, **kwargs).updateBatch(small02.gyr, small02.acc, mag)[
        key
    ]
    np.testing.assert_array_equal(get("vqf").estimate(small02, variant, tauAcc=1.5, tauMag=20.0), direct)


def test_vqf_basic_and_offline_equal_the_library(small02):
    ts = 1 / small02.rate
    basic = vqf.BasicVQF(ts).updateBatch(small02.gyr, small02.acc, small02.mag)["quat9D"]
    np.testing.assert_array_equal(get("vqf-basic").estimate(small02, "9D"), basic)
    offline = vqf.offlineVQF(small02.gyr, small02.acc, None, ts, {"tauAcc": 2.0})["quat6D"]
    np.testing.assert_array_equal(get("vqf-offline").estimate(small02, "6D", tauAcc=2.0), offline)


def test_vqf_error_is_plausible_on_real_trials(trial02, trial24):
    # Measured: trial 02 1.38° total (0.43° incl.), trial 24 (tapping) a few degrees.
    for trial in (trial02, trial24):
        r = rmse(get("vqf").estimate(trial, "9D"), trial)
        assert r.total < 5.0 and r.inclination < 2.0, (trial.name, r)
        r6 = rmse(get("vqf").estimate(trial, "6D"), trial)
        assert r6.inclination < 2.0, (trial.name, r6)


def test_six_d_variants_are_flagged():
    algo = get("vqf")
    assert algo.heading_meaningless("6D") and algo.heading_meaningless("6D-no-rest-bias")
    assert not algo.heading_meaningless("9D") and not algo.heading_meaningless()
    assert get("riann").heading_meaningless()
    assert not get(
        "strapdown"
    ).heading_meaningless()  # gyro-only from the true start: heading drifts but means something


# --- ahrs ----------------------------------------------------------------------------------------

AHRS_CASES = [("madgwick", "9D"), ("madgwick", "6D"), ("mahony", "9D"), ("mahony", "6D"), ("ekf", "9D"), ("aqua", "9D")]


@pytest.mark.parametrize("key, variant", AHRS_CASES)
def test_ahrs_adapters_convert_the_library_output(small02, key, variant):
    filters = ahrs.filters
    spec = ahrs_filters._FILTERS[key]
    params = {p.name: p.default for p in spec.params}
    direct = getattr(filters, spec.cls)(
        gyr=small02.gyr,
        acc=spec.acc_sign * small02.acc,
        mag=small02.mag if variant == "9D" else None,
        frequency=small02.rate,
        **spec.kwargs(params),
    ).Q
    q = get(f"ahrs-{key}").estimate(small02, variant)
    np.testing.assert_allclose(q, ahrs_filters.to_enu(key, direct), atol=1e-12)
    r = rmse(q, small02)
    assert r.inclination < 3.0, r  # measured 0.2–0.8°
    if variant == "9D":
        assert r.total < 5.0, r  # measured 0.6–2.1°
        # The stated frame matters: the library output taken as ENU is ≥ 45° off (90° NWU, 180° NED).
        if spec.frame is not EarthFrame.ENU:
            as_if_enu = quat_conj(direct) if spec.conjugate else direct
            assert rmse(as_if_enu, small02).total > 45.0


# --- riann ---------------------------------------------------------------------------------------


def test_riann_equals_the_packaged_model_and_tracks_inclination(trial02):
    direct = riann.RIANN(riann_nn.model_path()).predict(trial02.acc, trial02.gyr, trial02.rate)
    q = get("riann").estimate(trial02)
    np.testing.assert_allclose(q, direct, atol=1e-6)  # float32 output renormalised in float64
    assert rmse(q, trial02).inclination < 2.0  # measured 0.63°


# --- failure modes -------------------------------------------------------------------------------


def test_missing_library_is_a_one_line_error():
    with pytest.raises(SelectionError, match=r"needs the Python package 'no-such-dist'.*pip install no-such-dist"):
        require("no_such_module_xyz", "no-such-dist")


def test_bad_parameter_is_rejected_before_running(trial02):
    with pytest.raises(SelectionError, match=r"tauAcc=-1.0 is outside"):
        get("vqf").estimate(trial02, "9D", tauAcc=-1.0)
    with pytest.raises(SelectionError, match="no variant '12D'"):
        get("vqf").estimate(trial02, "12D")
