//! Binding of x-io's Fusion AHRS: one run per trial, and the fused grid over settings given as rows
//! of an (S, 4) array (gain, acceleration_rejection, magnetic_rejection, rejection_timeout). The grid
//! is `broadbench_core::grid::grid_scalar`: rayon over (setting, trial), metric fused, no trajectory.

use broadbench_core::filters::fusion::{Fusion, FusionParams};
use broadbench_core::{filters, grid};
use numpy::{PyArray2, PyArray3, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{imu, rows, scalar_grid_array, to_array2, value_error, GridTrial};

/// `9D` runs `FusionAhrsUpdate`, `6D` `FusionAhrsUpdateNoMagnetometer`.
fn magnetometer(variant: &str) -> PyResult<bool> {
    match variant {
        "9D" => Ok(true),
        "6D" => Ok(false),
        _ => Err(PyValueError::new_err(format!(
            "fusion variant '{variant}': expected 9D or 6D"
        ))),
    }
}

fn params(s: &[f64; 4], magnetometer: bool) -> FusionParams {
    FusionParams {
        gain: s[0],
        acceleration_rejection: s[1],
        magnetic_rejection: s[2],
        rejection_timeout: s[3],
        magnetometer,
    }
}

/// Fusion over a trial from the identity, as `imufusion` starts, (N, 4) sensor-to-ENU.
#[pyfunction]
#[pyo3(signature = (gyr, acc, mag, rate, gain, acceleration_rejection, magnetic_rejection, rejection_timeout, variant="9D"))]
#[allow(clippy::too_many_arguments)]
pub fn fusion<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    rate: f64,
    gain: f64,
    acceleration_rejection: f64,
    magnetic_rejection: f64,
    rejection_timeout: f64,
    variant: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = params(
        &[gain, acceleration_rejection, magnetic_rejection, rejection_timeout],
        magnetometer(variant)?,
    );
    let arrays = (gyr, acc, mag);
    let data = imu(&arrays)?;
    let identity = [1.0, 0.0, 0.0, 0.0];
    let out = py
        .detach(|| filters::run::<Fusion>(&p, &data, rate, Some(&identity)))
        .map_err(value_error)?;
    Ok(to_array2(py, out))
}

/// Fused Fusion grid: `settings` (S, 4) rows (gain, acceleration_rejection, magnetic_rejection,
/// rejection_timeout); RMSE in rad (S, T, 3); `threads` caps the rayon pool (default: all cores).
#[pyfunction]
#[pyo3(signature = (trials, settings, variant="9D", threads=None))]
pub fn fusion_grid<'py>(
    py: Python<'py>,
    trials: Vec<GridTrial<'py>>,
    settings: PyReadonlyArray2<'py, f64>,
    variant: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let magnetometer = magnetometer(variant)?;
    let params: Vec<FusionParams> = rows::<4>(&settings, "settings")?
        .iter()
        .map(|s| params(s, magnetometer))
        .collect();
    scalar_grid_array(py, &trials, grid::ScalarSettings::Fusion(&params), threads)
}
