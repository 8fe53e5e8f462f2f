//! Filters written in C (or C++ with `extern "C"`) against broadbench's plugin ABI
//! (`python/broadbench/algorithms/broadbench_plugin.h`, ABI version [`ABI_VERSION`]).
//!
//! A plugin is two functions over a state buffer it sizes itself: `init(state, params, rate, q0,
//! gyr, acc, mag)` once per run with the first sample (f64) and the published initial orientation
//! `q0` (sensor-to-ENU), then `step(state, gyr, acc, mag, q_out)` for every sample, the first
//! included, in the plugin's precision (f32 or f64), writing the sensor-to-ENU estimate `[w, x, y,
//! z]` as f64. This module only calls them: loading the library and reading its parameter table
//! is the caller's (the Python package does it with `ctypes` and passes the function addresses).
//!
//! [`CFilter`] implements [`Filter`], so a plugin runs wherever a Rust filter does;
//! [`plugin_grid`] is the fused grid over settings × trials with the lane form of the metric
//! ([`crate::metrics::lane`] in f64, as the built-in lane kernels; within 5e-11 relative of the
//! exact one that [`run_plugin`]'s trajectories are scored with), which also stops a cell at the
//! first non-finite or non-unit quaternion and says which sample it was. [`score_trajectories`]
//! scores, by the same code, trajectories that another runtime stepped (the numba plugins).

use std::ffi::c_void;
use std::fmt;

use rayon::prelude::*;

use crate::error::CoreError;
use crate::filters::{check_len, check_rate, initial_orientation, Filter, Imu};
use crate::grid::TrialData;
use crate::metrics::lane::half_error_angles;
use crate::metrics::{reference_valid, RmseAccumulator};
use crate::quat::Quat;
use crate::simd::{Simd, V};

/// The ABI version this core speaks (`BROADBENCH_PLUGIN_ABI` in the header).
pub const ABI_VERSION: u32 = 1;
/// Most parameters a plugin may declare (`BROADBENCH_MAX_PARAMS`).
pub const MAX_PARAMS: usize = 16;
/// Largest state buffer accepted, in bytes.
pub const MAX_STATE_BYTES: usize = 1 << 20;
/// A quaternion whose norm is further than this from 1 fails its cell (as `check_estimate` does).
const UNIT_TOLERANCE: f64 = 1e-2;

/// `int broadbench_init(void *state, const double *params, double rate, const double q0[4],
/// const double gyr[3], const double acc[3], const double mag[3])`; 0 is success.
pub type InitFn =
    unsafe extern "C" fn(*mut c_void, *const f64, f64, *const f64, *const f64, *const f64, *const f64) -> i32;
/// `void broadbench_step(void *state, const R gyr[3], const R acc[3], const R mag[3], double q_out[4])`.
pub type StepFn<R> = unsafe extern "C" fn(*mut c_void, *const R, *const R, *const R, *mut f64);

/// The step in the precision the plugin was compiled for (`sizeof(bb_real)`).
#[derive(Clone, Copy)]
pub enum Step {
    F32(StepFn<f32>),
    F64(StepFn<f64>),
}

/// A loaded plugin's entry points and layout.
#[derive(Clone, Copy)]
pub struct Plugin {
    init: InitFn,
    step: Step,
    state_size: usize,
    n_params: usize,
}

impl fmt::Debug for Plugin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Plugin")
            .field("state_size", &self.state_size)
            .field("n_params", &self.n_params)
            .finish()
    }
}

impl Plugin {
    /// # Safety
    /// `init` and `step` must be functions of the signatures above that stay loaded while the
    /// plugin is used, that touch nothing but the `state_size` bytes of state, the arguments and
    /// their own constants (every cell runs on its own buffer, cells run on many threads), and that
    /// read `n_params` parameters.
    pub unsafe fn new(init: InitFn, step: Step, state_size: usize, n_params: usize) -> Result<Plugin, CoreError> {
        if state_size > MAX_STATE_BYTES {
            return Err(CoreError::BadParameter {
                name: "state_size".into(),
                value: state_size as f64,
                reason: "exceeds the ABI's 1 MiB state limit",
            });
        }
        if n_params > MAX_PARAMS {
            return Err(CoreError::BadParameter {
                name: "n_params".into(),
                value: n_params as f64,
                reason: "exceeds BROADBENCH_MAX_PARAMS (16)",
            });
        }
        Ok(Plugin {
            init,
            step,
            state_size,
            n_params,
        })
    }

