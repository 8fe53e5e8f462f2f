//! Vector types the filter steps run on in the lane kernels: one parameter setting per lane.
//!
//! Each type implements [`Real`], so the scalar reference step (`madgwick::step`, `mahony::step`)
//! runs on it unchanged; IEEE `+ − × ÷ √` are correctly rounded in every lane and Rust never
//! fuses `a·b + c` on its own, so each lane is bit-identical to the scalar run with its
//! parameters. AVX-512 and AVX2 types wrap `std::arch` registers; their methods are
//! `#[inline(always)]` and only ever called from code inside a `#[target_feature]` function of
//! [`crate::grid`] (selected after run-time detection), where the intrinsics inline. [`V`] is a
//! plain array for any CPU.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::lanes::{Real, Scalar};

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

#[cfg(target_arch = "x86_64")]
pub use x86::{F32x16, F32x8, F64x4, F64x8};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use std::arch::x86_64::*;

    macro_rules! vector {
        ($name:ident, $reg:ty, $s:ty, $n:literal, $set1:ident, $add:ident, $sub:ident, $mul:ident, $div:ident, $sqrt:ident,
         $load:ident, $store:ident $(, { $($extra:tt)* })?) => {
            #[derive(Clone, Copy, Debug)]
            #[repr(transparent)]
            pub struct $name(pub $reg);

            // SAFETY (all intrinsics below): only reached from `#[target_feature]` code after
            // run-time detection of the features these types need (see the module docs).
            impl Add for $name {
                type Output = Self;
                #[inline(always)]
                fn add(self, o: Self) -> Self {
                    $name(unsafe { $add(self.0, o.0) })
                }
            }
            impl Sub for $name {
                type Output = Self;
                #[inline(always)]
                fn sub(self, o: Self) -> Self {
                    $name(unsafe { $sub(self.0, o.0) })
                }
            }
            impl Mul for $name {
                type Output = Self;
                #[inline(always)]
                fn mul(self, o: Self) -> Self {
                    $name(unsafe { $mul(self.0, o.0) })
                }
            }
            impl Div for $name {
                type Output = Self;
                #[inline(always)]
                fn div(self, o: Self) -> Self {
                    $name(unsafe { $div(self.0, o.0) })
                }
            }
            impl Neg for $name {
                type Output = Self;
                #[inline(always)]
                fn neg(self) -> Self {
                    // Flip the sign bit, exactly as scalar negation (0 − x would turn −0 into +0).
                    self.flip_sign()
                }
            }
            impl Real for $name {
                #[inline(always)]
                fn c(v: f64) -> Self {
                    $name(unsafe { $set1(v as $s) })
                }
                #[inline(always)]
                fn sqrt(self) -> Self {
                    $name(unsafe { $sqrt(self.0) })
                }
                #[inline(always)]
                fn if_positive(self, a: Self, b: Self) -> Self {
                    self.select_gt(Self::splat(0.0), a, b)
                }
            }
            impl Simd for $name {
                type S = $s;
                const N: usize = $n;
                #[inline(always)]
                fn splat(v: $s) -> Self {
                    $name(unsafe { $set1(v) })
                }
                #[inline(always)]
                fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
                    self.select_gt_impl(o, a, b)
                }
                #[inline(always)]
                fn abs(self) -> Self {
                    self.abs_impl()
                }
                #[inline(always)]
                fn load(a: &[$s]) -> Self {
                    assert!(a.len() >= $n);
                    $name(unsafe { $load(a.as_ptr()) })
                }
                #[inline(always)]
                fn store(self, out: &mut [$s]) {
                    assert!(out.len() >= $n);
                    unsafe { $store(out.as_mut_ptr(), self.0) }
                }
                $($($extra)*)?
            }
        };
    }

    vector!(
        F32x16,
        __m512,
        f32,
        16,
        _mm512_set1_ps,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps,
        _mm512_sqrt_ps,
        _mm512_loadu_ps,
        _mm512_storeu_ps,
        {
            #[inline(always)]
            fn mul_add(self, b: Self, c: Self) -> Self {
                F32x16(unsafe { _mm512_fmadd_ps(self.0, b.0, c.0) })
            }
            // 14-bit estimates and one Newton step (14 → 28 bits, more than f32's 24).
            #[inline(always)]
            fn recip_fast(self) -> Self {
                unsafe {
                    let y = _mm512_rcp14_ps(self.0);
                    let e = _mm512_fnmadd_ps(self.0, y, _mm512_set1_ps(1.0));
                    F32x16(_mm512_fmadd_ps(y, e, y))
                }
            }
            #[inline(always)]
            fn sqrt_fast(self) -> Self {
                unsafe {
                    let y = _mm512_rsqrt14_ps(self.0);
                    let half = _mm512_mul_ps(self.0, _mm512_set1_ps(0.5));
                    let y = _mm512_mul_ps(y, _mm512_fnmadd_ps(_mm512_mul_ps(half, y), y, _mm512_set1_ps(1.5)));
                    // rsqrt(0) = ∞ and 0·∞ = NaN: keep 0 there.
                    let positive = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, _mm512_setzero_ps());
                    F32x16(_mm512_maskz_mul_ps(positive, self.0, y))
                }
            }
        }
    );
    vector!(
        F64x8,
        __m512d,
        f64,
        8,
        _mm512_set1_pd,
        _mm512_add_pd,
        _mm512_sub_pd,
        _mm512_mul_pd,
        _mm512_div_pd,
        _mm512_sqrt_pd,
        _mm512_loadu_pd,
        _mm512_storeu_pd,
        {
            #[inline(always)]
            fn mul_add(self, b: Self, c: Self) -> Self {
                F64x8(unsafe { _mm512_fmadd_pd(self.0, b.0, c.0) })
            }
            // 14-bit hardware estimates and two Newton steps (14 → 28 → 56 bits): a few cheap
            // pipelined instructions instead of the long, unpipelined division and square root.
            #[inline(always)]
            fn recip_fast(self) -> Self {
                unsafe {
                    let one = _mm512_set1_pd(1.0);
                    let mut y = _mm512_rcp14_pd(self.0);
                    for _ in 0..2 {
                        let e = _mm512_fnmadd_pd(self.0, y, one);
                        y = _mm512_fmadd_pd(y, e, y);
                    }
                    F64x8(y)
                }
            }
            #[inline(always)]
            fn sqrt_fast(self) -> Self {
                unsafe {
                    let half = _mm512_mul_pd(self.0, _mm512_set1_pd(0.5));
                    let mut y = _mm512_rsqrt14_pd(self.0);
                    for _ in 0..2 {
                        let e = _mm512_fnmadd_pd(_mm512_mul_pd(half, y), y, _mm512_set1_pd(1.5));
                        y = _mm512_mul_pd(y, e);
                    }
                    // rsqrt(0) = ∞ and 0·∞ = NaN: keep 0 there.
                    let positive = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, _mm512_setzero_pd());
                    F64x8(_mm512_maskz_mul_pd(positive, self.0, y))
                }
            }
        }
    );
    vector!(
        F32x8,
        __m256,
        f32,
        8,
        _mm256_set1_ps,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps,
        _mm256_sqrt_ps,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        {
            #[inline(always)]
            fn mul_add(self, b: Self, c: Self) -> Self {
                F32x8(unsafe { _mm256_fmadd_ps(self.0, b.0, c.0) })
            }
        }
    );
    vector!(
        F64x4,
        __m256d,
        f64,
        4,
        _mm256_set1_pd,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_div_pd,
        _mm256_sqrt_pd,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        {
            #[inline(always)]
            fn mul_add(self, b: Self, c: Self) -> Self {
                F64x4(unsafe { _mm256_fmadd_pd(self.0, b.0, c.0) })
            }
        }
    );

    impl F32x16 {
        #[inline(always)]
        fn flip_sign(self) -> Self {
            unsafe {
                F32x16(_mm512_castsi512_ps(_mm512_xor_si512(
                    _mm512_castps_si512(self.0),
                    _mm512_set1_epi32(i32::MIN),
                )))
            }
        }
        #[inline(always)]
        fn abs_impl(self) -> Self {
            unsafe {
                F32x16(_mm512_castsi512_ps(_mm512_and_si512(
                    _mm512_castps_si512(self.0),
                    _mm512_set1_epi32(i32::MAX),
                )))
            }
        }
        #[inline(always)]
        fn select_gt_impl(self, o: Self, a: Self, b: Self) -> Self {
            unsafe {
                F32x16(_mm512_mask_blend_ps(
                    _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0),
                    b.0,
                    a.0,
                ))
            }
        }
    }

    impl F64x8 {
        #[inline(always)]
        fn flip_sign(self) -> Self {
            unsafe {
                F64x8(_mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MIN),
                )))
            }
        }
        #[inline(always)]
        fn abs_impl(self) -> Self {
            unsafe {
                F64x8(_mm512_castsi512_pd(_mm512_and_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MAX),
                )))
            }
        }
        #[inline(always)]
        fn select_gt_impl(self, o: Self, a: Self, b: Self) -> Self {
            unsafe {
                F64x8(_mm512_mask_blend_pd(
                    _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0),
                    b.0,
                    a.0,
                ))
            }
        }
    }

    impl F32x8 {
        #[inline(always)]
        fn flip_sign(self) -> Self {
            unsafe { F32x8(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0))) }
        }
        #[inline(always)]
        fn abs_impl(self) -> Self {
            unsafe { F32x8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0)) }
        }
        #[inline(always)]
        fn select_gt_impl(self, o: Self, a: Self, b: Self) -> Self {
            unsafe { F32x8(_mm256_blendv_ps(b.0, a.0, _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0))) }
        }
    }

    impl F64x4 {
        #[inline(always)]
        fn flip_sign(self) -> Self {
            unsafe { F64x4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
        #[inline(always)]
        fn abs_impl(self) -> Self {
            unsafe { F64x4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
        }
        #[inline(always)]
        fn select_gt_impl(self, o: Self, a: Self, b: Self) -> Self {
            unsafe { F64x4(_mm256_blendv_pd(b.0, a.0, _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0))) }
        }
    }

    impl Lane for F32x16 {
        type Wide = F64x8;
        const HALVES: usize = 2;
        #[inline(always)]
        fn widen(self, half: usize) -> F64x8 {
            unsafe {
                let h = _mm512_castpd_ps(_mm512_castpd256_pd512(if half == 0 {
                    _mm512_castpd512_pd256(_mm512_castps_pd(self.0))
                } else {
                    _mm512_extractf64x4_pd::<1>(_mm512_castps_pd(self.0))
                }));
                F64x8(_mm512_cvtps_pd(_mm512_castps512_ps256(h)))
            }
        }
    }

    impl Lane for F32x8 {
        type Wide = F64x4;
        const HALVES: usize = 2;
        #[inline(always)]
        fn widen(self, half: usize) -> F64x4 {
            unsafe {
                let h = if half == 0 {
                    _mm256_castps256_ps128(self.0)
                } else {
                    _mm256_extractf128_ps::<1>(self.0)
                };
                F64x4(_mm256_cvtps_pd(h))
            }
        }
    }

    impl Lane for F64x8 {
        type Wide = F64x8;
        const HALVES: usize = 1;
        #[inline(always)]
        fn widen(self, _half: usize) -> F64x8 {
            self
        }
    }

    impl Lane for F64x4 {
        type Wide = F64x4;
        const HALVES: usize = 1;
        #[inline(always)]
        fn widen(self, _half: usize) -> F64x4 {
            self
        }
    }
}

// atan(t)/t ≈ P(t²) on |t| ≤ tan(π/8): degree-6 Chebyshev least-squares fit (numpy, float64,
// 4000 nodes), relative error 2.1e-11 there; on an RMSE of 60° that is 1.3e-9°, far inside the
// 1e-6° the metric may deviate. Ascending in t². In f32 lanes the rounding of the arithmetic
// (≈1e-7 relative, unbiased) dominates instead; see the tests for its effect on an RMSE.
const ATAN_POLY: [f64; 7] = [
    0.999_999_999_979_128_4,
    -0.333_333_321_278_772_1,
    0.199_998_858_985_274_2,
    -0.142_816_392_553_110_6,
    0.110_410_541_107_776_16,
    -0.084_591_088_914_878_88,
    0.047_129_967_077_216_17,
];
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// `atan2(n, d)` for `n, d ≥ 0` per lane, in `[0, π/2]`; `(0, 0)` gives 0.
///
/// Octant reduction without branches: swap so that `a ≤ b`, then map `a/b > tan(π/8)` through
/// `atan(t) = π/4 + atan((a − b)/(a + b))`, leaving `|t| ≤ tan(π/8)` for one polynomial.
/// In f64 the relative error is ≤ 5e-11 (tested against `f64::atan2`). f32 lanes take
/// [`atan2_nonneg_f32`] instead.
#[inline(always)]
pub fn atan2_nonneg<W: Simd>(n: W, d: W) -> W {
    if std::mem::size_of::<W::S>() == 4 {
        return atan2_nonneg_f32(n, d);
    }
    let zero = W::c(0.0);
    let one = W::c(1.0);
    let a = n.select_gt(d, d, n);
    let b = n.select_gt(d, n, d);
    let far = a.select_gt(W::c(TAN_PI_8) * b, one, zero);
    let num = far.select_gt(zero, a - b, a);
    let den = far.select_gt(zero, a + b, b);
    // b = 0 means n = d = 0; dividing by 1 instead yields t = 0 and angle 0.
    let t = num * b.select_gt(zero, den, one).recip_fast();
    let z = t * t;
    let mut p = W::c(ATAN_POLY[ATAN_POLY.len() - 1]);
    for &k in ATAN_POLY.iter().rev().skip(1) {
        p = p.mul_add(z, W::c(k));
    }
    // π/4 and π/2 as hi + lo in `S`, the lo part added first: f32's π/4 alone is 2.8e-8 high,
    // a bias that would shift an RMSE by that much relative (1.6e-6° at 60°).
    let (q_hi, q_lo) = split::<W>(std::f64::consts::FRAC_PI_4);
    let r = t.mul_add(p, far.select_gt(zero, q_lo, zero)) + far.select_gt(zero, q_hi, zero);
    let (h_hi, h_lo) = split::<W>(std::f64::consts::FRAC_PI_2);
    n.select_gt(d, (h_lo - r) + h_hi, r)
}

// atan(t)/t ≈ 1 + z·Q(z), z = t², on all of 0 ≤ t ≤ 1: degree 9, fitted (numpy, Lawson's
// iteratively reweighted least squares) for the smallest maximum relative error with every
// coefficient an f32 value: the leading 1 fixed, then each coefficient in turn rounded to f32 and
// the rest refitted. Relative error ≤ 2.6e-9, mean 1.9e-10, below the ~1e-7 (unbiased) rounding
// of f32 arithmetic itself. Ascending in t².
const ATAN_POLY_F32: [f64; 10] = [
    1.0,
    -0.333_332_985_639_572_14,
    0.199_985_325_336_456_3,
    -0.142_640_724_778_175_35,
    0.109_512_850_642_204_28,
    -0.084_007_605_910_301_21,
    0.057_910_393_923_521_04,
    -0.031_129_552_051_424_98,
    0.010_887_953_452_765_942,
    -0.001_787_493_238_225_579_3,
];

/// [`atan2_nonneg`] for f32 lanes: after the swap to `a ≤ b`, one polynomial on `[0, 1]` with no
/// octant reduction, which saves seven of ~30 operations per angle (the metric is over a third
/// of a Mahony grid step) and is as accurate as f32 evaluates.
#[inline(always)]
fn atan2_nonneg_f32<W: Simd>(n: W, d: W) -> W {
    let a = n.select_gt(d, d, n);
    let b = n.select_gt(d, n, d);
    atan_fold(n, d, a * at_least_tiny(b).recip_fast())
}

/// `atan2(√n2, √d2)` for `n2, d2 ≥ 0`: f32 lanes take one square root of the ratio instead of
/// two of the arguments.
#[inline(always)]
fn atan2_squares<W: Simd>(n2: W, d2: W) -> W {
    if std::mem::size_of::<W::S>() != 4 {
        return atan2_nonneg(n2.sqrt_fast(), d2.sqrt_fast());
    }
    let a2 = n2.select_gt(d2, d2, n2);
    let b2 = n2.select_gt(d2, n2, d2);
    atan_fold(n2, d2, (a2 * at_least_tiny(b2).recip_fast()).sqrt_fast())
}

/// `max(b, smallest normal)`: `b = 0` only when both arguments are 0, and `0 · (1/tiny) = 0`
/// then gives the angle 0 (one `max`, where a select against 0 costs a compare and a blend).
#[inline(always)]
fn at_least_tiny<W: Simd>(b: W) -> W {
    let tiny = W::c(f32::MIN_POSITIVE as f64);
    b.select_gt(tiny, b, tiny)
}

/// `atan(t)` for `0 ≤ t ≤ 1` by [`ATAN_POLY_F32`], or `π/2 − atan(t)` in the lanes where `n > d`
/// (there the arguments were swapped so that `t ≤ 1`; the same compare as the swap's).
#[inline(always)]
fn atan_fold<W: Simd>(n: W, d: W, t: W) -> W {
    let z = t * t;
    let mut p = W::c(ATAN_POLY_F32[ATAN_POLY_F32.len() - 1]);
    for &k in ATAN_POLY_F32.iter().rev().skip(1) {
        p = p.mul_add(z, W::c(k));
    }
    let r = t * p;
    // π/2 as hi + lo in f32, the lo part added first (f32's π/2 alone is 4.4e-8 high).
    let (h_hi, h_lo) = split::<W>(std::f64::consts::FRAC_PI_2);
    n.select_gt(d, (h_lo - r) + h_hi, r)
}

/// `v` as the nearest `S` and the rest (zero in f64).
#[inline(always)]
fn split<W: Simd>(v: f64) -> (W, W) {
    let hi = W::S::from_f64(v);
    (W::splat(hi), W::c(v - hi.to_f64()))
}

/// Error angles `[total, heading, inclination]` of estimates `q` against one reference `r`
/// (any common earth frame): the lane form of [`crate::metrics::error_angles`], in the lanes'
/// precision (f32 lanes keep the well-conditioned atan2 form, good to ~1e-7 rad).
#[inline(always)]
pub fn error_angles<W: Simd>(q: &[W; 4], r: &[W::S; 4]) -> [W; 3] {
    let two = W::c(2.0);
    half_error_angles(q, r).map(|e| two * e)
}

/// Half the [`error_angles`]: the grid kernels square and sum these and double the RMSE once at
/// the end, which is exact (a power of two) and saves three multiplications per sample.
#[inline(always)]
pub fn half_error_angles<W: Simd>(q: &[W; 4], r: &[W::S; 4]) -> [W; 3] {
    let s = W::splat;
    // q ⊗ r* with r* = [r0, −r1, −r2, −r3].
    let w = q[3].mul_add(s(r[3]), q[2].mul_add(s(r[2]), q[1].mul_add(s(r[1]), q[0] * s(r[0]))));
    let x = q[3].mul_add(s(r[2]), q[2].mul_add(s(-r[3]), q[0].mul_add(s(-r[1]), q[1] * s(r[0]))));
    let y = q[3].mul_add(s(-r[1]), q[1].mul_add(s(r[3]), q[0].mul_add(s(-r[2]), q[2] * s(r[0]))));
    let z = q[2].mul_add(s(r[1]), q[1].mul_add(s(-r[2]), q[0].mul_add(s(-r[3]), q[3] * s(r[0]))));
    let (w, z) = (w.abs(), z.abs());
    let xy2 = x.mul_add(x, y * y);
    let wz2 = w.mul_add(w, z * z);
    let v = z.mul_add(z, xy2).sqrt_fast();
    [atan2_nonneg(v, w), atan2_nonneg(z, w), atan2_squares(xy2, wz2)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat::{from_rotvec, mul, normalized};

    type W = V<f64, 4>;

    #[test]
    fn atan2_matches_std_over_the_quadrant() {
        let mut worst = 0.0f64;
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..200_000 {
            // Uniform values mixed with ones spread over many decades (tiny angles matter most).
            let (n, d) = if k % 2 == 0 {
                (next(), next())
            } else {
                (next() * 10f64.powf(-12.0 * next()), next())
            };
            let (n, d) = if k % 4 == 1 { (d, n) } else { (n, d) };
            let got = atan2_nonneg(W::splat(n), W::splat(d)).0[0];
            let want = n.atan2(d);
            worst = worst.max((got - want).abs() / want.max(1e-300));
        }
        assert!(worst < 5e-11, "worst relative error {worst:e}");
        assert_eq!(atan2_nonneg(W::splat(0.0), W::splat(0.0)).0[0], 0.0);
        assert_eq!(
            atan2_nonneg(W::splat(1.0), W::splat(0.0)).0[0],
            std::f64::consts::FRAC_PI_2
        );
    }

    /// RMSE over angles spread up to `2·scale`: the f32 lane `2·atan2` against `f64::atan2` of the
    /// same f32 inputs (what an f32 kernel feeds it), for the portable and AVX-512 types, from the
    /// arguments and from their squares (the inclination's path).
    #[test]
    fn f32_atan2_rmse_within_1e_7_degree_of_exact() {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn avx512(n: &[f32], d: &[f32], out: &mut [f32]) {
            let two = F32x16::c(2.0);
            (two * atan2_nonneg(F32x16::load(n), F32x16::load(d))).store(out);
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn avx512_squares(n: &[f32], d: &[f32], out: &mut [f32]) {
            let (n, d) = (F32x16::load(n), F32x16::load(d));
            (F32x16::c(2.0) * atan2_squares(n * n, d * d)).store(out);
        }
        let portable = |n: &[f32], d: &[f32], out: &mut [f32]| {
            let two = V::<f32, 16>::c(2.0);
            (two * atan2_nonneg(V::<f32, 16>::load(n), V::<f32, 16>::load(d))).store(out);
        };
        let portable_squares = |n: &[f32], d: &[f32], out: &mut [f32]| {
            let (n, d) = (V::<f32, 16>::load(n), V::<f32, 16>::load(d));
            (V::<f32, 16>::c(2.0) * atan2_squares(n * n, d * d)).store(out);
        };
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for scale_deg in [1e-3, 0.1, 2.0, 10.0, 45.0, 89.0] {
            let (mut n, mut d) = (vec![0f32; 16 * 4000], vec![0f32; 16 * 4000]);
            for k in 0..n.len() {
                // Half angles as quaternion parts give them: |vector part| and |w| of a non-unit q.
                let half = (scale_deg * 2.0 * next()).to_radians() / 2.0;
                let norm = 0.5 + next();
                (n[k], d[k]) = ((norm * half.sin()) as f32, (norm * half.cos()) as f32);
            }
            let exact: f64 = n
                .iter()
                .zip(&d)
                .map(|(&a, &b)| (2.0 * (a as f64).atan2(b as f64)).powi(2))
                .sum();
            type Kernel<'a> = Box<dyn Fn(&[f32], &[f32], &mut [f32]) + 'a>;
            let mut kernels: Vec<(&str, Kernel)> = vec![
                ("portable", Box::new(portable)),
                ("portable squares", Box::new(portable_squares)),
            ];
            #[cfg(target_arch = "x86_64")]
            if is_x86_feature_detected!("avx512f") {
                kernels.push((
                    "avx512",
                    Box::new(|n: &[f32], d: &[f32], o: &mut [f32]| unsafe { avx512(n, d, o) }),
                ));
                kernels.push((
                    "avx512 squares",
                    Box::new(|n: &[f32], d: &[f32], o: &mut [f32]| unsafe { avx512_squares(n, d, o) }),
                ));
            }
            for (name, kernel) in kernels {
                let mut out = vec![0f32; n.len()];
                for c in 0..n.len() / 16 {
                    kernel(&n[16 * c..], &d[16 * c..], &mut out[16 * c..]);
                }
                // Squares summed in f64, as the grid kernels do.
                let approx: f64 = out.iter().map(|&e| (e as f64).powi(2)).sum();
                let m = n.len() as f64;
                let diff = ((approx / m).sqrt() - (exact / m).sqrt()).abs().to_degrees();
                // The bound is 1e-6°; held to 1e-7° (observed ≤ 5.2e-8°, at 178°).
                assert!(
                    diff <= 1e-7,
                    "{name}, angles up to {}°: RMSE off by {diff:e}°",
                    2.0 * scale_deg
                );
            }
        }
    }

    #[test]
    fn lane_error_angles_match_scalar_metric() {
        let r = normalized(&[0.9, 0.1, -0.3, 0.2]);
        for (k, rv) in [[0.0, 0.0, 1e-9], [0.01, -0.02, 0.03], [1.0, 2.0, -0.5], [3.0, 0.0, 0.1]]
            .iter()
            .enumerate()
        {
            let q = mul(&from_rotvec(rv), &r);
            let got = error_angles(&q.map(|v| W::splat(v * (1.0 + k as f64))), &r);
            let want = crate::metrics::error_angles(&q, &r);
            for m in 0..3 {
                // Polynomial bound 5e-11 relative; 1e-15 absolute for the rounding of q ⊗ r*,
                // which the two implementations order differently.
                assert!(
                    (got[m].0[2] - want[m]).abs() <= 5e-11 * want[m] + 1e-15,
                    "{k} {m}: {:?} vs {}",
                    got[m],
                    want[m]
                );
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn x86_vectors_match_scalar_ops_bit_for_bit() {
        #[target_feature(enable = "avx2,fma")]
        fn avx2(a: &[f32; 16], b: &[f32; 16]) -> [f32; 16] {
            let mut out = [0.0; 16];
            for h in 0..2 {
                let (x, y) = (F32x8::load(&a[8 * h..]), F32x8::load(&b[8 * h..]));
                let r = (x * y - y / (x + F32x8::c(10.0))).sqrt() + x.if_positive(x, -y) + x.abs();
                r.store(&mut out[8 * h..]);
            }
            out
        }
        #[target_feature(enable = "avx512f")]
        fn avx512(a: &[f32; 16], b: &[f32; 16]) -> [f32; 16] {
            let (x, y) = (F32x16::load(a), F32x16::load(b));
            let r = (x * y - y / (x + F32x16::c(10.0))).sqrt() + x.if_positive(x, -y) + x.abs();
            let mut out = [0.0; 16];
            r.store(&mut out);
            out
        }
        let a: [f32; 16] = std::array::from_fn(|i| 0.37 * i as f32 - 2.0);
        let b: [f32; 16] = std::array::from_fn(|i| 1.1 + (i as f32).sqrt());
        let want: [f32; 16] = std::array::from_fn(|i| {
            let (x, y) = (a[i], b[i]);
            Real::sqrt(x * y - y / (x + 10.0)) + if x > 0.0 { x } else { -y } + x.abs()
        });
        let same = |got: [f32; 16]| got.iter().zip(&want).all(|(g, w)| g.to_bits() == w.to_bits());
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            assert!(same(unsafe { avx2(&a, &b) }));
        }
        if is_x86_feature_detected!("avx512f") {
            assert!(same(unsafe { avx512(&a, &b) }));
        }
    }
}
