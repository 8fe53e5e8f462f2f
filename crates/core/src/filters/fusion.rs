//! x-io's Fusion AHRS (Madgwick's revised filter) exactly as `imufusion` 1.3.3 computes it.
//!
//! A transcription of x-io Technologies' Fusion, `Fusion/FusionAhrs.c` and `Fusion/FusionMath.h`
//! as shipped in the `imufusion` 1.3.3 sources (Copyright (c) 2021 x-io Technologies, MIT License):
//! the start-up gain ramp (10 → `gain` over 3 s), acceleration and magnetic rejection with the
//! recovery trigger and timeout, the ENU convention and `FusionAhrsUpdateNoMagnetometer` (6D: the
//! heading is zeroed while the start-up ramp lasts). float32, same operation order; `imufusion` is
//! built with `FUSION_USE_NORMAL_SQRT`, so normalisation is `1/sqrtf`, not the fast inverse square
//! root. Left out, because broadbench never used them through the library: the gyroscope overrange
//! soft restart (`gyroscope_range` 0 disables it) and `FusionAhrsSetSamplePeriod`.
//!
//! The inputs are converted as broadbench's adapter of `imufusion` did, in f64 before the f32 cast:
//! rad/s → deg/s (`numpy.rad2deg`), m/s² → g (÷ 9.80665); the magnetometer is only cast. Fusion's
//! quaternion is sensor-to-earth in its ENU convention, i.e. already broadbench's sensor-to-ENU.
//! It starts from the identity, not from `q0`: its start-up ramp finds the orientation.

use super::{check_gain, check_rate, Filter};
use crate::error::CoreError;
use crate::quat::Quat;

/// m/s² per g, the adapter's conversion of the accelerometer.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Fusion's start-up gain and period (`INITIAL_STARTUP_GAIN`, `STARTUP_PERIOD`).
const INITIAL_STARTUP_GAIN: f32 = 10.0;
const STARTUP_PERIOD: f32 = 3.0;

/// Fusion parameters (`FusionAhrsSettings` less the convention, fixed to ENU, and the gyroscope
/// range, 0), with broadbench's defaults: Fusion's recommended rejection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    /// Feedback gain after the start-up ramp (default 0.5); 0 also disables rejection.
    pub gain: f64,
    /// Accelerometer ignored while its inclination error exceeds this, degrees; 0 disables (default 10).
    pub acceleration_rejection: f64,
    /// Magnetometer ignored while its heading error exceeds this, degrees; 0 disables (default 10).
    pub magnetic_rejection: f64,
    /// Longest rejection before recovery forces the sensor back in, seconds; 0 disables
    /// rejection (default 5).
    pub rejection_timeout: f64,
    /// `FusionAhrsUpdate` (9D) when true, `FusionAhrsUpdateNoMagnetometer` (6D) when false.
    pub magnetometer: bool,
}

impl Default for FusionParams {
    fn default() -> Self {
        FusionParams {
            gain: 0.5,
            acceleration_rejection: 10.0,
            magnetic_rejection: 10.0,
            rejection_timeout: 5.0,
            magnetometer: true,
        }
    }
}

impl FusionParams {
    pub fn check(&self) -> Result<(), CoreError> {
        check_gain("gain", self.gain)?;
        for (name, value) in [
            ("acceleration_rejection", self.acceleration_rejection),
            ("magnetic_rejection", self.magnetic_rejection),
        ] {
            if !(value.is_finite() && (0.0..=180.0).contains(&value)) {
                return Err(CoreError::BadParameter {
                    name: name.into(),
                    value,
                    reason: "must be an angle in [0, 180] degrees",
                });
            }
        }
        check_gain("rejection_timeout", self.rejection_timeout)
    }
}

type V3 = [f32; 3];

#[inline(always)]
fn deg_to_rad(degrees: f32) -> f32 {
    degrees * (std::f32::consts::PI / 180.0)
}

#[inline(always)]
fn is_zero(v: &V3) -> bool {
    v[0] == 0.0 && v[1] == 0.0 && v[2] == 0.0
}

