//! LIG: Ligorio & Sabatini's Kalman filter with a dynamic inclinometer (IEEE TBME 62:2033, 2015;
//! the magnetometer extension as listed in Ligorio et al., Sensors 16:153, 2016), Algorithm C of the
//! BROAD paper.
//!
//! Two independent linear 6-state Kalman filters, both in sensor coordinates and both propagated by
//! the gyroscope, then TRIAD:
//!
//! * accelerometer filter, state `[g; a]`: `g` the accelerometer's reading of gravity (up, 9.81 m/s²
//!   at rest), `a` the linear acceleration, an AR(1) process `a_k = c_a·a_{k−1} + w_a`;
//! * magnetometer filter, state `[h; b]`: `h` the earth field, `b` a magnetic disturbance,
//!   `b_k = c_b·b_{k−1} + w_b`.
//!
//! Transition `blkdiag(exp(−[ω×]Δt), c·I)` (vectors fixed in the earth turn by −ω in the sensor);
//! measurement `y = v + d + noise`, `H = [I I]`. Gyroscope noise turns `v` by `Δt·[v×]·δω`, so the
//! process noise is `blkdiag(Δt²σgyr²·[v×][v×]ᵀ, σ_ar²·I)`. Orientation: TRIAD(g, h).
//!
//! The AR driving-noise levels `sigma_lin` (m/s²) and `sigma_dist` (µT) are parameters of their own:
//! with only `c_a`, `c_b` the model would tie how fast a disturbance decays to how large it is.
//!
//! Initialisation and `P₀` (our choice; the papers leave them open): the first sample sets
//! `g = acc₀`, `h = mag₀`, `a = b = 0`, with `P₀ = blkdiag(σ² I, σ_ar²/(1 − c²) I)` — the sensor
//! noise for the vectors, the AR process's stationary variance for the disturbances. Until then
//! (and for a degenerate g, h pair) the orientation is the previous one, initially `q0`.

use super::kf::{add, matmul, matvec, spd_solve, symmetrize, triad, Mat};
use super::{check_rate, Filter};
use crate::error::CoreError;
use crate::quat::{normalized, Quat};

/// LIG parameters (defaults: the TAGP setting on the 30 present BROAD trials). The filter is
/// invariant to a common scale of all σ (`P₀` is built from them): only their ratios matter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LigParams {
    /// AR(1) coefficient of the linear acceleration per sample, in [0, 1) (default 0.8).
    pub c_a: f64,
    /// AR(1) coefficient of the magnetic disturbance per sample, in [0, 1) (default 0.17).
    pub c_b: f64,
    /// Gyroscope noise standard deviation, rad/s (default 0.0072).
    pub sigma_gyr: f64,
    /// Accelerometer noise standard deviation, m/s² (default 0.2).
    pub sigma_acc: f64,
    /// Magnetometer noise standard deviation, µT (default 0.01).
    pub sigma_mag: f64,
    /// Driving noise of the linear-acceleration AR process, m/s² (default 0.09).
    pub sigma_lin: f64,
    /// Driving noise of the magnetic-disturbance AR process, µT (default 2.1).
    pub sigma_dist: f64,
}

impl Default for LigParams {
    fn default() -> Self {
        LigParams {
            c_a: 0.8,
            c_b: 0.17,
            sigma_gyr: 0.0072,
            sigma_acc: 0.2,
            sigma_mag: 0.01,
            sigma_lin: 0.09,
            sigma_dist: 2.1,
        }
    }
}

