"""VQF (Laidig & Seel 2023, PyPI ``vqf``): the full filter, BasicVQF and the offline variant.

Convention of ``vqf``: gyroscope rad/s, accelerometer m/s², magnetometer any unit (µT passed as
is); quaternions ``[w, x, y, z]`` sensor-to-ENU — broadbench's own, so no conversion is needed
(``tests/test_adapters.py`` checks that on real trials). Its 6D output has an arbitrary heading.

Variants: ``9D`` and ``6D``, and the full filter's feature switches turned off one at a time
(``-no-motion-bias``, ``-no-rest-bias``, ``-no-mag-rejection``; the last only for 9D).
"""

from __future__ import annotations

import numpy as np

from broadbench.algorithms.adapters._common import adapter_version, require
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm, Param

_SWITCHES = {
    "no-motion-bias": "motionBiasEstEnabled",
    "no-rest-bias": "restBiasEstEnabled",
    "no-mag-rejection": "magDistRejectionEnabled",
}
FULL_VARIANTS = (
    "9D",
    "6D",
    *(f"9D-{s}" for s in _SWITCHES),
    *(f"6D-{s}" for s in _SWITCHES if s != "no-mag-rejection"),
)
BASIC_VARIANTS = ("9D", "6D")

PARAMS = (
    Param(
        "tauAcc",
        3.0,
        "s",
        (0.05, 100.0),
        "log",
        doc="time constant of the accelerometer (inclination) correction; vqf default 3 s",
    ),
    Param(
        "tauMag",
        9.0,
        "s",
        (0.05, 1000.0),
        "log",
        doc="time constant of the magnetometer (heading) correction; vqf default 9 s, unused by 6D",
    ),
)


def _settings(variant: str, params: dict) -> tuple[bool, dict]:
    dims, _, switch = variant.partition("-")
    settings = {"tauAcc": params["tauAcc"], "tauMag": params["tauMag"]}
    if switch:
        settings[_SWITCHES[switch]] = False
    return dims == "9D", settings


def _quat(out: dict, nine_d: bool) -> np.ndarray:
    return np.asarray(out["quat9D" if nine_d else "quat6D"], dtype=np.float64)


def estimate_full(trial, variant: str, params: dict) -> np.ndarray:
    vqf = require("vqf", "vqf")
    nine_d, settings = _settings(variant, params)
    f = vqf.VQF(1.0 / trial.rate, **settings)
    return _quat(f.updateBatch(trial.gyr, trial.acc, trial.mag if nine_d else None), nine_d)


def estimate_basic(trial, variant: str, params: dict) -> np.ndarray:
    vqf = require("vqf", "vqf")
    nine_d = variant == "9D"
    f = vqf.BasicVQF(1.0 / trial.rate, tauAcc=params["tauAcc"], tauMag=params["tauMag"])
    return _quat(f.updateBatch(trial.gyr, trial.acc, trial.mag if nine_d else None), nine_d)


def estimate_offline(trial, variant: str, params: dict) -> np.ndarray:
    vqf = require("vqf", "vqf")
    nine_d, settings = _settings(variant, params)
    return _quat(
        vqf.offlineVQF(trial.gyr, trial.acc, trial.mag if nine_d else None, 1.0 / trial.rate, settings), nine_d
    )


def _six_d(variants):
    return {v: "6D" for v in variants if v.startswith("6D")}


register(
    Algorithm(
        "vqf",
        "VQF, versatile quaternion-based filter with bias estimation and magnetic disturbance rejection (vqf package)",
        estimate_full,
        PARAMS,
        FULL_VARIANTS,
        runs_in="python",
        version=adapter_version("vqf", 1),
        variant_dims=_six_d(FULL_VARIANTS),
        source="vqf.VQF",
    )
)
register(
    Algorithm(
        "vqf-basic",
        "BasicVQF: VQF without bias estimation and disturbance rejection (vqf package)",
        estimate_basic,
        PARAMS,
        BASIC_VARIANTS,
        runs_in="python",
        version=adapter_version("vqf", 1),
        variant_dims=_six_d(BASIC_VARIANTS),
        source="vqf.BasicVQF",
    )
)
register(
    Algorithm(
        "vqf-offline",
        "offline VQF: forward-backward VQF using the whole recording (vqf package)",
        estimate_offline,
        PARAMS,
        FULL_VARIANTS,
        runs_in="python",
        version=adapter_version("vqf", 1),
        variant_dims=_six_d(FULL_VARIANTS),
        source="vqf.offlineVQF",
    )
)