#[inline(always)]
fn add(a: &V3, b: &V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn scale(v: &V3, s: f32) -> V3 {
    [v[0] * s, v[1] * s, v[2] * s]
}

#[inline(always)]
fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `FusionVectorDot`: the sum of the element-wise product, left to right.
#[inline(always)]
fn dot(a: &V3, b: &V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `FusionVectorNormalise` with `FUSION_USE_NORMAL_SQRT`.
#[inline(always)]
fn normalise(v: &V3) -> V3 {
    scale(v, 1.0 / dot(v, v).sqrt())
}

/// `FusionQuaternionProduct(a, b)`.
#[inline(always)]
fn product(a: &[f32; 4], b: &[f32; 4]) -> [f32; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// `Residual`: the cross product while the angle is below 90°, beyond it the unit cross product.
#[inline(always)]
fn residual(sensor: &V3, reference: &V3) -> V3 {
    if dot(sensor, reference) > 0.0 {
        return cross(sensor, reference);
    }
    let c = cross(sensor, reference);
    if is_zero(&c) {
        return [0.0; 3];
    }
    normalise(&c)
}

/// `FusionAhrsSetSettings`, in f32 from the settings cast to float as `imufusion` casts them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Settings {
    sample_period: f32,
    gain: f32,
    startup_gain_rate: f32,
    /// Threshold of the squared half residual (`f32::MAX`: rejection off).
    acceleration_rejection: f32,
    magnetic_rejection: f32,
    /// In samples.
    rejection_timeout: i32,
}

impl Settings {
    fn new(p: &FusionParams, rate: f64) -> Result<Self, CoreError> {
        let sample_rate = rate as f32;
        let gain = p.gain as f32;
        let timeout = p.rejection_timeout as f32;
        let samples = sample_rate * timeout;
        if samples >= i32::MAX as f32 {
            return Err(CoreError::BadParameter {
                name: "rejection_timeout".into(),
                value: p.rejection_timeout,
                reason: "times the sampling rate must be below 2^31 samples",
            });
        }
        // Zero gain or timeout disables both rejections, as a zero angle disables one.
        let off = gain == 0.0 || timeout == 0.0;
        let threshold = |degrees: f64| {
            let degrees = degrees as f32;
            if off || degrees == 0.0 {
                f32::MAX
            } else {
                // powf(x, 2): imufusion's compiler turns it into x * x (exact either way).
                let half_sin = 0.5 * deg_to_rad(degrees).sin();
                half_sin * half_sin
            }
        };
        let sample_period = 1.0 / sample_rate;
        Ok(Settings {
            sample_period,
            gain,
            startup_gain_rate: ((INITIAL_STARTUP_GAIN - gain) / STARTUP_PERIOD) * sample_period,
            acceleration_rejection: threshold(p.acceleration_rejection),
            magnetic_rejection: threshold(p.magnetic_rejection),
            rejection_timeout: samples as i32,
        })
    }
}

/// Rejection and recovery of one sensor (`FusionAhrs`'s `…RecoveryTrigger`, `…RecoveryThreshold`,
/// `…Ignored`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejection {
    pub trigger: i32,
    pub threshold: i32,
    /// Whether the last update left the sensor out.
    pub ignored: bool,
}

impl Rejection {
    fn new(timeout: i32) -> Self {
        Rejection {
            trigger: 0,
            threshold: timeout,
            ignored: false,
        }
    }

    /// The body shared by `HalfInclinationFeedback` and `HalfHeadingFeedback` once the sensor
    /// sample is non-zero: the feedback is `half_residual` unless the sensor is ignored.
    #[inline(always)]
    fn feedback(&mut self, half_residual: V3, startup: bool, rejection: f32, timeout: i32) -> V3 {
        self.ignored = true;
        if startup || dot(&half_residual, &half_residual) <= rejection {
            self.ignored = false;
            self.trigger -= 9;
        } else {
            self.trigger += 1;
        }
        if self.trigger > self.threshold {
            self.threshold = 0;
            self.ignored = false;
        } else {
            self.threshold = timeout;
        }
        self.trigger = self.trigger.clamp(0, timeout);
        if self.ignored {
            [0.0; 3]
        } else {
            half_residual
        }
    }
}

/// Everything an update changes (what `FusionAhrs` holds beyond its settings and outputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionState {
    /// Sensor-to-ENU `[w, x, y, z]`.
    pub q: [f32; 4],
    pub startup: bool,
    pub startup_gain: f32,
    pub acceleration: Rejection,
    pub magnetic: Rejection,
}

#[derive(Debug, Clone)]
pub struct Fusion {
    params: FusionParams,
    settings: Settings,
    pub state: FusionState,
}

impl Fusion {
    /// `Startup`: the ramped-down gain while start-up lasts.
    #[inline(always)]
    fn startup(&mut self) -> f32 {
        let s = &mut self.state;
        if !s.startup {
            return self.settings.gain;
        }
        s.startup_gain -= self.settings.startup_gain_rate;
        if s.startup_gain > self.settings.gain {
            return s.startup_gain;
        }
        s.startup = false;
        self.settings.gain
    }

