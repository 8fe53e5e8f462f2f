//! Madgwick's gradient-descent AHRS exactly as x-io's `MadgwickAHRS.c` computes it.
//!
//! [`step`] is a line-by-line transcription of `MadgwickAHRSupdate` / `MadgwickAHRSupdateIMU`
//! (same operation order, exact `1/sqrtf` instead of the fast inverse square root), generic over
//! [`Real`] so that the same code is the scalar reference and the lane-parallel grid kernel.

use super::{check_gain, check_rate, enu_to_nwu, Filter, NWU_TO_ENU};
use crate::error::CoreError;
use crate::lanes::{Real, Scalar};
use crate::quat::{mul, Quat};

/// Which magnetic reference the gradient uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MagRef {
    /// x-io's code: `_2bx`, `_2bz` hold `bx`, `bz`, i.e. half the intended reference (the
    /// "missing ×2" of the x-io, Arduino and Adafruit versions). The published runs used this.
    Halved,
    /// The reference of Madgwick's report: `2·bx`, `2·bz`.
    Fixed,
}

impl MagRef {
    #[inline(always)]
    fn factor<T: Real>(self) -> T {
        T::c(match self {
            MagRef::Halved => 1.0,
            MagRef::Fixed => 2.0,
        })
    }
}

/// Madgwick parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MadgwickParams {
    /// Gradient step gain β in rad/s (default 0.1; the paper's grid 0.01…0.30, best 0.12).
    pub beta: f64,
    pub mag_ref: MagRef,
}

impl Default for MadgwickParams {
    fn default() -> Self {
        MadgwickParams {
            beta: 0.1,
            mag_ref: MagRef::Halved,
        }
    }
}

impl MadgwickParams {
    pub fn check(&self) -> Result<(), CoreError> {
        check_gain("beta", self.beta)
    }
}

/// One sample after the checks x-io makes on the raw values, normalised the way it normalises.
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

