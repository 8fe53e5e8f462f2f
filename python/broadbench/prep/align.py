"""Frame alignment of synchronized IMU and OMC data (paper Appendix C).

Frames: S sensor, B the OMC marker body, M the OMC reference frame, E the ENU earth frame. The OMC
gives ``q_MB(t)`` (``omc_quat``, maps B coordinates to M: ``v_M = q_MB ⊗ v_B ⊗ q_MB*``) and the
position of the body origin in M (``omc_pos``, m). The result holds the two constant rotations

* ``q_sensor_body`` (the paper's ``^S_B q``): maps sensor coordinates to body coordinates,
  ``v_B = q_sensor_body ⊗ v_S ⊗ q_sensor_body*``;
* ``q_earth_omc`` (the paper's ``^M_E q``): maps OMC coordinates to ENU, ``v_E = q_earth_omc ⊗ v_M ⊗ q_earth_omc*``;

so the ground truth is ``q_SE(t) = q_earth_omc ⊗ q_MB(t) ⊗ q_sensor_body`` (sensor-to-ENU,
:meth:`AlignResult.apply`). ``gyr_bias`` (rad/s) and ``acc_bias`` (m/s²) are in sensor coordinates
and are subtracted from the measurements; ``g`` (m/s²) is the magnitude of gravity.

Method: a closed-form (Kabsch/SVD) fit of the gyroscope against the optical rate and of gravity
against the mean specific force gives a start that converges from any misalignment; then
``e_gyr + e_acc`` (eqs. A5–A7: the central-difference optical rate and second-order central
differences of position, all 10 Hz low-passed) is minimized. The cost sees ``q_earth_omc`` only
through the direction of gravity in M, so, like the paper's constraint that its vertical-axis (z)
component is zero, only a rotation about horizontal axes of the closed-form tilt is fitted and the
result is reduced to its z-free inclination part (this holds for any tilt, e.g. a y-up OMC frame).
The heading is then set from the magnetometer as the circular mean of the horizontal field angle
over all valid samples, so that the field points north.

``lever_arm=True`` goes beyond the paper: it also fits the sensor position in the body frame
(``lever_arm_m``, the centripetal and tangential acceleration of an IMU off the body origin, ~1° of
tilt on fast rotation otherwise) and a small time lag ``lag_s`` of the IMU against the OMC data
(positive: the IMU signals are late). The lag is a nuisance parameter and is not applied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from broadbench import checks
from broadbench.errors import DataError
from broadbench.frames import quat_from_axis_angle, quat_mul, quat_normalize, quat_rotate
from broadbench.prep.signals import central_rate, dilate, fill_gaps, lowpass, valid_rows

GAP_MARGIN_S = 0.25
"""Samples this close to an OMC gap are left out: finite differences and the filter distort them."""
FIT_RATE_HZ = 50.0
"""The 10 Hz low-passed signals are fitted at about this rate (above their Nyquist rate; faster fits)."""


@dataclass(frozen=True)
class AlignResult:
    """Constant rotations and biases between IMU and OMC data (conventions: module docstring)."""

    q_sensor_body: np.ndarray
    q_earth_omc: np.ndarray
    gyr_bias: np.ndarray
    acc_bias: np.ndarray
    g: float
    e_gyr_dps: float
    e_acc: float
    n_used: int
    lever_arm_m: np.ndarray | None = None
    lag_s: float | None = None

    def apply(self, omc_quat: np.ndarray) -> np.ndarray:
        """Sensor-to-ENU ground truth ``q_earth_omc ⊗ q_MB(t) ⊗ q_sensor_body``; NaN rows stay NaN."""
        q = quat_mul(quat_mul(self.q_earth_omc, np.asarray(omc_quat, float)), self.q_sensor_body)
        q = quat_normalize(q)
        # One hemisphere (w ≥ 0) like BROAD's files.
        return np.where(q[..., :1] < 0, -q, q)

    def as_dict(self) -> dict:
        out = {
            "q_sensor_body": self.q_sensor_body.tolist(),
            "q_earth_omc": self.q_earth_omc.tolist(),
            "gyr_bias": self.gyr_bias.tolist(),
            "acc_bias": self.acc_bias.tolist(),
            "g": self.g,
            "e_gyr_dps": self.e_gyr_dps,
            "e_acc": self.e_acc,
            "n_used": self.n_used,
            "lever_arm_m": None if self.lever_arm_m is None else self.lever_arm_m.tolist(),
            "lag_s": self.lag_s,
        }
        return out

    @classmethod
    def from_dict(cls, d: dict, where: str = "alignment") -> AlignResult:
        try:
            return cls(
                q_sensor_body=quat_normalize(np.asarray(d["q_sensor_body"], float).reshape(4)),
                q_earth_omc=quat_normalize(np.asarray(d["q_earth_omc"], float).reshape(4)),
                gyr_bias=np.asarray(d["gyr_bias"], float).reshape(3),
                acc_bias=np.asarray(d["acc_bias"], float).reshape(3),
                g=float(d["g"]),
                e_gyr_dps=float(d.get("e_gyr_dps", np.nan)),
                e_acc=float(d.get("e_acc", np.nan)),
                n_used=int(d.get("n_used", 0)),
                lever_arm_m=None if d.get("lever_arm_m") is None else np.asarray(d["lever_arm_m"], float).reshape(3),
                lag_s=None if d.get("lag_s") is None else float(d["lag_s"]),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise DataError(
                f"is not an alignment result ({e})",
                where=where,
                hint="write one with `broadbench prep align FILE -o alignment.json`",
            ) from None


def _matrices(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(q[..., [1, 2, 3, 0]]).as_matrix()


def _quat(rotation: np.ndarray) -> np.ndarray:
    xyzw = Rotation.from_matrix(rotation).as_quat()
    q = xyzw[..., [3, 0, 1, 2]]
    return np.where(q[..., :1] < 0, -q, q)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flips signs so consecutive quaternions lie in one hemisphere (component interpolation needs it)."""
    q = q.copy()
    valid = np.flatnonzero(valid_rows(q))
    if len(valid) > 1:
        flips = np.cumsum(np.einsum("ij,ij->i", q[valid[1:]], q[valid[:-1]]) < 0) % 2
        q[valid[1:][flips == 1]] *= -1
    return q


