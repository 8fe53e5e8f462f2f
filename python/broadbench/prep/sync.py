"""Time synchronization of an IMU and an optical motion capture (OMC) recording (paper Appendix B).

Time base and sign convention: IMU sample ``k`` is at IMU-clock time ``t_k = k / imu_rate``; OMC
sample ``j`` was taken at IMU-clock time ``offset_s + scale · j / omc_rate``. So ``offset_s > 0``
means the OMC recording started after the IMU one, and ``scale > 1`` means the OMC clock runs slow
against the IMU clock (its real sample period is longer than the nominal one);
``drift_ppm = (scale − 1)·10⁶``.

Method: the norm of the gyroscope rate is compared with the norm of the optical rate (eqs. A1–A2,
gaps filled before filtering, both low-passed at 10 Hz, zero phase). A coarse offset search on a
10 ms grid (RMSE between the norms, via FFT cross-correlation, for every offset with enough overlap)
finds the basin; a local search on each half of the overlap gives start and end shifts; nonlinear
least squares (eqs. A3–A4) then refines the correction parametrized as shifts at the start and at
the end of the overlap, which are equally well conditioned, unlike an offset and a rate.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares
from scipy.signal import correlate, correlation_lags

from broadbench import checks
from broadbench.errors import DataError
from broadbench.frames import quat_normalize, quat_slerp
from broadbench.prep.signals import backward_rate, dilate, fill_gaps, lowpass

COARSE_STEP_S = 0.01
"""Grid of the coarse offset search (s); at most 0.1 s: coarser grids find wrong minima on fast motion."""
GAP_MARGIN_S = 0.1
"""Samples this close to an OMC gap are left out of the fit: filling and filtering distort them."""
MAX_DRIFT_PPM = 1000.0
"""Largest clock-rate error the start/end search covers (crystal clocks are typically within ±100 ppm)."""
EDGE_MARGIN_S = 1.0
"""The fit ignores this much at both ends of the overlap, so the refined shifts cannot run off it."""


@dataclass(frozen=True)
class SyncResult:
    """Estimated time mapping from OMC samples to IMU time (see the module docstring for signs)."""

    offset_s: float
    scale: float
    imu_rate: float
    omc_rate: float
    n_imu: int
    rmse_dps: float
    coarse_offset_s: float
    n_used: int

    @property
    def drift_ppm(self) -> float:
        return (self.scale - 1.0) * 1e6

    def omc_index(self) -> np.ndarray:
        """Fractional OMC sample index at each IMU sample time."""
        t = np.arange(self.n_imu) / self.imu_rate
        return (t - self.offset_s) * self.omc_rate / self.scale

    def resample(self, omc_quat: np.ndarray, omc_pos: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """OMC orientation (slerp) and position (linear) at the IMU sample times.

        Rows outside the OMC recording, or between samples of which one is NaN, are NaN.
        """
        q = np.asarray(omc_quat, float)
        j = self.omc_index()
        j0 = np.floor(j).astype(np.int64)
        frac = j - j0
        # The last OMC sample itself is inside the recording.
        at_end = j0 == len(q) - 1
        j0 = np.where(at_end, j0 - 1, j0)
        frac = np.where(at_end, 1.0, frac)
        inside = (j0 >= 0) & (j0 + 1 < len(q))
        lo, hi = np.clip(j0, 0, len(q) - 1), np.clip(j0 + 1, 0, len(q) - 1)
        quat = quat_slerp(q[lo], q[hi], frac)
        quat[~inside] = np.nan
        pos = None
        if omc_pos is not None:
            p = np.asarray(omc_pos, float)
            pos = p[lo] + frac[:, None] * (p[hi] - p[lo])
            pos[~inside] = np.nan
        return quat, pos

    def as_dict(self) -> dict:
        return asdict(self) | {"drift_ppm": self.drift_ppm}


def imu_rate_norm(gyr: np.ndarray, imu_rate: float) -> np.ndarray:
    """Low-passed gyroscope rate norm in rad/s."""
    return lowpass(np.linalg.norm(gyr, axis=1), imu_rate)


def omc_rate_norm(omc_quat: np.ndarray, omc_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Low-passed optical rate norm in rad/s (gaps filled) and the mask of samples usable for fitting."""
    w = np.linalg.norm(backward_rate(omc_quat, omc_rate), axis=1)
    valid = np.isfinite(w)
    if valid.sum() < 10:
        raise DataError("has fewer than 10 valid consecutive orientation pairs", where="omc_quat")
    good = valid & ~dilate(~valid, int(np.ceil(GAP_MARGIN_S * omc_rate)))
    return lowpass(fill_gaps(w, valid), omc_rate), good


