//! AVX-512 and AVX2 lane types wrapping `std::arch` registers (`F32x16`, `F64x8`, `F32x8`,
//! `F64x4`). Sound only inside `#[target_feature]` code reached after run-time detection.

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Lane, Simd};
use crate::lanes::Real;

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

#[cfg(test)]
mod tests {
    use super::*;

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