def _kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Rotation R minimizing Σ|dst − R·src|² (rows are vectors)."""
    u, _, vt = np.linalg.svd(src.T @ dst)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def _vertical_to_z(v: np.ndarray) -> np.ndarray:
    """Shortest rotation (quaternion) taking direction v onto +z; its axis is horizontal."""
    v = v / np.linalg.norm(v)
    axis = np.cross(v, [0.0, 0.0, 1.0])
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.array([1.0, 0, 0, 0]) if v[2] > 0 else np.array([0.0, 1, 0, 0])
    return quat_from_axis_angle(axis, np.arctan2(s, v[2]))


def _without_heading(q: np.ndarray) -> np.ndarray:
    """``q = q_z(ψ) ⊗ q_i`` with ``q_i``'s z component zero; returns ``q_i``."""
    psi = 2 * np.arctan2(q[3], q[0])
    return quat_mul(quat_from_axis_angle([0, 0, 1], -psi), q)


def _check(name: str, a, width: int, n: int | None) -> np.ndarray:
    hint = "OMC data must already be resampled to the IMU times (`broadbench prep sync`)"
    a = checks.rows(a, width, "", name, n=n, kind=None, hint=hint)
    if n is not None:
        checks.length(a, n, "", name, like="gyr", hint=hint)
    return a


