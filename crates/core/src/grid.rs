//! Fused grid evaluation: the RMSE of every parameter setting on every trial, computed while the
//! filters run, so no quaternion trajectory is ever written to memory.
//!
//! Two paths give the same trajectories (f64 lanes: metrics agree to 5e-11 relative; f32 lanes: to
//! ~1e-7 rad, the f32 rounding of the lane metric):
//! * [`grid_scalar`] works for any [`Filter`]: one scalar run per (setting, trial), the metric of
//!   [`crate::metrics`] accumulated per sample. New filters get grid search through it.
//! * the lane kernels ([`madgwick_grid`], [`mahony_grid`]) run settings side by side in SIMD
//!   lanes (16 × f32 per AVX-512 register, 8 on AVX2, 8 in the portable array type; half as many
//!   f64), up to four registers per task (see `simd::lane_dispatch!`). `Isa::Scalar` runs the same code on
//!   [`crate::simd::Reg`]: scalar instructions, one setting per register, four settings interleaved.
//!   The step is the scalar reference step instantiated on the vector types of [`crate::simd`],
//!   so each lane's trajectory is bit-identical to the scalar one. The per-sample branch (which
//!   x-io update applies) is the same for all lanes because they share the data. The metric
//!   is the lane form in [`crate::metrics::lane`] in the lanes' own precision (an f64 metric on f32
//!   lanes, two f64 vectors per f32 one, took about half of each step), squares summed in f64.
//!
//! Work is split into (trial, chunk of settings) tasks for rayon; the CPU's vector width is
//! detected at run time, so one build uses AVX-512 or AVX2 where present.

use std::any::Any;

use rayon::prelude::*;

use crate::error::CoreError;
use crate::filters::fusion::{Fusion, FusionParams};
use crate::filters::guo::{Guo, GuoParams};
use crate::filters::lig::{Lig, LigParams};
use crate::filters::madgwick::{self, MagRef};
use crate::filters::mahony::{self, MahonyParams, MahonyState};
use crate::filters::{
    check_gain, check_len, check_rate, enu_to_nwu, initial_orientation, Filter, Imu, Obs, NWU_TO_ENU,
};
use crate::lanes::Scalar;
use crate::metrics::lane::half_error_angles;
use crate::metrics::{error_angles, reference_valid, RmseAccumulator};
use crate::quat::{conj, mul, Quat};
use crate::simd::{lane_dispatch, Isa, Lane, Precision, Simd};

/// One trial as the grid needs it: IMU samples, rate, ground truth and the movement mask.
#[derive(Clone, Copy, Debug)]
pub struct TrialData<'a> {
    pub imu: Imu<'a>,
    pub rate: f64,
    /// Sensor-to-ENU ground truth, NaN rows where tracking was lost.
    pub q_ref: &'a [Quat],
    pub movement: &'a [bool],
}

impl TrialData<'_> {
    pub fn check(&self) -> Result<(), CoreError> {
        self.imu.check()?;
        check_rate(self.rate)?;
        check_len("reference quaternions", self.imu.len(), self.q_ref.len())?;
        check_len("movement", self.imu.len(), self.movement.len())
    }

    pub(crate) fn counts(&self, k: usize) -> bool {
        self.movement[k] && reference_valid(&self.q_ref[k])
    }

    fn q0(&self) -> Quat {
        initial_orientation(&self.imu.acc[0], &self.imu.mag[0])
    }
}

