"""The paper's complementary filters in the Rust core, as x-io's C code ran them: ``madgwick``
(Algorithm A, ``MadgwickAHRS``) and ``mahony`` (Algorithm B, ``MahonyAHRS``).

Variants: ``xio`` is float32 arithmetic exactly as the published runs (for Madgwick including
x-io's halved magnetic reference ``bx``, ``bz``); ``fixed`` (float32) and ``fixed64`` (float64)
use Madgwick's intended reference; Mahony's ``f64`` is the x-io code in float64. All start from
the published first-sample orientation (``_core.initial_orientation``) and output sensor-to-ENU.

Both have a fused, lane-parallel grid kernel: RMSE of every setting on every trial without
writing a trajectory (see ``crates/core/src/grid.rs``).
"""

from __future__ import annotations

import numpy as np

from broadbench import _core, checks
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm, Param

# The paper's grids (Section 5): β 0.01…0.30 step 0.01; Kp 0.02…2.0 step 0.02, Ki 0…0.004 step 0.0001.
BETA_GRID = tuple(round(0.01 * k, 2) for k in range(1, 31))
KP_GRID = tuple(round(0.02 * k, 2) for k in range(1, 101))
KI_GRID = tuple(round(0.0001 * k, 4) for k in range(0, 41))

MADGWICK_PARAMS = (
    Param(
        "beta",
        0.1,
        "rad/s",
        (0.0, 100.0),
        paper_grid=BETA_GRID,
        doc="gradient step gain (x-io default 0.1; the paper's best common value 0.12)",
    ),
)
MAHONY_PARAMS = (
    Param(
        "Kp",
        0.5,
        "rad/s",
        (0.0, 100.0),
        paper_grid=KP_GRID,
        doc="proportional gain (x-io default 0.5; the paper's best common value 0.74)",
    ),
    Param(
        "Ki",
        0.0,
        "rad/s²",
        (0.0, 100.0),
        paper_grid=KI_GRID,
        doc="integral gain of the gyroscope bias estimate, 0 disables it (the paper's best 0.0012)",
    ),
)


def imu_arrays(trial, check_finite: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trial's gyr/acc/mag as C-contiguous float64 (N, 3), checked before any filter runs."""
    where = checks.where_of(trial)
    out = {}
    for field, a in (("imu_gyr", trial.gyr), ("imu_acc", trial.acc), ("imu_mag", trial.mag)):
        out[field] = a = checks.rows(a, 3, f"field '{field}'", where, kind=None)
        if check_finite:
            checks.finite(a, f"field '{field}'", where, hint=checks.FINITE_IMU_HINT)
    checks.same_length(out, where)
    return out["imu_gyr"], out["imu_acc"], out["imu_mag"]


def grid_trials(trials) -> list[tuple]:
    """Trials as the Rust grid kernels take them: (gyr, acc, mag, opt_quat, movement, rate).

    The finiteness check is left to the kernel (it checks before running); see :func:`_run_grid`."""
    return [
        (
            *imu_arrays(t, check_finite=False),
            np.ascontiguousarray(t.opt_quat, dtype=np.float64),
            np.ascontiguousarray(t.movement, dtype=bool),
            float(t.rate),
        )
        for t in trials
    ]


def _run_grid(kernel, trials, *args) -> np.ndarray:
    try:
        return kernel(grid_trials(trials), *args)
    except ValueError:
        # The kernel does not know trial names: find the bad trial for a one-line DataError.
        for t in trials:
            imu_arrays(t)
        raise


def _column(settings: list[dict], name: str) -> np.ndarray:
    return np.ascontiguousarray([s[name] for s in settings], dtype=np.float64)


def madgwick(trial, variant: str, params: dict) -> np.ndarray:
    return _core.madgwick(*imu_arrays(trial), float(trial.rate), params["beta"], variant)


def mahony(trial, variant: str, params: dict) -> np.ndarray:
    return _core.mahony(*imu_arrays(trial), float(trial.rate), params["Kp"], params["Ki"], variant)


def madgwick_grid(
    trials, variant: str, settings: list[dict], isa: str = "auto", threads: int | None = None
) -> np.ndarray:
    """(S, T, 3) RMSE in rad of every β on every trial; ``isa``/``threads`` for benchmarks."""
    return _run_grid(_core.madgwick_grid, trials, _column(settings, "beta"), variant, isa, threads)


def mahony_grid(
    trials, variant: str, settings: list[dict], isa: str = "auto", threads: int | None = None
) -> np.ndarray:
    """(S, T, 3) RMSE in rad of every (Kp, Ki) on every trial; ``isa``/``threads`` for benchmarks."""
    return _run_grid(_core.mahony_grid, trials, _column(settings, "Kp"), _column(settings, "Ki"), variant, isa, threads)


_VERSION = f"rust-{_core.__version__}"
register(
    Algorithm(
        "madgwick",
        "Madgwick's gradient-descent AHRS, x-io MadgwickAHRS as the paper ran it (Algorithm A)",
        madgwick,
        MADGWICK_PARAMS,
        ("xio", "fixed", "fixed64"),
        runs_in="rust",
        version=f"{_VERSION}/madgwick-1",
        grid_kernel=madgwick_grid,
        source="broadbench_core::filters::madgwick",
    )
)
register(
    Algorithm(
        "mahony",
        "Mahony's nonlinear complementary filter, x-io MahonyAHRS as the paper ran it (Algorithm B)",
        mahony,
        MAHONY_PARAMS,
        ("xio", "f64"),
        runs_in="rust",
        version=f"{_VERSION}/mahony-1",
        grid_kernel=mahony_grid,
        source="broadbench_core::filters::mahony",
    )
)
