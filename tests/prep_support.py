"""Known perturbations of real BROAD trials for the prep tests: un-synchronize and un-align."""

from __future__ import annotations

from dataclasses import dataclass, replace

import h5py
import numpy as np

from broadbench.data import Trial
from broadbench.frames import quat_conj, quat_from_axis_angle, quat_mul, quat_rotate, quat_slerp
from broadbench.metrics import trial_rmse

OMC_RATE = 120.0
"""BROAD's OptiTrack rate (paper Section 4.1)."""


def interpolate_at(q: np.ndarray, rate: float, times: np.ndarray) -> np.ndarray:
    """Slerp of a uniformly sampled quaternion (or, for width 3, linear) signal at ``times``."""
    x = times * rate
    k = np.clip(np.floor(x).astype(int), 0, len(q) - 2)
    f = x - k
    if q.shape[1] == 4:
        return quat_slerp(q[k], q[k + 1], f)
    return q[k] + f[:, None] * (q[k + 1] - q[k])


@dataclass
class Unsynced:
    gyr: np.ndarray
    imu_rate: float
    omc_quat: np.ndarray
    omc_pos: np.ndarray
    reference: np.ndarray
    movement: np.ndarray
    offset_s: float
    scale: float


def unsync(trial: Trial, offset_s: float, drift_ppm: float, crop_s: float = 2.5) -> Unsynced:
    """IMU data from ``crop_s`` on; OMC at 120 Hz on its own clock: sample j taken at IMU time
    ``offset_s + scale·j/120`` (so negative offsets down to −crop_s are representable)."""
    c = round(crop_s * trial.rate)
    crop_s = c / trial.rate
    scale = 1 + drift_ppm * 1e-6
    t_end = (trial.n_samples - 1) / trial.rate
    n_omc = int(np.floor((t_end - crop_s - offset_s) / (scale / OMC_RATE))) + 1
    times = crop_s + offset_s + scale * np.arange(n_omc) / OMC_RATE
    return Unsynced(
        trial.gyr[c:],
        trial.rate,
        interpolate_at(trial.opt_quat, trial.rate, times),
        interpolate_at(trial.opt_pos, trial.rate, times),
        trial.opt_quat[c:],
        trial.movement[c:],
        offset_s,
        scale,
    )


def random_rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    return quat_from_axis_angle(axis, np.deg2rad(rng.uniform(0.3, 1.0) * max_deg))


@dataclass
class Frames:
    """The constant unknowns of an alignment: q_BS (sensor→body), q_EM (OMC→ENU), gyroscope bias."""

    q_sensor_body: np.ndarray
    q_earth_omc: np.ndarray
    gyr_bias: np.ndarray


def random_frames(rng: np.random.Generator) -> Frames:
    """Body ≤ 10° off the sensor, OMC frame with arbitrary heading and ≤ 5° tilt, bias ≤ 1 °/s per axis."""
    q_sb = random_rotation(rng, 10.0)
    tilt = rng.normal(size=2)
    q_tilt = quat_from_axis_angle([tilt[0], tilt[1], 0.0], np.deg2rad(rng.uniform(1.0, 5.0)))
    q_em = quat_mul(quat_from_axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi)), q_tilt)
    return Frames(q_sb, q_em, np.deg2rad(rng.uniform(-1.0, 1.0, size=3)))


@dataclass
class Unaligned:
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    omc_quat: np.ndarray
    omc_pos: np.ndarray
    frames: Frames

    @property
    def gyr_bias(self) -> np.ndarray:
        return self.frames.gyr_bias


def unalign(trial: Trial, rng_or_frames: np.random.Generator | Frames, *, crop: slice = slice(None)) -> Unaligned:
    """OMC data in frames M and B given by ``Frames`` (or random ones); BROAD's own frames are
    the truth (opt_quat is sensor-to-ENU and opt_pos is in ENU)."""
    f = rng_or_frames if isinstance(rng_or_frames, Frames) else random_frames(rng_or_frames)
    q_se = trial.opt_quat[crop]
    # q_SE = q_EM ⊗ q_MB ⊗ q_BS  ⇒  q_MB = q_EM* ⊗ q_SE ⊗ q_BS*.
    omc_quat = quat_mul(quat_mul(quat_conj(f.q_earth_omc), q_se), quat_conj(f.q_sensor_body))
    omc_pos = quat_rotate(quat_conj(f.q_earth_omc), trial.opt_pos[crop])
    return Unaligned(trial.gyr[crop] + f.gyr_bias, trial.acc[crop], trial.mag[crop], omc_quat, omc_pos, f)


def raw_recordings(
    trial: Trial, frames: Frames, offset_s: float, drift_ppm: float, crop: slice = slice(None)
) -> tuple[dict, dict, Unsynced]:
    """Raw IMU and OMC recordings (fields of the raw file format) of an un-aligned, un-synchronized trial."""
    u = unalign(trial, frames, crop=crop)
    shifted = replace(
        trial, gyr=u.gyr, acc=u.acc, mag=u.mag, opt_quat=u.omc_quat, opt_pos=u.omc_pos, movement=trial.movement[crop]
    )
    s = unsync(shifted, offset_s, drift_ppm)
    c = len(u.gyr) - len(s.gyr)
    s = replace(s, reference=trial.opt_quat[crop][c:])
    imu = {"imu_gyr": s.gyr, "imu_acc": u.acc[c:], "imu_mag": u.mag[c:], "sampling_rate": trial.rate}
    omc = {"opt_quat": s.omc_quat, "opt_pos": s.omc_pos, "sampling_rate": OMC_RATE}
    return imu, omc, s


def heading_offset_and_rmse(est: np.ndarray, ref: np.ndarray, movement: np.ndarray) -> tuple[float, float]:
    """Circular-mean heading of ``est ⊗ ref*`` over motion (deg) and the total RMSE (deg) once it
    is removed; samples where either side is NaN are left out."""
    use = movement & np.isfinite(ref).all(axis=1) & np.isfinite(est).all(axis=1)
    qe = quat_mul(est[use], quat_conj(ref[use]))
    psi = float(np.angle(np.mean(np.exp(2j * np.arctan2(qe[:, 3], qe[:, 0])))))
    corrected = quat_mul(quat_from_axis_angle([0, 0, 1], -psi), est)
    return float(np.rad2deg(psi)), trial_rmse(np.where(use[:, None], corrected, ref), ref, use).total


def write_h5(path, fields: dict) -> None:
    """A raw recording as HDF5: arrays as datasets, ``sampling_rate`` as an attribute."""
    with h5py.File(path, "w") as f:
        for k, v in fields.items():
            if k == "sampling_rate":
                f.attrs[k] = v
            else:
                f[k] = v
