//! Thin PyO3 binding: converts numpy arrays to slices, releases the GIL around kernels and maps
//! `CoreError` to `ValueError`. No numerics live here.

use broadbench_core::filters::madgwick::{Madgwick, MadgwickParams, MagRef};
use broadbench_core::filters::mahony::{Mahony, MahonyParams};
use broadbench_core::filters::{self, Imu};
use broadbench_core::grid::{self, TrialData};
use broadbench_core::simd::{Isa, Precision};
use broadbench_core::{baseline, metrics, CoreError};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

mod fusion;
mod kalman;
mod plugin;

fn value_error(e: CoreError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Views a C-contiguous (N, D) float64 array as rows; anything else is a `ValueError` naming `what`.
fn rows<'a, const D: usize>(arr: &'a PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<&'a [[f64; D]]> {
    let shape = arr.shape();
    if shape[1] != D {
        return Err(PyValueError::new_err(format!(
            "{what}: has shape ({}, {}), expected (N, {D})",
            shape[0], shape[1]
        )));
    }
    let flat = arr
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what}: must be C-contiguous (use numpy.ascontiguousarray)")))?;
    // SAFETY: [f64; D] has the alignment of f64 and size D·8; `flat` holds exactly N·D values.
    Ok(unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; D], shape[0]) })
}

fn to_array2<'py, const D: usize>(py: Python<'py>, data: Vec<[f64; D]>) -> Bound<'py, PyArray2<f64>> {
    let n = data.len();
    let flat: Vec<f64> = data.into_iter().flatten().collect();
    PyArray1::from_vec(py, flat)
        .reshape([n, D])
        .expect("length is n·D by construction")
}

/// Per-sample [total, heading, inclination] error in rad (N, 3); NaN where the reference is NaN.
#[pyfunction]
fn error_angles<'py>(
    py: Python<'py>,
    est: PyReadonlyArray2<'py, f64>,
    reference: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (e, r) = (rows::<4>(&est, "estimate")?, rows::<4>(&reference, "reference")?);
    let out = py.detach(|| metrics::error_series(e, r)).map_err(value_error)?;
    Ok(to_array2(py, out))
}

/// Trial RMSE [total, heading, inclination] in rad over movement samples with a valid reference.
#[pyfunction]
fn trial_rmse<'py>(
    py: Python<'py>,
    est: PyReadonlyArray2<'py, f64>,
    reference: PyReadonlyArray2<'py, f64>,
    movement: PyReadonlyArray1<'py, bool>,
) -> PyResult<(f64, f64, f64)> {
    let (e, r) = (rows::<4>(&est, "estimate")?, rows::<4>(&reference, "reference")?);
    let m = movement
        .as_slice()
        .map_err(|_| PyValueError::new_err("movement: must be C-contiguous"))?;
    let out = py.detach(|| metrics::trial_rmse(e, r, m)).map_err(value_error)?;
    Ok((out[0], out[1], out[2]))
}

/// Gyroscope strapdown integration from `q0` (N, 4).
#[pyfunction]
fn strapdown<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    rate: f64,
    q0: [f64; 4],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let g = rows::<3>(&gyr, "gyr")?;
    let out = py.detach(|| baseline::strapdown(g, rate, &q0)).map_err(value_error)?;
    Ok(to_array2(py, out))
}

fn madgwick_variant(variant: &str) -> PyResult<(MagRef, Precision)> {
    match variant {
        "xio" => Ok((MagRef::Halved, Precision::F32)),
        "fixed" => Ok((MagRef::Fixed, Precision::F32)),
        "fixed64" => Ok((MagRef::Fixed, Precision::F64)),
        _ => Err(PyValueError::new_err(format!(
            "madgwick variant '{variant}': expected xio, fixed or fixed64"
        ))),
    }
}

fn mahony_variant(variant: &str) -> PyResult<Precision> {
    match variant {
        "xio" => Ok(Precision::F32),
        "f64" => Ok(Precision::F64),
        _ => Err(PyValueError::new_err(format!(
            "mahony variant '{variant}': expected xio or f64"
        ))),
    }
}

