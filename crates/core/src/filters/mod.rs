//! Orientation filters, each as `Params` / state / `update` / `update_batch` (vqf style).
//!
//! Every filter implements [`Filter`]: built from its parameters, the sampling rate and an initial
//! sensor-to-ENU orientation, it consumes one IMU sample per `update` and reports sensor-to-ENU.
//! [`crate::grid::grid_scalar`] evaluates any `Filter` over a parameter grid, so a new filter
//! (e.g. a Kalman filter in `guo.rs`) gets grid search and the fused metric by implementing it.
//!
//! The x-io filters (Madgwick, Mahony) work in a north-west-up earth frame; they convert at the
//! boundary with [`NWU_TO_ENU`]. x-io's Fusion runs in its own ENU convention.

#[cfg(test)]
mod conformance;
pub mod fusion;
pub mod guo;
pub mod kf;
pub mod lig;
pub mod madgwick;
pub mod mahony;

use std::fmt::Debug;

use crate::error::{first_non_finite, CoreError};
use crate::lanes::{Real, Scalar};
use crate::quat::{conj, mul, normalized, Quat};

const H: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// Left factor taking a sensor-to-NWU quaternion to sensor-to-ENU (a quarter turn about up).
pub const NWU_TO_ENU: Quat = [H, 0.0, 0.0, H];

/// A sample-by-sample orientation filter.
pub trait Filter: Clone + Send + Sized {
    /// Tuning parameters (units and defaults documented per filter).
    type Params: Copy + Send + Sync;

    /// What `state` returns and `set_state` takes.
    type State: Clone + PartialEq + Debug + Send;

    /// The filter at orientation `q0` (sensor-to-ENU) for samples at `rate` Hz.
    fn new(params: &Self::Params, rate: f64, q0: &Quat) -> Result<Self, CoreError>;

    /// One sample: gyroscope rad/s, accelerometer m/s², magnetometer µT (all zero: not available).
    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]);

    /// Current estimate, sensor-to-ENU, unit norm.
    fn quat(&self) -> Quat;

    /// Everything `update` changes, in the filter's own frame and precision.
    fn state(&self) -> Self::State;

    /// A filter built with the same parameters and rate continues a run bit for bit from the
    /// `state()` of another (the chunk property every filter is tested for in `conformance`).
    fn set_state(&mut self, state: Self::State);

    /// Runs `update` over a batch, writing the state after each sample to `out`.
    fn update_batch(&mut self, imu: &Imu<'_>, out: &mut [Quat]) -> Result<(), CoreError> {
        imu.check()?;
        check_len("output", imu.len(), out.len())?;
        for (k, o) in out.iter_mut().enumerate() {
            self.update(&imu.gyr[k], &imu.acc[k], &imu.mag[k]);
            *o = self.quat();
        }
        Ok(())
    }
}

/// One sample after the checks x-io makes on the raw values, normalised the way it normalises
/// (shared by the x-io filters, scalar and lane-parallel).
#[derive(Clone, Copy, Debug)]
pub enum Obs<T> {
    /// Accelerometer sample exactly zero: gyroscope integration only.
    GyrOnly,
    /// Magnetometer sample exactly zero: the IMU (6D) update with unit `acc`.
    Acc([T; 3]),
    /// The full (9D) update with unit `acc` and `mag`.
    AccMag([T; 3], [T; 3]),
}

/// x-io's `recipNorm = 1/sqrtf(|v|²); v *= recipNorm`.
#[inline(always)]
pub fn normalise<T: Real>(v: [T; 3]) -> [T; 3] {
    let r = T::c(1.0) / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] * r, v[1] * r, v[2] * r]
}

impl<T: Scalar> Obs<T> {
    /// x-io's branches: mag exactly zero → IMU update; acc exactly zero → no correction.
    #[inline(always)]
    pub fn new(acc: [T; 3], mag: [T; 3]) -> Self {
        let zero = |v: &[T; 3]| v.iter().all(|c| *c == T::default());
        if zero(&acc) {
            Obs::GyrOnly
        } else if zero(&mag) {
            Obs::Acc(normalise(acc))
        } else {
            Obs::AccMag(normalise(acc), normalise(mag))
        }
    }
}

/// Borrowed IMU samples of one trial; `mag` may be all zeros for 6D use.
#[derive(Clone, Copy, Debug)]
pub struct Imu<'a> {
    pub gyr: &'a [[f64; 3]],
    pub acc: &'a [[f64; 3]],
    pub mag: &'a [[f64; 3]],
}

impl Imu<'_> {
    pub fn len(&self) -> usize {
        self.gyr.len()
    }

    pub fn is_empty(&self) -> bool {
        self.gyr.is_empty()
    }

    /// Equal lengths and finite values, so that no filter ever starts on bad input.
    pub fn check(&self) -> Result<(), CoreError> {
        check_len("acc", self.gyr.len(), self.acc.len())?;
        check_len("mag", self.gyr.len(), self.mag.len())?;
        for (what, rows) in [("gyr", self.gyr), ("acc", self.acc), ("mag", self.mag)] {
            if let Some(index) = first_non_finite(rows) {
                return Err(CoreError::NonFinite { what, index });
            }
        }
        Ok(())
    }
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), CoreError> {
    if expected == got {
        Ok(())
    } else {
        Err(CoreError::LengthMismatch { what, expected, got })
    }
}

