//! Mahony's nonlinear complementary filter exactly as x-io's `MahonyAHRS.c` computes it.
//!
//! [`step`] transcribes `MahonyAHRSupdate` / `MahonyAHRSupdateIMU` (same operation order, exact
//! `1/sqrtf`), generic over [`Real`] so the same code is the scalar reference and the lane kernel.
//! x-io's `twoKp`, `twoKi` are `2·Kp`, `2·Ki`; its `halfe` is half the cross-product error.

use super::madgwick::Obs;
use super::{check_gain, check_rate, enu_to_nwu, Filter, NWU_TO_ENU};
use crate::error::CoreError;
use crate::lanes::{Real, Scalar};
use crate::quat::{mul, Quat};

/// Mahony parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MahonyParams {
    /// Proportional gain Kp in rad/s (x-io default 0.5; the paper's grid 0.02…2.0, best 0.74).
    pub kp: f64,
    /// Integral gain Ki in rad/s² (x-io default 0; the paper's grid 0…0.004, best 0.0012);
    /// 0 disables and resets the bias integral.
    pub ki: f64,
}

impl Default for MahonyParams {
    fn default() -> Self {
        MahonyParams { kp: 0.5, ki: 0.0 }
    }
}

impl MahonyParams {
    pub fn check(&self) -> Result<(), CoreError> {
        check_gain("Kp", self.kp)?;
        check_gain("Ki", self.ki)
    }
}

/// Mahony filter state in `T`: quaternion and the integral feedback (gyro bias estimate, rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MahonyState<T> {
    /// Sensor-to-NWU `[q0, q1, q2, q3]`.
    pub q: [T; 4],
    /// x-io's `integralFB`, added to the gyroscope rate.
    pub integral: [T; 3],
}

/// One x-io Mahony update; `two_kp`, `two_ki` are x-io's `twoKp`, `twoKi`, `dt` is `1/sampleFreq`.
#[inline(always)]
pub fn step<T: Real>(s: &mut MahonyState<T>, two_kp: T, two_ki: T, dt: T, g: [T; 3], obs: Obs<T>) {
    let c = T::c;
    let [q0, q1, q2, q3] = s.q;
    let [mut gx, mut gy, mut gz] = g;
    let halfe = match obs {
        Obs::GyrOnly => None,
        Obs::Acc([ax, ay, az]) => {
            // Estimated direction of gravity and vector perpendicular to magnetic flux
            let halfvx = q1 * q3 - q0 * q2;
            let halfvy = q0 * q1 + q2 * q3;
            let halfvz = q0 * q0 - c(0.5) + q3 * q3;
            // Error is sum of cross product between estimated and measured direction of gravity
            Some([
                ay * halfvz - az * halfvy,
                az * halfvx - ax * halfvz,
                ax * halfvy - ay * halfvx,
            ])
        }
        Obs::AccMag([ax, ay, az], [mx, my, mz]) => {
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
            let hx = c(2.0) * (mx * (c(0.5) - q2q2 - q3q3) + my * (q1q2 - q0q3) + mz * (q1q3 + q0q2));
            let hy = c(2.0) * (mx * (q1q2 + q0q3) + my * (c(0.5) - q1q1 - q3q3) + mz * (q2q3 - q0q1));
            let bx = (hx * hx + hy * hy).sqrt();
            let bz = c(2.0) * (mx * (q1q3 - q0q2) + my * (q2q3 + q0q1) + mz * (c(0.5) - q1q1 - q2q2));
            // Estimated direction of gravity and magnetic field
            let halfvx = q1q3 - q0q2;
            let halfvy = q0q1 + q2q3;
            let halfvz = q0q0 - c(0.5) + q3q3;
            let halfwx = bx * (c(0.5) - q2q2 - q3q3) + bz * (q1q3 - q0q2);
            let halfwy = bx * (q1q2 - q0q3) + bz * (q0q1 + q2q3);
            let halfwz = bx * (q0q2 + q1q3) + bz * (c(0.5) - q1q1 - q2q2);
            // Error is sum of cross product between estimated direction and measured direction of field vectors
            Some([
                (ay * halfvz - az * halfvy) + (my * halfwz - mz * halfwy),
                (az * halfvx - ax * halfvz) + (mz * halfwx - mx * halfwz),
                (ax * halfvy - ay * halfvx) + (mx * halfwy - my * halfwx),
            ])
        }
    };
    if let Some([ex, ey, ez]) = halfe {
        // Integral feedback if twoKi > 0, else reset (prevents windup); per lane for lane types.
        let zero = c(0.0);
        let i = &mut s.integral;
        i[0] = two_ki.if_positive(i[0] + two_ki * ex * dt, zero);
        i[1] = two_ki.if_positive(i[1] + two_ki * ey * dt, zero);
        i[2] = two_ki.if_positive(i[2] + two_ki * ez * dt, zero);
        gx = two_ki.if_positive(gx + i[0], gx);
        gy = two_ki.if_positive(gy + i[1], gy);
        gz = two_ki.if_positive(gz + i[2], gz);
        // Apply proportional feedback
        gx = gx + two_kp * ex;
        gy = gy + two_kp * ey;
        gz = gz + two_kp * ez;
    }
    // Integrate rate of change of quaternion
    let h = c(0.5) * dt;
    gx = gx * h;
    gy = gy * h;
    gz = gz * h;
    let (qa, qb, qc) = (q0, q1, q2);
    let q0 = q0 + (-qb * gx - qc * gy - q3 * gz);
    let q1 = q1 + (qa * gx + qc * gz - q3 * gy);
    let q2 = q2 + (qa * gy - qb * gz + q3 * gx);
    let q3 = q3 + (qa * gz + qb * gy - qc * gx);
    // Normalise quaternion
    let r = c(1.0) / (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3).sqrt();
    s.q = [q0 * r, q1 * r, q2 * r, q3 * r];
}