def align(gyr, acc, mag, omc_quat, omc_pos, rate: float, lever_arm: bool = False) -> AlignResult:
    """Estimates ``q_sensor_body``, ``q_earth_omc``, biases and ``g`` (see the module docstring).

    All arrays have one row per IMU sample (OMC data already synchronized and resampled, NaN in
    tracking gaps). The recording needs rich motion: rotation about several axes.
    """
    gyr = _check("gyr", gyr, 3, None)
    n = len(gyr)
    acc, mag = _check("acc", acc, 3, n), _check("mag", mag, 3, n)
    omc_quat, omc_pos = _check("omc_quat", omc_quat, 4, n), _check("omc_pos", omc_pos, 3, n)
    rate = checks.rate(rate, None, "rate")
    for name, a in (("gyr", gyr), ("acc", acc), ("mag", mag)):
        checks.finite(a, "", name, hint=checks.FINITE_IMU_HINT)
    valid = valid_rows(omc_quat) & valid_rows(omc_pos)
    if valid.sum() < 10 * rate:
        raise DataError(
            f"has only {valid.sum() / rate:.1f} s of valid OMC data",
            where="omc_quat",
            hint="alignment needs at least 10 s of rich motion",
        )
    q = quat_normalize(fill_gaps(_continuous(quat_normalize(omc_quat)), valid))
    pos = fill_gaps(omc_pos, valid)
    use = valid & ~dilate(~valid, int(np.ceil(GAP_MARGIN_S * rate)))
    use[: int(rate * GAP_MARGIN_S)] = use[-int(rate * GAP_MARGIN_S) - 1 :] = False

    w_b = lowpass(fill_gaps(central_rate(q, rate)), rate)
    a_m = np.full_like(pos, np.nan)
    a_m[1:-1] = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) * rate**2
    a_m = lowpass(fill_gaps(a_m), rate)
    w_s_all, f_s_all = lowpass(gyr, rate), lowpass(acc, rate)
    r_mb = _matrices(q)

    idx = np.flatnonzero(use)[:: max(1, int(rate // FIT_RATE_HZ))]
    w_s, f_s, w_b, a_m, r_mb_u = w_s_all[idx], f_s_all[idx], w_b[idx], a_m[idx], r_mb[idx]
    if lever_arm:
        # Sensor position p_O + R_MB·r ⇒ its acceleration is a_O + (d²R_MB/dt²)·r: linear in r.
        d2r = np.full_like(r_mb, np.nan)
        d2r[1:-1] = (r_mb[2:] - 2 * r_mb[1:-1] + r_mb[:-2]) * rate**2
        d2r = lowpass(fill_gaps(d2r.reshape(n, 9)), rate).reshape(n, 3, 3)[idx]
        dw_s = np.gradient(w_s_all, axis=0)[idx] * rate
        df_s = np.gradient(f_s_all, axis=0)[idx] * rate

    # Closed-form start: ω_B = R_sb·(ω_S − b) with centred data, then gravity from the mean specific force.
    r_sb0 = _kabsch(w_s - w_s.mean(0), w_b - w_b.mean(0))
    b_w0 = w_s.mean(0) - r_sb0.T @ w_b.mean(0)
    g_dir = np.mean(np.einsum("nij,nj->ni", r_mb_u, f_s @ r_sb0.T) - a_m, axis=0)
    q_em0 = _vertical_to_z(g_dir)
    r_em0 = _matrices(q_em0)

    def unpack(x):
        r_sb = r_sb0 @ Rotation.from_rotvec(x[0:3]).as_matrix()
        r_em = Rotation.from_rotvec([x[3], x[4], 0.0]).as_matrix() @ r_em0
        return r_sb, r_em, x[5:8], x[8:11], x[11]

    def parts(x):
        r_sb, r_em, b_w, b_a, g = unpack(x)
        ws, fs = w_s, f_s
        am = a_m
        if lever_arm:
            lag = x[15]
            # IMU at t + lag against OMC at t, to first order (the lag is a few ms).
            ws, fs = w_s + lag * dw_s, f_s + lag * df_s
            am = a_m + d2r @ x[12:15]
        e_g = ws - b_w - w_b @ r_sb  # R_sbᵀ·ω_B for each row
        g_m = r_em.T @ np.array([0.0, 0.0, g])
        e_a = am + g_m - np.einsum("nij,nj->ni", r_mb_u, (fs - b_a) @ r_sb.T)
        return e_g, e_a

    def residuals(x, weights):
        e_g, e_a = parts(x)
        return np.concatenate([weights[0] * e_g.ravel(), weights[1] * e_a.ravel()])

    x = np.zeros(16 if lever_arm else 12)
    x[5:8], x[11] = b_w0, np.linalg.norm(g_dir)
    weights = np.ones(2)
    # Minimizing Σw_g·|e_g|² + Σw_a·|e_a|² with w = 1/RMSE at the solution has the same stationary
    # point as the paper's e_gyr + e_acc; a few reweighted rounds reach it.
    for _ in range(3):
        x = least_squares(residuals, x, args=(np.sqrt(weights),), method="lm", x_scale="jac").x
        e_g, e_a = parts(x)
        rms = np.array([np.sqrt(np.mean(np.sum(e_g**2, 1))), np.sqrt(np.mean(np.sum(e_a**2, 1)))])
        weights = 1.0 / np.maximum(rms, 1e-9)
    r_sb, r_em, b_w, b_a, g = unpack(x)
    q_sb = _quat(r_sb)
    q_i = _without_heading(_quat(r_em))

    # Heading: the horizontal field angle in the levelled frame, circular mean over valid samples.
    m_l = quat_rotate(quat_mul(q_i, q[valid]), mag[valid] @ r_sb.T)
    theta = np.angle(np.mean(np.exp(1j * np.arctan2(m_l[:, 1], m_l[:, 0]))))
    q_em = quat_mul(quat_from_axis_angle([0, 0, 1], np.pi / 2 - theta), q_i)
    q_em = np.where(q_em[0] < 0, -q_em, q_em)
    return AlignResult(
        q_sensor_body=q_sb,
        q_earth_omc=q_em,
        gyr_bias=np.asarray(b_w, float),
        acc_bias=np.asarray(b_a, float),
        g=float(g),
        e_gyr_dps=float(np.rad2deg(rms[0])),
        e_acc=float(rms[1]),
        n_used=len(idx),
        lever_arm_m=np.asarray(x[12:15], float) if lever_arm else None,
        lag_s=float(x[15]) if lever_arm else None,
    )
