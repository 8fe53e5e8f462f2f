"""x-io's Fusion AHRS (Madgwick's revised filter with rejection and recovery) in the Rust core,
transcribed from ``imufusion`` 1.3.3 (``crates/core/src/filters/fusion.rs``): float32, same operation
order, so its quaternions are bit-identical to the library's on the BROAD trials.

Variants: ``9D`` (``FusionAhrsUpdate``) and ``6D`` (``FusionAhrsUpdateNoMagnetometer``, heading
zeroed during the start-up ramp). Inputs are converted as broadbench's former adapter converted
them (rad/s → deg/s, m/s² → g, in float64 before the float32 cast); the sample rate sets the
start-up ramp and the rejection timeout; the earth frame is Fusion's ENU convention, whose
sensor-to-earth quaternion needs no rotation. Fusion starts from the identity.

The fused grid kernel runs every setting on every trial in parallel with the metric accumulated in
the sample loop. :func:`imufusion_reference` calls the library itself sample by sample, kept as the
reference the Rust code is tested against. ``imufusion`` 1.3.3 ignores the ``convention`` argument
of ``AhrsSettings(...)`` (it parses it but never stores it; every other argument works), so the
reference sets every field as an attribute.
"""

from __future__ import annotations

import numpy as np

from broadbench import _core
from broadbench.algorithms.complementary import grid_trials, imu_arrays
from broadbench.algorithms.kalman import settings_array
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
ORDER = tuple(p.name for p in PARAMS)


def fusion(trial, variant: str, params: dict) -> np.ndarray:
    gain, acc_rejection, mag_rejection, timeout = (params[n] for n in ORDER)
    return _core.fusion(*imu_arrays(trial), float(trial.rate), gain, acc_rejection, mag_rejection, timeout, variant)


def fusion_grid(trials, variant: str, settings: list[dict]) -> np.ndarray:
    return _core.fusion_grid(grid_trials(trials), settings_array(settings, ORDER), variant)


# --- imufusion reference -------------------------------------------------------------------------


def imufusion_settings(imufusion, rate: float, params: dict):
    s = imufusion.AhrsSettings()
    s.sample_rate = rate
    s.convention = imufusion.CONVENTION_ENU
    s.gain = params["gain"]
    s.acceleration_rejection = params["acceleration_rejection"]
    s.magnetic_rejection = params["magnetic_rejection"]
    s.rejection_timeout = params["rejection_timeout"]
    return s


def imufusion_reference(trial, variant: str, params: dict) -> np.ndarray:
    """The same filter through ``imufusion`` (its C code called once per sample), (N, 4) sensor-to-ENU."""
    from broadbench.algorithms.adapters._common import require  # the adapters register on import

    imufusion = require("imufusion", "imufusion")
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion_settings(imufusion, trial.rate, params))
    # Given float32 rows, imufusion skips its per-call conversion of each float64 array: the same
    # rounding, done once per trial.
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
        "x-io Fusion AHRS (revised Madgwick filter with rejection and recovery), imufusion 1.3.3 transcribed to Rust",
        fusion,
        PARAMS,
        ("9D", "6D"),
        runs_in="rust",
        version=f"rust-{_core.__version__}/fusion-1",
        grid_kernel=fusion_grid,
        variant_dims={"6D": "6D"},
        source="broadbench_core::filters::fusion",
    )
)