pub(crate) fn check_rate(rate: f64) -> Result<(), CoreError> {
    if rate.is_finite() && rate > 0.0 {
        Ok(())
    } else {
        Err(CoreError::BadParameter {
            name: "rate".into(),
            value: rate,
            reason: "must be a positive sampling rate in Hz",
        })
    }
}

pub(crate) fn check_gain(name: &str, value: f64) -> Result<(), CoreError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(CoreError::BadParameter {
            name: name.into(),
            value,
            reason: "must be finite and >= 0",
        })
    }
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(v: &[f64; 3]) -> Option<[f64; 3]> {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (n > 0.0 && n.is_finite()).then(|| v.map(|c| c / n))
}

/// Quaternion of a rotation matrix given as rows (Shepperd's method, `w ≥ 0`).
pub fn quat_from_rows(m: &[[f64; 3]; 3]) -> Quat {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = 2.0 * (1.0 + tr).sqrt();
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt();
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt();
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let q = normalized(&q);
    if q[0] < 0.0 {
        q.map(|v| -v)
    } else {
        q
    }
}

/// The published runs' initial orientation from the first sample, sensor-to-ENU.
///
/// In sensor coordinates `z = acc`, `x = (z × (−mag)) × z`, `y = z × x`; the normalised `x, y, z`
/// are the columns of `R`, and the quaternion of `R` is the x-io filters' initial (NWU) state.
/// This reproduces the published results bit for bit (see the README's "Algorithms" section), but
/// it is not the physical orientation: `R`'s columns are earth axes (south, east, up) seen from the
/// sensor, so the physically consistent NWU state would be a half turn about up of `Rᵀ`. For a
/// level sensor the two differ by `180° − 2ψ` in heading (ψ its heading); filters with β ≳ 0.05
/// converge during the initial rest phase, small gains carry the offset into the motion phases.
///
/// A zero magnetometer sample (6D use) or one parallel to gravity takes the sensor's x axis
/// (else y) instead of `mag` for the horizontal reference. A zero accelerometer sample gives the
/// identity in NWU.
pub fn initial_orientation(acc: &[f64; 3], mag: &[f64; 3]) -> Quat {
    let Some(z) = unit(acc) else { return NWU_TO_ENU };
    let horizontal = |v: &[f64; 3]| unit(&cross(&cross(&z, &v.map(|c| -c)), &z));
    let x = horizontal(mag)
        .or_else(|| horizontal(&[1.0, 0.0, 0.0]))
        .or_else(|| horizontal(&[0.0, 1.0, 0.0]))
        .expect("a unit vector is not parallel to both x and y");
    let y = cross(&z, &x);
    let r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
    mul(&NWU_TO_ENU, &quat_from_rows(&r))
}

/// Sensor-to-NWU from sensor-to-ENU.
#[inline]
pub fn enu_to_nwu(q: &Quat) -> Quat {
    mul(&conj(&NWU_TO_ENU), q)
}

/// Runs `filter` from the published initial orientation over a whole trial (one output per sample).
pub fn run<F: Filter>(params: &F::Params, imu: &Imu<'_>, rate: f64, q0: Option<&Quat>) -> Result<Vec<Quat>, CoreError> {
    imu.check()?;
    if imu.is_empty() {
        return Ok(Vec::new());
    }
    let q0 = q0
        .copied()
        .unwrap_or_else(|| initial_orientation(&imu.acc[0], &imu.mag[0]));
    let mut f = F::new(params, rate, &q0)?;
    let mut out = vec![[0.0; 4]; imu.len()];
    f.update_batch(imu, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat::rotate;

    #[test]
    fn initial_orientation_follows_the_published_formula() {
        // Level, x towards magnetic north: x = (z × −m) × z points along −x, y = z × x along −y,
        // so R is a half turn about z and that is the NWU state.
        let q = enu_to_nwu(&initial_orientation(&[0.0, 0.0, 9.81], &[20.0, 0.0, -40.0]));
        assert!((q[3].abs() - 1.0).abs() < 1e-12, "{q:?}");
        // Generic case: R's columns must come back from the quaternion.
        let (acc, mag) = ([1.0, -2.0, 9.0], [15.0, 7.0, -30.0]);
        let q = enu_to_nwu(&initial_orientation(&acc, &mag));
        let z = unit(&acc).unwrap();
        let x = unit(&cross(&cross(&z, &mag.map(|v| -v)), &z)).unwrap();
        for (axis, col) in [([1.0, 0.0, 0.0], x), ([0.0, 0.0, 1.0], z)] {
            let got = rotate(&q, &axis);
            assert!((0..3).all(|i| (got[i] - col[i]).abs() < 1e-12), "{got:?} vs {col:?}");
        }
    }

    #[test]
    fn degenerate_first_samples_still_give_unit_quaternions() {
        for (acc, mag) in [
            ([0.0; 3], [1.0, 2.0, 3.0]),
            ([0.0, 0.0, 9.8], [0.0; 3]),
            ([1.0, 0.0, 0.0], [5.0, 0.0, 0.0]),
        ] {
            let q = initial_orientation(&acc, &mag);
            let n: f64 = q.iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-12, "{acc:?} {mag:?} {q:?}");
        }
        // Gravity still points up when heading is free.
        let q = initial_orientation(&[0.0, 9.8, 0.0], &[0.0; 3]);
        let up = rotate(&q, &[0.0, 1.0, 0.0]);
        assert!((up[2] - 1.0).abs() < 1e-12);
    }
}