impl LigParams {
    pub fn check(&self) -> Result<(), CoreError> {
        for (name, value) in [("c_a", self.c_a), ("c_b", self.c_b)] {
            if !(value.is_finite() && (0.0..1.0).contains(&value)) {
                return Err(CoreError::BadParameter {
                    name: name.into(),
                    value,
                    reason: "must be in [0, 1)",
                });
            }
        }
        for (name, value) in [
            ("sigma_gyr", self.sigma_gyr),
            ("sigma_acc", self.sigma_acc),
            ("sigma_mag", self.sigma_mag),
            ("sigma_lin", self.sigma_lin),
            ("sigma_dist", self.sigma_dist),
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

/// One of the two linear filters: state `[v; d]` (vector fixed in the earth, disturbance) and `P`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VectorKf {
    pub x: [f64; 6],
    pub p: Mat<6, 6>,
}

impl VectorKf {
    /// The state right after the first measurement `y`: `v = y`, `d = 0`.
    pub fn initial(y: &[f64; 3], sigma: f64, c: f64, sigma_ar: f64) -> VectorKf {
        let mut p = [[0.0; 6]; 6];
        for i in 0..3 {
            p[i][i] = sigma * sigma;
            p[i + 3][i + 3] = sigma_ar * sigma_ar / (1.0 - c * c);
        }
        VectorKf {
            x: [y[0], y[1], y[2], 0.0, 0.0, 0.0],
            p,
        }
    }

    /// Propagation with the sensor rotation `phi = exp(−[ω×]Δt)`.
    pub fn predict(&mut self, phi: &Mat<3, 3>, c: f64, dt_sigma_gyr: f64, sigma_ar: f64) {
        let v = [self.x[0], self.x[1], self.x[2]];
        let vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let (s, ar) = (dt_sigma_gyr * dt_sigma_gyr, sigma_ar * sigma_ar);
        let mut q = [[0.0; 6]; 6];
        for i in 0..3 {
            for k in 0..3 {
                // [v×][v×]ᵀ = |v|² I − v vᵀ
                q[i][k] = s * (if i == k { vv } else { 0.0 } - v[i] * v[k]);
            }
            q[i + 3][i + 3] = ar;
        }
        let turned = matvec(phi, &v);
        self.x = [
            turned[0],
            turned[1],
            turned[2],
            c * self.x[3],
            c * self.x[4],
            c * self.x[5],
        ];
        self.p = symmetrize(&add(&propagate(phi, c, &self.p), &q));
    }

    /// Update with `y = v + d + noise`, `H = [I I]`.
    pub fn correct(&mut self, y: &[f64; 3], sigma: f64) {
        let p = &self.p;
        // P Hᵀ (6×3) and S = H P Hᵀ + σ² I (3×3).
        let pht: Mat<6, 3> = std::array::from_fn(|i| std::array::from_fn(|k| p[i][k] + p[i][k + 3]));
        let mut s: Mat<3, 3> = std::array::from_fn(|i| std::array::from_fn(|k| pht[i][k] + pht[i + 3][k]));
        for (i, row) in s.iter_mut().enumerate() {
            row[i] += sigma * sigma;
        }
        // Kᵀ = S⁻¹ (P Hᵀ)ᵀ
        let hp: Mat<3, 6> = std::array::from_fn(|i| std::array::from_fn(|k| pht[k][i]));
        let Some(kt) = spd_solve(&s, &hp) else { return };
        let innovation: [f64; 3] = std::array::from_fn(|i| y[i] - self.x[i] - self.x[i + 3]);
        for (i, x) in self.x.iter_mut().enumerate() {
            *x += (0..3).map(|k| kt[k][i] * innovation[k]).sum::<f64>();
        }
        // P = P − K H P, with H P = (P Hᵀ)ᵀ.
        let k: Mat<6, 3> = std::array::from_fn(|i| std::array::from_fn(|c| kt[c][i]));
        let khp = matmul(&k, &hp);
        let mut p_new = self.p;
        for i in 0..6 {
            for j in 0..6 {
                p_new[i][j] -= khp[i][j];
            }
        }
        self.p = symmetrize(&p_new);
    }

    pub fn vector(&self) -> [f64; 3] {
        [self.x[0], self.x[1], self.x[2]]
    }
}

/// `F P Fᵀ` for the transition `F = blkdiag(Φ, c·I)`, skipping the products with F's zero blocks: term
/// for term the sums of the dense `kf::sandwich(F, P)` (each skipped term adds a zero), a fifth of its
/// multiplications. The dense form is the test's reference.
fn propagate(phi: &Mat<3, 3>, c: f64, p: &Mat<6, 6>) -> Mat<6, 6> {
    // F P: rows Φ·P[0..3] on top, c·P[3..6] below.
    let mut fp = [[0.0; 6]; 6];
    for i in 0..3 {
        for k in 0..3 {
            for j in 0..6 {
                fp[i][j] += phi[i][k] * p[k][j];
            }
        }
        fp[i + 3] = p[i + 3].map(|v| c * v);
    }
    // (F P) Fᵀ: columns (F P)·Φᵀ on the left, (F P)·c on the right.
    let mut out = [[0.0; 6]; 6];
    for (row, fp) in out.iter_mut().zip(&fp) {
        for j in 0..3 {
            for k in 0..3 {
                row[j] += fp[k] * phi[j][k];
            }
        }
        for j in 3..6 {
            row[j] = fp[j] * c;
        }
    }
    out
}

/// Readable and settable state: the two filters (absent before the first sample) and the output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LigState {
    pub acc: Option<VectorKf>,
    pub mag: Option<VectorKf>,
    pub q: Quat,
}

#[derive(Debug, Clone)]
pub struct Lig {
    pub params: LigParams,
    pub dt: f64,
    pub state: LigState,
}

/// `exp(−[ω×]Δt)` (Rodrigues), the rotation of earth-fixed vectors seen from the sensor.
pub fn sensor_rotation(gyr: &[f64; 3], dt: f64) -> Mat<3, 3> {
    let angle = (gyr[0] * gyr[0] + gyr[1] * gyr[1] + gyr[2] * gyr[2]).sqrt() * dt;
    let k = if angle > 0.0 {
        gyr.map(|v| v * dt / angle)
    } else {
        [0.0; 3]
    };
    let kx: Mat<3, 3> = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
    let kx2 = matmul(&kx, &kx);
    let (s, c) = (angle.sin(), 1.0 - angle.cos());
    std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 } - s * kx[i][j] + c * kx2[i][j]))
}