/// One x-io Madgwick update of `q` (sensor-to-NWU, `[q0, q1, q2, q3]`); `dt` is `1/sampleFreq`.
#[inline(always)]
pub fn step<T: Real>(q: &mut [T; 4], beta: T, dt: T, g: [T; 3], obs: Obs<T>, mag_ref: MagRef) {
    let c = T::c;
    let [q0, q1, q2, q3] = *q;
    let [gx, gy, gz] = g;
    // Rate of change of quaternion from gyroscope
    let mut qdot1 = c(0.5) * (-q1 * gx - q2 * gy - q3 * gz);
    let mut qdot2 = c(0.5) * (q0 * gx + q2 * gz - q3 * gy);
    let mut qdot3 = c(0.5) * (q0 * gy - q1 * gz + q3 * gx);
    let mut qdot4 = c(0.5) * (q0 * gz + q1 * gy - q2 * gx);

    let s = match obs {
        Obs::GyrOnly => None,
        Obs::Acc([ax, ay, az]) => {
            let _2q0 = c(2.0) * q0;
            let _2q1 = c(2.0) * q1;
            let _2q2 = c(2.0) * q2;
            let _2q3 = c(2.0) * q3;
            let _4q0 = c(4.0) * q0;
            let _4q1 = c(4.0) * q1;
            let _4q2 = c(4.0) * q2;
            let _8q1 = c(8.0) * q1;
            let _8q2 = c(8.0) * q2;
            let q0q0 = q0 * q0;
            let q1q1 = q1 * q1;
            let q2q2 = q2 * q2;
            let q3q3 = q3 * q3;
            let s0 = _4q0 * q2q2 + _2q2 * ax + _4q0 * q1q1 - _2q1 * ay;
            let s1 =
                _4q1 * q3q3 - _2q3 * ax + c(4.0) * q0q0 * q1 - _2q0 * ay - _4q1 + _8q1 * q1q1 + _8q1 * q2q2 + _4q1 * az;
            let s2 =
                c(4.0) * q0q0 * q2 + _2q0 * ax + _4q2 * q3q3 - _2q3 * ay - _4q2 + _8q2 * q1q1 + _8q2 * q2q2 + _4q2 * az;
            let s3 = c(4.0) * q1q1 * q3 - _2q1 * ax + c(4.0) * q2q2 * q3 - _2q2 * ay;
            Some([s0, s1, s2, s3])
        }
        Obs::AccMag([ax, ay, az], [mx, my, mz]) => {
            let _2q0mx = c(2.0) * q0 * mx;
            let _2q0my = c(2.0) * q0 * my;
            let _2q0mz = c(2.0) * q0 * mz;
            let _2q1mx = c(2.0) * q1 * mx;
            let _2q0 = c(2.0) * q0;
            let _2q1 = c(2.0) * q1;
            let _2q2 = c(2.0) * q2;
            let _2q3 = c(2.0) * q3;
            let _2q0q2 = c(2.0) * q0 * q2;
            let _2q2q3 = c(2.0) * q2 * q3;
            let q0q0 = q0 * q0;
            let q0q1 = q0 * q1;
            let q0q2 = q0 * q2;
            let q0q3 = q0 * q3;
            let q1q1 = q1 * q1;
            let q1q2 = q1 * q2;
            let q1q3 = q1 * q3;
            let q2q2 = q2 * q2;
            let q2q3 = q2 * q3;
            let q3q3 = q3 * q3;
            // Reference direction of Earth's magnetic field
            let hx = mx * q0q0 - _2q0my * q3 + _2q0mz * q2 + mx * q1q1 + _2q1 * my * q2 + _2q1 * mz * q3
                - mx * q2q2
                - mx * q3q3;
            let hy = _2q0mx * q3 + my * q0q0 - _2q0mz * q1 + _2q1mx * q2 - my * q1q1 + my * q2q2 + _2q2 * mz * q3
                - my * q3q3;
            let k = mag_ref.factor::<T>();
            let _2bx = k * (hx * hx + hy * hy).sqrt();
            let _2bz = k
                * (-_2q0mx * q2 + _2q0my * q1 + mz * q0q0 + _2q1mx * q3 - mz * q1q1 + _2q2 * my * q3 - mz * q2q2
                    + mz * q3q3);
            let _4bx = c(2.0) * _2bx;
            let _4bz = c(2.0) * _2bz;
            // Gradient descent corrective step (objective terms shared by the four components)
            let fgx = c(2.0) * q1q3 - _2q0q2 - ax;
            let fgy = c(2.0) * q0q1 + _2q2q3 - ay;
            let fgz = c(1.0) - c(2.0) * q1q1 - c(2.0) * q2q2 - az;
            let fmx = _2bx * (c(0.5) - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx;
            let fmy = _2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my;
            let fmz = _2bx * (q0q2 + q1q3) + _2bz * (c(0.5) - q1q1 - q2q2) - mz;
            let s0 = -_2q2 * fgx + _2q1 * fgy - _2bz * q2 * fmx + (-_2bx * q3 + _2bz * q1) * fmy + _2bx * q2 * fmz;
            let s1 = _2q3 * fgx + _2q0 * fgy - c(4.0) * q1 * fgz
                + _2bz * q3 * fmx
                + (_2bx * q2 + _2bz * q0) * fmy
                + (_2bx * q3 - _4bz * q1) * fmz;
            let s2 = -_2q0 * fgx + _2q3 * fgy - c(4.0) * q2 * fgz
                + (-_4bx * q2 - _2bz * q0) * fmx
                + (_2bx * q1 + _2bz * q3) * fmy
                + (_2bx * q0 - _4bz * q2) * fmz;
            let s3 = _2q1 * fgx
                + _2q2 * fgy
                + (-_4bx * q3 + _2bz * q1) * fmx
                + (-_2bx * q0 + _2bz * q2) * fmy
                + _2bx * q1 * fmz;
            Some([s0, s1, s2, s3])
        }
    };
    if let Some([s0, s1, s2, s3]) = s {
        // normalise step magnitude
        let r = c(1.0) / (s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3).sqrt();
        // Apply feedback step
        qdot1 = qdot1 - beta * (s0 * r);
        qdot2 = qdot2 - beta * (s1 * r);
        qdot3 = qdot3 - beta * (s2 * r);
        qdot4 = qdot4 - beta * (s3 * r);
    }
    // Integrate rate of change of quaternion to yield quaternion
    let q0 = q0 + qdot1 * dt;
    let q1 = q1 + qdot2 * dt;
    let q2 = q2 + qdot3 * dt;
    let q3 = q3 + qdot4 * dt;
    let r = c(1.0) / (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3).sqrt();
    *q = [q0 * r, q1 * r, q2 * r, q3 * r];
}

/// Madgwick's filter in precision `T` (`f32` as published, or `f64`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Madgwick<T> {
    pub params: MadgwickParams,
    /// `1/sampleFreq` in `T`, as x-io computes it.
    pub dt: T,
    pub beta: T,
    /// State: sensor-to-NWU quaternion `[q0, q1, q2, q3]` (readable and settable).
    pub q: [T; 4],
}

