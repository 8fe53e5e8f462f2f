"""Small algorithms for the search / store / execution tests (importing registers them).

``lowpass_triad``: TRIAD on accelerometer and magnetometer low-passed with time constant ``tau``; one
parameter with an interior optimum, vectorised (scipy lfilter), so grids over real trials stay fast.
``flaky``: like ``lowpass_triad`` but fails on chosen trials in every way a plugin can fail.
``slow_triad``: ``lowpass_triad`` that sleeps, so a run can be killed halfway.
"""

from __future__ import annotations

import os
import time
from types import SimpleNamespace

import numpy as np
from scipy.signal import lfilter

from broadbench.algorithms import Algorithm, Param, register
from broadbench.algorithms.baselines import triad

TAU = Param("tau", 0.5, "s", (0.0, 10.0), "linear", None, "low-pass time constant of acc and mag")


def lowpass(x: np.ndarray, rate: float, tau: float) -> np.ndarray:
    if tau <= 0:
        return x
    a = np.exp(-1.0 / (rate * tau))
    y, _ = lfilter([1 - a], [1, -a], x, axis=0, zi=np.asarray(x[:1]) * a)
    return y


def lowpass_triad(trial, variant: str, params: dict) -> np.ndarray:
    t = SimpleNamespace(
        acc=lowpass(trial.acc, trial.rate, params["tau"]), mag=lowpass(trial.mag, trial.rate, params["tau"])
    )
    return triad(t, variant, params)


def flaky(trial, variant: str, params: dict) -> np.ndarray:
    q = lowpass_triad(trial, variant, params)
    if trial.number == 2:
        raise RuntimeError("filter exploded")
    if trial.number == 3:
        q[len(q) // 2 :] = np.nan  # diverged
    if trial.number == 5:
        return q[:-1]  # wrong length
    return q


def slow_triad(trial, variant: str, params: dict) -> np.ndarray:
    time.sleep(float(os.environ.get("SLOW_TRIAD_SLEEP", "0.3")))
    return lowpass_triad(trial, variant, params)


register(
    Algorithm("lowpass_triad", "TRIAD on low-passed acc/mag (test plugin)", lowpass_triad, (TAU,), runs_in="plugin")
)
register(Algorithm("flaky", "fails on trials 2, 3 and 5 (test plugin)", flaky, (TAU,), runs_in="plugin"))
register(Algorithm("slow_triad", "lowpass_triad that sleeps (test plugin)", slow_triad, (TAU,), runs_in="plugin"))
