"""RIANN (Weber, Gühmann & Seel 2021, PyPI ``riann``): a recurrent network for 6D attitude.

Convention of ``riann``: accelerometer m/s², gyroscope rad/s, sampling rate in Hz (the network
takes Δt as an input); output ``[w, x, y, z]`` float32 sensor-to-earth with z up and an arbitrary
heading — so only the inclination error is meaningful. The adapter casts to float64 and
renormalises.

The ONNX model ships inside the package, but ``RIANN()`` in riann 0.2.0 fails to locate it (it asks
``importlib.resources`` for the *module* ``riann.riann`` instead of the package); the adapter
passes the path of the installed file explicitly.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from broadbench.algorithms.adapters._common import adapter_version, require
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm
from broadbench.frames import quat_normalize


def model_path() -> str:
    from importlib.resources import files

    require("riann", "riann")
    return str(files("riann") / "riann.onnx")


@lru_cache(maxsize=1)
def _network():
    # Loading the ONNX session is the slow part; one per process is enough (predict() keeps no state).
    return require("riann", "riann").RIANN(model_path())


def estimate(trial, variant: str, params: dict) -> np.ndarray:
    q = _network().predict(trial.acc, trial.gyr, trial.rate)
    return quat_normalize(np.asarray(q, dtype=np.float64))


register(
    Algorithm(
        "riann",
        "RIANN recurrent neural network attitude estimator, 6D (riann package, ONNX)",
        estimate,
        (),
        ("6D",),
        uses_mag=False,
        runs_in="python",
        version=adapter_version("riann", 1),
        dims="6D",
        slow=True,
        source="riann.RIANN",
    )
)