impl<T: Scalar> Madgwick<T> {
    /// State as sensor-to-ENU `f64`.
    pub fn state(&self) -> Quat {
        self.quat()
    }

    pub fn set_state(&mut self, q_enu: &Quat) {
        self.q = enu_to_nwu(q_enu).map(T::from_f64);
    }
}

impl<T: Scalar> Filter for Madgwick<T> {
    type Params = MadgwickParams;

    fn new(params: &MadgwickParams, rate: f64, q0: &Quat) -> Result<Self, CoreError> {
        params.check()?;
        check_rate(rate)?;
        let dt = T::c(1.0) / T::from_f64(rate);
        let mut f = Madgwick {
            params: *params,
            dt,
            beta: T::from_f64(params.beta),
            q: [T::default(); 4],
        };
        f.set_state(q0);
        Ok(f)
    }

    #[inline]
    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) {
        let cast = |v: &[f64; 3]| v.map(T::from_f64);
        let obs = Obs::new(cast(acc), cast(mag));
        step(&mut self.q, self.beta, self.dt, cast(gyr), obs, self.params.mag_ref);
    }

    fn quat(&self) -> Quat {
        mul(&NWU_TO_ENU, &self.q.map(T::to_f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::{initial_orientation, run, Imu};
    use crate::quat::{conj, from_rotvec};

    /// Gyroscope, accelerometer and magnetometer samples, the true orientations and the start orientation.
    type Synthetic = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<Quat>, Quat);

    /// Sensor turning about a tilted axis in a constant field: samples, the true orientation
    /// after each sample, and the orientation before the first (the filters' `q0`).
    fn synthetic(n: usize, rate: f64) -> Synthetic {
        let w = [0.4, -0.3, 0.8];
        let start = from_rotvec(&[0.2, 0.1, 1.0]);
        let mut q = start;
        let (mut gyr, mut acc, mut mag, mut truth) = (vec![], vec![], vec![], vec![]);
        let to_sensor = |q: &Quat, v: [f64; 3]| {
            let p = mul(&mul(&conj(q), &[0.0, v[0], v[1], v[2]]), q);
            [p[1], p[2], p[3]]
        };
        for _ in 0..n {
            q = crate::quat::normalized(&mul(&q, &from_rotvec(&w.map(|c| c / rate))));
            gyr.push(w);
            acc.push(to_sensor(&q, [0.0, 0.0, 9.81]));
            mag.push(to_sensor(&q, [0.0, 20.0, -40.0]));
            truth.push(q);
        }
        (gyr, acc, mag, truth, start)
    }

    #[test]
    fn tracks_a_noise_free_rotation() {
        let (gyr, acc, mag, truth, start) = synthetic(3000, 100.0);
        for mag_ref in [MagRef::Halved, MagRef::Fixed] {
            let p = MadgwickParams { beta: 0.1, mag_ref };
            let imu = Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &mag,
            };
            let est = run::<Madgwick<f64>>(&p, &imu, 100.0, Some(&start)).unwrap();
            let e = crate::metrics::error_angles(est.last().unwrap(), truth.last().unwrap());
            // Inclination has an exact fixed point; the halved reference biases the magnetic
            // residual, which still keeps heading within a few degrees.
            assert!(e[2].to_degrees() < 0.5, "{mag_ref:?} {e:?}");
            assert!(
                e[1].to_degrees() < if mag_ref == MagRef::Fixed { 0.5 } else { 10.0 },
                "{mag_ref:?} {e:?}"
            );
        }
    }

    #[test]
    fn fixed_reference_converges_from_a_wrong_heading() {
        let (gyr, acc, mag, truth, start) = synthetic(20000, 100.0);
        let p = MadgwickParams {
            beta: 0.3,
            mag_ref: MagRef::Fixed,
        };
        let q0 = mul(&from_rotvec(&[0.0, 0.0, 0.5]), &start);
        let est = run::<Madgwick<f64>>(
            &p,
            &Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &mag,
            },
            100.0,
            Some(&q0),
        )
        .unwrap();
        let e = crate::metrics::error_angles(est.last().unwrap(), truth.last().unwrap());
        // x-io corrects the pre-update state with the new sample, so the fixed point trails the
        // truth by about one sample's rotation, |ω|·dt = 0.54° here; the start was 28.6° off.
        assert!(e[0].to_degrees() < 0.7, "{e:?}");
    }

    #[test]
    fn zero_samples_take_the_reduced_updates() {
        let (gyr, acc, mag, _, _) = synthetic(200, 100.0);
        let zeros = vec![[0.0; 3]; 200];
        let p = MadgwickParams::default();
        let q0 = initial_orientation(&acc[0], &mag[0]);
        let gyro_only = run::<Madgwick<f32>>(
            &p,
            &Imu {
                gyr: &gyr,
                acc: &zeros,
                mag: &mag,
            },
            100.0,
            Some(&q0),
        )
        .unwrap();
        let six_d = run::<Madgwick<f32>>(
            &p,
            &Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &zeros,
            },
            100.0,
            Some(&q0),
        )
        .unwrap();
        let strap = crate::baseline::strapdown(&gyr, 100.0, &crate::filters::enu_to_nwu(&q0)).unwrap();
        let e = crate::metrics::error_angles(
            &crate::filters::enu_to_nwu(gyro_only.last().unwrap()),
            strap.last().unwrap(),
        );
        assert!(e[0] < 1e-4, "gyro-only differs from strapdown by {e:?}");
        assert!(six_d.iter().flatten().all(|v| v.is_finite()));
    }

    #[test]
    fn two_chunks_with_carried_state_equal_one_run() {
        let (gyr, acc, mag, _, _) = synthetic(1000, 285.0);
        let p = MadgwickParams {
            beta: 0.12,
            mag_ref: MagRef::Halved,
        };
        let imu = Imu {
            gyr: &gyr,
            acc: &acc,
            mag: &mag,
        };
        let q0 = initial_orientation(&acc[0], &mag[0]);
        let whole = run::<Madgwick<f32>>(&p, &imu, 285.0, Some(&q0)).unwrap();
        let mut a = Madgwick::<f32>::new(&p, 285.0, &q0).unwrap();
        let mut out = vec![[0.0; 4]; 1000];
        let (lo, hi) = out.split_at_mut(400);
        a.update_batch(
            &Imu {
                gyr: &gyr[..400],
                acc: &acc[..400],
                mag: &mag[..400],
            },
            lo,
        )
        .unwrap();
        let mut b = Madgwick::<f32>::new(&p, 285.0, &[1.0, 0.0, 0.0, 0.0]).unwrap();
        b.q = a.q;
        b.update_batch(
            &Imu {
                gyr: &gyr[400..],
                acc: &acc[400..],
                mag: &mag[400..],
            },
            hi,
        )
        .unwrap();
        assert_eq!(whole, out);
    }

    #[test]
    fn rejects_bad_parameters_and_input() {
        let q0 = [1.0, 0.0, 0.0, 0.0];
        assert!(Madgwick::<f32>::new(
            &MadgwickParams {
                beta: -1.0,
                ..Default::default()
            },
            100.0,
            &q0
        )
        .is_err());
        assert!(Madgwick::<f32>::new(&MadgwickParams::default(), 0.0, &q0).is_err());
        let bad = vec![[f64::INFINITY, 0.0, 0.0]];
        let ok = vec![[0.0, 0.0, 1.0]];
        let err = run::<Madgwick<f32>>(
            &MadgwickParams::default(),
            &Imu {
                gyr: &ok,
                acc: &bad,
                mag: &ok,
            },
            100.0,
            None,
        );
        assert_eq!(err, Err(CoreError::NonFinite { what: "acc", index: 0 }));
    }
}
