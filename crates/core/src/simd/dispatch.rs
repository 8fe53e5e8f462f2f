//! Which instruction set the lane kernels use (detected at run time, so one build uses AVX-512
//! or AVX2 where present) and which lane type runs a grid of a given size and precision.

use crate::error::CoreError;

/// Instruction set of the lane kernels; `Auto` picks the widest the CPU has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Auto,
    Avx512,
    Avx2,
    /// Baseline x86-64 (SSE2) or any other architecture.
    Portable,
    /// The scalar kernel: one setting per scalar register, up to four settings interleaved
    /// (same prepared data and metric as the lane kernels).
    Scalar,
}

impl Isa {
    /// The ISA `Auto` resolves to on this CPU.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    /// The instruction encoding the scalar kernel is compiled for: VEX (AVX2) where present, as
    /// three-operand forms save register copies. Not AVX-512: `Reg`'s barrier pins values to
    /// xmm0–15, so the extra registers only add copies (measured 15 vs 22 M steps/s).
    pub(crate) fn scalar_encoding() -> Isa {
        match Isa::detect() {
            Isa::Portable => Isa::Portable,
            _ => Isa::Avx2,
        }
    }

    /// `self`, or `Auto` resolved; an error for an ISA this CPU lacks.
    pub(crate) fn resolve(self) -> Result<Isa, CoreError> {
        let detected = Isa::detect();
        let rank = |i: Isa| match i {
            Isa::Avx512 => 2,
            Isa::Avx2 => 1,
            _ => 0,
        };
        match self {
            Isa::Auto => Ok(detected),
            Isa::Avx512 | Isa::Avx2 if rank(self) > rank(detected) => Err(CoreError::BadParameter {
                name: format!("isa={self:?}"),
                value: f64::NAN,
                reason: "not supported by this CPU",
            }),
            other => Ok(other),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Auto => "auto",
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Portable => "portable",
            Isa::Scalar => "scalar",
        }
    }
}

/// Float precision of a kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

/// Calls `$run::<X, _>(args…, isa)` with the lane type `X` of `isa` and `precision` for `n` settings: as many registers per task as
/// the settings fill (a half-empty group costs what a full one does). One step is a long serial
/// chain of sqrt and division, so independent registers stepped together overlap their
/// latencies: on AVX-512 f32 four registers (64 lanes) beat two by ~1.4×; eight spill and lose;
/// f64 four (32 lanes) beat two by ~1.15× for Mahony and tie for Madgwick.
/// The scalar kernel gains the same way: four interleaved settings run at ~1.7× one (22 vs 13 M
/// Madgwick steps/s); eight gain nothing more.
macro_rules! lane_dispatch {
    ($run:ident($($arg:expr),*), $n:expr, $isa:expr, $prec:expr) => {{
        use $crate::simd::{Isa, Pair, Precision, Reg, V};
        #[cfg(target_arch = "x86_64")]
        use $crate::simd::{F32x16, F32x8, F64x4, F64x8};
        let (n, isa) = ($n, $isa);
        match (isa, $prec) {
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Precision::F32) if n <= 16 => $run::<F32x16, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Precision::F32) if n <= 32 => $run::<Pair<F32x16>, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Precision::F32) => $run::<Pair<Pair<F32x16>>, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Precision::F64) if n <= 8 => $run::<F64x8, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Precision::F64) if n <= 16 => $run::<Pair<F64x8>, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, Precision::F64) => $run::<Pair<Pair<F64x8>>, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2, Precision::F32) if n <= 8 => $run::<F32x8, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2, Precision::F32) => $run::<Pair<F32x8>, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2, Precision::F64) if n <= 4 => $run::<F64x4, _>($($arg,)* isa),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2, Precision::F64) => $run::<Pair<F64x4>, _>($($arg,)* isa),
            (Isa::Scalar, Precision::F32) if n <= 1 => $run::<Reg<f32>, _>($($arg,)* Isa::scalar_encoding()),
            (Isa::Scalar, Precision::F32) if n <= 2 => $run::<Pair<Reg<f32>>, _>($($arg,)* Isa::scalar_encoding()),
            (Isa::Scalar, Precision::F32) => $run::<Pair<Pair<Reg<f32>>>, _>($($arg,)* Isa::scalar_encoding()),
            (Isa::Scalar, Precision::F64) if n <= 1 => $run::<Reg<f64>, _>($($arg,)* Isa::scalar_encoding()),
            (Isa::Scalar, Precision::F64) if n <= 2 => $run::<Pair<Reg<f64>>, _>($($arg,)* Isa::scalar_encoding()),
            (Isa::Scalar, Precision::F64) => $run::<Pair<Pair<Reg<f64>>>, _>($($arg,)* Isa::scalar_encoding()),
            (_, Precision::F32) => $run::<V<f32, 8>, _>($($arg,)* Isa::Portable),
            (_, Precision::F64) => $run::<V<f64, 4>, _>($($arg,)* Isa::Portable),
        }
    }};
}
pub(crate) use lane_dispatch;

/// `fn $name(isa, args…)`: `$body(args…)` compiled for `isa` where this CPU has it (`Isa::Auto`: the
/// widest it has) — AVX-512 or AVX2 — else the baseline build. The body is the same portable or
/// lane-typed code in each; `#[inline(always)]` on it puts it inside each `#[target_feature]`
/// function. The same IEEE operations in every encoding (Rust never fuses `a·b + c`), so the same
/// bits.
macro_rules! encoded {
    (fn $name:ident $(<$($g:ident: $bound:path),+>)? ($($arg:ident: $ty:ty),*) -> $ret:ty = $body:ident) => {
        fn $name $(<$($g: $bound),+>)? (isa: $crate::simd::Isa, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                use $crate::simd::Isa;
                #[target_feature(enable = "avx512f,avx2,fma")]
                fn avx512 $(<$($g: $bound),+>)? ($($arg: $ty),*) -> $ret {
                    $body $(::<$($g),+>)? ($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn avx2 $(<$($g: $bound),+>)? ($($arg: $ty),*) -> $ret {
                    $body $(::<$($g),+>)? ($($arg),*)
                }
                match isa.resolve() {
                    // SAFETY: `resolve` accepts only instruction sets this CPU has.
                    Ok(Isa::Avx512) => return unsafe { avx512 $(::<$($g),+>)? ($($arg),*) },
                    Ok(Isa::Avx2) => return unsafe { avx2 $(::<$($g),+>)? ($($arg),*) },
                    _ => {}
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = isa;
            $body $(::<$($g),+>)? ($($arg),*)
        }
    };
}
pub(crate) use encoded;