/// Per setting and trial `[total, heading, inclination]` RMSE in rad, row-major `(S, T)`, for any
/// filter: one scalar run per pair, the metric of [`crate::metrics`] fused into the sample loop.
pub fn grid_scalar<F: Filter>(trials: &[TrialData<'_>], settings: &[F::Params]) -> Result<Vec<[f64; 3]>, CoreError> {
    check_trials(trials)?;
    let n_t = trials.len();
    (0..settings.len() * n_t)
        .into_par_iter()
        .map(|i| {
            let (s, t) = (&settings[i / n_t], &trials[i % n_t]);
            if t.imu.is_empty() {
                return Ok([f64::NAN; 3]);
            }
            let mut f = F::new(s, t.rate, &t.q0())?;
            let mut acc = RmseAccumulator::default();
            for k in 0..t.imu.len() {
                f.update(&t.imu.gyr[k], &t.imu.acc[k], &t.imu.mag[k]);
                if t.counts(k) {
                    acc.add(&error_angles(&f.quat(), &t.q_ref[k]));
                }
            }
            Ok(acc.rmse())
        })
        .collect()
}

/// The settings of one [`grid_scalar`] run of a filter the binding exposes, so that the generic grid is
/// instantiated in this crate: instantiated in the binding, without cross-crate LTO, the filter's
/// internals would be calls it cannot inline (Fusion measured up to ~10 % slower that way).
#[derive(Clone, Copy)]
pub enum ScalarSettings<'a> {
    Fusion(&'a [FusionParams]),
    Guo(&'a [GuoParams]),
    Lig(&'a [LigParams]),
}

impl ScalarSettings<'_> {
    pub fn len(&self) -> usize {
        match self {
            ScalarSettings::Fusion(s) => s.len(),
            ScalarSettings::Guo(s) => s.len(),
            ScalarSettings::Lig(s) => s.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// [`grid_scalar`] of the filter `settings` names.
pub fn scalar_grid(trials: &[TrialData<'_>], settings: ScalarSettings<'_>) -> Result<Vec<[f64; 3]>, CoreError> {
    match settings {
        ScalarSettings::Fusion(s) => grid_scalar::<Fusion>(trials, s),
        ScalarSettings::Guo(s) => grid_scalar::<Guo>(trials, s),
        ScalarSettings::Lig(s) => grid_scalar::<Lig>(trials, s),
    }
}

/// A trial converted once for all settings: samples cast to `T` and normalised as x-io does,
/// ground truth in the filters' NWU frame and in `T` (NaN row where the sample does not count).
pub struct Prepared<T> {
    samples: Vec<([T; 3], Obs<T>)>,
    refs: Vec<[T; 4]>,
    q0: [T; 4],
    /// x-io's `1/sampleFreq` in `T`.
    dt: T,
}

impl<T: Scalar> Prepared<T> {
    fn new(t: &TrialData<'_>) -> Self {
        let cast = |v: &[f64; 3]| v.map(T::from_f64);
        let samples = (0..t.imu.len())
            .map(|k| (cast(&t.imu.gyr[k]), Obs::new(cast(&t.imu.acc[k]), cast(&t.imu.mag[k]))))
            .collect();
        // Angles of q_nwu ⊗ r_nwu* equal those of the ENU pair: the two differ by a rotation
        // about the vertical, which keeps |w|, |z| and √(x²+y²).
        let to_nwu = conj(&NWU_TO_ENU);
        let refs = (0..t.imu.len())
            .map(|k| {
                if t.counts(k) {
                    mul(&to_nwu, &t.q_ref[k])
                } else {
                    [f64::NAN; 4]
                }
                .map(T::from_f64)
            })
            .collect();
        let q0 = if t.imu.is_empty() {
            [T::default(); 4]
        } else {
            enu_to_nwu(&t.q0()).map(T::from_f64)
        };
        Prepared {
            samples,
            refs,
            q0,
            dt: T::c(1.0) / T::from_f64(t.rate),
        }
    }
}

/// Checked trials converted once into the lane kernels' layout and precision, for any number of
/// grids over them (both x-io filters of one precision use the same conversion): a search that
/// runs many chunks of settings converts its trials once, not once per chunk.
pub enum PreparedTrials {
    F32(Vec<Prepared<f32>>),
    F64(Vec<Prepared<f64>>),
}

impl PreparedTrials {
    pub fn new(trials: &[TrialData<'_>], precision: Precision) -> Result<Self, CoreError> {
        check_trials(trials)?;
        Ok(match precision {
            Precision::F32 => PreparedTrials::F32(trials.par_iter().map(Prepared::new).collect()),
            Precision::F64 => PreparedTrials::F64(trials.par_iter().map(Prepared::new).collect()),
        })
    }

    pub fn precision(&self) -> Precision {
        match self {
            PreparedTrials::F32(_) => Precision::F32,
            PreparedTrials::F64(_) => Precision::F64,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            PreparedTrials::F32(v) => v.len(),
            PreparedTrials::F64(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The trials in `T`, which `lane_dispatch!` picked from [`Self::precision`].
    fn get<T: Scalar>(&self) -> &[Prepared<T>] {
        let any: &dyn Any = match self {
            PreparedTrials::F32(v) => v,
            PreparedTrials::F64(v) => v,
        };
        any.downcast_ref::<Vec<Prepared<T>>>()
            .expect("the lane type's scalar is the prepared precision")
    }
}

/// What a lane kernel needs from a filter: its state in lane vectors and one step.
trait LaneFilter<X: Lane>: Sync {
    type State: Copy;
    fn init(&self, first: usize, q0: [X::S; 4]) -> Self::State;
    /// One sample for every lane; `dt` is x-io's `1/sampleFreq`.
    fn step(&self, s: &mut Self::State, dt: X, g: [X; 3], obs: Obs<X>);
    fn quat(s: &Self::State) -> [X; 4];
}

/// Parameters of one lane group, padded by repeating the last setting.
fn lane_values<X: Lane>(values: &[f64], first: usize) -> X {
    let v: Vec<X::S> = (0..X::N)
        .map(|i| X::S::from_f64(values[(first + i).min(values.len() - 1)]))
        .collect();
    X::load(&v)
}

struct MadgwickLanes {
    beta: Vec<f64>,
    mag_ref: MagRef,
}

impl<X: Lane> LaneFilter<X> for MadgwickLanes {
    type State = ([X; 4], X);
    #[inline(always)]
    fn init(&self, first: usize, q0: [X::S; 4]) -> Self::State {
        (q0.map(X::splat), lane_values(&self.beta, first))
    }
    #[inline(always)]
    fn step(&self, s: &mut Self::State, dt: X, g: [X; 3], obs: Obs<X>) {
        madgwick::step(&mut s.0, s.1, dt, g, obs, self.mag_ref);
    }
    #[inline(always)]
    fn quat(s: &Self::State) -> [X; 4] {
        s.0
    }
}

/// x-io's `twoKp`, `twoKi` per setting (doubled in f64, then cast, as [`mahony::Mahony::new`]).
struct MahonyLanes {
    two_kp: Vec<f64>,
    two_ki: Vec<f64>,
}

impl<X: Lane> LaneFilter<X> for MahonyLanes {
    type State = (MahonyState<X>, X, X);
    #[inline(always)]
    fn init(&self, first: usize, q0: [X::S; 4]) -> Self::State {
        let zero = X::splat(X::S::default());
        let state = MahonyState {
            q: q0.map(X::splat),
            integral: [zero; 3],
        };
        (
            state,
            lane_values(&self.two_kp, first),
            lane_values(&self.two_ki, first),
        )
    }
    #[inline(always)]
    fn step(&self, s: &mut Self::State, dt: X, g: [X; 3], obs: Obs<X>) {
        mahony::step(&mut s.0, s.1, s.2, dt, g, obs);
    }
    #[inline(always)]
    fn quat(s: &Self::State) -> [X; 4] {
        s.0.q
    }
}

/// Explicit element lists, not `array::map`: closures are not inlined into the
/// `#[target_feature]` caller reliably, which leaves every intrinsic an out-of-line call.
#[inline(always)]
fn splat3<X: Simd>(v: &[X::S; 3]) -> [X; 3] {
    [X::splat(v[0]), X::splat(v[1]), X::splat(v[2])]
}

/// One trial for `X::N` settings from `first`: the filter loop with the metric fused.
#[inline(always)]
fn run_lanes<X: Lane, K: LaneFilter<X>>(k: &K, p: &Prepared<X::S>, first: usize) -> Vec<[f64; 3]> {
    let mut state = k.init(first, p.q0);
    let dt = X::splat(p.dt);
    let zero = X::Wide::splat(0.0);
    // sum[h][m]: squared errors of metric m for the lanes of half h.
    let mut sum = [[zero; 3]; 8];
    let mut count = 0usize;
    for ((g, obs), r) in p.samples.iter().zip(&p.refs) {
        let obs = match obs {
            Obs::GyrOnly => Obs::GyrOnly,
            Obs::Acc(a) => Obs::Acc(splat3::<X>(a)),
            Obs::AccMag(a, m) => Obs::AccMag(splat3::<X>(a), splat3::<X>(m)),
        };
        k.step(&mut state, dt, splat3::<X>(g), obs);
        if !r[0].is_nan() {
            let e = half_error_angles(&K::quat(&state), r);
            for (h, sum) in sum.iter_mut().enumerate().take(X::HALVES) {
                for m in 0..3 {
                    let e = e[m].widen(h);
                    sum[m] = e.mul_add(e, sum[m]);
                }
            }
            count += 1;
        }
    }
    let w = X::Wide::N;
    let mut flat = vec![[0.0; 3]; X::N];
    let mut buf = vec![0.0; w];
    for (h, sum) in sum.iter().enumerate().take(X::HALVES) {
        for m in 0..3 {
            sum[m].store(&mut buf);
            for i in 0..w {
                flat[h * w + i][m] = buf[i];
            }
        }
    }
    flat.into_iter()
        .map(|sum_sq| RmseAccumulator { sum_sq, count }.rmse().map(|half| 2.0 * half))
        .collect()
}

crate::simd::encoded!(fn run_lanes_in<X: Lane, K: LaneFilter<X>>(k: &K, p: &Prepared<X::S>, first: usize) -> Vec<[f64; 3]> = run_lanes);

/// `isa` is the instruction set the loop is compiled for (the lane type `X` is chosen by the caller).
fn run_grid<X: Lane, K: LaneFilter<X>>(k: &K, trials: &PreparedTrials, n_settings: usize, isa: Isa) -> Vec<[f64; 3]> {
    let prepared = trials.get::<X::S>();
    let n_t = prepared.len();
    let lanes = X::N;
    let chunks = n_settings.div_ceil(lanes);
    // Longest trials first so the tail of the schedule is short ones.
    let mut order: Vec<usize> = (0..n_t).collect();
    order.sort_by_key(|&t| std::cmp::Reverse(prepared[t].samples.len()));
    let tasks: Vec<(usize, usize)> = order.iter().flat_map(|&t| (0..chunks).map(move |c| (t, c))).collect();
    type Cell = ((usize, usize), Vec<[f64; 3]>);
    let results: Vec<Cell> = tasks
        .into_par_iter()
        .map(|(t, c)| {
            let p = &prepared[t];
            let r = if p.samples.is_empty() {
                vec![[f64::NAN; 3]; lanes]
            } else {
                run_lanes_in::<X, K>(isa, k, p, c * lanes)
            };
            ((t, c), r)
        })
        .collect();
    let mut out = vec![[f64::NAN; 3]; n_settings * n_t];
    for ((t, c), r) in results {
        for (i, v) in r.into_iter().enumerate() {
            let s = c * lanes + i;
            if s < n_settings {
                out[s * n_t + t] = v;
            }
        }
    }
    out
}

/// Runs `f` on `threads` worker threads (a pool of its own), or on rayon's global pool for `None`.
pub fn with_threads<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> Result<R, CoreError> {
    match threads {
        None => Ok(f()),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|_| CoreError::BadParameter {
                    name: "threads".into(),
                    value: n as f64,
                    reason: "cannot start that many worker threads",
                })?;
            Ok(pool.install(f))
        }
    }
}

fn check_trials(trials: &[TrialData<'_>]) -> Result<(), CoreError> {
    trials.iter().try_for_each(TrialData::check)
}

/// Madgwick over `betas` on every prepared trial, in the trials' precision: `(S, T)` RMSE rows in rad.
pub fn madgwick_grid(
    trials: &PreparedTrials,
    betas: &[f64],
    mag_ref: MagRef,
    isa: Isa,
) -> Result<Vec<[f64; 3]>, CoreError> {
    for &b in betas {
        check_gain("beta", b)?;
    }
    let isa = isa.resolve()?;
    if betas.is_empty() {
        return Ok(Vec::new());
    }
    let k = MadgwickLanes {
        beta: betas.to_vec(),
        mag_ref,
    };
    let n = betas.len();
    Ok(lane_dispatch!(run_grid(&k, trials, n), n, isa, trials.precision()))
}

/// Mahony over `(Kp, Ki)` settings on every prepared trial, in the trials' precision: `(S, T)` RMSE
/// rows in rad.
pub fn mahony_grid(trials: &PreparedTrials, gains: &[(f64, f64)], isa: Isa) -> Result<Vec<[f64; 3]>, CoreError> {
    for &(kp, ki) in gains {
        MahonyParams { kp, ki }.check()?;
    }
    let isa = isa.resolve()?;
    if gains.is_empty() {
        return Ok(Vec::new());
    }
    let k = MahonyLanes {
        two_kp: gains.iter().map(|g| 2.0 * g.0).collect(),
        two_ki: gains.iter().map(|g| 2.0 * g.1).collect(),
    };
    let n = gains.len();
    Ok(lane_dispatch!(run_grid(&k, trials, n), n, isa, trials.precision()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::madgwick::{Madgwick, MadgwickParams};
    use crate::filters::mahony::Mahony;

    struct Owned {
        gyr: Vec<[f64; 3]>,
        acc: Vec<[f64; 3]>,
        mag: Vec<[f64; 3]>,
        q_ref: Vec<Quat>,
        movement: Vec<bool>,
    }

    /// A wobbling sensor with noisy, biased readings and a ground truth that is off by a slowly
    /// varying rotation, NaN for a stretch; the first fifth is rest (not counted).
    fn trial(n: usize, seed: f64) -> Owned {
        let mut o = Owned {
            gyr: vec![],
            acc: vec![],
            mag: vec![],
            q_ref: vec![],
            movement: vec![],
        };
        for k in 0..n {
            let t = k as f64 / 100.0 + seed;
            o.gyr.push([
                0.6 * (1.3 * t).sin() + 0.01,
                0.4 * (0.7 * t).cos(),
                -0.5 * (0.9 * t).sin(),
            ]);
            o.acc
                .push([0.8 * (1.1 * t).sin(), 0.5 * (0.5 * t).cos(), 9.7 + 0.3 * t.sin()]);
            o.mag.push([18.0 + 3.0 * (0.3 * t).cos(), 4.0 * (0.2 * t).sin(), -40.0]);
            let q = crate::quat::normalized(&[1.0, 0.05 * t.sin(), 0.03 * (2.0 * t).cos(), 0.4 * (0.1 * t).sin()]);
            o.q_ref.push(if (n / 2..n / 2 + 20).contains(&k) {
                [f64::NAN; 4]
            } else {
                q
            });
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

    fn isas() -> Vec<Isa> {
        let mut v = vec![Isa::Scalar, Isa::Portable];
        if Isa::Avx2.resolve().is_ok() && Isa::detect() != Isa::Portable {
            v.push(Isa::Avx2);
        }
        if Isa::detect() == Isa::Avx512 {
            v.push(Isa::Avx512);
        }
        v
    }

    fn close(a: &[[f64; 3]], b: &[[f64; 3]], prec: Precision) {
        assert_eq!(a.len(), b.len());
        // Same trajectories. f64 lanes: the polynomial atan is good to 5e-11 relative. f32 lanes
        // compute q ⊗ r* and the angles in f32: a few roundings of unit-size components, ≤ 1e-6 rad
        // (6e-5°, far inside the 0.01° the published results are matched to).
        let (rel, abs) = match prec {
            Precision::F64 => (1e-10, 1e-13),
            Precision::F32 => (1e-6, 1e-6),
        };
        for (x, y) in a.iter().zip(b) {
            for m in 0..3 {
                // The empty trial gives NaN in both.
                let same = (x[m] - y[m]).abs() <= rel * y[m] + abs || (x[m].is_nan() && y[m].is_nan());
                assert!(same, "{x:?} vs {y:?}");
            }
        }
    }

    #[test]
    fn lane_kernels_equal_the_generic_scalar_grid() {
        let owned = [trial(900, 0.0), trial(400, 3.0), trial(0, 0.0)];
        let trials: Vec<TrialData> = owned.iter().map(view).collect();
        // 37 fills four registers with padding, 21 two, 5 takes the single-register kernels;
        // 2 and 1 the scalar kernel's narrower interleaves.
        for n in [37, 21, 5, 2, 1] {
            let betas: Vec<f64> = (0..n).map(|i| 0.01 * i as f64).collect();
            for (mag_ref, prec) in [
                (MagRef::Halved, Precision::F32),
                (MagRef::Fixed, Precision::F32),
                (MagRef::Fixed, Precision::F64),
            ] {
                let params: Vec<MadgwickParams> = betas.iter().map(|&beta| MadgwickParams { beta, mag_ref }).collect();
                let want = match prec {
                    Precision::F32 => grid_scalar::<Madgwick<f32>>(&trials, &params).unwrap(),
                    Precision::F64 => grid_scalar::<Madgwick<f64>>(&trials, &params).unwrap(),
                };
                let prepared = PreparedTrials::new(&trials, prec).unwrap();
                for isa in isas() {
                    close(&madgwick_grid(&prepared, &betas, mag_ref, isa).unwrap(), &want, prec);
                }
            }
        }
        let gains: Vec<(f64, f64)> = (0..21).map(|i| (0.1 * i as f64, [0.0, 0.002, 0.05][i % 3])).collect();
        let params: Vec<MahonyParams> = gains.iter().map(|&(kp, ki)| MahonyParams { kp, ki }).collect();
        for prec in [Precision::F32, Precision::F64] {
            let want = match prec {
                Precision::F32 => grid_scalar::<Mahony<f32>>(&trials, &params).unwrap(),
                Precision::F64 => grid_scalar::<Mahony<f64>>(&trials, &params).unwrap(),
            };
            let prepared = PreparedTrials::new(&trials, prec).unwrap();
            for isa in isas() {
                close(&mahony_grid(&prepared, &gains, isa).unwrap(), &want, prec);
            }
        }
    }

    #[test]
    fn empty_and_invalid_grids() {
        let owned = trial(50, 0.0);
        let trials = PreparedTrials::new(&[view(&owned)], Precision::F32).unwrap();
        assert!(madgwick_grid(&trials, &[], MagRef::Halved, Isa::Auto)
            .unwrap()
            .is_empty());
        assert!(madgwick_grid(&trials, &[f64::NAN], MagRef::Halved, Isa::Auto).is_err());
        assert!(mahony_grid(&trials, &[(0.5, -1.0)], Isa::Auto).is_err());
        let short = Owned {
            movement: vec![true; 10],
            ..trial(50, 0.0)
        };
        assert!(matches!(
            PreparedTrials::new(&[view(&short)], Precision::F32),
            Err(CoreError::LengthMismatch { what: "movement", .. })
        ));
    }

    #[test]
    fn one_preparation_serves_both_filters_and_every_chunk() {
        let owned = [trial(700, 1.0), trial(300, 2.0)];
        let views: Vec<TrialData> = owned.iter().map(view).collect();
        let prepared = PreparedTrials::new(&views, Precision::F32).unwrap();
        let betas: Vec<f64> = (1..=70).map(|i| 0.005 * i as f64).collect();
        let whole = madgwick_grid(&prepared, &betas, MagRef::Halved, Isa::Auto).unwrap();
        // Chunks of settings over the same preparation give the rows of the whole grid exactly.
        let mut chunked = madgwick_grid(&prepared, &betas[..64], MagRef::Halved, Isa::Auto).unwrap();
        chunked.extend(madgwick_grid(&prepared, &betas[64..], MagRef::Halved, Isa::Auto).unwrap());
        let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&whole), bits(&chunked));
        let gains = [(0.74, 0.0012), (0.5, 0.0)];
        let params: Vec<MahonyParams> = gains.iter().map(|&(kp, ki)| MahonyParams { kp, ki }).collect();
        close(
            &mahony_grid(&prepared, &gains, Isa::Auto).unwrap(),
            &grid_scalar::<Mahony<f32>>(&views, &params).unwrap(),
            Precision::F32,
        );
    }
}
