//! GUO: Guo et al.'s fast Kalman filter (J. Sensors 2017, e8542153), Algorithm D of the BROAD paper.
//!
//! State: the sensor-to-ENU quaternion `q` and its 4×4 covariance `P`.
//!
//! * **Prediction.** `q⁻ = Φ q` with `Φ = I + (Δt/2)·Ω(ω)`, `Ω(ω) q = q ⊗ [0, ω]`. Gyroscope noise
//!   `δω` moves the quaternion by `(Δt/2)·Ξ(q)·δω` with `q ⊗ [0, v] = Ξ(q)·v`, so the process noise
//!   is `Σw = (Δt/2)²·Ξ Σgyr Ξᵀ = (Δt·σgyr/2)²·(I − q qᵀ)` (`ΞᵀΞ = I₃`, `ΞΞᵀ = I₄ − q qᵀ`).
//!   `P⁻ = Φ P Φᵀ + Σw`.
//! * **Measurement quaternion.** From the normalised accelerometer `â` and magnetometer `m̂` with a
//!   dynamic magnetic reference `[0, √(1 − d²), d]`, `d = â·m̂`: its vertical component is measured,
//!   so no dip angle is needed. Guo's equations `W_a q = q`, `W_m q = q` then have the exact common
//!   solution ±TRIAD(â, m̂), which is used (sign chosen next to `q⁻`).
//! * **Its covariance** `Σv = J Σam Jᵀ`, `Σam = diag(σacc² I₃, σmag² I₃)`, with the analytic
//!   Jacobian `J = ∂q_y/∂(â, m̂)`: a perturbation tilts the measured vertical by `R δa` and turns the
//!   heading by `((R δm)_x − d·(R δa)_x)/√(1 − d²)`; the earth-frame rotation `δθ` moves the
//!   quaternion by `½·[0, δθ] ⊗ q_y` — that ½ is the ¼ of Guo's covariance. `Σv` has no radial
//!   component (unit quaternions), so `tr(Σv)/3·q_y q_yᵀ` is added to keep `P⁻ + Σv` invertible;
//!   the radial part of the update is removed again by the renormalisation.
//! * **Update** with `H = I`: `K = P⁻ (P⁻ + Σv)⁻¹`, `q = q⁻ + K (q_y − q⁻)`, `P = (I − K) P⁻`;
//!   `q` is renormalised.
//!
//! Differences from `ahrs.filters.FKF` (0.4.0), which describes the same filter: it computes the
//! measurement quaternion as one projection step `¼(W_a + I)(W_m + I) q_{k−1}` from the previous
//! estimate (whose error then carries into the "measurement"), normalises that and then multiplies
//! it by ¼ (the measurement, and so the output, shrinks to norm ~¼), drops the ¼ on the Jacobian,
//! uses σ as variance, never renormalises, and its Ξ (process noise) has two typos
//! (row 2 a sign, row 3 an index: `q_y` for `q_z`), so its `ΞΞᵀ ≠ I − q qᵀ`.
//!
//! Initialisation: `q0` from the caller (the published first-sample orientation in `run`/the grid),
//! `P₀ = p0·I`. A sample whose accelerometer or magnetometer is zero or parallel skips the update.

use super::kf::{add, identity, matmul, matvec, rotation, sandwich, spd_solve, symmetrize, transpose, triad, Mat};
use super::{check_rate, Filter};
use crate::error::CoreError;
use crate::quat::{normalized, Quat};

/// GUO parameters (searched on a log scale; defaults: the TAGP setting on the 30 present BROAD trials).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuoParams {
    /// Gyroscope noise standard deviation, rad/s (default 0.002).
    pub sigma_gyr: f64,
    /// Noise standard deviation of the *normalised* accelerometer, dimensionless (default 0.0037).
    pub sigma_acc: f64,
    /// Noise standard deviation of the *normalised* magnetometer, dimensionless (default 0.01).
    pub sigma_mag: f64,
    /// Initial covariance `P₀ = p0·I` (default 1e-2, i.e. ~0.1 per component, ~11° at most).
    pub p0: f64,
}

impl Default for GuoParams {
    fn default() -> Self {
        GuoParams {
            sigma_gyr: 0.002,
            sigma_acc: 0.0037,
            sigma_mag: 0.01,
            p0: 1e-2,
        }
    }
}