    /// `FusionAhrsUpdate` in f32 units of Fusion (deg/s, g, any magnetometer unit).
    #[inline(always)]
    fn update_f32(&mut self, gyroscope: &V3, accelerometer: &V3, magnetometer: &V3) {
        let gain = self.startup();
        let set = self.settings;
        let s = &mut self.state;
        let [w, x, y, z] = s.q;
        let half_gyroscope = scale(gyroscope, deg_to_rad(0.5));
        // Third column of the transposed rotation matrix scaled by 0.5.
        let half_gravity = [x * z - w * y, y * z + w * x, w * w - 0.5 + z * z];

        let mut half_inclination = [0.0; 3];
        if !is_zero(accelerometer) {
            let r = residual(&normalise(accelerometer), &half_gravity);
            half_inclination = s
                .acceleration
                .feedback(r, s.startup, set.acceleration_rejection, set.rejection_timeout);
        } else {
            s.acceleration.ignored = true;
        }

        let mut half_heading = [0.0; 3];
        if !is_zero(magnetometer) {
            // ENU: first column of the transposed rotation matrix scaled by -0.5.
            let half_west = [0.5 - w * w - x * x, w * z - x * y, -(x * z + w * y)];
            let r = residual(&normalise(&cross(&half_gravity, magnetometer)), &half_west);
            half_heading = s
                .magnetic
                .feedback(r, s.startup, set.magnetic_rejection, set.rejection_timeout);
        } else {
            s.magnetic.ignored = true;
        }

        let half_feedback = add(&half_inclination, &half_heading);
        let half_angular_rate = add(&half_gyroscope, &scale(&half_feedback, gain));
        let v = scale(&half_angular_rate, set.sample_period);
        // q + FusionQuaternionVectorProduct(q, v)
        let q = [
            w + (-x * v[0] - y * v[1] - z * v[2]),
            x + (w * v[0] + y * v[2] - z * v[1]),
            y + (w * v[1] - x * v[2] + z * v[0]),
            z + (w * v[2] + x * v[1] - y * v[0]),
        ];
        let r = 1.0 / (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        s.q = [q[0] * r, q[1] * r, q[2] * r, q[3] * r];
    }

    /// `FusionAhrsSetHeading(ahrs, 0)` (Fusion's `-1.0f * v` is written `-v`: the same value).
    #[inline(always)]
    fn zero_heading(&mut self) {
        let [w, x, y, z] = self.state.q;
        let yaw = (w * z + x * y).atan2(0.5 - y * y - z * z);
        let half_yaw_minus_heading = 0.5 * (yaw - deg_to_rad(0.0));
        let rotation = [half_yaw_minus_heading.cos(), 0.0, 0.0, -half_yaw_minus_heading.sin()];
        self.state.q = product(&rotation, &self.state.q);
    }
}

impl Filter for Fusion {
    type Params = FusionParams;

    /// `q0` is not used: Fusion starts from the identity (see the module documentation).
    fn new(params: &FusionParams, rate: f64, _q0: &Quat) -> Result<Self, CoreError> {
        params.check()?;
        check_rate(rate)?;
        let settings = Settings::new(params, rate)?;
        Ok(Fusion {
            params: *params,
            settings,
            state: FusionState {
                q: [1.0, 0.0, 0.0, 0.0],
                startup: true,
                startup_gain: INITIAL_STARTUP_GAIN,
                acceleration: Rejection::new(settings.rejection_timeout),
                magnetic: Rejection::new(settings.rejection_timeout),
            },
        })
    }

    #[inline]
    fn update(&mut self, gyr: &[f64; 3], acc: &[f64; 3], mag: &[f64; 3]) {
        let gyroscope = gyr.map(|v| (v * (180.0 / std::f64::consts::PI)) as f32);
        let accelerometer = acc.map(|v| (v / STANDARD_GRAVITY) as f32);
        if self.params.magnetometer {
            self.update_f32(&gyroscope, &accelerometer, &mag.map(|v| v as f32));
        } else {
            self.update_f32(&gyroscope, &accelerometer, &[0.0; 3]);
            if self.state.startup {
                self.zero_heading();
            }
        }
    }

    fn quat(&self) -> Quat {
        self.state.q.map(f64::from)
    }

    type State = FusionState;

    fn state(&self) -> FusionState {
        self.state
    }