    pub fn n_params(&self) -> usize {
        self.n_params
    }
}

/// One setting: the plugin and its parameter vector (the first `n_params` values count).
#[derive(Clone, Copy, Debug)]
pub struct PluginParams {
    pub plugin: Plugin,
    pub values: [f64; MAX_PARAMS],
}

impl PluginParams {
    pub fn new(plugin: Plugin, values: &[f64]) -> Result<Self, CoreError> {
        if values.len() != plugin.n_params {
            return Err(CoreError::LengthMismatch {
                what: "plugin parameters",
                expected: plugin.n_params,
                got: values.len(),
            });
        }
        let mut v = [0.0; MAX_PARAMS];
        v[..values.len()].copy_from_slice(values);
        Ok(PluginParams { plugin, values: v })
    }
}

/// Why a plugin cell has no score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellFailure {
    /// `broadbench_init` returned this nonzero code.
    Init(i32),
    /// The quaternion after sample `sample` was not finite or not of unit norm.
    BadQuat { sample: usize, q: Quat },
}

impl fmt::Display for CellFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CellFailure::Init(code) => write!(f, "C plugin: broadbench_init returned {code}"),
            CellFailure::BadQuat { sample, q } => {
                let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                if q.iter().all(|v| v.is_finite()) {
                    write!(f, "C plugin: non-unit quaternion (norm {n:.4}) at sample {sample}")
                } else {
                    write!(f, "C plugin: NaN/Inf quaternion at sample {sample}")
                }
            }
        }
    }
}

/// Whether a squared norm is that of a unit quaternion (written so that NaN fails).
fn unit_norm(n2: f64) -> bool {
    (n2.sqrt() - 1.0).abs() <= UNIT_TOLERANCE
}

fn check_quat(q: &Quat, sample: usize) -> Result<(), CellFailure> {
    if unit_norm(q.iter().map(|v| v * v).sum()) {
        Ok(())
    } else {
        Err(CellFailure::BadQuat { sample, q: *q })
    }
}

/// Zeroed state storage, 16-byte aligned as the header promises.
#[derive(Clone, Copy, Default)]
#[repr(C, align(16))]
struct Block([u8; 16]);

fn state_buffer(bytes: usize) -> Vec<Block> {
    vec![Block::default(); bytes.div_ceil(16).max(1)]
}

/// A plugin as a [`Filter`]. `init` runs at the first `update` (it sees the first sample);
/// a failed `init` leaves a NaN estimate.
#[derive(Clone)]
pub struct CFilter {
    params: PluginParams,
    rate: f64,
    q0: Quat,
    state: Vec<Block>,
    started: Option<i32>,
    q: Quat,
}

impl CFilter {
    fn state_ptr(&mut self) -> *mut c_void {
        self.state.as_mut_ptr() as *mut c_void
    }

    fn init(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) -> i32 {
        let (p, rate, q0) = (self.params, self.rate, self.q0);
        // SAFETY: `Plugin::new`'s contract; every pointer is valid for the read lengths of the ABI.
        unsafe {
            (p.plugin.init)(
                self.state_ptr(),
                p.values.as_ptr(),
                rate,
                q0.as_ptr(),
                gyr.as_ptr(),
                acc.as_ptr(),
                mag.as_ptr(),
            )
        }
    }
}

/// What [`CFilter::state`] returns: the plugin's state buffer, whether `init` has run (and what it
/// returned), and the last estimate — everything a run carries from one sample to the next.
#[derive(Clone, Debug, PartialEq)]
pub struct CState {
    bytes: Vec<u8>,
    started: Option<i32>,
    q: Quat,
}

impl Filter for CFilter {
    type Params = PluginParams;
    type State = CState;

