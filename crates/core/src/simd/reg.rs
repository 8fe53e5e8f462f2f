//! [`Reg`]: the scalar kernel's lane type, with the optimisation barrier that keeps it scalar.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Lane, Simd};
use crate::lanes::{Real, Scalar};

/// One setting in one scalar register: the scalar kernel's lane type (`Pair<Pair<Reg<f32>>>`
/// interleaves four settings, whose independent dependency chains the CPU overlaps; a single
/// x-io step is ~200 cycles of serial sqrt/div latency). Every result passes through an empty
/// `asm!`, opaque to LLVM, because its SLP vectorizer otherwise packs the interleaved settings
/// into SSE vectors with shuffles: measured slower, and no longer scalar code.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reg<T>(pub T);

/// The values [`Reg`] can hold, with the optimisation barrier for each.
pub trait Opaque: Scalar {
    fn opaque(self) -> Self;
}

macro_rules! opaque {
    ($t:ty) => {
        impl Opaque for $t {
            #[inline(always)]
            fn opaque(self) -> Self {
                #[cfg(target_arch = "x86_64")]
                {
                    let mut v = self;
                    // SAFETY: emits no instruction; only pins `v` to an xmm register.
                    unsafe { std::arch::asm!("/* {0} */", inout(xmm_reg) v, options(pure, nomem, nostack, preserves_flags)) };
                    v
                }
                #[cfg(not(target_arch = "x86_64"))]
                {
                    std::hint::black_box(self)
                }
            }
        }
    };
}
opaque!(f32);
opaque!(f64);

macro_rules! reg_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Opaque> $tr for Reg<T> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Reg((self.0 $op o.0).opaque())
            }
        }
    };
}
reg_op!(Add, add, +);
reg_op!(Sub, sub, -);
reg_op!(Mul, mul, *);
reg_op!(Div, div, /);

impl<T: Opaque> Neg for Reg<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Reg((-self.0).opaque())
    }
}

impl<T: Opaque> Real for Reg<T> {
    #[inline(always)]
    fn c(v: f64) -> Self {
        Reg(T::from_f64(v))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Reg(self.0.sqrt().opaque())
    }
    #[inline(always)]
    fn if_positive(self, a: Self, b: Self) -> Self {
        self.select_gt(Reg(T::default()), a, b)
    }
}

impl<T: Opaque> Simd for Reg<T> {
    type S = T;
    const N: usize = 1;
    #[inline(always)]
    fn splat(v: T) -> Self {
        Reg(v)
    }
    #[inline(always)]
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
        Reg(if self.0 > o.0 { a.0 } else { b.0 }.opaque())
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Reg(if self.0 < T::default() { -self.0 } else { self.0 }.opaque())
    }
    #[inline(always)]
    fn load(a: &[T]) -> Self {
        Reg(a[0])
    }
    #[inline(always)]
    fn store(self, out: &mut [T]) {
        out[0] = self.0;
    }
}

impl<T: Opaque> Lane for Reg<T> {
    type Wide = Reg<f64>;
    const HALVES: usize = 1;
    #[inline(always)]
    fn widen(self, _half: usize) -> Reg<f64> {
        Reg(self.0.to_f64())
    }
}