fn isa_from(name: &str) -> PyResult<Isa> {
    match name {
        "auto" => Ok(Isa::Auto),
        "avx512" => Ok(Isa::Avx512),
        "avx2" => Ok(Isa::Avx2),
        "portable" => Ok(Isa::Portable),
        "scalar" => Ok(Isa::Scalar),
        _ => Err(PyValueError::new_err(format!(
            "isa '{name}': expected auto, avx512, avx2, portable or scalar"
        ))),
    }
}

type ImuArrays<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
);

fn imu<'a>(a: &'a ImuArrays<'_>) -> PyResult<Imu<'a>> {
    Ok(Imu {
        gyr: rows::<3>(&a.0, "gyr")?,
        acc: rows::<3>(&a.1, "acc")?,
        mag: rows::<3>(&a.2, "mag")?,
    })
}

/// Madgwick (x-io) over a trial from `q0` (default: the published first-sample orientation), (N, 4) ENU.
#[pyfunction]
#[pyo3(signature = (gyr, acc, mag, rate, beta, variant="xio", q0=None))]
#[allow(clippy::too_many_arguments)]
fn madgwick<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    rate: f64,
    beta: f64,
    variant: &str,
    q0: Option<[f64; 4]>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (mag_ref, precision) = madgwick_variant(variant)?;
    let arrays = (gyr, acc, mag);
    let data = imu(&arrays)?;
    let p = MadgwickParams { beta, mag_ref };
    let out = py
        .detach(|| match precision {
            Precision::F32 => filters::run::<Madgwick<f32>>(&p, &data, rate, q0.as_ref()),
            Precision::F64 => filters::run::<Madgwick<f64>>(&p, &data, rate, q0.as_ref()),
        })
        .map_err(value_error)?;
    Ok(to_array2(py, out))
}

/// Mahony (x-io) over a trial from `q0` (default: the published first-sample orientation), (N, 4) ENU.
#[pyfunction]
#[pyo3(signature = (gyr, acc, mag, rate, kp, ki, variant="xio", q0=None))]
#[allow(clippy::too_many_arguments)]
fn mahony<'py>(
    py: Python<'py>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    rate: f64,
    kp: f64,
    ki: f64,
    variant: &str,
    q0: Option<[f64; 4]>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let precision = mahony_variant(variant)?;
    let arrays = (gyr, acc, mag);
    let data = imu(&arrays)?;
    let p = MahonyParams { kp, ki };
    let out = py
        .detach(|| match precision {
            Precision::F32 => filters::run::<Mahony<f32>>(&p, &data, rate, q0.as_ref()),
            Precision::F64 => filters::run::<Mahony<f64>>(&p, &data, rate, q0.as_ref()),
        })
        .map_err(value_error)?;
    Ok(to_array2(py, out))
}

/// The published runs' initial sensor-to-ENU orientation from one accelerometer and magnetometer sample.
#[pyfunction]
fn initial_orientation(acc: [f64; 3], mag: [f64; 3]) -> [f64; 4] {
    filters::initial_orientation(&acc, &mag)
}

/// The lane instruction set `isa="auto"` uses on this CPU.
#[pyfunction]
fn cpu_isa() -> &'static str {
    Isa::detect().name()
}

/// One grid trial: (gyr, acc, mag, opt_quat, movement, rate).
type GridTrial<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, bool>,
    f64,
);

fn trial_views<'a>(trials: &'a [GridTrial<'_>]) -> PyResult<Vec<TrialData<'a>>> {
    trials
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let name = |f: &str| format!("trial {i} {f}");
            let movement =
                t.4.as_slice()
                    .map_err(|_| PyValueError::new_err(format!("{}: must be C-contiguous", name("movement"))))?;
            Ok(TrialData {
                imu: Imu {
                    gyr: rows::<3>(&t.0, &name("gyr"))?,
                    acc: rows::<3>(&t.1, &name("acc"))?,
                    mag: rows::<3>(&t.2, &name("mag"))?,
                },
                q_ref: rows::<4>(&t.3, &name("opt_quat"))?,
                movement,
                rate: t.5,
            })
        })
        .collect()
}

/// A fused grid of a filter without lane kernels (LIG, GUO, Fusion) off the GIL, on `threads` worker
/// threads (default: all cores): (S, T, 3) RMSE in rad.
fn scalar_grid_array<'py>(
    py: Python<'py>,
    trials: &[GridTrial<'py>],
    settings: grid::ScalarSettings<'_>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let views = trial_views(trials)?;
    let out = py
        .detach(|| grid::with_threads(threads, || grid::scalar_grid(&views, settings)))
        .and_then(|r| r)
        .map_err(value_error)?;
    Ok(to_array3(py, out, settings.len(), views.len()))
}

