//! Errors raised by kernels on bad input; the binding maps them to `ValueError`.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum CoreError {
    /// Two arrays that must have one row per sample differ in length.
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A sample of an input channel is NaN or infinite.
    NonFinite { what: &'static str, index: usize },
    /// A parameter is outside its valid range.
    BadParameter {
        name: String,
        value: f64,
        reason: &'static str,
    },
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::LengthMismatch { what, expected, got } => {
                write!(f, "{what}: has {got} samples, expected {expected}")
            }
            CoreError::NonFinite { what, index } => {
                write!(f, "{what}: non-finite value (NaN or Inf) at sample {index}")
            }
            CoreError::BadParameter { name, value, reason } => {
                write!(f, "parameter {name}={value}: {reason}")
            }
        }
    }
}

impl std::error::Error for CoreError {}

/// First sample index at which any component is not finite.
pub fn first_non_finite<const D: usize>(rows: &[[f64; D]]) -> Option<usize> {
    rows.iter().position(|r| r.iter().any(|v| !v.is_finite()))
}
