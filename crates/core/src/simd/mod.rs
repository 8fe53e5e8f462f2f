//! Vector types the filter steps run on in the lane kernels (one parameter setting per lane), and
//! the choice of instruction set and lane type at run time.
//!
//! Each type implements [`Real`], so the scalar reference step (`madgwick::step`, `mahony::step`)
//! runs on it unchanged; IEEE `+ − × ÷ √` are correctly rounded in every lane and Rust never
//! fuses `a·b + c` on its own, so each lane is bit-identical to the scalar run with its
//! parameters. The types, by idea:
//! * [`V`] (here): a plain array of lanes for any CPU, with the lane traits [`Simd`] and [`Lane`];
//! * [`Reg`] (`reg.rs`): one setting in one scalar register behind an optimisation barrier;
//! * [`Pair`] (`pair.rs`): two vectors stepped together;
//! * `F32x16`, `F64x8`, `F32x8`, `F64x4` (`x86.rs`): AVX-512 and AVX2 registers of `std::arch`,
//!   whose `#[inline(always)]` methods are only ever called from code inside a
//!   `#[target_feature]` function of [`crate::grid`] (selected after run-time detection), where
//!   the intrinsics inline.
//!
//! [`Isa`] and `lane_dispatch!` (`dispatch.rs`) pick the instruction set and lane type; `encoded!` compiles a function for each instruction set. The lane form of the error metric is [`crate::metrics::lane`].

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::lanes::{Real, Scalar};

mod dispatch;
mod pair;
mod reg;
#[cfg(target_arch = "x86_64")]
mod x86;

pub(crate) use dispatch::{encoded, lane_dispatch};
pub use dispatch::{Isa, Precision};
pub use pair::Pair;
pub use reg::{Opaque, Reg};
#[cfg(target_arch = "x86_64")]
pub use x86::{F32x16, F32x8, F64x4, F64x8};

/// A vector of `N` lanes of `S`.
pub trait Simd: Real + Send + Sync + 'static {
    type S: Scalar;
    const N: usize;
    fn splat(v: Self::S) -> Self;
    /// Per lane `if self > o { a } else { b }`.
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self;
    fn abs(self) -> Self;
    /// The first `N` values of `a`.
    fn load(a: &[Self::S]) -> Self;
    fn store(self, out: &mut [Self::S]);
    /// `self·b + c`, fused where the ISA has FMA (metric code only: filter steps stay unfused).
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self * b + c
    }
    /// `1/self` to within 2 ulp of `S` (metric code only).
    #[inline(always)]
    fn recip_fast(self) -> Self {
        Self::c(1.0) / self
    }
    /// `√self` to within 2 ulp of `S`, `0` for `0` (metric code only).
    #[inline(always)]
    fn sqrt_fast(self) -> Self {
        self.sqrt()
    }
}

/// A filter lane type with the `f64` type its squared errors are summed in (`HALVES` of those per vector).
pub trait Lane: Simd {
    type Wide: Simd<S = f64>;
    const HALVES: usize;
    fn widen(self, half: usize) -> Self::Wide;
}

/// `L` lanes as a plain array: the portable fallback (compiler-vectorised where it can).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct V<T, const L: usize>(pub [T; L]);

macro_rules! array_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Scalar, const L: usize> $tr for V<T, L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                V(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}
array_op!(Add, add, +);
array_op!(Sub, sub, -);
array_op!(Mul, mul, *);
array_op!(Div, div, /);

impl<T: Scalar, const L: usize> Neg for V<T, L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V(self.0.map(|a| -a))
    }
}

impl<T: Scalar, const L: usize> Real for V<T, L> {
    #[inline(always)]
    fn c(v: f64) -> Self {
        V([T::from_f64(v); L])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        V(self.0.map(|a| a.sqrt()))
    }
    #[inline(always)]
    fn if_positive(self, a: Self, b: Self) -> Self {
        self.select_gt(V([T::default(); L]), a, b)
    }
}

impl<T: Scalar, const L: usize> Simd for V<T, L> {
    type S = T;
    const N: usize = L;
    #[inline(always)]
    fn splat(v: T) -> Self {
        V([v; L])
    }
    #[inline(always)]
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
        V(std::array::from_fn(
            |i| if self.0[i] > o.0[i] { a.0[i] } else { b.0[i] },
        ))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        V(self.0.map(|a| if a < T::default() { -a } else { a }))
    }
    #[inline(always)]
    fn load(a: &[T]) -> Self {
        V(std::array::from_fn(|i| a[i]))
    }
    #[inline(always)]
    fn store(self, out: &mut [T]) {
        out[..L].copy_from_slice(&self.0);
    }
}

impl<T: Scalar, const L: usize> Lane for V<T, L> {
    type Wide = V<f64, L>;
    const HALVES: usize = 1;
    #[inline(always)]
    fn widen(self, _half: usize) -> V<f64, L> {
        V(self.0.map(T::to_f64))
    }
}
