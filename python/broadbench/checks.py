"""Array checks at every boundary: readers, algorithm outputs, metric inputs.

One function per property (shape and dtype, length, finiteness, unit norm, sampling rate); each
raises a one-line :class:`~broadbench.errors.DataError` that names the array (``subject``, e.g.
"field 'imu_gyr'"; empty when ``where`` already names it, as for a function's argument), the file or
caller (``where``) and, for rows, the first offending sample.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from broadbench.errors import DataError

FINITE_IMU_HINT = "IMU channels must be finite; repair or drop those samples"


def _has(subject: str) -> str:
    return f"{subject} has" if subject else "has"


def where_of(trial) -> str:
    """How errors name a trial: its file when it has one, else its name."""
    return str(trial.path) if getattr(trial, "path", None) else trial.name


def rows(
    a,
    width: int,
    subject: str,
    where: str | None,
    *,
    n: int | None = None,
    kind: type[np.generic] | None = np.floating,
    hint: str | None = None,
) -> np.ndarray:
    """``a`` as a C-contiguous float64 (N, width) array; ``n`` (when given) is the N the message expects.

    ``kind`` is the dtype family the input must have (``np.floating``, ``np.number``), or None to
    convert whatever NumPy can."""
    a = np.asarray(a)
    if a.ndim != 2 or a.shape[1] != width:
        raise DataError(f"{_has(subject)} shape {a.shape}, expected ({n or 'N'}, {width})", where=where, hint=hint)
    # Complex numbers would lose their imaginary part with only a warning, and text would not convert.
    if a.dtype.kind not in "biuf":
        raise DataError(f"{_has(subject)} dtype {a.dtype}, expected real numbers", where=where, hint=hint)
    if kind is not None and not np.issubdtype(a.dtype, kind):
        expected = "floating point" if kind is np.floating else "numbers"
        raise DataError(f"{_has(subject)} dtype {a.dtype}, expected {expected}", where=where, hint=hint)
    return np.ascontiguousarray(a, dtype=np.float64)


def length(a, n: int, subject: str, where: str | None, *, like: str = "", hint: str | None = None) -> None:
    """``a`` has ``n`` samples (``like`` names what set ``n``)."""
    if len(a) != n:
        like = f" like {like}" if like else ""
        raise DataError(f"{_has(subject)} {len(a)} samples, expected {n}{like}", where=where, hint=hint)


def same_length(arrays: Mapping[str, np.ndarray], where: str | None, *, what: str = "field") -> int:
    """All arrays have the length of the first; returns it."""
    names = list(arrays)
    n = len(arrays[names[0]])
    for name in names[1:]:
        length(arrays[name], n, f"{what} '{name}'", where, like=names[0])
    return n


def finite(a: np.ndarray, subject: str, where: str | None, *, hint: str | None = None) -> None:
    """Every row of ``a`` is finite."""
    ok = np.isfinite(a)
    bad = ~ok.all(axis=tuple(range(1, ok.ndim))) if ok.ndim > 1 else ~ok
    if bad.any():
        raise DataError(f"{_has(subject)} NaN/Inf at sample {int(np.argmax(bad))}", where=where, hint=hint)


def unit_norm(
    q: np.ndarray, subject: str, where: str | None, *, tol: float, skip_nan: bool = False, hint: str | None = None
) -> None:
    """Every row of ``q`` has norm 1 within ``tol``; ``skip_nan`` leaves out non-finite rows (lost tracking)."""
    index = np.flatnonzero(np.isfinite(q).all(axis=1)) if skip_nan else np.arange(len(q))
    norms = np.linalg.norm(q[index], axis=1)
    if norms.size and np.abs(norms - 1.0).max() > tol:
        worst = int(np.argmax(np.abs(norms - 1.0)))
        raise DataError(
            f"{subject} is not a unit quaternion at sample {int(index[worst])} (norm {norms[worst]:.4f})",
            where=where,
            hint=hint,
        )


RATE_RANGE_HZ = (1.0, 100_000.0)
"""Sampling rates accepted (BROAD: 285.7 Hz); outside, a number is a unit mix-up (kHz, a period in s), not a rate."""


def rate(value, where: str | None, subject: str = "sampling_rate", *, hint: str | None = None) -> float:
    """A sampling rate: exactly one real number (an attribute, a 1×1 matrix) of Hz in :data:`RATE_RANGE_HZ`."""
    a = np.asarray(value)
    if a.dtype.kind not in "iuf" or a.size != 1:
        shown = f"{a.reshape(-1)[0].item()!r}" if a.size == 1 else f"{a.size} values"
        raise DataError(f"{subject} is {shown} (dtype {a.dtype}), expected one number", where=where, hint=hint)
    value = float(a.reshape(-1)[0])
    lo, hi = RATE_RANGE_HZ
    if not (np.isfinite(value) and lo <= value <= hi):
        raise DataError(f"{subject} is {value:g} Hz, outside {lo:g}–{hi:g} Hz", where=where, hint="give the rate in Hz")
    return value


ESTIMATE_NORM_TOL = 1e-2
_CLEAR_MARGIN = 1e-9
"""Relative room :func:`clearly_unit` leaves inside the tolerance: far more than the few ulp by which its
sums of squares may differ from :func:`unit_norm`'s norms, so whatever it clears, unit_norm passes too."""


def clearly_unit(q: np.ndarray, tol: float) -> bool:
    """True when every row of the (N, 4) ``q`` is finite with a norm inside ``1 ± tol`` by a margin: one
    pass over the squared norms (a NaN or Inf makes its row's sum non-finite, and min/max NaN), without
    the temporaries of :func:`finite` and :func:`unit_norm`. False decides nothing: those then judge."""
    if not len(q):
        return True
    n2 = np.einsum("ij,ij->i", q, q)
    lo, hi = n2.min(), n2.max()
    return bool((1 - tol) ** 2 * (1 + _CLEAR_MARGIN) <= lo and hi <= (1 + tol) ** 2 * (1 - _CLEAR_MARGIN))


def check_estimate(q, trial, where: str) -> np.ndarray:
    """An algorithm's or user's trajectory for ``trial``: (N, 4) unit quaternions, one per IMU sample."""
    subject = f"estimate for {trial.name}"
    q = rows(q, 4, subject, where, n=trial.n_samples, kind=np.number)
    length(q, trial.n_samples, subject, where, like="the trial", hint="estimates need one quaternion per IMU sample")
    # Every grid cell passes through here: the good estimate is cleared in one pass, and only one it cannot
    # clear is judged (and its bad sample named) by the checks themselves.
    if not clearly_unit(q, ESTIMATE_NORM_TOL):
        finite(q, subject, where)
        unit_norm(q, subject, where, tol=ESTIMATE_NORM_TOL, hint="give unit quaternions, w first")
    return q