    fn set_state(&mut self, state: FusionState) {
        self.state = state;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::{run, Imu};
    use crate::metrics::error_angles;
    use crate::quat::{conj, from_rotvec, mul, normalized, rotate};

    const G: f64 = STANDARD_GRAVITY;

    /// A sensor at rest (gyroscope zero) whose accelerometer reads `acc` (in g) for `n` samples.
    fn rest(f: &mut Fusion, acc: [f64; 3], n: usize) {
        for _ in 0..n {
            f.update(&[0.0; 3], &acc.map(|v| v * G), &[0.0; 3]);
        }
    }

    fn six_d(rejection: f64, timeout: f64) -> FusionParams {
        FusionParams {
            acceleration_rejection: rejection,
            rejection_timeout: timeout,
            magnetometer: false,
            ..FusionParams::default()
        }
    }

    #[test]
    fn rejection_lasts_the_timeout_in_seconds_then_recovery_takes_the_sensor_back() {
        // A constant 46° inclination error after start-up: ignored for exactly rate × timeout
        // samples, then recovery forces the accelerometer back in.
        for (rate, timeout) in [(100.0, 1.0), (50.0, 2.0), (285.0, 0.5)] {
            let mut f = Fusion::new(&six_d(10.0, timeout), rate, &[1.0, 0.0, 0.0, 0.0]).unwrap();
            rest(&mut f, [0.0, 0.0, 1.0], (4.0 * rate) as usize);
            assert!(!f.state.startup && !f.state.acceleration.ignored);
            let mut ignored = 0;
            loop {
                rest(&mut f, [0.0, 0.8f64.sin(), 0.8f64.cos()], 1);
                if !f.state.acceleration.ignored {
                    break;
                }
                ignored += 1;
            }
            assert_eq!(ignored, (rate * timeout) as i32, "{rate} Hz, {timeout} s");
        }
    }

    #[test]
    fn zero_angle_zero_timeout_or_zero_gain_disable_rejection() {
        for p in [
            six_d(0.0, 5.0),
            six_d(10.0, 0.0),
            FusionParams {
                gain: 0.0,
                ..six_d(10.0, 5.0)
            },
        ] {
            let mut f = Fusion::new(&p, 100.0, &[1.0, 0.0, 0.0, 0.0]).unwrap();
            rest(&mut f, [0.0, 0.0, 1.0], 400);
            rest(&mut f, [0.0, 0.8f64.sin(), 0.8f64.cos()], 1);
            assert!(!f.state.acceleration.ignored, "{p:?}");
        }
    }

    #[test]
    fn start_up_ramp_levels_the_sensor_and_6d_keeps_zero_heading() {
        // Tilted by 0.6 rad about x and turned in heading: start-up (gain 10 → 0.5 over 3 s)
        // brings the inclination in, the 6D update holds the heading at zero meanwhile.
        let truth = mul(&from_rotvec(&[0.0, 0.0, 1.0]), &from_rotvec(&[0.6, 0.0, 0.0]));
        let up = rotate(&conj(&truth), &[0.0, 0.0, 1.0]);
        let mut f = Fusion::new(&six_d(10.0, 5.0), 100.0, &[1.0, 0.0, 0.0, 0.0]).unwrap();
        rest(&mut f, up, 250);
        assert!(f.state.startup);
        let [w, x, y, z] = f.quat();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        assert!(yaw.abs() < 1e-6, "{yaw}");
        rest(&mut f, up, 100);
        assert!(!f.state.startup);
        assert!(error_angles(&f.quat(), &truth)[2] < 1e-3);
    }

    #[test]
    fn tracks_a_rotation_in_9d() {
        let (rate, w) = (100.0, [0.3, -0.2, 0.6]);
        let mut q = normalized(&from_rotvec(&[0.3, 0.1, -1.0]));
        let (mut gyr, mut acc, mut mag, mut truth) = (vec![], vec![], vec![], vec![]);
        for _ in 0..3000 {
            q = normalized(&mul(&q, &from_rotvec(&w.map(|v| v / rate))));
            gyr.push(w);
            acc.push(rotate(&conj(&q), &[0.0, 0.0, 9.81]));
            mag.push(rotate(&conj(&q), &[0.0, 20.0, -40.0]));
            truth.push(q);
        }
        let imu = Imu {
            gyr: &gyr,
            acc: &acc,
            mag: &mag,
        };
        let est = run::<Fusion>(&FusionParams::default(), &imu, rate, None).unwrap();
        let e = error_angles(est.last().unwrap(), truth.last().unwrap());
        assert!(e[0].to_degrees() < 1.0, "{e:?}");
    }

    #[test]
    fn rejects_bad_parameters() {
        let q0 = [1.0, 0.0, 0.0, 0.0];
        for p in [
            FusionParams {
                gain: -0.1,
                ..Default::default()
            },
            FusionParams {
                magnetic_rejection: 181.0,
                ..Default::default()
            },
            FusionParams {
                rejection_timeout: f64::NAN,
                ..Default::default()
            },
            FusionParams {
                rejection_timeout: 1e9,
                ..Default::default()
            },
        ] {
            assert!(
                matches!(Fusion::new(&p, 100.0, &q0), Err(CoreError::BadParameter { .. })),
                "{p:?}"
            );
        }
        assert!(Fusion::new(&FusionParams::default(), 0.0, &q0).is_err());
    }
}
