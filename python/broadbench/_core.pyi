# Type stubs for the Rust extension module (crates/py). tests/test_stubs.py checks them against it.
from typing import final

import numpy as np
import numpy.typing as npt

__version__: str

def error_angles(est: npt.NDArray[np.float64], reference: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def trial_rmse(
    est: npt.NDArray[np.float64], reference: npt.NDArray[np.float64], movement: npt.NDArray[np.bool_]
) -> tuple[float, float, float]: ...
def strapdown(
    gyr: npt.NDArray[np.float64], rate: float, q0: tuple[float, float, float, float]
) -> npt.NDArray[np.float64]: ...

# GUO / LIG Kalman filters (crates/py/src/kalman.rs). Grid trials: (gyr, acc, mag, opt_quat, movement, rate).
_GridTrial = tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    float,
]

def guo(
    gyr: npt.NDArray[np.float64],
    acc: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    rate: float,
    sigma_gyr: float,
    sigma_acc: float,
    sigma_mag: float,
    q0: tuple[float, float, float, float] | None = None,
) -> npt.NDArray[np.float64]: ...
def lig(
    gyr: npt.NDArray[np.float64],
    acc: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    rate: float,
    c_a: float,
    c_b: float,
    sigma_gyr: float,
    sigma_acc: float,
    sigma_mag: float,
    sigma_lin: float,
    sigma_dist: float,
    q0: tuple[float, float, float, float] | None = None,
) -> npt.NDArray[np.float64]: ...
def guo_grid(
    trials: list[_GridTrial], settings: npt.NDArray[np.float64], threads: int | None = None
) -> npt.NDArray[np.float64]: ...
def lig_grid(
    trials: list[_GridTrial], settings: npt.NDArray[np.float64], threads: int | None = None
) -> npt.NDArray[np.float64]: ...

# x-io Fusion AHRS (crates/py/src/fusion.rs). Variants: 9D|6D; settings rows (gain, acceleration_rejection,
# magnetic_rejection, rejection_timeout).
def fusion(
    gyr: npt.NDArray[np.float64],
    acc: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    rate: float,
    gain: float,
    acceleration_rejection: float,
    magnetic_rejection: float,
    rejection_timeout: float,
    variant: str = "9D",
) -> npt.NDArray[np.float64]: ...
def fusion_grid(
    trials: list[_GridTrial], settings: npt.NDArray[np.float64], variant: str = "9D", threads: int | None = None
) -> npt.NDArray[np.float64]: ...

# x-io Madgwick / Mahony (crates/py/src/lib.rs). Variants: madgwick xio|fixed|fixed64, mahony xio|f64;
# isa: auto|avx512|avx2|portable|scalar. Grid outputs are (S, T, 3) RMSE in rad.
def madgwick(
    gyr: npt.NDArray[np.float64],
    acc: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    rate: float,
    beta: float,
    variant: str = "xio",
    q0: tuple[float, float, float, float] | None = None,
) -> npt.NDArray[np.float64]: ...
def mahony(
    gyr: npt.NDArray[np.float64],
    acc: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    rate: float,
    kp: float,
    ki: float,
    variant: str = "xio",
    q0: tuple[float, float, float, float] | None = None,
) -> npt.NDArray[np.float64]: ...
def initial_orientation(acc: tuple[float, float, float], mag: tuple[float, float, float]) -> list[float]: ...
def cpu_isa() -> str: ...
def grid_precision(algorithm: str, variant: str) -> str: ...

@final
class PreparedTrials:
    """Trials checked and converted once for the lane grid kernels (``"float32"`` or ``"float64"``)."""

    def __new__(cls, trials: list[_GridTrial], precision: str) -> PreparedTrials: ...
    @property
    def precision(self) -> str: ...
    def __len__(self) -> int: ...

def madgwick_grid(
    trials: PreparedTrials | list[_GridTrial],
    beta: npt.NDArray[np.float64],
    variant: str = "xio",
    isa: str = "auto",
    threads: int | None = None,
) -> npt.NDArray[np.float64]: ...
def mahony_grid(
    trials: PreparedTrials | list[_GridTrial],
    kp: npt.NDArray[np.float64],
    ki: npt.NDArray[np.float64],
    variant: str = "xio",
    isa: str = "auto",
    threads: int | None = None,
) -> npt.NDArray[np.float64]: ...

PLUGIN_ABI_VERSION: int
PLUGIN_MAX_PARAMS: int
PLUGIN_SCORE_LANES: int
# (init address, step address, sizeof(bb_real), state bytes) of a loaded C plugin.
_PluginDescriptor = tuple[int, int, int, int]

def plugin_grid(
    trials: list[_GridTrial],
    plugin: _PluginDescriptor,
    params: npt.NDArray[np.float64],
    threads: int | None = None,
) -> tuple[npt.NDArray[np.float64], list[str]]: ...
def plugin_run(
    gyr: npt.NDArray[np.float64],
    acc: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    rate: float,
    plugin: _PluginDescriptor,
    params: list[float],
) -> npt.NDArray[np.float64]: ...
def plugin_score(
    quats: npt.NDArray[np.float64],
    reference: npt.NDArray[np.float64],
    valid: npt.NDArray[np.bool_],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]: ...