fn to_array3<'py>(
    py: Python<'py>,
    rmse: Vec<[f64; 3]>,
    n_settings: usize,
    n_trials: usize,
) -> Bound<'py, PyArray3<f64>> {
    let flat: Vec<f64> = rmse.into_iter().flatten().collect();
    PyArray1::from_vec(py, flat)
        .reshape([n_settings, n_trials, 3])
        .expect("S·T·3 values by construction")
}

fn values<'a>(a: &'a PyReadonlyArray1<'_, f64>, what: &str) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what}: must be a C-contiguous float64 vector")))
}

fn precision_from(name: &str) -> PyResult<Precision> {
    match name {
        "float32" => Ok(Precision::F32),
        "float64" => Ok(Precision::F64),
        _ => Err(PyValueError::new_err(format!(
            "precision '{name}': expected float32 or float64"
        ))),
    }
}

fn precision_name(p: Precision) -> &'static str {
    match p {
        Precision::F32 => "float32",
        Precision::F64 => "float64",
    }
}

/// The float precision the fused grid kernel of `algorithm` (madgwick, mahony) runs `variant` in.
#[pyfunction]
fn grid_precision(algorithm: &str, variant: &str) -> PyResult<&'static str> {
    let p = match algorithm {
        "madgwick" => madgwick_variant(variant)?.1,
        "mahony" => mahony_variant(variant)?,
        _ => {
            return Err(PyValueError::new_err(format!(
                "algorithm '{algorithm}': no lane grid kernel (expected madgwick or mahony)"
            )))
        }
    };
    Ok(precision_name(p))
}

/// Trials checked and converted once into the lane grid kernels' layout and precision, reusable by
/// every `madgwick_grid`/`mahony_grid` call of that precision (a search's chunks, both filters).
#[pyclass(name = "PreparedTrials", module = "broadbench._core", frozen)]
struct PyPreparedTrials(grid::PreparedTrials);

#[pymethods]
impl PyPreparedTrials {
    #[new]
    fn new(py: Python<'_>, trials: Vec<GridTrial<'_>>, precision: &str) -> PyResult<Self> {
        let precision = precision_from(precision)?;
        let views = trial_views(&trials)?;
        let prepared = py
            .detach(|| grid::PreparedTrials::new(&views, precision))
            .map_err(value_error)?;
        Ok(PyPreparedTrials(prepared))
    }

    #[getter]
    fn precision(&self) -> &'static str {
        precision_name(self.0.precision())
    }

    fn __len__(&self) -> usize {
        self.0.len()
    }

    fn __repr__(&self) -> String {
        format!("PreparedTrials({} trials, {})", self.0.len(), self.precision())
    }
}

/// A grid kernel's trials: prepared once, or the arrays (prepared for this call).
#[derive(FromPyObject)]
enum GridTrials<'py> {
    Prepared(PyRef<'py, PyPreparedTrials>),
    Arrays(Vec<GridTrial<'py>>),
}

/// Runs `kernel` on the trials in `precision` (the variant's), converting arrays for this call only.
fn with_prepared<R: Send>(
    py: Python<'_>,
    trials: &GridTrials<'_>,
    precision: Precision,
    kernel: impl FnOnce(&grid::PreparedTrials) -> Result<R, CoreError> + Send,
) -> PyResult<R> {
    match trials {
        GridTrials::Prepared(p) => {
            if p.0.precision() != precision {
                return Err(PyValueError::new_err(format!(
                    "trials: prepared in {}, this variant runs in {} (prepare them with precision='{}')",
                    precision_name(p.0.precision()),
                    precision_name(precision),
                    precision_name(precision)
                )));
            }
            let prepared = &p.0;
            py.detach(|| kernel(prepared)).map_err(value_error)
        }
        GridTrials::Arrays(arrays) => {
            let views = trial_views(arrays)?;
            py.detach(|| kernel(&grid::PreparedTrials::new(&views, precision)?))
                .map_err(value_error)
        }
    }
}

/// Fused Madgwick grid: RMSE [total, heading, inclination] in rad, shape (len(beta), len(trials), 3).
/// `trials`: a `PreparedTrials` of the variant's precision, or a list of trial tuples.
#[pyfunction]
#[pyo3(signature = (trials, beta, variant="xio", isa="auto", threads=None))]
fn madgwick_grid<'py>(
    py: Python<'py>,
    trials: GridTrials<'py>,
    beta: PyReadonlyArray1<'py, f64>,
    variant: &str,
    isa: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (mag_ref, precision) = madgwick_variant(variant)?;
    let isa = isa_from(isa)?;
    let betas = values(&beta, "beta")?;
    let (out, n_t) = with_prepared(py, &trials, precision, |p| {
        grid::with_threads(threads, || grid::madgwick_grid(p, betas, mag_ref, isa))
            .and_then(|r| r)
            .map(|out| (out, p.len()))
    })?;
    Ok(to_array3(py, out, betas.len(), n_t))
}

