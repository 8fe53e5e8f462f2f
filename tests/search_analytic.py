"""Algorithms whose RMSE is known in closed form, for checking optimisers and the fused-kernel path.

``offset``: the ground truth turned about the vertical by ``K_DEG * |beta - BETA_STAR|`` degrees, so on
every trial the total and heading RMSE are exactly that angle and the inclination RMSE is 0.
``logoffset``: the same with angle ``K_DEG * |log10(gain / GAIN_STAR)|`` (a log-scaled parameter).
``offset2``: both at once, angle ``K_DEG * (|beta - BETA_STAR| + |log10(gain / GAIN_STAR)|)``.
``kernelled``: ``offset`` with a fused grid kernel that fails on trial 3 and yields NaN for beta > 0.9.
"""

from __future__ import annotations

import math

import numpy as np

from broadbench.algorithms import Algorithm, Param, register
from broadbench.frames import quat_mul

K_DEG = 10.0
BETA_STAR = 0.137
GAIN_STAR = 0.02


def turned(trial, angle_deg: float) -> np.ndarray:
    q = trial.opt_quat.copy()
    q[~np.isfinite(q).all(axis=1)] = [1.0, 0.0, 0.0, 0.0]  # rows without ground truth do not count
    half = math.radians(angle_deg) / 2
    return quat_mul(np.array([math.cos(half), 0.0, 0.0, math.sin(half)]), q)


def offset(trial, variant: str, params: dict) -> np.ndarray:
    return turned(trial, K_DEG * abs(params["beta"] - BETA_STAR))


def logoffset(trial, variant: str, params: dict) -> np.ndarray:
    return turned(trial, K_DEG * abs(math.log10(params["gain"] / GAIN_STAR)))


def offset2(trial, variant: str, params: dict) -> np.ndarray:
    return turned(trial, K_DEG * (abs(params["beta"] - BETA_STAR) + abs(math.log10(params["gain"] / GAIN_STAR))))


def offset_kernel(trials, variant: str, settings: list[dict]) -> np.ndarray:
    if any(t.number == 3 for t in trials):
        raise RuntimeError("kernel cannot handle trial 3")
    out = np.empty((len(settings), len(trials), 3))
    for i, s in enumerate(settings):
        e = math.radians(K_DEG * abs(s["beta"] - BETA_STAR))
        out[i] = [e, e, 0.0] if s["beta"] <= 0.9 else [np.nan] * 3
    return out


BETA = Param("beta", 0.1, "", (0.0, 1.0))
register(
    Algorithm(
        "offset", "ground truth turned by a beta-dependent heading offset (test)", offset, (BETA,), runs_in="plugin"
    )
)
GAIN = Param("gain", 0.1, "", (1e-3, 10.0), "log")
register(
    Algorithm(
        "logoffset", "ground truth turned by a log-gain-dependent offset (test)", logoffset, (GAIN,), runs_in="plugin"
    )
)
register(
    Algorithm(
        "offset2",
        "offset and logoffset together: two parameters, no paper grid (test)",
        offset2,
        (BETA, GAIN),
        runs_in="plugin",
    )
)
register(
    Algorithm(
        "kernelled",
        "offset with a fused kernel that fails on trial 3 (test)",
        offset,
        (BETA,),
        runs_in="plugin",
        grid_kernel=offset_kernel,
    )
)
