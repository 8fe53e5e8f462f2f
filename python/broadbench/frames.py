"""The one frame-and-unit convention of broadbench, and the quaternion helpers that go with it.

* Units: gyroscope rad/s, accelerometer m/s², magnetometer µT, time s, angles reported in degrees.
* Quaternions are ``[w, x, y, z]`` (scalar first), Hamilton product.
* An orientation ``q`` is sensor-to-earth with an ENU earth frame (x east, y north, z up):
  ``v_E = q ⊗ v_S ⊗ q*``. BROAD's ``opt_quat`` uses exactly this convention.

Adapters for other libraries convert at their boundary using :func:`earth_frame_to_enu`.
"""

from __future__ import annotations

from enum import Enum

import numpy as np


class EarthFrame(str, Enum):
    """Earth frames in which external estimates may be given."""

    ENU = "enu"
    NED = "ned"
    NWU = "nwu"


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternion arrays (..., 4), broadcasting."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates vectors (..., 3) by quaternions (..., 4): ``q ⊗ v ⊗ q*``."""
    v = np.asarray(v, float)
    vq = np.concatenate([np.zeros((*v.shape[:-1], 1)), v], axis=-1)
    return quat_mul(quat_mul(q, vq), quat_conj(q))[..., 1:]


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """Quaternion(s) ``[w, x, y, z]`` of rotation matrices (..., 3, 3), ``w >= 0``."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(rotation).as_quat()
    q = np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)
    return np.where(q[..., :1] < 0, -q, q)


def quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) of rotation vectors (..., 3) (axis times angle in rad)."""
    v = np.asarray(rotvec, float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(a/2)/a → 1/2 as a → 0; the series keeps full precision for tiny angles.
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-8, np.sin(angle / 2) / angle, 0.5 - angle**2 / 48)
    return np.concatenate([np.cos(angle / 2), k * v], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of quaternions (..., 4), angle in [0, π]; NaN rows stay NaN."""
    q = np.asarray(q, float)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(s, q[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, angle / s, 2.0 / np.where(q[..., :1] == 0, 1.0, q[..., :1]))
    return k * q[..., 1:]


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation between quaternion arrays (..., 4) at fractions ``t`` (...),
    along the shorter arc (``q`` and ``-q`` are the same rotation); NaN inputs give NaN rows."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    t = np.asarray(t, float)[..., None]
    delta = quat_mul(quat_conj(q0), q1)
    return quat_normalize(quat_mul(q0, quat_from_rotvec(t * quat_to_rotvec(delta))))


_TO_ENU = {
    # Rotation of each frame's axes into ENU (applied on the left of a sensor-to-frame quaternion).
    EarthFrame.ENU: np.array([1.0, 0.0, 0.0, 0.0]),
    # NED → ENU: x_E = y_N, y_E = x_N, z_E = -z_N (a half turn about (1, 1, 0)/√2).
    EarthFrame.NED: np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0]),
    # NWU → ENU: a quarter turn about z (north becomes y, west becomes -x).
    EarthFrame.NWU: np.array([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]),
}


def earth_frame_to_enu(q: np.ndarray, frame: EarthFrame | str, heading_offset_deg: float = 0.0) -> np.ndarray:
    """Converts sensor-to-``frame`` quaternions to sensor-to-ENU, then rotates the earth frame
    by ``heading_offset_deg`` about the vertical (positive: counter-clockwise seen from above)."""
    q_frame = _TO_ENU[EarthFrame(frame)]
    q_offset = quat_from_axis_angle([0.0, 0.0, 1.0], np.deg2rad(heading_offset_deg))
    return quat_mul(quat_mul(q_offset, q_frame), q)