/// Mahony's filter in precision `T` (`f32` as published, or `f64`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mahony<T> {
    pub params: MahonyParams,
    pub two_kp: T,
    pub two_ki: T,
    /// `1/sampleFreq` in `T`.
    pub dt: T,
    pub state: MahonyState<T>,
}

impl<T: Scalar> Mahony<T> {
    pub fn set_quat(&mut self, q_enu: &Quat) {
        self.state.q = enu_to_nwu(q_enu).map(T::from_f64);
    }
}

impl<T: Scalar> Filter for Mahony<T> {
    type Params = MahonyParams;

    fn new(params: &MahonyParams, rate: f64, q0: &Quat) -> Result<Self, CoreError> {
        params.check()?;
        check_rate(rate)?;
        let zero = T::default();
        let mut f = Mahony {
            params: *params,
            two_kp: T::from_f64(2.0 * params.kp),
            two_ki: T::from_f64(2.0 * params.ki),
            dt: T::c(1.0) / T::from_f64(rate),
            state: MahonyState {
                q: [zero; 4],
                integral: [zero; 3],
            },
        };
        f.set_quat(q0);
        Ok(f)
    }

    #[inline]
    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) {
        let cast = |v: &[f64; 3]| v.map(T::from_f64);
        let obs = Obs::new(cast(acc), cast(mag));
        step(&mut self.state, self.two_kp, self.two_ki, self.dt, cast(gyr), obs);
    }

    fn quat(&self) -> Quat {
        mul(&NWU_TO_ENU, &self.state.q.map(T::to_f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::{initial_orientation, run, Imu};
    use crate::quat::{conj, from_rotvec, normalized};

    #[test]
    fn integral_term_estimates_a_constant_gyro_bias() {
        // Sensor at rest, level, field north: the integral must converge to minus the bias.
        let n = 60_000;
        let bias = [0.01, -0.02, 0.015];
        let gyr = vec![bias; n];
        let acc = vec![[0.0, 0.0, 9.81]; n];
        let mag = vec![[20.0, 0.0, -40.0]; n];
        let p = MahonyParams { kp: 0.5, ki: 0.05 };
        // Level with x towards magnetic north: the identity in NWU.
        let q0 = crate::filters::NWU_TO_ENU;
        let mut f = Mahony::<f64>::new(&p, 100.0, &q0).unwrap();
        let mut out = vec![[0.0; 4]; n];
        f.update_batch(
            &Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &mag,
            },
            &mut out,
        )
        .unwrap();
        for (integral, b) in f.state.integral.iter().zip(&bias) {
            assert!((integral + b).abs() < 1e-6, "{:?}", f.state.integral);
        }
        let e = crate::metrics::error_angles(&out[n - 1], &q0);
        assert!(e[0] < 1e-5, "{e:?}");
    }

    #[test]
    fn ki_zero_keeps_the_integral_at_zero() {
        let gyr = vec![[0.1, 0.0, 0.0]; 100];
        let acc = vec![[0.0, 1.0, 9.81]; 100];
        let mag = vec![[20.0, 0.0, -40.0]; 100];
        let mut f = Mahony::<f32>::new(&MahonyParams { kp: 1.0, ki: 0.0 }, 100.0, &[1.0, 0.0, 0.0, 0.0]).unwrap();
        f.state.integral = [0.5, 0.5, 0.5];
        f.update(&gyr[0], &acc[0], &mag[0]);
        assert_eq!(f.state.integral, [0.0; 3]);
    }

    #[test]
    fn tracks_tilt_without_magnetometer() {
        // 6D: constant rotation about a tilted axis; inclination must stay near zero error.
        let w = [0.3, 0.2, -0.5];
        let start = normalized(&[0.9, 0.1, 0.2, 0.3]);
        let mut q = start;
        let (mut gyr, mut acc, mut truth) = (vec![], vec![], vec![]);
        for _ in 0..5000 {
            q = normalized(&mul(&q, &from_rotvec(&w.map(|c| c / 200.0))));
            let g = mul(&mul(&conj(&q), &[0.0, 0.0, 0.0, 9.81]), &q);
            gyr.push(w);
            acc.push([g[1], g[2], g[3]]);
            truth.push(q);
        }
        let mag = vec![[0.0; 3]; 5000];
        let est = run::<Mahony<f32>>(
            &MahonyParams::default(),
            &Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &mag,
            },
            200.0,
            Some(&start),
        )
        .unwrap();
        let e = crate::metrics::error_angles(&est[4999], &truth[4999]);
        // One sample of lag (the correction uses the pre-update state): |ω|·dt = 0.18°.
        assert!(e[2].to_degrees() < 0.18, "{e:?}");
    }

    #[test]
    fn two_chunks_with_carried_state_equal_one_run() {
        let n = 800;
        let gyr: Vec<[f64; 3]> = (0..n).map(|k| [0.3 * (k as f64 * 0.01).sin(), 0.2, -0.1]).collect();
        let acc: Vec<[f64; 3]> = (0..n).map(|k| [0.5, (k as f64 * 0.02).cos(), 9.7]).collect();
        let mag: Vec<[f64; 3]> = (0..n).map(|k| [20.0, 3.0 * (k as f64 * 0.03).sin(), -40.0]).collect();
        let p = MahonyParams { kp: 0.74, ki: 0.0012 };
        let imu = Imu {
            gyr: &gyr,
            acc: &acc,
            mag: &mag,
        };
        let q0 = initial_orientation(&acc[0], &mag[0]);
        let whole = run::<Mahony<f32>>(&p, &imu, 285.0, Some(&q0)).unwrap();
        let mut a = Mahony::<f32>::new(&p, 285.0, &q0).unwrap();
        let mut out = vec![[0.0; 4]; n];
        let (lo, hi) = out.split_at_mut(300);
        a.update_batch(
            &Imu {
                gyr: &gyr[..300],
                acc: &acc[..300],
                mag: &mag[..300],
            },
            lo,
        )
        .unwrap();
        let mut b = Mahony::<f32>::new(&p, 285.0, &[1.0, 0.0, 0.0, 0.0]).unwrap();
        b.state = a.state;
        b.update_batch(
            &Imu {
                gyr: &gyr[300..],
                acc: &acc[300..],
                mag: &mag[300..],
            },
            hi,
        )
        .unwrap();
        assert_eq!(whole, out);
    }
}
