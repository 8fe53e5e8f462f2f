//! The numbers the filter steps are written against: `f32` (as published), `f64`, and the
//! vector types of [`crate::simd`], so that one step function is both the readable scalar
//! reference and the lane-parallel kernel.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Arithmetic a filter step needs.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The constant `v` (filters only use constants exact in `f32`).
    fn c(v: f64) -> Self;
    fn sqrt(self) -> Self;
    /// Per lane: `if self > 0 { a } else { b }`.
    fn if_positive(self, a: Self, b: Self) -> Self;
}

/// A scalar float type that can fill a lane.
pub trait Scalar: Real + Default + PartialOrd + std::fmt::Debug + Send + Sync + 'static {
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn is_nan(self) -> bool;
}

macro_rules! scalar_real {
    ($t:ty) => {
        impl Real for $t {
            #[inline(always)]
            fn c(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn if_positive(self, a: Self, b: Self) -> Self {
                if self > 0.0 {
                    a
                } else {
                    b
                }
            }
        }
        impl Scalar for $t {
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
        }
    };
}
scalar_real!(f32);
scalar_real!(f64);
