//! Properties every [`Filter`] must have, checked for each filter listed in [`every_filter!`]:
//! a run split in two with the state carried over equals one run, `update_batch` in chunks equals
//! sample-by-sample `update`, and non-finite input is rejected with its channel and sample index
//! before the state changes. A new filter (a plugin-backed one too) is tested by adding one line.

use super::fusion::{Fusion, FusionParams};
use super::guo::{Guo, GuoParams};
use super::lig::{Lig, LigParams};
use super::madgwick::{Madgwick, MadgwickParams, MagRef};
use super::mahony::{Mahony, MahonyParams};
use super::{initial_orientation, run, Filter, Imu};
use crate::error::CoreError;
use crate::quat::{conj, from_rotvec, mul, normalized, rotate, Quat};

const RATE: f64 = 285.0;

/// A sensor turning about a changing axis with a wobbling acceleration and field, including the
/// x-io filters' special cases: a stretch without magnetometer and one accelerometer sample of zero.
struct Signal {
    gyr: Vec<[f64; 3]>,
    acc: Vec<[f64; 3]>,
    mag: Vec<[f64; 3]>,
}

impl Signal {
    fn new(n: usize) -> Signal {
        let mut q = from_rotvec(&[0.3, -0.2, 1.1]);
        let (mut gyr, mut acc, mut mag) = (vec![], vec![], vec![]);
        for k in 0..n {
            let t = k as f64 / RATE;
            let w = [
                0.6 * (1.3 * t).sin(),
                0.4 * (0.7 * t).cos(),
                -0.5 + 0.3 * (2.1 * t).sin(),
            ];
            q = normalized(&mul(&q, &from_rotvec(&w.map(|v| v / RATE))));
            gyr.push(w);
            let lin = [0.8 * (3.0 * t).sin(), 0.0, 0.3 * (5.0 * t).cos()];
            acc.push(if k == 250 {
                [0.0; 3]
            } else {
                rotate(&conj(&q), &[lin[0], lin[1], 9.81 + lin[2]])
            });
            mag.push(if (300..340).contains(&k) {
                [0.0; 3]
            } else {
                rotate(&conj(&q), &[2.0 * (0.9 * t).sin(), 20.0, -40.0])
            });
        }
        Signal { gyr, acc, mag }
    }

    fn imu(&self, range: std::ops::Range<usize>) -> Imu<'_> {
        Imu {
            gyr: &self.gyr[range.clone()],
            acc: &self.acc[range.clone()],
            mag: &self.mag[range],
        }
    }

    fn q0(&self) -> Quat {
        initial_orientation(&self.acc[0], &self.mag[0])
    }
}

const N: usize = 600;

/// Carried state continues the run exactly, whatever the second filter was built with.
fn split_run_equals_one_run<F: Filter>(params: &F::Params) {
    let s = Signal::new(N);
    let mut whole = F::new(params, RATE, &s.q0()).unwrap();
    let mut expected = vec![[0.0; 4]; N];
    whole.update_batch(&s.imu(0..N), &mut expected).unwrap();
    for cut in [1, 260, 320, N - 1] {
        let mut first = F::new(params, RATE, &s.q0()).unwrap();
        let mut out = vec![[0.0; 4]; N];
        let (lo, hi) = out.split_at_mut(cut);
        first.update_batch(&s.imu(0..cut), lo).unwrap();
        let mut second = F::new(params, RATE, &from_rotvec(&[1.0, 2.0, -0.5])).unwrap();
        second.set_state(first.state());
        second.update_batch(&s.imu(cut..N), hi).unwrap();
        assert_eq!(out, expected, "split at {cut}");
        assert_eq!(second.state(), whole.state(), "split at {cut}");
    }
    // Not a trivial pass: the estimates are unit quaternions that move.
    for q in &expected {
        assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-5, "{q:?}");
    }
    assert_ne!(expected[0], expected[N - 1]);
}

