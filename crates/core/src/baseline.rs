//! Baseline estimators: pure gyroscope strapdown integration.

use crate::error::{first_non_finite, CoreError};
use crate::quat::{from_rotvec, mul, normalized, Quat};

/// Integrates the gyroscope from `q0`: `q_k = q_{k-1} ⊗ exp(ω_k·Δt/2)`, one output per sample
/// (the state after the update, as every filter here records it).
pub fn strapdown(gyr: &[[f64; 3]], rate: f64, q0: &Quat) -> Result<Vec<Quat>, CoreError> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(CoreError::BadParameter {
            name: "rate".into(),
            value: rate,
            reason: "must be a positive sampling rate in Hz",
        });
    }
    if let Some(index) = first_non_finite(gyr) {
        return Err(CoreError::NonFinite { what: "gyr", index });
    }
    let dt = 1.0 / rate;
    let mut q = normalized(q0);
    Ok(gyr
        .iter()
        .map(|w| {
            q = normalized(&mul(&q, &from_rotvec(&[w[0] * dt, w[1] * dt, w[2] * dt])));
            q
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_rate_integrates_to_expected_angle() {
        let gyr = vec![[0.0, 0.0, 1.0]; 100];
        let q = strapdown(&gyr, 100.0, &[1.0, 0.0, 0.0, 0.0]).unwrap();
        let angle = 2.0 * q[99][3].atan2(q[99][0]);
        assert!((angle - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_nan_input() {
        let gyr = vec![[0.0, f64::NAN, 1.0]];
        assert_eq!(
            strapdown(&gyr, 100.0, &[1.0, 0.0, 0.0, 0.0]),
            Err(CoreError::NonFinite { what: "gyr", index: 0 })
        );
    }
}
