"""The BROAD paper's Kalman filters in the Rust core: ``lig`` (Algorithm C, Ligorio & Sabatini) and
``guo`` (Algorithm D, Guo et al.'s fast Kalman filter). Equations, initialisation, ``P₀`` and how
GUO differs from ``ahrs.filters.FKF`` are in ``crates/core/src/filters/{guo,lig}.rs``.

Both have a fused grid kernel (every setting on every trial, metric accumulated in the sample
loop, parallel over settings × trials). :func:`guo_numpy` and :func:`lig_numpy` are the same
filters written out in NumPy, kept as the reference the Rust code is tested against.
"""

from __future__ import annotations

import numpy as np

from broadbench import _core
from broadbench.algorithms.registry import register
from broadbench.algorithms.spec import Algorithm, Param
from broadbench.frames import quat_from_matrix

# Defaults: the TAGP setting found on the 30 present trials (grid + local refinement, see docs/algorithms.md);
# for GUO only the ratios matter beyond the start-up transient, since P₀ is fixed.
GUO_PARAMS = (
    Param("sigma_gyr", 0.002, "rad/s", (1e-5, 10.0), "log", doc="gyroscope noise std (process noise)"),
    Param("sigma_acc", 0.0037, "", (1e-5, 10.0), "log", doc="noise std of the normalised accelerometer"),
    Param("sigma_mag", 0.01, "", (1e-5, 10.0), "log", doc="noise std of the normalised magnetometer"),
)
# LIG is invariant to a common scale of all its σ (P₀ is built from them too): only ratios matter.
# Defaults: the leaderboard's continuous-search optimum, rescaled to σ_acc = 0.2 m/s² and rounded.
LIG_PARAMS = (
    Param("c_a", 0.8, "", (0.0, 0.9999), doc="AR(1) coefficient of the linear acceleration, per sample"),
    Param("c_b", 0.17, "", (0.0, 0.99999), doc="AR(1) coefficient of the magnetic disturbance, per sample"),
    Param("sigma_gyr", 0.0072, "rad/s", (1e-6, 100.0), "log", doc="gyroscope noise std"),
    Param("sigma_acc", 0.2, "m/s²", (1e-4, 1000.0), "log", doc="accelerometer noise std"),
    Param("sigma_mag", 0.01, "µT", (1e-6, 1000.0), "log", doc="magnetometer noise std"),
    Param("sigma_lin", 0.09, "m/s²", (1e-4, 1000.0), "log", doc="driving noise of the linear-acceleration AR process"),
    Param("sigma_dist", 2.1, "µT", (1e-4, 10000.0), "log", doc="driving noise of the magnetic-disturbance AR process"),
)
GUO_ORDER = tuple(p.name for p in GUO_PARAMS)
LIG_ORDER = tuple(p.name for p in LIG_PARAMS)


def kernel_trials(trials) -> list[tuple]:
    """Trials as the Rust grid kernels take them: (gyr, acc, mag, opt_quat, movement, rate)."""
    return [(t.gyr, t.acc, t.mag, t.opt_quat, t.movement, t.rate) for t in trials]


def settings_array(settings: list[dict], order: tuple[str, ...]) -> np.ndarray:
    return np.ascontiguousarray([[s[name] for name in order] for s in settings], dtype=np.float64).reshape(
        -1, len(order)
    )


def guo(trial, variant: str, params: dict) -> np.ndarray:
    return _core.guo(trial.gyr, trial.acc, trial.mag, trial.rate, *(params[n] for n in GUO_ORDER))


def lig(trial, variant: str, params: dict) -> np.ndarray:
    return _core.lig(trial.gyr, trial.acc, trial.mag, trial.rate, *(params[n] for n in LIG_ORDER))


def guo_grid(trials, variant: str, settings: list[dict]) -> np.ndarray:
    return _core.guo_grid(kernel_trials(trials), settings_array(settings, GUO_ORDER))


def lig_grid(trials, variant: str, settings: list[dict]) -> np.ndarray:
    return _core.lig_grid(kernel_trials(trials), settings_array(settings, LIG_ORDER))


# --- NumPy references ----------------------------------------------------------------------------


def _triad(up: np.ndarray, mag: np.ndarray) -> np.ndarray | None:
    n_up = np.linalg.norm(up)
    if n_up == 0:
        return None
    up = up / n_up
    east = np.cross(mag, up)
    n_east = np.linalg.norm(east)
    if n_east == 0:
        return None
    east /= n_east
    return quat_from_matrix(np.stack([east, np.cross(up, east), up]))


def _rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def guo_xi(q: np.ndarray) -> np.ndarray:
    """Ξ(q) with q ⊗ [0, v] = Ξ(q)·v."""
    w, x, y, z = q
    return np.array([[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]])


