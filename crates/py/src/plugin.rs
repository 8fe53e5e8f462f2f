//! Binding of C filter plugins: Python loads the library (`ctypes`) and passes the addresses of
//! `broadbench_init` / `broadbench_step` with the layout its info struct declares.

use broadbench_core::plugin::{self, InitFn, Plugin, PluginParams, Step, StepFn};
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{imu, rows, to_array2, to_array3, trial_views, value_error, GridTrial, ImuArrays};

/// `(init address, step address, sizeof(bb_real), state bytes)`, as `broadbench.algorithms.cplugin` reads them.
type Descriptor = (usize, usize, u32, usize);

fn plugin_of(d: Descriptor, n_params: usize) -> PyResult<Plugin> {
    let (init, step, real_size, state_size) = d;
    if init == 0 || step == 0 {
        return Err(PyValueError::new_err("plugin: null function address"));
    }
    // SAFETY: the caller passes the addresses of the library's exported `broadbench_init` and
    // `broadbench_step` (declared by broadbench_plugin.h with exactly these signatures) and keeps the
    // library loaded; what the user's code does inside them is the user's, as with any plugin.
    unsafe {
        let init: InitFn = std::mem::transmute::<usize, InitFn>(init);
        let step = match real_size {
            4 => Step::F32(std::mem::transmute::<usize, StepFn<f32>>(step)),
            8 => Step::F64(std::mem::transmute::<usize, StepFn<f64>>(step)),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "plugin: sizeof(bb_real) is {real_size}, expected 4 (float) or 8 (double)"
                )))
            }
        };
        Plugin::new(init, step, state_size, n_params).map_err(value_error)
    }
}

fn settings_of(plugin: Plugin, params: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<PluginParams>> {
    let shape = params.shape();
    let flat = params
        .as_slice()
        .map_err(|_| PyValueError::new_err("params: must be a C-contiguous float64 (S, P) array"))?;
    let p = shape[1];
    (0..shape[0])
        .map(|i| PluginParams::new(plugin, &flat[i * p..(i + 1) * p]).map_err(value_error))
        .collect()
}

/// Fused grid of a C plugin over the rows of `params` (S, P): RMSE in rad (S, T, 3) and per cell
/// (row-major) an empty string or why it failed.
#[pyfunction]
#[pyo3(signature = (trials, plugin, params, threads=None))]
pub fn plugin_grid<'py>(
    py: Python<'py>,
    trials: Vec<GridTrial<'py>>,
    plugin: Descriptor,
    params: PyReadonlyArray2<'py, f64>,
    threads: Option<usize>,
) -> PyResult<(Bound<'py, numpy::PyArray3<f64>>, Vec<String>)> {
    let views = trial_views(&trials)?;
    let settings = settings_of(plugin_of(plugin, params.shape()[1])?, &params)?;
    let cells = py
        .detach(|| broadbench_core::grid::with_threads(threads, || plugin::plugin_grid(&views, &settings)))
        .and_then(|r| r)
        .map_err(value_error)?;
    let mut reasons = Vec::with_capacity(cells.len());
    let rmse = cells
        .into_iter()
        .map(|c| match c {
            Ok(r) => {
                reasons.push(String::new());
                r
            }
            Err(e) => {
                reasons.push(e.to_string());
                [f64::NAN; 3]
            }
        })
        .collect();
    Ok((to_array3(py, rmse, settings.len(), views.len()), reasons))
}

/// A C plugin over one trial from the published initial orientation, (N, 4) sensor-to-ENU; a
/// failing cell (init error, NaN or non-unit quaternion) is a `ValueError` naming the sample.
#[pyfunction]
pub fn plugin_run<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    rate: f64,
    plugin: Descriptor,
    params: Vec<f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let p = PluginParams::new(plugin_of(plugin, params.len())?, &params).map_err(value_error)?;
    let arrays: ImuArrays = (gyr, acc, mag);
    let data = imu(&arrays)?;
    let out = py
        .detach(|| plugin::run_plugin(&p, &data, rate))
        .map_err(value_error)?
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(to_array2(py, out))
}

/// RMSE (L, 3) and first bad sample (L,) per setting.
type Scores<'py> = (Bound<'py, numpy::PyArray2<f64>>, Bound<'py, PyArray1<i64>>);

/// Scores the trajectories of L settings on one trial, `quats` (N, L, 4) C-contiguous, against
/// `reference` (N, 4) over the samples where `valid` (N,) is true and the reference is finite: per
/// setting the RMSE in rad (L, 3), NaN for a failed one, and the first sample whose quaternion is
/// NaN/Inf or not of unit norm (L,), -1 for none. The numba plugins' grid scores by this.
#[pyfunction]
pub fn plugin_score<'py>(
    py: Python<'py>,
    quats: PyReadonlyArray3<'py, f64>,
    reference: PyReadonlyArray2<'py, f64>,
    valid: PyReadonlyArray1<'py, bool>,
) -> PyResult<Scores<'py>> {
    let shape = quats.shape();
    if shape[2] != 4 {
        return Err(PyValueError::new_err(format!(
            "quats: has shape ({}, {}, {}), expected (N, L, 4)",
            shape[0], shape[1], shape[2]
        )));
    }
    let flat = quats
        .as_slice()
        .map_err(|_| PyValueError::new_err("quats: must be C-contiguous (use numpy.ascontiguousarray)"))?;
    // SAFETY: [f64; 4] has the alignment of f64 and size 32; `flat` holds exactly N·L·4 values.
    let q = unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; 4], shape[0] * shape[1]) };
    let r = rows::<4>(&reference, "reference")?;
    let v = valid
        .as_slice()
        .map_err(|_| PyValueError::new_err("valid: must be C-contiguous"))?;
    let cells = py
        .detach(|| plugin::score_trajectories(q, shape[1], r, v))
        .map_err(value_error)?;
    let mut bad = Vec::with_capacity(cells.len());
    let rmse = cells
        .into_iter()
        .map(|c| match c {
            Ok(r) => {
                bad.push(-1);
                r
            }
            Err(plugin::CellFailure::BadQuat { sample, .. }) => {
                bad.push(sample as i64);
                [f64::NAN; 3]
            }
            Err(e) => unreachable!("scoring fails only on quaternions: {e}"),
        })
        .collect();
    Ok((to_array2(py, rmse), PyArray1::from_vec(py, bad)))
}