impl Filter for Lig {
    type Params = LigParams;

    fn new(params: &LigParams, rate: f64, q0: &Quat) -> Result<Self, CoreError> {
        check_rate(rate)?;
        params.check()?;
        Ok(Lig {
            params: *params,
            dt: 1.0 / rate,
            state: LigState {
                acc: None,
                mag: None,
                q: normalized(q0),
            },
        })
    }

    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) {
        let p = self.params;
        let phi = sensor_rotation(gyr, self.dt);
        let dt_sg = self.dt * p.sigma_gyr;
        match &mut self.state.acc {
            None => self.state.acc = Some(VectorKf::initial(acc, p.sigma_acc, p.c_a, p.sigma_lin)),
            Some(f) => {
                f.predict(&phi, p.c_a, dt_sg, p.sigma_lin);
                f.correct(acc, p.sigma_acc);
            }
        }
        match &mut self.state.mag {
            None => self.state.mag = Some(VectorKf::initial(mag, p.sigma_mag, p.c_b, p.sigma_dist)),
            Some(f) => {
                f.predict(&phi, p.c_b, dt_sg, p.sigma_dist);
                f.correct(mag, p.sigma_mag);
            }
        }
        let (g, h) = (self.state.acc.unwrap().vector(), self.state.mag.unwrap().vector());
        if let Some(mut q) = triad(&g, &h) {
            // Keep the sign continuous (TRIAD returns w ≥ 0).
            if q.iter().zip(&self.state.q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                q = q.map(|v| -v);
            }
            self.state.q = q;
        }
    }

    fn quat(&self) -> Quat {
        self.state.q
    }

    type State = LigState;

    fn state(&self) -> LigState {
        self.state
    }

    fn set_state(&mut self, state: LigState) {
        self.state = state;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::{run, Imu};
    use crate::metrics::error_angles;
    use crate::quat::{conj, from_rotvec, mul, rotate};

    #[test]
    fn sensor_rotation_turns_earth_vectors_like_the_conjugate_rotation() {
        let (w, dt) = ([0.7, -1.3, 2.1], 0.01);
        let phi = sensor_rotation(&w, dt);
        let v = [0.2, 0.5, -0.9];
        // v_S' = q_Δ* ⊗ v_S ⊗ q_Δ for the body rotation q_Δ = exp(ω Δt).
        let expected = rotate(&conj(&from_rotvec(&w.map(|x| x * dt))), &v);
        let got = matvec(&phi, &v);
        assert!(got.iter().zip(&expected).all(|(a, b)| (a - b).abs() < 1e-14));
    }

    #[test]
    fn the_block_propagation_is_the_dense_sandwich_bit_for_bit() {
        // A covariance of a running filter: symmetric, every entry non-zero, after a real turn.
        let phi = sensor_rotation(&[0.7, -1.3, 2.1], 0.01);
        let mut p = [[0.0; 6]; 6];
        for (i, row) in p.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = 0.3 / (1.0 + i as f64 + j as f64) + if i == j { 1.7 } else { 0.0 };
            }
        }
        let c = 0.8;
        let mut f = [[0.0; 6]; 6];
        for i in 0..3 {
            f[i][..3].copy_from_slice(&phi[i]);
            f[i + 3][i + 3] = c;
        }
        let dense = crate::filters::kf::sandwich(&f, &p);
        let fast = propagate(&phi, c, &p);
        for (a, b) in fast.iter().flatten().zip(dense.iter().flatten()) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
        }
    }

    /// Gyroscope, accelerometer and magnetometer samples with the true orientations.
    type Samples = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<Quat>);

    fn turning(n: usize, rate: f64, lin: impl Fn(usize) -> [f64; 3]) -> Samples {
        let w = [0.3, -0.2, 0.6];
        let mut q = from_rotvec(&[0.3, 0.1, -1.0]);
        let (mut gyr, mut acc, mut mag, mut truth) = (vec![], vec![], vec![], vec![]);
        for k in 0..n {
            q = normalized(&mul(&q, &from_rotvec(&w.map(|v| v / rate))));
            let a = lin(k);
            gyr.push(w);
            acc.push(rotate(&conj(&q), &[a[0], a[1], 9.81 + a[2]]));
            mag.push(rotate(&conj(&q), &[0.0, 20.0, -40.0]));
            truth.push(q);
        }
        (gyr, acc, mag, truth)
    }

    #[test]
    fn exact_sensors_give_the_exact_orientation_and_unit_norm() {
        let (gyr, acc, mag, truth) = turning(2000, 100.0, |_| [0.0; 3]);
        let out = run::<Lig>(
            &LigParams::default(),
            &Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &mag,
            },
            100.0,
            None,
        )
        .unwrap();
        for (q, t) in out.iter().zip(&truth) {
            assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(error_angles(q, t)[0] < 1e-6);
        }
    }

    #[test]
    fn the_inclinometer_rejects_a_short_acceleration_burst() {
        // 0.5 s of 3 m/s² sideways acceleration: TRIAD on the raw accelerometer tilts by ~17°,
        // the dynamic inclinometer far less.
        let burst = |k: usize| {
            if (1000..1050).contains(&k) {
                [3.0, 0.0, 0.0]
            } else {
                [0.0; 3]
            }
        };
        let (gyr, acc, mag, truth) = turning(1100, 100.0, burst);
        let out = run::<Lig>(
            &LigParams::default(),
            &Imu {
                gyr: &gyr,
                acc: &acc,
                mag: &mag,
            },
            100.0,
            None,
        )
        .unwrap();
        let raw = triad(&acc[1049], &mag[1049]).unwrap();
        let (e_raw, e_lig) = (
            error_angles(&raw, &truth[1049])[2],
            error_angles(&out[1049], &truth[1049])[2],
        );
        assert!(
            e_raw > 10f64.to_radians() && e_lig < 0.3 * e_raw,
            "raw {e_raw}, LIG {e_lig} rad"
        );
    }

    #[test]
    fn rejects_bad_parameters() {
        let bad = LigParams {
            c_a: 1.0,
            ..LigParams::default()
        };
        assert!(matches!(
            Lig::new(&bad, 100.0, &[1.0, 0.0, 0.0, 0.0]),
            Err(CoreError::BadParameter { .. })
        ));
    }
}
