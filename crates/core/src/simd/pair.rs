//! [`Pair`]: two lane vectors as one, for more independent work per task.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Lane, Simd};
use crate::lanes::Real;

/// Two vectors stepped together: twice the lanes per task, and two independent dependency
/// chains the CPU overlaps (one filter step is a long serial chain of sqrt and division).
#[derive(Clone, Copy, Debug)]
pub struct Pair<X>(pub X, pub X);

macro_rules! pair_op {
    ($tr:ident, $f:ident) => {
        impl<X: Simd> $tr for Pair<X> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Pair(self.0.$f(o.0), self.1.$f(o.1))
            }
        }
    };
}
pair_op!(Add, add);
pair_op!(Sub, sub);
pair_op!(Mul, mul);
pair_op!(Div, div);

impl<X: Simd> Neg for Pair<X> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Pair(-self.0, -self.1)
    }
}

impl<X: Simd> Real for Pair<X> {
    #[inline(always)]
    fn c(v: f64) -> Self {
        Pair(X::c(v), X::c(v))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Pair(self.0.sqrt(), self.1.sqrt())
    }
    #[inline(always)]
    fn if_positive(self, a: Self, b: Self) -> Self {
        Pair(self.0.if_positive(a.0, b.0), self.1.if_positive(a.1, b.1))
    }
}

impl<X: Simd> Simd for Pair<X> {
    type S = X::S;
    const N: usize = 2 * X::N;
    #[inline(always)]
    fn splat(v: X::S) -> Self {
        Pair(X::splat(v), X::splat(v))
    }
    #[inline(always)]
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
        Pair(self.0.select_gt(o.0, a.0, b.0), self.1.select_gt(o.1, a.1, b.1))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Pair(self.0.abs(), self.1.abs())
    }
    #[inline(always)]
    fn load(a: &[X::S]) -> Self {
        Pair(X::load(a), X::load(&a[X::N..]))
    }
    #[inline(always)]
    fn store(self, out: &mut [X::S]) {
        self.0.store(out);
        self.1.store(&mut out[X::N..]);
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Pair(self.0.mul_add(b.0, c.0), self.1.mul_add(b.1, c.1))
    }
    #[inline(always)]
    fn recip_fast(self) -> Self {
        Pair(self.0.recip_fast(), self.1.recip_fast())
    }
    #[inline(always)]
    fn sqrt_fast(self) -> Self {
        Pair(self.0.sqrt_fast(), self.1.sqrt_fast())
    }
}

impl<X: Lane> Lane for Pair<X> {
    type Wide = X::Wide;
    const HALVES: usize = 2 * X::HALVES;
    #[inline(always)]
    fn widen(self, half: usize) -> X::Wide {
        if half < X::HALVES {
            self.0.widen(half)
        } else {
            self.1.widen(half - X::HALVES)
        }
    }
}