    fn new(params: &PluginParams, rate: f64, q0: &Quat) -> Result<Self, CoreError> {
        check_rate(rate)?;
        Ok(CFilter {
            params: *params,
            rate,
            q0: *q0,
            state: state_buffer(params.plugin.state_size),
            started: None,
            q: *q0,
        })
    }

    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) {
        let code = match self.started {
            Some(code) => code,
            None => {
                let code = self.init(gyr, acc, mag);
                self.started = Some(code);
                code
            }
        };
        if code != 0 {
            self.q = [f64::NAN; 4];
            return;
        }
        let state = self.state_ptr();
        let out = self.q.as_mut_ptr();
        // SAFETY: as in `init`; `out` has room for 4 values.
        unsafe {
            match self.params.plugin.step {
                Step::F32(step) => {
                    let c = |v: &[f64; 3]| v.map(|x| x as f32);
                    step(state, c(gyr).as_ptr(), c(acc).as_ptr(), c(mag).as_ptr(), out)
                }
                Step::F64(step) => step(state, gyr.as_ptr(), acc.as_ptr(), mag.as_ptr(), out),
            }
        }
    }

    fn quat(&self) -> Quat {
        self.q
    }

    fn state(&self) -> CState {
        let bytes = self
            .state
            .iter()
            .flat_map(|b| b.0)
            .take(self.params.plugin.state_size)
            .collect();
        CState {
            bytes,
            started: self.started,
            q: self.q,
        }
    }

    fn set_state(&mut self, state: CState) {
        for (block, chunk) in self.state.iter_mut().zip(state.bytes.chunks(16)) {
            block.0[..chunk.len()].copy_from_slice(chunk);
        }
        self.started = state.started;
        self.q = state.q;
    }
}

/// Runs a plugin over one trial from the published initial orientation: one estimate per sample,
/// or the failure at the first bad quaternion.
pub fn run_plugin(
    params: &PluginParams,
    imu: &Imu<'_>,
    rate: f64,
) -> Result<Result<Vec<Quat>, CellFailure>, CoreError> {
    imu.check()?;
    if imu.is_empty() {
        return Ok(Ok(Vec::new()));
    }
    let mut f = CFilter::new(params, rate, &initial_orientation(&imu.acc[0], &imu.mag[0]))?;
    let mut out = Vec::with_capacity(imu.len());
    for k in 0..imu.len() {
        f.update(&imu.gyr[k], &imu.acc[k], &imu.mag[k]);
        if let Some(code) = f.started.filter(|&c| c != 0) {
            return Ok(Err(CellFailure::Init(code)));
        }
        if let Err(e) = check_quat(&f.q, k) {
            return Ok(Err(e));
        }
        out.push(f.q);
    }
    Ok(Ok(out))
}

/// A trial's samples as the step takes them, interleaved `[gyr, acc, mag]`, cast once per grid.
fn interleave<R: Copy>(imu: &Imu<'_>, cast: impl Fn(f64) -> R) -> Vec<[R; 9]> {
    (0..imu.len())
        .map(|k| {
            let (g, a, m) = (&imu.gyr[k], &imu.acc[k], &imu.mag[k]);
            [g[0], g[1], g[2], a[0], a[1], a[2], m[0], m[1], m[2]].map(&cast)
        })
        .collect()
}

/// Settings one task steps side by side on one trial: a filter step is a serial chain of
/// dependent operations, and independent chains let the CPU overlap them. They are also the lanes
/// of the metric: eight f64, one AVX-512 register, halve the metric's share of a step against four
/// (x-io Mahony in C ~12 %, Madgwick ~6 % faster per core in interleaved runs, same bits).
const BLOCK: usize = 8;

/// Settings [`score_trajectories`] scores together: four, as the numba driver's buffer of that many
/// trajectories stays half the size of eight (with eight the numba grid ran ~7 % slower).
pub const SCORED_LANES: usize = 4;

type Cell = Result<[f64; 3], CellFailure>;

/// The metric of up to `L` settings on one trial, one setting per lane, fed sample by sample:
/// the lane metric of [`crate::metrics::lane`] in f64, as the built-in kernels score (its
/// polynomial `atan2` is within 5e-11 relative of the exact metric; the exact one's three libm
/// `atan2` per setting and sample were a third of a C plugin's time), and the unit-norm check.
/// Shared by the C plugins' fused grid ([`run_block`]) and trajectories run elsewhere
/// ([`score_trajectories`], the numba plugins). The lanes are the portable array type, not the AVX
/// types: one code path gives the same RMSE on every CPU, compiled per encoding by `simd::encoded!`.
struct LaneScore<const L: usize> {
    sum: [V<f64, L>; 3],
    count: usize,
}

