//! The paper's error metrics (Section 4.3), in a well-conditioned form.
//!
//! With `q_e = q ⊗ q_ref⁻¹ = [w, x, y, z]` (earth frame) the paper defines
//! `e = 2·acos|w|`, `e_h = 2·atan|z/w|` and `e_i = 2·acos√(w²+z²)`. `acos` near 1 loses half the
//! digits, so the same angles are computed as `atan2` of the vector part's norm over the scalar part:
//! `e = 2·atan2(√(x²+y²+z²), |w|)`, `e_h = 2·atan2(|z|, |w|)`, `e_i = 2·atan2(√(x²+y²), √(w²+z²))`.
//! The ratios make normalisation of either quaternion unnecessary, and `w = 0` gives `e_h = π`.

pub mod lane;

use crate::error::CoreError;
use crate::quat::{conj, mul, Quat};

/// Error angles `[total, heading, inclination]` in rad of estimate `q` against reference `q_ref`.
#[inline(always)]
pub fn error_angles(q: &Quat, q_ref: &Quat) -> [f64; 3] {
    let e = mul(q, &conj(q_ref));
    let (w, x, y, z) = (e[0].abs(), e[1], e[2], e[3]);
    let xy = (x * x + y * y).sqrt();
    let wz = (w * w + z * z).sqrt();
    let v = (xy * xy + z * z).sqrt();
    [2.0 * v.atan2(w), 2.0 * z.abs().atan2(w), 2.0 * xy.atan2(wz)]
}

/// Sums squared error angles over the samples that count: in motion, reference not NaN.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RmseAccumulator {
    pub sum_sq: [f64; 3],
    pub count: usize,
}

impl RmseAccumulator {
    #[inline(always)]
    pub fn add(&mut self, angles: &[f64; 3]) {
        for (s, a) in self.sum_sq.iter_mut().zip(angles) {
            *s += a * a;
        }
        self.count += 1;
    }

    /// RMSE `[total, heading, inclination]` in rad; NaN where no sample counted.
    pub fn rmse(&self) -> [f64; 3] {
        if self.count == 0 {
            return [f64::NAN; 3];
        }
        self.sum_sq.map(|s| (s / self.count as f64).sqrt())
    }
}

/// Whether a reference sample is usable (optical tracking present).
#[inline(always)]
pub fn reference_valid(q_ref: &Quat) -> bool {
    q_ref.iter().all(|v| v.is_finite())
}

/// Per-sample error angles, NaN where the reference is missing.
pub fn error_series(est: &[Quat], reference: &[Quat]) -> Result<Vec<[f64; 3]>, CoreError> {
    check_len("reference quaternions", est.len(), reference.len())?;
    Ok(est
        .iter()
        .zip(reference)
        .map(|(q, r)| {
            if reference_valid(r) {
                error_angles(q, r)
            } else {
                [f64::NAN; 3]
            }
        })
        .collect())
}

/// RMSE of one trial over movement samples with a valid reference.
pub fn trial_rmse(est: &[Quat], reference: &[Quat], movement: &[bool]) -> Result<[f64; 3], CoreError> {
    check_len("reference quaternions", est.len(), reference.len())?;
    check_len("movement", est.len(), movement.len())?;
    let mut acc = RmseAccumulator::default();
    for ((q, r), &m) in est.iter().zip(reference).zip(movement) {
        if m && reference_valid(r) {
            acc.add(&error_angles(q, r));
        }
    }
    Ok(acc.rmse())
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), CoreError> {
    if expected == got {
        Ok(())
    } else {
        Err(CoreError::LengthMismatch { what, expected, got })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat::{from_rotvec, normalized};

    const EPS: f64 = 1e-12;

    #[test]
    fn vertical_rotation_is_pure_heading() {
        let e = error_angles(&from_rotvec(&[0.0, 0.0, 0.7]), &[1.0, 0.0, 0.0, 0.0]);
        assert!((e[0] - 0.7).abs() < EPS && (e[1] - 0.7).abs() < EPS && e[2].abs() < EPS);
    }

    #[test]
    fn horizontal_rotation_is_pure_inclination() {
        let e = error_angles(&from_rotvec(&[0.3, -0.4, 0.0]), &[1.0, 0.0, 0.0, 0.0]);
        assert!((e[0] - 0.5).abs() < EPS && e[1].abs() < EPS && (e[2] - 0.5).abs() < EPS);
    }

    #[test]
    fn w_zero_gives_half_turn_heading() {
        let e = error_angles(&[0.0, 0.0, 0.0, 1.0], &[1.0, 0.0, 0.0, 0.0]);
        assert!((e[1] - std::f64::consts::PI).abs() < EPS);
    }

    #[test]
    fn error_is_sign_and_scale_invariant() {
        let q = normalized(&[0.2, 0.5, -0.3, 0.7]);
        let r = normalized(&[0.9, 0.1, 0.2, -0.1]);
        let a = error_angles(&q, &r);
        let b = error_angles(&q.map(|v| -3.0 * v), &r.map(|v| 0.5 * v));
        for i in 0..3 {
            assert!((a[i] - b[i]).abs() < EPS);
        }
    }

    #[test]
    fn rmse_skips_rest_and_missing_reference() {
        let id = [1.0, 0.0, 0.0, 0.0];
        let est = [from_rotvec(&[0.0, 0.0, 0.1]), from_rotvec(&[0.0, 0.0, 9.0]), id];
        let reference = [id, id, [f64::NAN; 4]];
        let r = trial_rmse(&est, &reference, &[true, false, true]).unwrap();
        assert!((r[0] - 0.1).abs() < EPS);
        assert!(trial_rmse(&est, &reference, &[true]).is_err());
    }
}
