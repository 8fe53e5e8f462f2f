//! The lane form of [`super::error_angles`]: the same `atan2` formulas on lane vectors in the
//! lanes' precision, with polynomial `atan` and refined hardware reciprocal/square-root estimates,
//! accumulated by the fused grid kernels of [`crate::grid`].

use crate::lanes::Scalar;
use crate::simd::Simd;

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
/// (any common earth frame): the lane form of [`super::error_angles`], in the lanes'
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
    use crate::lanes::Real;
    use crate::quat::{from_rotvec, mul, normalized};
    #[cfg(target_arch = "x86_64")]
    use crate::simd::F32x16;
    use crate::simd::V;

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
}