def guo_measurement(acc: np.ndarray, mag: np.ndarray, prior: np.ndarray):
    """TRIAD measurement quaternion (sign next to ``prior``) and its Jacobian w.r.t. (â, m̂)."""
    a, m = acc / np.linalg.norm(acc), mag / np.linalg.norm(mag)
    d = a @ m
    m_n = np.sqrt(max(1.0 - d * d, 0.0))
    if m_n < 1e-6:
        return None
    q = _triad(a, m)
    assert q is not None  # m_n >= 1e-6: a and m are not parallel, so TRIAD is defined
    if q @ prior < 0:
        q = -q
    r = _rotation(q)
    big_m = np.zeros((3, 6))
    big_m[0, :3], big_m[1, :3] = r[1], -r[0]
    big_m[2, :3], big_m[2, 3:] = -d * r[0] / m_n, r[0] / m_n
    w, x, y, z = q
    right = np.array([[-x, -y, -z], [w, z, -y], [-z, w, x], [y, -x, w]])  # [0, v] ⊗ q = right·v
    return q, 0.5 * right @ big_m


def guo_numpy(
    gyr, acc, mag, rate: float, q0, sigma_gyr: float, sigma_acc: float, sigma_mag: float, p0: float = 1e-2
) -> np.ndarray:
    """Reference GUO: one predict + update per sample from ``q0`` with P₀ = p0·I."""
    dt = 1.0 / rate
    q, p = np.asarray(q0, float) / np.linalg.norm(q0), np.eye(4) * p0
    sigma_am = np.diag([sigma_acc**2] * 3 + [sigma_mag**2] * 3)
    out = np.empty((len(gyr), 4))
    for k in range(len(gyr)):
        wx, wy, wz = 0.5 * dt * np.asarray(gyr[k])
        phi = np.array([[1, -wx, -wy, -wz], [wx, 1, wz, -wy], [wy, -wz, 1, wx], [wz, wy, -wx, 1]])
        xi = guo_xi(q)
        p = phi @ p @ phi.T + (0.5 * dt * sigma_gyr) ** 2 * xi @ xi.T
        q = phi @ q
        meas = guo_measurement(np.asarray(acc[k], float), np.asarray(mag[k], float), q)
        if meas is not None:
            qy, jac = meas
            r = jac @ sigma_am @ jac.T
            r += np.trace(r) / 3 * np.outer(qy, qy)
            gain = p @ np.linalg.inv(p + r)
            q = q + gain @ (qy - q)
            p = (np.eye(4) - gain) @ p
            p = 0.5 * (p + p.T)
        q = q / np.linalg.norm(q)
        out[k] = q
    return out


def _skew(v):
    x, y, z = v
    return np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])


def lig_numpy(
    gyr, acc, mag, rate: float, q0, c_a, c_b, sigma_gyr, sigma_acc, sigma_mag, sigma_lin, sigma_dist
) -> np.ndarray:
    """Reference LIG: two 6-state linear KFs (state [v; d], H = [I I]) and TRIAD."""
    from scipy.spatial.transform import Rotation

    dt = 1.0 / rate
    # exp(−[ω×]Δt) for every sample at once: the sensor turns by ωΔt, earth-fixed vectors by the inverse.
    phis = Rotation.from_rotvec(-np.asarray(gyr, float) * dt).as_matrix()
    h = np.hstack([np.eye(3), np.eye(3)])
    specs = [(np.asarray(acc, float), c_a, sigma_acc, sigma_lin), (np.asarray(mag, float), c_b, sigma_mag, sigma_dist)]
    states: list = [None, None]
    q = np.asarray(q0, float) / np.linalg.norm(q0)
    out = np.empty((len(gyr), 4))
    for k in range(len(gyr)):
        phi = phis[k]
        for i, (y, c, s, s_ar) in enumerate(specs):
            if states[i] is None:
                states[i] = (np.concatenate([y[k], np.zeros(3)]), np.diag([s**2] * 3 + [s_ar**2 / (1 - c * c)] * 3))
                continue
            x, p = states[i]
            f = np.zeros((6, 6))
            f[:3, :3], f[3:, 3:] = phi, c * np.eye(3)
            sk = _skew(x[:3])
            qn = np.zeros((6, 6))
            qn[:3, :3], qn[3:, 3:] = (dt * sigma_gyr) ** 2 * sk @ sk.T, s_ar**2 * np.eye(3)
            x, p = f @ x, f @ p @ f.T + qn
            gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + s**2 * np.eye(3))
            x, p = x + gain @ (y[k] - h @ x), (np.eye(6) - gain @ h) @ p
            states[i] = (x, 0.5 * (p + p.T))
        qt = _triad(states[0][0][:3], states[1][0][:3])
        if qt is not None:
            q = -qt if qt @ q < 0 else qt
        out[k] = q
    return out


_VERSION = f"rust-{_core.__version__}"
register(
    Algorithm(
        "guo",
        "GUO: Guo et al.'s fast Kalman filter (quaternion state, TRIAD measurement with a dynamic "
        "magnetic reference; the paper's Algorithm D)",
        guo,
        GUO_PARAMS,
        ("9D",),
        runs_in="rust",
        version=f"{_VERSION}/guo-1",
        grid_kernel=guo_grid,
        source="broadbench_core::filters::guo",
    )
)
register(
    Algorithm(
        "lig",
        "LIG: Ligorio & Sabatini's Kalman filter with a dynamic inclinometer (two linear 6-state "
        "filters + TRIAD; the paper's Algorithm C)",
        lig,
        LIG_PARAMS,
        ("9D",),
        runs_in="rust",
        version=f"{_VERSION}/lig-1",
        grid_kernel=lig_grid,
        source="broadbench_core::filters::lig",
    )
)
