"""The paper's error metrics (Section 4.3): total, heading and inclination error and their RMSE.

``q_e = q ⊗ q_ref⁻¹`` is the error in the earth frame; with ``q_e = [w, x, y, z]``
``e = 2·acos|w|``, ``e_h = 2·atan|z/w|``, ``e_i = 2·acos√(w²+z²)``. The RMSE of a trial counts the
movement samples whose ground truth is not NaN; a set of trials is summarised by the mean of RMSEs.

The fast path is the Rust kernel (an ``atan2`` form that stays accurate near zero error);
:func:`error_angles_numpy` is the paper's formula written out in NumPy, kept as the reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Literal

import numpy as np

from broadbench import _core, checks


class Metric(str, Enum):
    TOTAL = "total"
    HEADING = "heading"
    INCLINATION = "inclination"

    @property
    def key(self) -> str:
        """The JSON key of this metric's RMSE in degrees."""
        return f"{self.value}_rmse_deg"


METRICS = tuple(Metric)


@dataclass(frozen=True)
class Rmse:
    """Total, heading and inclination RMSE in degrees."""

    total: float
    heading: float
    inclination: float

    @classmethod
    def from_rad(cls, values) -> Rmse:
        t, h, i = np.rad2deg(np.asarray(values, dtype=float))
        return cls(float(t), float(h), float(i))

    def __getitem__(self, metric: Metric | str) -> float:
        return getattr(self, Metric(metric).value)

    def as_dict(self) -> dict[str, float]:
        return {m.key: self[m] for m in METRICS}

    @classmethod
    def mean(cls, values: list[Rmse]) -> Rmse:
        if not values:
            return cls(float("nan"), float("nan"), float("nan"))
        a = np.array([[v.total, v.heading, v.inclination] for v in values])
        return cls(*map(float, a.mean(axis=0)))


def _as_quats(q, what: str) -> np.ndarray:
    return checks.rows(q, 4, what, None, kind=None, hint="quaternions w first")


def error_angles_numpy(est, reference) -> np.ndarray:
    """Reference implementation: the paper's acos/atan formulas, (N, 3) rad, NaN rows kept."""
    from broadbench.frames import quat_conj, quat_mul, quat_normalize

    qe = quat_mul(quat_normalize(est), quat_conj(quat_normalize(reference)))
    w, z = qe[:, 0], qe[:, 3]
    total = 2 * np.arccos(np.clip(np.abs(w), 0, 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        heading = 2 * np.arctan(np.abs(z / w))
    heading = np.where(w == 0, np.pi, heading)
    inclination = 2 * np.arccos(np.clip(np.sqrt(w**2 + z**2), 0, 1))
    return np.stack([total, heading, inclination], axis=1)


def error_angles(est, reference, *, impl: Literal["rust", "numpy"] = "rust") -> np.ndarray:
    """Per-sample [total, heading, inclination] error in rad, shape (N, 3); NaN where the reference is NaN."""
    e, r = _as_quats(est, "estimate"), _as_quats(reference, "reference")
    checks.same_length({"estimate": e, "reference": r}, None, what="argument")
    if impl == "numpy":
        return error_angles_numpy(e, r)
    return _core.error_angles(e, r)


def trial_rmse(est, reference, movement, *, impl: Literal["rust", "numpy"] = "rust") -> Rmse:
    """RMSE over movement samples with valid reference, in degrees."""
    e, r = _as_quats(est, "estimate"), _as_quats(reference, "reference")
    m = np.ascontiguousarray(movement, dtype=bool)
    checks.same_length({"estimate": e, "reference": r, "movement": m}, None, what="argument")
    if impl == "numpy":
        angles = error_angles_numpy(e, r)
        use = m & np.isfinite(r).all(axis=1)
        if not use.any():
            return Rmse.from_rad([np.nan] * 3)
        return Rmse.from_rad(np.sqrt(np.mean(angles[use] ** 2, axis=0)))
    return Rmse.from_rad(_core.trial_rmse(e, r, m))