/// Fused Mahony grid over paired (Kp[i], Ki[i]) settings: RMSE in rad, shape (len(kp), len(trials), 3).
/// `trials`: a `PreparedTrials` of the variant's precision, or a list of trial tuples.
#[pyfunction]
#[pyo3(signature = (trials, kp, ki, variant="xio", isa="auto", threads=None))]
#[allow(clippy::too_many_arguments)]
fn mahony_grid<'py>(
    py: Python<'py>,
    trials: GridTrials<'py>,
    kp: PyReadonlyArray1<'py, f64>,
    ki: PyReadonlyArray1<'py, f64>,
    variant: &str,
    isa: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let precision = mahony_variant(variant)?;
    let isa = isa_from(isa)?;
    let (kp, ki) = (values(&kp, "Kp")?, values(&ki, "Ki")?);
    if kp.len() != ki.len() {
        return Err(PyValueError::new_err(format!(
            "Ki: has {} values, expected {} like Kp",
            ki.len(),
            kp.len()
        )));
    }
    let gains: Vec<(f64, f64)> = kp.iter().copied().zip(ki.iter().copied()).collect();
    let (out, n_t) = with_prepared(py, &trials, precision, |p| {
        grid::with_threads(threads, || grid::mahony_grid(p, &gains, isa))
            .and_then(|r| r)
            .map(|out| (out, p.len()))
    })?;
    Ok(to_array3(py, out, gains.len(), n_t))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(error_angles, m)?)?;
    m.add_function(wrap_pyfunction!(trial_rmse, m)?)?;
    m.add_function(wrap_pyfunction!(strapdown, m)?)?;
    m.add_function(wrap_pyfunction!(madgwick, m)?)?;
    m.add_function(wrap_pyfunction!(mahony, m)?)?;
    m.add_function(wrap_pyfunction!(initial_orientation, m)?)?;
    m.add_function(wrap_pyfunction!(cpu_isa, m)?)?;
    m.add_function(wrap_pyfunction!(grid_precision, m)?)?;
    m.add_class::<PyPreparedTrials>()?;
    m.add_function(wrap_pyfunction!(madgwick_grid, m)?)?;
    m.add_function(wrap_pyfunction!(mahony_grid, m)?)?;
    m.add_function(wrap_pyfunction!(kalman::guo, m)?)?;
    m.add_function(wrap_pyfunction!(kalman::lig, m)?)?;
    m.add_function(wrap_pyfunction!(kalman::guo_grid, m)?)?;
    m.add_function(wrap_pyfunction!(kalman::lig_grid, m)?)?;
    m.add_function(wrap_pyfunction!(fusion::fusion, m)?)?;
    m.add_function(wrap_pyfunction!(fusion::fusion_grid, m)?)?;
    m.add_function(wrap_pyfunction!(plugin::plugin_grid, m)?)?;
    m.add_function(wrap_pyfunction!(plugin::plugin_run, m)?)?;
    m.add_function(wrap_pyfunction!(plugin::plugin_score, m)?)?;
    m.add("PLUGIN_ABI_VERSION", broadbench_core::plugin::ABI_VERSION)?;
    m.add("PLUGIN_MAX_PARAMS", broadbench_core::plugin::MAX_PARAMS)?;
    m.add("PLUGIN_SCORE_LANES", broadbench_core::plugin::SCORED_LANES)?;
    Ok(())
}
