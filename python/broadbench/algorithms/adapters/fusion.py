"""x-io Fusion (Madgwick's revised AHRS, PyPI ``imufusion``).

Convention of ``imufusion``: gyroscope in deg/s, accelerometer in g, magnetometer any calibrated
unit; the earth frame is a setting (NWU by default) and the quaternion ``[w, x, y, z]`` is
sensor-to-earth. The adapter converts rad/s → deg/s and m/s² → g at the input, passes the
sample rate (used by the start-up gain ramp and the rejection timeout) and selects ENU so the
output needs no rotation.

imufusion 1.3.3 ignores the ``convention`` argument of ``AhrsSettings(...)`` (it parses it but
never stores it; every other argument works), so the adapter sets every field as an attribute.
"""

from __future__ import annotations

import numpy as np

from broadbench.algorithms.adapters._common import adapter_version, require
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm, Param

STANDARD_GRAVITY = 9.80665  # m/s² per g

PARAMS = (
    Param("gain", 0.5, "", (1e-3, 50.0), "log", doc="feedback gain after the 3 s start-up ramp; imufusion default 0.5"),
    Param(
        "acceleration_rejection",
        10.0,
        "deg",
        (0.0, 180.0),
        doc="accelerometer ignored while its inclination error exceeds this; 0 disables (imufusion's "
        "AhrsSettings() default), 10 is Fusion's recommendation",
    ),
    Param(
        "magnetic_rejection",
        10.0,
        "deg",
        (0.0, 180.0),
        doc="magnetometer ignored while its heading error exceeds this; 0 disables (AhrsSettings() default), "
        "10 is Fusion's recommendation; unused by 6D",
    ),
    Param(
        "rejection_timeout",
        5.0,
        "s",
        (0.0, 600.0),
        doc="longest rejection before recovery forces the sensor back in (seconds: checked against imufusion "
        "1.3.3 at 100 Hz); 0 disables rejection",
    ),
)


def settings(fusion, rate: float, params: dict):
    s = fusion.AhrsSettings()
    s.sample_rate = rate
    s.convention = fusion.CONVENTION_ENU
    s.gain = params["gain"]
    s.acceleration_rejection = params["acceleration_rejection"]
    s.magnetic_rejection = params["magnetic_rejection"]
    s.rejection_timeout = params["rejection_timeout"]
    return s


def estimate(trial, variant: str, params: dict) -> np.ndarray:
    fusion = require("imufusion", "imufusion")
    ahrs = fusion.Ahrs()
    ahrs.set_settings(settings(fusion, trial.rate, params))
    # Fusion computes in C float: given float32 rows, imufusion skips its per-call conversion of each
    # float64 array, the same rounding done once per trial (identical output, ~1.7x faster a sample).
    gyr = np.rad2deg(trial.gyr).astype(np.float32)
    acc = (trial.acc / STANDARD_GRAVITY).astype(np.float32)
    get_quaternion = ahrs.get_quaternion
    if variant == "9D":
        update = ahrs.update
        rows = [
            (update(g, a, m), get_quaternion())[1]
            for g, a, m in zip(gyr, acc, trial.mag.astype(np.float32), strict=True)
        ]
    else:
        update_6d = ahrs.update_no_magnetometer
        rows = [(update_6d(g, a), get_quaternion())[1] for g, a in zip(gyr, acc, strict=True)]
    return np.array(rows, dtype=float).reshape(trial.n_samples, 4)


register(
    Algorithm(
        "fusion",
        "x-io Fusion AHRS (revised Madgwick filter with rejection and recovery; imufusion)",
        estimate,
        PARAMS,
        ("9D", "6D"),
        runs_in="python",
        version=adapter_version("imufusion", 1),
        variant_dims={"6D": "6D"},
        source="imufusion.Ahrs",
    )
)