/// `update_batch` over chunks of uneven sizes (an overriding implementation included) equals
/// `update` then `quat` per sample, and `run` from the published initial orientation.
fn chunks_equal_sample_by_sample<F: Filter>(params: &F::Params) {
    let s = Signal::new(N);
    let mut single = F::new(params, RATE, &s.q0()).unwrap();
    let expected: Vec<Quat> = (0..N)
        .map(|k| {
            single.update(&s.gyr[k], &s.acc[k], &s.mag[k]);
            single.quat()
        })
        .collect();
    let mut chunked = F::new(params, RATE, &s.q0()).unwrap();
    let mut out = vec![[0.0; 4]; N];
    let (mut start, mut size) = (0, 1);
    while start < N {
        let end = (start + size).min(N);
        chunked.update_batch(&s.imu(start..end), &mut out[start..end]).unwrap();
        (start, size) = (end, size * 3 + 1);
    }
    assert_eq!(out, expected);
    assert_eq!(chunked.state(), single.state());
    assert_eq!(run::<F>(params, &s.imu(0..N), RATE, None).unwrap(), expected);
}

/// NaN or Inf in any channel: an error naming it and the sample, the state untouched.
fn rejects_non_finite_input<F: Filter>(params: &F::Params) {
    let s = Signal::new(40);
    let mut f = F::new(params, RATE, &s.q0()).unwrap();
    let mut out = vec![[0.0; 4]; 40];
    f.update_batch(&s.imu(0..20), &mut out[..20]).unwrap();
    let before = f.state();
    for (what, bad) in [("gyr", f64::NAN), ("acc", f64::INFINITY), ("mag", f64::NEG_INFINITY)] {
        let mut t = Signal::new(40);
        let rows = match what {
            "gyr" => &mut t.gyr,
            "acc" => &mut t.acc,
            _ => &mut t.mag,
        };
        rows[31][1] = bad;
        let err = Err(CoreError::NonFinite { what, index: 11 });
        assert_eq!(f.update_batch(&t.imu(20..40), &mut out[20..]), err);
        assert_eq!(f.state(), before, "{what}");
        let err = Err(CoreError::NonFinite { what, index: 31 });
        assert_eq!(run::<F>(params, &t.imu(0..40), RATE, None), err);
    }
}

/// One line per filter: `name: Type = parameters;` (a test module `name` with the three tests).
macro_rules! every_filter {
    ($($name:ident: $filter:ty = $params:expr;)*) => {$(
        mod $name {
            use super::*;

            #[test]
            fn split_run_with_carried_state_equals_one_run() {
                split_run_equals_one_run::<$filter>(&$params);
            }

            #[test]
            fn update_batch_in_chunks_equals_sample_by_sample() {
                chunks_equal_sample_by_sample::<$filter>(&$params);
            }

            #[test]
            fn non_finite_input_is_rejected_before_the_state_changes() {
                rejects_non_finite_input::<$filter>(&$params);
            }
        }
    )*};
}

every_filter! {
    madgwick_xio: Madgwick<f32> = MadgwickParams { beta: 0.12, mag_ref: MagRef::Halved };
    madgwick_fixed: Madgwick<f32> = MadgwickParams { beta: 0.12, mag_ref: MagRef::Fixed };
    madgwick_fixed64: Madgwick<f64> = MadgwickParams { beta: 0.12, mag_ref: MagRef::Fixed };
    mahony_xio: Mahony<f32> = MahonyParams { kp: 0.74, ki: 0.0012 };
    mahony_f64: Mahony<f64> = MahonyParams { kp: 0.74, ki: 0.0012 };
    lig: Lig = LigParams::default();
    guo: Guo = GuoParams::default();
    fusion_9d: Fusion = FusionParams::default();
    fusion_6d: Fusion = FusionParams { magnetometer: false, ..FusionParams::default() };
    // A gain above Fusion's start-up gain ends start-up at once: rejection and recovery then act.
    fusion_recovery: Fusion = FusionParams { gain: 12.0, acceleration_rejection: 1.0, magnetic_rejection: 1.0, rejection_timeout: 0.2, ..FusionParams::default() };
    c_plugin: crate::plugin::CFilter = crate::plugin::tests::madgwick_params();
}