impl<const L: usize> LaneScore<L> {
    fn new() -> Self {
        LaneScore {
            sum: [V::splat(0.0); 3],
            count: 0,
        }
    }

    /// Scores one sample's quaternions against `r` if the sample counts; per lane, whether the
    /// quaternion is finite and of unit norm. Lanes without a setting hold any unit quaternion.
    #[inline(always)]
    fn add(&mut self, q: &[Quat; L], r: Option<&Quat>) -> [bool; L] {
        // Component-major, read element by element as the step stored them (a 16-byte load of
        // two 8-byte stores cannot be forwarded and stalls).
        let lanes: [V<f64, L>; 4] = std::array::from_fn(|c| V(std::array::from_fn(|j| q[j][c])));
        let n2 = lanes[0] * lanes[0] + lanes[1] * lanes[1] + lanes[2] * lanes[2] + lanes[3] * lanes[3];
        if let Some(r) = r {
            let e = half_error_angles(&lanes, r);
            for (s, e) in self.sum.iter_mut().zip(e) {
                *s = e.mul_add(e, *s);
            }
            self.count += 1;
        }
        n2.0.map(unit_norm)
    }

    /// Lane `j`'s RMSE `[total, heading, inclination]` in rad; NaN if no sample counted.
    fn rmse(&self, j: usize) -> [f64; 3] {
        let sum_sq = [self.sum[0].0[j], self.sum[1].0[j], self.sum[2].0[j]];
        RmseAccumulator {
            sum_sq,
            count: self.count,
        }
        .rmse()
        .map(|half| 2.0 * half)
    }
}

/// Up to [`BLOCK`] settings on one trial: init each, then step them sample by sample and score the
/// block's quaternions together by [`LaneScore`]. A setting that fails stops there; the others go
/// on.
#[inline(always)]
fn run_block<R: Copy>(step: StepFn<R>, settings: &[PluginParams], t: &TrialData<'_>, samples: &[[R; 9]]) -> Vec<Cell> {
    let n = settings.len();
    if samples.is_empty() {
        return vec![Ok([f64::NAN; 3]); n];
    }
    let q0 = initial_orientation(&t.imu.acc[0], &t.imu.mag[0]);
    let mut filters: Vec<CFilter> = settings
        .iter()
        .map(|p| CFilter::new(p, t.rate, &q0).expect("rate checked with the trial"))
        .collect();
    let mut out: Vec<Option<Cell>> = filters
        .iter_mut()
        .map(|f| match f.init(&t.imu.gyr[0], &t.imu.acc[0], &t.imu.mag[0]) {
            0 => None,
            code => Some(Err(CellFailure::Init(code))),
        })
        .collect();
    let states: Vec<*mut c_void> = filters.iter_mut().map(|f| f.state_ptr()).collect();
    // Lanes past `n` keep `q0`, a unit quaternion; their sums are dropped.
    let mut q = [q0; BLOCK];
    let mut score = LaneScore::<BLOCK>::new();
    for (k, s) in samples.iter().enumerate() {
        for j in 0..n {
            if out[j].is_none() {
                // SAFETY: `Plugin::new`'s contract; `s` holds gyr, acc, mag back to back and each
                // setting steps its own state buffer.
                unsafe {
                    step(
                        states[j],
                        s.as_ptr(),
                        s[3..].as_ptr(),
                        s[6..].as_ptr(),
                        q[j].as_mut_ptr(),
                    )
                };
            }
        }
        let unit = score.add(&q, t.counts(k).then(|| &t.q_ref[k]));
        for j in 0..n {
            if out[j].is_none() && !unit[j] {
                out[j] = Some(Err(CellFailure::BadQuat { sample: k, q: q[j] }));
            }
        }
    }
    (0..n).map(|j| out[j].unwrap_or_else(|| Ok(score.rmse(j)))).collect()
}

