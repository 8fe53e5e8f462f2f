//! Bindings of the GUO and LIG Kalman filters: one run per trial, and the fused grid over settings
//! given as rows of an (S, P) array (GUO: sigma_gyr, sigma_acc, sigma_mag; LIG: c_a, c_b,
//! sigma_gyr, sigma_acc, sigma_mag, sigma_lin, sigma_dist). The grid is
//! `broadbench_core::grid::grid_scalar`: rayon over (setting, trial), metric fused, no trajectory.

use broadbench_core::filters::guo::{Guo, GuoParams};
use broadbench_core::filters::lig::{Lig, LigParams};
use broadbench_core::{filters, grid};
use numpy::{PyArray2, PyArray3, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::{imu, rows, scalar_grid_array, to_array2, value_error, GridTrial};

fn guo_params(s: &[f64; 3]) -> GuoParams {
    GuoParams {
        sigma_gyr: s[0],
        sigma_acc: s[1],
        sigma_mag: s[2],
        ..GuoParams::default()
    }
}

fn lig_params(s: &[f64; 7]) -> LigParams {
    LigParams {
        c_a: s[0],
        c_b: s[1],
        sigma_gyr: s[2],
        sigma_acc: s[3],
        sigma_mag: s[4],
        sigma_lin: s[5],
        sigma_dist: s[6],
    }
}

/// GUO over a trial from `q0` (default: the published first-sample orientation), (N, 4) ENU.
#[pyfunction]
#[pyo3(signature = (gyr, acc, mag, rate, sigma_gyr, sigma_acc, sigma_mag, q0=None))]
#[allow(clippy::too_many_arguments)]
pub fn guo<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    rate: f64,
    sigma_gyr: f64,
    sigma_acc: f64,
    sigma_mag: f64,
    q0: Option<[f64; 4]>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let arrays = (gyr, acc, mag);
    let data = imu(&arrays)?;
    let p = guo_params(&[sigma_gyr, sigma_acc, sigma_mag]);
    let out = py
        .detach(|| filters::run::<Guo>(&p, &data, rate, q0.as_ref()))
        .map_err(value_error)?;
    Ok(to_array2(py, out))
}

/// LIG over a trial (N, 4) ENU; `q0` is only the output before the first sample initialises it.
#[pyfunction]
#[pyo3(signature = (gyr, acc, mag, rate, c_a, c_b, sigma_gyr, sigma_acc, sigma_mag, sigma_lin, sigma_dist, q0=None))]
#[allow(clippy::too_many_arguments)]
pub fn lig<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    rate: f64,
    c_a: f64,
    c_b: f64,
    sigma_gyr: f64,
    sigma_acc: f64,
    sigma_mag: f64,
    sigma_lin: f64,
    sigma_dist: f64,
    q0: Option<[f64; 4]>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let arrays = (gyr, acc, mag);
    let data = imu(&arrays)?;
    let p = lig_params(&[c_a, c_b, sigma_gyr, sigma_acc, sigma_mag, sigma_lin, sigma_dist]);
    let out = py
        .detach(|| filters::run::<Lig>(&p, &data, rate, q0.as_ref()))
        .map_err(value_error)?;
    Ok(to_array2(py, out))
}

/// Fused GUO grid: `settings` (S, 3) rows (sigma_gyr, sigma_acc, sigma_mag); RMSE in rad (S, T, 3);
/// `threads` caps the rayon pool (default: all cores).
#[pyfunction]
#[pyo3(signature = (trials, settings, threads=None))]
pub fn guo_grid<'py>(
    py: Python<'py>,
    trials: Vec<GridTrial<'py>>,
    settings: PyReadonlyArray2<'py, f64>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let params: Vec<GuoParams> = rows::<3>(&settings, "settings")?.iter().map(guo_params).collect();
    scalar_grid_array(py, &trials, grid::ScalarSettings::Guo(&params), threads)
}

/// Fused LIG grid: `settings` (S, 7) rows (c_a, c_b, sigma_gyr, sigma_acc, sigma_mag, sigma_lin,
/// sigma_dist); RMSE in rad (S, T, 3); `threads` caps the rayon pool (default: all cores).
#[pyfunction]
#[pyo3(signature = (trials, settings, threads=None))]
pub fn lig_grid<'py>(
    py: Python<'py>,
    trials: Vec<GridTrial<'py>>,
    settings: PyReadonlyArray2<'py, f64>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let params: Vec<LigParams> = rows::<7>(&settings, "settings")?.iter().map(lig_params).collect();
    scalar_grid_array(py, &trials, grid::ScalarSettings::Lig(&params), threads)
}