def _coarse_offset(
    a: np.ndarray, imu_rate: float, b: np.ndarray, b_ok: np.ndarray, omc_rate: float, min_overlap: float
) -> float:
    """Offset (s) minimizing the RMSE of the two norms on a regular grid, with scale 1."""
    h = COARSE_STEP_S
    ga = np.interp(np.arange(0, len(a) / imu_rate, h), np.arange(len(a)) / imu_rate, a)
    u = np.arange(0, len(b) / omc_rate, h)
    gb = np.interp(u, np.arange(len(b)) / omc_rate, b)
    wb = np.interp(u, np.arange(len(b)) / omc_rate, b_ok.astype(float)) > 0.999
    gb = np.where(wb, gb, 0.0)
    wa = np.ones_like(ga)
    wbf = wb.astype(float)

    def xc(x, y):
        # xc(x, y)[m] = Σ_j x[j + m] · y[j]: IMU grid sample j + m meets OMC grid sample j.
        return correlate(x, y, mode="full", method="fft")

    n = xc(wa, wbf)
    sse = xc(ga**2, wbf) - 2 * xc(ga, gb) + xc(wa, gb**2)
    lags = correlation_lags(len(ga), len(gb), mode="full")
    need = min_overlap * min(len(ga), int(wb.sum()))
    ok = n >= max(need, 1.0)
    if not ok.any():
        raise DataError(
            "the recordings are too short to overlap",
            where="sync",
            hint="lower min_overlap or check the sampling rates",
        )
    rmse2 = np.where(ok, sse / np.maximum(n, 1.0), np.inf)
    return float(lags[int(np.argmin(rmse2))] * h)


def sync(
    gyr: np.ndarray, imu_rate: float, omc_quat: np.ndarray, omc_rate: float, *, min_overlap: float = 0.5
) -> SyncResult:
    """Estimates the time offset and clock scale between an IMU and an OMC recording.

    ``gyr`` (N, 3) rad/s on the IMU clock; ``omc_quat`` (M, 4) OMC orientations (w first, NaN in
    tracking gaps) at the nominal ``omc_rate``. ``min_overlap`` is the smallest fraction of the
    shorter recording that must overlap in the coarse search (it rules out matching rest with rest).
    """
    gyr = checks.rows(gyr, 3, "", "gyr", kind=None)
    omc_quat = checks.rows(omc_quat, 4, "", "omc_quat", kind=None)
    imu_rate, omc_rate = checks.rate(imu_rate, None, "imu_rate"), checks.rate(omc_rate, None, "omc_rate")
    checks.finite(gyr, "", "gyr", hint=checks.FINITE_IMU_HINT)
    a = imu_rate_norm(gyr, imu_rate)
    b, b_ok = omc_rate_norm(quat_normalize(omc_quat), omc_rate)
    coarse = _coarse_offset(a, imu_rate, b, b_ok, omc_rate, min_overlap)

    spline = CubicSpline(np.arange(len(b)) / omc_rate, b)
    t = np.arange(len(a)) / imu_rate
    u0 = t - coarse
    # Usable IMU samples: mapped inside the OMC recording (with margins) and away from gaps.
    margin = EDGE_MARGIN_S
    inside = (u0 >= margin) & (u0 <= (len(b) - 1) / omc_rate - margin)
    j_near = np.clip(np.rint(u0 * omc_rate).astype(np.int64), 0, len(b) - 1)
    use = inside & b_ok[j_near]
    if use.sum() < 10 * imu_rate:
        raise DataError(
            f"only {use.sum() / imu_rate:.1f} s of overlap with valid OMC data",
            where="sync",
            hint="the recordings must share at least 10 s of motion",
        )
    tu, au = t[use], a[use]
    ts, te = tu[0], tu[-1]
    ramp = (tu - ts) / (te - ts)

    def mapped(x):
        return tu - coarse - x[0] - (x[1] - x[0]) * ramp

    def residuals(x):
        return au - spline(mapped(x))

    def jac(x):
        d = spline(mapped(x), 1)
        return np.stack([d * (1 - ramp), d * ramp], axis=1)

    x0 = _local_shifts(au, spline, tu, coarse, ramp)
    # Solve for the change from x0, starting at exactly zero: the solvers size their first step
    # from |x0|, and a start near (not at) zero would make it vanishingly small. The 10 ms scale
    # keeps that first step inside the basin of the 10 Hz signal.
    fit = least_squares(
        lambda dx: residuals(x0 + dx),
        np.zeros(2),
        jac=lambda dx: jac(x0 + dx),
        method="trf",
        x_scale=0.01,
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    ds, de = x0 + fit.x
    # u = α·t + β  ⇔  t = (u − β) / α.
    alpha = 1 - (de - ds) / (te - ts)
    beta = -coarse - ds + (de - ds) * ts / (te - ts)
    rmse = float(np.sqrt(np.mean(fit.fun**2)))
    return SyncResult(
        offset_s=float(-beta / alpha),
        scale=float(1 / alpha),
        imu_rate=imu_rate,
        omc_rate=omc_rate,
        n_imu=len(gyr),
        rmse_dps=float(np.rad2deg(rmse)),
        coarse_offset_s=coarse,
        n_used=int(use.sum()),
    )


def _local_shifts(au, spline, tu, coarse, ramp) -> np.ndarray:
    """Start/end shifts from a grid search on each half of the overlap (drift moves them apart).

    The grid spans what a clock error of up to ``MAX_DRIFT_PPM`` can move the halves from the
    coarse offset, and at least ±0.2 s."""
    reach = max(0.2, MAX_DRIFT_PPM * 1e-6 * (tu[-1] - tu[0]))
    grid = np.arange(-reach, reach + 1e-9, COARSE_STEP_S)
    centres, best = [], []
    for half in (ramp < 0.5, ramp >= 0.5):
        errs = [np.mean((au[half] - spline(tu[half] - coarse - d)) ** 2) for d in grid]
        best.append(grid[int(np.argmin(errs))])
        centres.append(ramp[half].mean())
    (c0, c1), (d0, d1) = centres, best
    slope = (d1 - d0) / (c1 - c0)
    return np.array([d0 - slope * c0, d0 + slope * (1 - c0)])