crate::simd::encoded!(fn run_block_in<R: Copy>(step: StepFn<R>, settings: &[PluginParams], t: &TrialData<'_>, samples: &[[R; 9]]) -> Vec<Cell> = run_block);
crate::simd::encoded!(fn score_in(quats: &[Quat], n_settings: usize, q_ref: &[Quat], valid: &[bool]) -> Vec<Cell> = score);

/// Scores trajectories run elsewhere, `quats` sample-major: the `n_settings` quaternions of sample
/// 0, then those of sample 1, … (a C-contiguous `(N, L, 4)` array), against the reference `q_ref`
/// over the samples where `valid` is true and the reference is finite. Per setting the RMSE
/// `[total, heading, inclination]` in rad, or the first sample whose quaternion is NaN/Inf or not
/// of unit norm: the numbers [`plugin_grid`] gives for the same trajectories, by the same code.
pub fn score_trajectories(
    quats: &[Quat],
    n_settings: usize,
    q_ref: &[Quat],
    valid: &[bool],
) -> Result<Vec<Cell>, CoreError> {
    check_len("movement", q_ref.len(), valid.len())?;
    check_len("trajectory quaternions", q_ref.len() * n_settings, quats.len())?;
    Ok(score_in(crate::simd::Isa::Auto, quats, n_settings, q_ref, valid))
}

#[inline(always)]
fn score(quats: &[Quat], n_settings: usize, q_ref: &[Quat], valid: &[bool]) -> Vec<Cell> {
    let mut out = Vec::with_capacity(n_settings);
    for first in (0..n_settings).step_by(SCORED_LANES) {
        let m = SCORED_LANES.min(n_settings - first);
        let mut score = LaneScore::<SCORED_LANES>::new();
        let mut bad: [Option<(usize, Quat)>; SCORED_LANES] = [None; SCORED_LANES];
        // Lanes past `m` hold the identity: unit, and their sums are dropped.
        let mut q = [[1.0, 0.0, 0.0, 0.0]; SCORED_LANES];
        for (k, r) in q_ref.iter().enumerate() {
            let row = &quats[k * n_settings + first..][..m];
            let counts = valid[k] && reference_valid(r);
            // A full block is read where it lies: copied first, it would be loaded back before the
            // copy's stores retire.
            let unit = match <&[Quat; SCORED_LANES]>::try_from(row) {
                Ok(full) => score.add(full, counts.then_some(r)),
                Err(_) => {
                    q[..m].copy_from_slice(row);
                    score.add(&q, counts.then_some(r))
                }
            };
            for j in 0..m {
                if bad[j].is_none() && !unit[j] {
                    bad[j] = Some((k, row[j]));
                }
            }
        }
        out.extend((0..m).map(|j| match bad[j] {
            Some((sample, q)) => Err(CellFailure::BadQuat { sample, q }),
            None => Ok(score.rmse(j)),
        }));
    }
    out
}

fn run_tasks<R: Copy + Send + Sync>(
    step: StepFn<R>,
    trials: &[TrialData<'_>],
    settings: &[PluginParams],
    cast: impl Fn(f64) -> R + Sync + Copy,
) -> Vec<Cell> {
    let n_t = trials.len();
    let prepared: Vec<Vec<[R; 9]>> = trials.par_iter().map(|t| interleave(&t.imu, cast)).collect();
    let blocks = settings.len().div_ceil(BLOCK);
    // Longest trials first so the tail of the schedule is short ones.
    let mut order: Vec<usize> = (0..n_t).collect();
    order.sort_by_key(|&t| std::cmp::Reverse(trials[t].imu.len()));
    let tasks: Vec<(usize, usize)> = order.iter().flat_map(|&t| (0..blocks).map(move |b| (t, b))).collect();
    let results: Vec<((usize, usize), Vec<Cell>)> = tasks
        .into_par_iter()
        .map(|(t, b)| {
            let chunk = &settings[b * BLOCK..((b + 1) * BLOCK).min(settings.len())];
            (
                (t, b),
                run_block_in(crate::simd::Isa::Auto, step, chunk, &trials[t], &prepared[t]),
            )
        })
        .collect();
    let mut out = vec![Ok([f64::NAN; 3]); settings.len() * n_t];
    for ((t, b), cells) in results {
        for (i, c) in cells.into_iter().enumerate() {
            out[(b * BLOCK + i) * n_t + t] = c;
        }
    }
    out
}

/// Per setting and trial `[total, heading, inclination]` RMSE in rad (or the cell's failure),
/// row-major `(S, T)`: the fused grid of one plugin (every setting must hold the same one), rayon
/// over (trial, block of settings) tasks.
pub fn plugin_grid(trials: &[TrialData<'_>], settings: &[PluginParams]) -> Result<Vec<Cell>, CoreError> {
    trials.iter().try_for_each(TrialData::check)?;
    let Some(first) = settings.first() else {
        return Ok(Vec::new());
    };
    Ok(match first.plugin.step {
        Step::F32(step) => run_tasks(step, trials, settings, |v| v as f32),
        Step::F64(step) => run_tasks(step, trials, settings, |v| v),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    //! A plugin written in Rust with the C calling convention stands in for a compiled one: an
    //! x-io Madgwick (f32) through the ABI must give the built-in filter's numbers exactly.
    use super::*;
    use crate::filters::madgwick::{self, Madgwick, MadgwickParams, MagRef};
    use crate::filters::Obs;
    use crate::filters::{enu_to_nwu, NWU_TO_ENU};
    use crate::grid::grid_scalar;
    use crate::quat::mul;
    use crate::simd::Isa;

    #[repr(C)]
    struct State {
        q: [f32; 4],
        beta: f32,
        dt: f32,
    }

    unsafe extern "C" fn init(
        s: *mut c_void,
        p: *const f64,
        rate: f64,
        q0: *const f64,
        _g: *const f64,
        _a: *const f64,
        _m: *const f64,
    ) -> i32 {
        let s = &mut *(s as *mut State);
        let q0 = std::slice::from_raw_parts(q0, 4);
        s.q = enu_to_nwu(&[q0[0], q0[1], q0[2], q0[3]]).map(|v| v as f32);
        s.beta = *p as f32;
        s.dt = 1.0 / rate as f32;
        if *p < 0.0 {
            7
        } else {
            0
        }
    }

    unsafe extern "C" fn step(s: *mut c_void, g: *const f32, a: *const f32, m: *const f32, out: *mut f64) {
        let s = &mut *(s as *mut State);
        let v = |p: *const f32| [*p, *p.add(1), *p.add(2)];
        let obs = Obs::new(v(a), v(m));
        madgwick::step(&mut s.q, s.beta, s.dt, v(g), obs, MagRef::Halved);
        let q = mul(&NWU_TO_ENU, &s.q.map(f64::from));
        std::ptr::copy_nonoverlapping(q.as_ptr(), out, 4);
    }

    unsafe extern "C" fn nan_step(_s: *mut c_void, _g: *const f64, _a: *const f64, _m: *const f64, out: *mut f64) {
        std::ptr::copy_nonoverlapping([f64::NAN; 4].as_ptr(), out, 4);
    }

    fn plugin() -> Plugin {
        unsafe { Plugin::new(init, Step::F32(step), std::mem::size_of::<State>(), 1).unwrap() }
    }

    /// The x-io Madgwick through the ABI at β = 0.12, for the filter conformance list.
    pub(crate) fn madgwick_params() -> PluginParams {
        PluginParams::new(plugin(), &[0.12]).unwrap()
    }

    struct Owned {
        gyr: Vec<[f64; 3]>,
        acc: Vec<[f64; 3]>,
        mag: Vec<[f64; 3]>,
        q_ref: Vec<Quat>,
        movement: Vec<bool>,
    }

    fn trial(n: usize) -> Owned {
        let mut o = Owned {
            gyr: vec![],
            acc: vec![],
            mag: vec![],
            q_ref: vec![],
            movement: vec![],
        };
        for k in 0..n {
            let t = k as f64 / 100.0;
            o.gyr
                .push([0.6 * (1.3 * t).sin(), 0.4 * (0.7 * t).cos(), -0.5 * (0.9 * t).sin()]);
            o.acc.push([0.8 * (1.1 * t).sin(), 0.5 * (0.5 * t).cos(), 9.7]);
            o.mag.push([18.0, 4.0 * (0.2 * t).sin(), -40.0]);
            o.q_ref.push(crate::quat::normalized(&[
                1.0,
                0.05 * t.sin(),
                0.03,
                0.4 * (0.1 * t).sin(),
            ]));
            o.movement.push(k > n / 5);
        }
        o
    }

    fn view(o: &Owned) -> TrialData<'_> {
        TrialData {
            imu: Imu {
                gyr: &o.gyr,
                acc: &o.acc,
                mag: &o.mag,
            },
            rate: 100.0,
            q_ref: &o.q_ref,
            movement: &o.movement,
        }
    }

    #[test]
    fn plugin_grid_scores_the_builtin_trajectories() {
        let owned = [trial(700), trial(300), trial(0)];
        let trials: Vec<TrialData> = owned.iter().map(view).collect();
        // Six settings: a full block of four and a padded one of two.
        let betas = [0.01, 0.1, 0.5, 0.03, 0.2, 1.0];
        let settings: Vec<PluginParams> = betas
            .iter()
            .map(|b| PluginParams::new(plugin(), &[*b]).unwrap())
            .collect();
        let builtin: Vec<MadgwickParams> = betas
            .iter()
            .map(|&beta| MadgwickParams {
                beta,
                mag_ref: MagRef::Halved,
            })
            .collect();
        // The built-in filter's trajectories scored by the exact (libm atan2) metric.
        let exact = grid_scalar::<Madgwick<f32>>(&trials, &builtin).unwrap();
        let got = plugin_grid(&trials, &settings).unwrap();
        for (g, w) in got.iter().zip(&exact) {
            let g = g.unwrap();
            for m in 0..3 {
                // The lane metric's polynomial atan2 is within 5e-11 relative of libm's, and an RMSE
                // inherits that bound; q ⊗ r* rounds at 1e-16 in both (in another order).
                let close = (g[m] - w[m]).abs() <= 1e-10 * w[m] + 1e-15 || (g[m].is_nan() && w[m].is_nan());
                assert!(close, "{g:?} vs {w:?}");
            }
        }
        let imu = trials[0].imu;
        let traj = run_plugin(&settings[1], &imu, 100.0).unwrap().unwrap();
        let builtin_traj = crate::filters::run::<Madgwick<f32>>(&builtin[1], &imu, 100.0, None).unwrap();
        assert_eq!(traj, builtin_traj);
    }

    /// Trajectories scored in bulk: the fused grid's numbers bit for bit (the same lane code on
    /// the same quaternions; on an AVX2 CPU also the AVX2 build against the baseline one), and
    /// within the lane metric's bound of the exact scalar metric.
    #[test]
    fn scored_trajectories_match_the_grid_and_the_exact_metric() {
        let mut owned = trial(600);
        // A lost reference on a movement sample must not count.
        owned.q_ref[400] = [f64::NAN; 4];
        let trials = [view(&owned)];
        let betas = [0.01, 0.1, 0.5, 0.03, 0.2, 1.0];
        let settings: Vec<PluginParams> = betas
            .iter()
            .map(|b| PluginParams::new(plugin(), &[*b]).unwrap())
            .collect();
        let imu = trials[0].imu;
        let runs: Vec<Vec<Quat>> = settings
            .iter()
            .map(|p| run_plugin(p, &imu, 100.0).unwrap().unwrap())
            .collect();
        let n = imu.len();
        // Sample-major (N, L, 4), as the numba driver writes it.
        let quats: Vec<Quat> = (0..n * betas.len())
            .map(|i| runs[i % betas.len()][i / betas.len()])
            .collect();
        let got = score_trajectories(&quats, betas.len(), &owned.q_ref, &owned.movement).unwrap();
        let grid = plugin_grid(&trials, &settings).unwrap();
        for (j, (g, w)) in got.iter().zip(&grid).enumerate() {
            let (g, w) = (g.unwrap(), w.unwrap());
            assert!((0..3).all(|m| g[m].to_bits() == w[m].to_bits()), "{g:?} vs {w:?}");
            let exact = crate::metrics::trial_rmse(&runs[j], &owned.q_ref, &owned.movement).unwrap();
            // The lane metric's polynomial atan2 is within 5e-11 relative of libm's (see above).
            assert!(
                (0..3).all(|m| (g[m] - exact[m]).abs() <= 1e-10 * exact[m]),
                "{g:?} vs {exact:?}"
            );
        }
        assert!(score_trajectories(&quats[1..], betas.len(), &owned.q_ref, &owned.movement).is_err());
        // The dispatch above took the widest encoding this CPU has: every other one gives the same bits.
        let samples = interleave(&imu, |v| v as f32);
        let Step::F32(step) = settings[0].plugin.step else {
            unreachable!()
        };
        for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
            if isa.resolve().is_err() {
                continue; // not on this CPU
            }
            assert_eq!(score_in(isa, &quats, betas.len(), &owned.q_ref, &owned.movement), got);
            assert_eq!(
                run_block_in(isa, step, &settings, &trials[0], &samples),
                grid,
                "{isa:?}"
            );
        }
    }

    #[test]
    fn scored_trajectories_name_the_first_bad_sample() {
        let owned = trial(300);
        let imu = view(&owned).imu;
        let run = run_plugin(&PluginParams::new(plugin(), &[0.1]).unwrap(), &imu, 100.0)
            .unwrap()
            .unwrap();
        let n_settings = 5;
        let mut quats: Vec<Quat> = (0..300 * n_settings).map(|i| run[i / n_settings]).collect();
        // Setting 1 turns NaN at sample 120, setting 4 (in the second block of lanes) is off unit
        // norm at 200, just past the tolerance, and unit again after it; setting 2 is once just
        // inside the tolerance, which passes.
        for k in 120..300 {
            quats[k * n_settings + 1] = [f64::NAN; 4];
        }
        quats[200 * n_settings + 4] = run[200].map(|v| v * (1.0 + 1.1 * UNIT_TOLERANCE));
        quats[250 * n_settings + 4] = [1.0, 0.0, 0.0, 0.0];
        quats[150 * n_settings + 2] = run[150].map(|v| v * (1.0 + 0.9 * UNIT_TOLERANCE));
        let got = score_trajectories(&quats, n_settings, &owned.q_ref, &owned.movement).unwrap();
        assert!(
            matches!(got[1], Err(CellFailure::BadQuat { sample: 120, .. })),
            "{:?}",
            got[1]
        );
        assert!(
            matches!(got[4], Err(CellFailure::BadQuat { sample: 200, .. })),
            "{:?}",
            got[4]
        );
        // The failure carries the quaternion that failed (its norm is in the message).
        let Err(CellFailure::BadQuat { q, .. }) = got[4] else {
            unreachable!()
        };
        assert_eq!(q, quats[200 * n_settings + 4]);
        let good = got[0].unwrap();
        assert_eq!(got[3].unwrap(), good);
        assert!(got[2].is_ok(), "{:?}", got[2]);
    }

    #[test]
    fn failures_name_their_cause() {
        let owned = [trial(50)];
        let trials: Vec<TrialData> = owned.iter().map(view).collect();
        let bad_init = PluginParams::new(plugin(), &[-1.0]).unwrap();
        assert_eq!(plugin_grid(&trials, &[bad_init]).unwrap()[0], Err(CellFailure::Init(7)));
        let nan = unsafe { Plugin::new(init, Step::F64(nan_step), 24, 1).unwrap() };
        let cell = plugin_grid(&trials, &[PluginParams::new(nan, &[0.1]).unwrap()]).unwrap()[0];
        assert!(matches!(cell, Err(CellFailure::BadQuat { sample: 0, .. })), "{cell:?}");
        assert!(cell.unwrap_err().to_string().contains("NaN/Inf quaternion at sample 0"));
        assert!(PluginParams::new(plugin(), &[0.1, 0.2]).is_err());
        assert!(unsafe { Plugin::new(init, Step::F32(step), MAX_STATE_BYTES + 1, 1) }.is_err());
    }

    #[test]
    fn a_failed_setting_leaves_its_block_mates_as_they_run_alone() {
        let owned = [trial(400)];
        let trials: Vec<TrialData> = owned.iter().map(view).collect();
        let p = |b: f64| PluginParams::new(plugin(), &[b]).unwrap();
        // A failed init, and a NaN β whose first step is NaN, between two good settings.
        let got = plugin_grid(&trials, &[p(0.1), p(-1.0), p(f64::NAN), p(0.2)]).unwrap();
        assert_eq!(got[1], Err(CellFailure::Init(7)));
        assert!(matches!(got[2], Err(CellFailure::BadQuat { sample: 0, .. })));
        for (i, b) in [(0, 0.1), (3, 0.2)] {
            let alone = plugin_grid(&trials, &[p(b)]).unwrap()[0].unwrap();
            let mates = got[i].unwrap();
            assert!(
                (0..3).all(|m| alone[m].to_bits() == mates[m].to_bits()),
                "{alone:?} vs {mates:?}"
            );
        }
    }
}