impl GuoParams {
    pub fn check(&self) -> Result<(), CoreError> {
        for (name, value) in [
            ("sigma_gyr", self.sigma_gyr),
            ("sigma_acc", self.sigma_acc),
            ("sigma_mag", self.sigma_mag),
            ("p0", self.p0),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(CoreError::BadParameter {
                    name: name.into(),
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// Readable and settable state: the estimate and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuoState {
    /// Sensor-to-ENU, unit norm.
    pub q: Quat,
    pub p: Mat<4, 4>,
}

#[derive(Debug, Clone)]
pub struct Guo {
    pub params: GuoParams,
    pub dt: f64,
    pub state: GuoState,
}

/// `Ξ(q)` with `q ⊗ [0, v] = Ξ(q)·v`.
pub fn xi(q: &Quat) -> Mat<4, 3> {
    let [w, x, y, z] = *q;
    [[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]]
}

/// `Φ = I + (Δt/2)·Ω(ω)`.
pub fn transition(gyr: &[f64; 3], dt: f64) -> Mat<4, 4> {
    let [x, y, z] = gyr.map(|v| 0.5 * dt * v);
    [[1.0, -x, -y, -z], [x, 1.0, z, -y], [y, -z, 1.0, x], [z, y, -x, 1.0]]
}

/// `Σw = (Δt/2)²·σ²·Ξ Ξᵀ`.
pub fn process_noise(q: &Quat, dt: f64, sigma_gyr: f64) -> Mat<4, 4> {
    let x = xi(q);
    let s = (0.5 * dt * sigma_gyr).powi(2);
    matmul(&x, &transpose(&x)).map(|row| row.map(|v| s * v))
}

/// `p ⊗ q = right(q)·p`: the columns for a pure `p` are the last three.
fn right_vec(q: &Quat) -> Mat<4, 3> {
    let [w, x, y, z] = *q;
    [[-x, -y, -z], [w, z, -y], [-z, w, x], [y, -x, w]]
}

/// The measurement quaternion (sign next to `prior`) and its Jacobian with respect to the
/// normalised accelerometer and magnetometer, `(q_y, J)`; `None` for a degenerate sample.
pub fn measurement(acc: &[f64; 3], mag: &[f64; 3], prior: &Quat) -> Option<(Quat, Mat<4, 6>)> {
    let a = super::unit(acc)?;
    let m = super::unit(mag)?;
    let d = a[0] * m[0] + a[1] * m[1] + a[2] * m[2];
    let m_n = (1.0 - d * d).max(0.0).sqrt();
    if m_n < 1e-6 {
        return None;
    }
    let mut q = triad(&a, &m)?;
    if q.iter().zip(prior).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
        q = q.map(|v| -v);
    }
    let r = rotation(&q);
    // δθ = M·[δa; δm] in the earth frame.
    let mut big_m = [[0.0; 6]; 3];
    for j in 0..3 {
        big_m[0][j] = r[1][j];
        big_m[1][j] = -r[0][j];
        big_m[2][j] = -d * r[0][j] / m_n;
        big_m[2][j + 3] = r[0][j] / m_n;
    }
    let half = right_vec(&q).map(|row| row.map(|v| 0.5 * v));
    Some((q, matmul(&half, &big_m)))
}

impl Guo {
    /// Prediction with one gyroscope sample (rad/s).
    pub fn predict(&mut self, gyr: &[f64; 3]) {
        let phi = transition(gyr, self.dt);
        let q_noise = process_noise(&self.state.q, self.dt, self.params.sigma_gyr);
        self.state.p = symmetrize(&add(&sandwich(&phi, &self.state.p), &q_noise));
        self.state.q = matvec(&phi, &self.state.q);
    }

    /// Update with one accelerometer/magnetometer sample, then renormalisation.
    pub fn correct(&mut self, acc: &[f64; 3], mag: &[f64; 3]) {
        if let Some((qy, j)) = measurement(acc, mag, &self.state.q) {
            let (sa, sm) = (self.params.sigma_acc.powi(2), self.params.sigma_mag.powi(2));
            // R = J Σ Jᵀ, Σ = diag(σa² I, σm² I): J's columns scaled, then one product — term for term the
            // dense sandwich's sums without its products with Σ's zeros.
            let j_sigma: Mat<4, 6> = j.map(|row| std::array::from_fn(|k| row[k] * if k < 3 { sa } else { sm }));
            let mut r = matmul(&j_sigma, &transpose(&j));
            let radial = (r[0][0] + r[1][1] + r[2][2] + r[3][3]) / 3.0;
            for i in 0..4 {
                for k in 0..4 {
                    r[i][k] += radial * qy[i] * qy[k];
                }
            }
            let p = self.state.p;
            // K = P (P + R)⁻¹, i.e. Kᵀ = (P + R)⁻¹ P for symmetric P, R.
            if let Some(kt) = spd_solve(&add(&p, &r), &p) {
                let k = transpose(&kt);
                let innovation: [f64; 4] = std::array::from_fn(|i| qy[i] - self.state.q[i]);
                let dq = matvec(&k, &innovation);
                self.state.q = std::array::from_fn(|i| self.state.q[i] + dq[i]);
                let i_k = add(&identity::<4>(), &k.map(|row| row.map(|v| -v)));
                self.state.p = symmetrize(&matmul(&i_k, &p));
            }
        }
        self.state.q = normalized(&self.state.q);
    }
}

impl Filter for Guo {
    type Params = GuoParams;

    fn new(params: &GuoParams, rate: f64, q0: &Quat) -> Result<Self, CoreError> {
        check_rate(rate)?;
        params.check()?;
        let p = identity::<4>().map(|row| row.map(|v| v * params.p0));
        Ok(Guo {
            params: *params,
            dt: 1.0 / rate,
            state: GuoState { q: normalized(q0), p },
        })
    }

    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) {
        self.predict(gyr);
        self.correct(acc, mag);
    }

    fn quat(&self) -> Quat {
        self.state.q
    }

    type State = GuoState;

    fn state(&self) -> GuoState {
        self.state
    }

    fn set_state(&mut self, state: GuoState) {
        self.state = state;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::{run, Imu};
    use crate::metrics::error_angles;
    use crate::quat::{conj, from_rotvec, mul, rotate};

    fn unit_quats() -> Vec<Quat> {
        (0..50)
            .map(|i| {
                let t = i as f64;
                normalized(&[
                    (0.3 * t).sin() + 0.2,
                    (1.1 * t).cos(),
                    (0.7 * t + 1.0).sin(),
                    (2.3 * t).cos() - 0.1,
                ])
            })
            .collect()
    }

    #[test]
    fn xi_is_an_isometry_onto_the_tangent_space() {
        for q in unit_quats() {
            let x = xi(&q);
            let xtx = matmul(&transpose(&x), &x);
            let xxt = matmul(&x, &transpose(&x));
            for i in 0..4 {
                for k in 0..4 {
                    let expected = if i == k { 1.0 } else { 0.0 } - q[i] * q[k];
                    assert!((xxt[i][k] - expected).abs() < 1e-12, "ΞΞᵀ ≠ I − qqᵀ");
                    if i < 3 && k < 3 {
                        assert!((xtx[i][k] - if i == k { 1.0 } else { 0.0 }).abs() < 1e-12, "ΞᵀΞ ≠ I");
                    }
                }
            }
            // Ξ(q)·v is q ⊗ [0, v].
            let v = [0.3, -1.2, 0.7];
            let a = matvec(&x, &v);
            let b = mul(&q, &[0.0, v[0], v[1], v[2]]);
            assert!(a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-12));
        }
    }

    #[test]
    fn measurement_is_exact_and_its_jacobian_matches_finite_differences() {
        let field = [0.0, 19.0, -45.0];
        for q_true in unit_quats() {
            let acc = rotate(&conj(&q_true), &[0.0, 0.0, 9.81]);
            let mag = rotate(&conj(&q_true), &field);
            let (qy, j) = measurement(&acc, &mag, &q_true).unwrap();
            assert!(error_angles(&qy, &q_true)[0] < 1e-9);
            assert!(
                qy.iter().zip(&q_true).map(|(a, b)| a * b).sum::<f64>() > 0.0,
                "sign follows the prior"
            );
            let (a, m) = (super::super::unit(&acc).unwrap(), super::super::unit(&mag).unwrap());
            let h = 1e-6;
            for c in 0..6 {
                let shift = |s: f64| {
                    let (mut a2, mut m2) = (a, m);
                    if c < 3 {
                        a2[c] += s
                    } else {
                        m2[c - 3] += s
                    }
                    measurement(&a2, &m2, &qy).unwrap().0
                };
                let (qp, qm) = (shift(h), shift(-h));
                for i in 0..4 {
                    let fd = (qp[i] - qm[i]) / (2.0 * h);
                    assert!(
                        (fd - j[i][c]).abs() < 1e-6,
                        "J[{i}][{c}] = {} vs finite difference {fd}",
                        j[i][c]
                    );
                }
            }
        }
    }

    /// Gyroscope, accelerometer and magnetometer samples with the true orientations.
    type Samples = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<Quat>);

    /// A sensor turning at a constant rate with exact accelerometer/magnetometer readings.
    fn rotating_trial(n: usize, rate: f64, q_start: Quat, w: [f64; 3]) -> Samples {
        let mut q = q_start;
        let (mut gyr, mut acc, mut mag, mut truth) = (vec![], vec![], vec![], vec![]);
        for _ in 0..n {
            q = normalized(&mul(&q, &from_rotvec(&w.map(|v| v / rate))));
            gyr.push(w);
            acc.push(rotate(&conj(&q), &[0.0, 0.0, 9.81]));
            mag.push(rotate(&conj(&q), &[0.0, 20.0, -40.0]));
            truth.push(q);
        }
        (gyr, acc, mag, truth)
    }

    #[test]
    fn stays_unit_and_converges_from_a_wrong_start() {
        let rate = 100.0;
        let (gyr, acc, mag, truth) = rotating_trial(3000, rate, from_rotvec(&[0.2, -0.1, 1.0]), [0.0, 0.0, 0.3]);
        let imu = Imu {
            gyr: &gyr,
            acc: &acc,
            mag: &mag,
        };
        let wrong = from_rotvec(&[0.0, 0.6, 1.8]); // ~50° off
                                                   // A confident wrong start (tiny P₀): only the process noise lets the measurements back in.
        let params = GuoParams {
            sigma_gyr: 0.05,
            p0: 1e-10,
            ..GuoParams::default()
        };
        let out = run::<Guo>(&params, &imu, rate, Some(&wrong)).unwrap();
        for q in &out {
            assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
        }
        assert!(error_angles(&out[0], &truth[0])[0] > 0.5);
        let e_end = error_angles(&out[2999], &truth[2999])[0];
        assert!(e_end < 1e-6, "after 30 s the error is {e_end} rad");
    }

    #[test]
    fn static_accuracy_with_noisy_sensors() {
        // At rest with deterministic pseudo-noise: the error stays well below the noise of the
        // per-sample TRIAD, because the gyroscope smooths it.
        let rate = 200.0;
        let q_true = from_rotvec(&[0.4, 0.2, -2.0]);
        let mut seed = 1u64;
        let mut noise = |s: f64| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            s * (((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5) * 3.46 // uniform, std s
        };
        let n = 4000;
        let (mut gyr, mut acc, mut mag) = (vec![], vec![], vec![]);
        for _ in 0..n {
            let a = rotate(&conj(&q_true), &[0.0, 0.0, 9.81]);
            let m = rotate(&conj(&q_true), &[0.0, 20.0, -40.0]);
            gyr.push([noise(0.01), noise(0.01), noise(0.01)]);
            acc.push([a[0] + noise(0.1), a[1] + noise(0.1), a[2] + noise(0.1)]);
            mag.push([m[0] + noise(0.5), m[1] + noise(0.5), m[2] + noise(0.5)]);
        }
        let imu = Imu {
            gyr: &gyr,
            acc: &acc,
            mag: &mag,
        };
        let out = run::<Guo>(&GuoParams::default(), &imu, rate, None).unwrap();
        let worst = out[n / 2..]
            .iter()
            .map(|q| error_angles(q, &q_true)[0])
            .fold(0.0, f64::max);
        assert!(worst < 0.5f64.to_radians(), "static error {}°", worst.to_degrees());
    }

    #[test]
    fn rejects_bad_parameters() {
        let bad = GuoParams {
            sigma_acc: 0.0,
            ..GuoParams::default()
        };
        assert!(matches!(
            Guo::new(&bad, 100.0, &[1.0, 0.0, 0.0, 0.0]),
            Err(CoreError::BadParameter { .. })
        ));
    }
}
