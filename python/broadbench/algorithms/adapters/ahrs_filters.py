"""Filters of the ``ahrs`` package (PyPI ``ahrs``, pure Python; most are slow, ~50–150 µs per sample).

``ahrs`` takes SI units (rad/s, m/s², magnetometer any unit) but its frames and signs differ from
filter to filter, whatever the docstrings say; each entry of ``_FILTERS`` states what the filter
really does, established on BROAD trials (``tests/test_adapters.py`` re-checks it):

* Madgwick, AQUA: physical accelerometer (+g up at rest); the magnetic reference
  is built from the data, which puts x along magnetic north: the earth frame is **NWU**.
  AQUA returns the *earth-to-sensor* quaternion, so the adapter conjugates it.
* Mahony: physical accelerometer, output sensor-to-**ENU**.
* EKF (``frame='NED'``): expects the accelerometer with the **opposite sign** (gravity, not
  specific force: ``a_ref = [0, 0, 1]`` in NED) and a magnetic dip angle; output sensor-to-NED.
  Its ``frame='ENU'`` mode does not converge on BROAD with either sign and is not offered.

Not offered: FKF (0.4.0; its quaternion norm drifts far from 1, see GUO in ``kalman.py``) and
Complementary (its inclination error grows to ~14° RMSE on trial 02, a slow rotation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from broadbench.algorithms.adapters._common import adapter_version, require
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm, Param
from broadbench.frames import EarthFrame, earth_frame_to_enu, quat_conj


@dataclass(frozen=True)
class _Filter:
    cls: str
    frame: EarthFrame
    acc_sign: float
    conjugate: bool
    kwargs: Callable[[dict], dict]
    params: tuple[Param, ...]
    variants: tuple[str, ...]
    slow: bool
    description: str


_FILTERS = {
    "madgwick": _Filter(
        "Madgwick",
        EarthFrame.NWU,
        1.0,
        False,
        lambda p: {"gain": p["gain"]},
        (Param("gain", 0.041, "", (1e-4, 10.0), "log", doc="β; ahrs default 0.041 (9D), 0.033 (6D)"),),
        ("9D", "6D"),
        True,
        "Madgwick's gradient-descent filter",
    ),
    "mahony": _Filter(
        "Mahony",
        EarthFrame.ENU,
        1.0,
        False,
        lambda p: {"k_P": p["k_P"], "k_I": p["k_I"]},
        (
            Param("k_P", 1.0, "", (1e-3, 100.0), "log", doc="proportional gain; ahrs default 1.0"),
            Param("k_I", 0.3, "", (0.0, 10.0), doc="integral (bias) gain; ahrs default 0.3"),
        ),
        ("9D", "6D"),
        True,
        "Mahony's nonlinear complementary filter",
    ),
    "ekf": _Filter(
        "EKF",
        EarthFrame.NED,
        -1.0,
        False,
        lambda p: {
            "frame": "NED",
            "magnetic_ref": p["dip"],
            "noises": [p["sigma_gyr"] ** 2, p["sigma_acc"] ** 2, p["sigma_mag"] ** 2],
        },
        (
            Param("sigma_gyr", 0.3, "rad/s", (1e-6, 100.0), "log", doc="gyroscope noise std; ahrs default 0.3"),
            Param(
                "sigma_acc", 0.5, "", (1e-6, 100.0), "log", doc="normalised accelerometer noise std; ahrs default 0.5"
            ),
            Param(
                "sigma_mag", 0.8, "", (1e-6, 100.0), "log", doc="normalised magnetometer noise std; ahrs default 0.8"
            ),
            Param(
                "dip",
                69.5,
                "deg",
                (-90.0, 90.0),
                doc="magnetic dip angle of the reference field; 69.5° is the mean measured on BROAD trial 02",
            ),
        ),
        ("9D",),
        True,
        "extended Kalman filter on the quaternion",
    ),
    "aqua": _Filter(
        "AQUA",
        EarthFrame.NWU,
        1.0,
        True,
        lambda p: {"alpha": p["alpha"], "beta": p["beta"]},
        (
            Param("alpha", 0.01, "", (1e-4, 1.0), "log", doc="accelerometer interpolation gain; ahrs default 0.01"),
            Param("beta", 0.01, "", (1e-4, 1.0), "log", doc="magnetometer interpolation gain; ahrs default 0.01"),
        ),
        ("9D",),
        True,
        "algebraic quaternion algorithm (Valenti et al.)",
    ),
}


def raw_estimate(key: str, trial, variant: str, params: dict) -> np.ndarray:
    """The library's own output, in its own frame (what a user calling ``ahrs`` directly gets)."""
    spec = _FILTERS[key]
    filters = require("ahrs.filters", "ahrs")
    mag = trial.mag if variant == "9D" else None
    f = getattr(filters, spec.cls)(
        gyr=trial.gyr, acc=spec.acc_sign * trial.acc, mag=mag, frequency=trial.rate, **spec.kwargs(params)
    )
    return np.asarray(f.Q, dtype=np.float64)


def to_enu(key: str, q: np.ndarray) -> np.ndarray:
    spec = _FILTERS[key]
    return earth_frame_to_enu(quat_conj(q) if spec.conjugate else q, spec.frame)


def _estimator(key: str) -> Callable:
    def estimate(trial, variant: str, params: dict) -> np.ndarray:
        return to_enu(key, raw_estimate(key, trial, variant, params))

    return estimate


for _key, _spec in _FILTERS.items():
    register(
        Algorithm(
            f"ahrs-{_key}",
            f"{_spec.description} (ahrs package; earth frame {_spec.frame.value.upper()}"
            f"{', accelerometer sign flipped' if _spec.acc_sign < 0 else ''})",
            _estimator(_key),
            _spec.params,
            _spec.variants,
            runs_in="python",
            version=adapter_version("ahrs", 1),
            variant_dims={"6D": "6D"} if "6D" in _spec.variants else {},
            slow=_spec.slow,
            source=f"ahrs.filters.{_spec.cls}",
        )
    )
