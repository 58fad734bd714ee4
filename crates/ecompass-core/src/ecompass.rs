//! The eCompass estimator: the source paper's Kalman-filtered, tilt-compensated compass.
//!
//! [`ECompass`] takes calibrated accelerometer and magnetometer samples (no gyroscope) and gives
//! orientation, heading, roll, pitch, an honest heading uncertainty σ and disturbance flags.
//!
//! # The model
//!
//! The paper's block diagram (sensors → calibration → Kalman filter → tilt compensation →
//! heading) does not say what the filter estimates. Here it is two small Kalman filters:
//!
//! * **Heading filter** — state `[ψ, ψ̇]` (magnetic heading, rad; turn rate, rad/s), a
//!   constant-turn-rate model driven by white angular acceleration. The measurement is the
//!   tilt-compensated heading of the raw sample ([`crate::tilt::tilt_compensated_heading`]); the
//!   innovation is taken on the circle ([`crate::conventions::angle_diff`]) and the state is kept
//!   in `[0, 2π)`, so crossing north is nothing special (a unit test shows the filter is exactly
//!   invariant under a 180° shift of all measurements). The measurement variance follows from the
//!   sensor noise and the geometry, per sample: `R = σ_mag²/H² + σ_down²·(tan² I + tan² θ)` with
//!   `H` the measured horizontal field, `I` the dip, `θ` the pitch and `σ_down` the uncertainty of
//!   "down" that the acceleration gate reports (the accelerometer noise at rest, more while the
//!   device accelerates).
//! * **Tilt filter** — state: the unit "down" vector in the body frame (isotropic random walk);
//!   measurement `−acc/|acc|` with variance `σ_down²`. Roll and pitch come from it.
//!
//! Without a gyroscope nothing measures rotation, so such a filter trades noise against lag: one
//! fixed process noise cannot both smooth a compass at rest and follow a 90°/s turn. Both
//! filters therefore **adapt their process noise** (a manoeuvre detector in the manner of
//! Bar-Shalom's adaptive trackers): a fading-memory mean of the normalised innovations
//! (0.1 s) is ≈ 0 while the model fits; above 1.3 (≈ 4σ of its value under white noise) the
//! filter switches from the *holding* noise ([`ECompassSettings::rest_rate_noise`],
//! [`ECompassSettings::rest_tilt_rate`]) to the *turning* noise (a rate of
//! [`ECompassSettings::expected_angular_rate`] reached within
//! [`ECompassSettings::turn_onset_time`]). At the moment a heading manoeuvre is detected the
//! filter has already lagged for a few samples, so its state is re-fitted to the last 0.12 s of
//! measurements (a weighted straight-line fit, fused with the widened prior). The quaternion is
//! composed from roll, pitch and heading.
//!
//! # Disturbances
//!
//! A [`MagneticGate`] compares |B| and the dip with a reference (learned during the first second,
//! or given, e.g. from the World Magnetic Model). At the first disturbed sample the heading
//! filter rolls back 8 samples (0.16 s at 50 Hz), discarding what the magnet already bent before
//! the gate saw it, and from then on only predicts — it holds the heading (the turn rate decays
//! with a 0.5 s time constant), its σ grows — and [`ECompassOutput::magnetic_disturbance`] is
//! set until the field has agreed with the reference again for the gate's recovery time. An
//! [`AccelerationGate`] compares |a| with g; linear acceleration raises `σ_down`, which
//! down-weights the accelerometer in the tilt filter and the heading measurements through `R`;
//! [`ECompassOutput::accelerating`] is set.
//!
//! A magnet that fades in bends the heading before |B| or the dip leave the gate's tolerance,
//! and to a gyro-less compass a bent heading looks like the start of a turn. A turn, however,
//! leaves |B| and the dip constant; a magnet moves them. A **field-change test** (a short minus a
//! long mean of |B| and of the dip, normalised by their noise; two time scales, 0.03 s and
//! 0.1 s, against a 1 s baseline, so that a steady offset is ignored) watches for that:
//!
//! * while it is clearly above noise (3σ) the heading filter takes no magnetometer headings
//!   (during an established turn it predicts at the estimated rate: a short gap, not a hold) and
//!   starts no manoeuvre, and if a manoeuvre started from rest within the last 8 samples it is
//!   undone (rolled back like at a gate onset) — it was probably the magnet;
//! * at rest, the start of a manoeuvre (the re-fit) is postponed by up to 2 samples unless the
//!   slow field change is within 1.2σ, and by up to 5 samples if the re-fitted turn rate is
//!   below a third of [`ECompassSettings::expected_angular_rate`] (a heading that stepped rather
//!   than turned; waiting costs little lag). Meanwhile the gate usually catches the magnet;
//! * if the gate flags a disturbance less than 2 s after a manoeuvre started from rest, its
//!   roll-back also sets the turn rate to zero: the "turn" was most likely the magnet, and the
//!   hold should not extrapolate it.
//!
//! The price is paid at the start of genuine turns: about half of them start one or two samples
//! later. Turns from rest, magnets that fade in over 0.1–0.5 s and those over 1 s are measured
//! in `tests/ecompass.rs` and `tests/magnet_onset.rs`.
//!
//! Limits (physics, not tuning): a magnet that adds a *horizontal* field perpendicular to the
//! Earth's changes |B| and the dip only to second order, and without a gyroscope a slow one is
//! indistinguishable from a turn; a magnet that fades in over a second moves |B| and the dip so
//! slowly that in some runs (about 1 in 18 in the tests) the heading has moved by 5–8° before
//! either is distinguishable from noise; the σ of a held heading assumes the device keeps
//! still; near pitch ±90° the heading of the x axis is undefined and `R` grows as `tan² θ`, so
//! the heading is held there.
//!
//! # Batch use
//!
//! [`ECompass::update`] takes one sample. [`ECompass::update_batch`] gives the same results and
//! state for a whole log, faster: what each sample says on its own (validation and tilt
//! compensation) is computed four samples at a time, then the filters take the samples in
//! order. Its stages are public ([`ECompass::stages`]) so that a caller with threads can run
//! them as a pipeline, as the Python bindings do: the two filters are independent — only the
//! heading side (the gates, the field-change test and the heading filter) decides whether a
//! sample is accepted, and the tilt filter takes the accepted samples afterwards.
//!
//! ```
//! use ecompass_core::conventions::{EarthField, EulerAngles, Frame};
//! use ecompass_core::ecompass::{ECompass, ECompassSettings};
//!
//! let mut compass = ECompass::new(ECompassSettings::new(50.0, Frame::Ned));
//! // A device at rest, heading 120°, pitched up 10°.
//! let q = EulerAngles { roll: 0.0, pitch: 0.17, yaw: 120f32.to_radians() }.to_quat(Frame::Ned);
//! let acc = q.inverse() * Frame::Ned.gravity_specific_force();
//! let mag = q.inverse() * EarthField::default().vector(Frame::Ned);
//! let mut out = compass.update(acc, mag).unwrap();
//! for _ in 0..100 {
//!     out = compass.update(acc, mag).unwrap();
//! }
//! assert!((out.heading.to_degrees() - 120.0).abs() < 0.01);
//! assert!((out.pitch() - 0.17).abs() < 1e-4);
//! assert!(!out.magnetic_disturbance && !out.accelerating);
//! // Bad input is refused and changes nothing.
//! assert!(compass.update(acc, glam::Vec3::ZERO).is_err());
//! ```
use crate::conventions::{angle_diff, wrap_2pi, Frame};
use crate::fastmath::{atan2, sin_cos};

/// Largest accepted |acc|, m/s² (10⁴ g; as the fusion filters).
const MAX_ACCELERATION: f32 = 1e5;
/// Largest accepted |mag|, µT.
const MAX_FIELD: f32 = 1e6;
use crate::gating::{
    AccelerationGate, AccelerationGateSettings, MagneticGate, MagneticGateSettings,
    MagneticReference,
};
use crate::tilt::{earth_axes_and_lengths, SampleError, Sensor};
use core::f32::consts::FRAC_PI_2;
#[cfg(target_feature = "sse2")]
use glam::Vec3A;
use glam::{Quat, Vec3};
use nalgebra::{Matrix2, Vector2};

/// Settings of the [`ECompass`]. Every field has a physical unit and a default that works for a
/// typical MEMS compass; build them with [`ECompassSettings::new`] and struct-update syntax.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ECompassSettings {
    /// Sample rate of the paired accelerometer + magnetometer samples, Hz.
    pub sample_rate: f32,
    /// Earth and body frame of the inputs and of the output quaternion.
    pub frame: Frame,
    /// Magnetometer white noise, µT (1σ per axis, after calibration). Default 0.5 µT.
    pub magnetometer_noise: f32,
    /// Accelerometer white noise, m/s² (1σ per axis). Default 0.05 m/s².
    pub accelerometer_noise: f32,
    /// The fastest turn rate the filter should follow without lag, rad/s. Default 90°/s.
    pub expected_angular_rate: f32,
    /// Time in which a turn reaches `expected_angular_rate`, s. Default 0.25 s.
    pub turn_onset_time: f32,
    /// How much the turn rate wanders while the device is held still, rad/s per √s
    /// (the angular-acceleration noise density of the holding model). Default 0.2°/s/√s.
    pub rest_rate_noise: f32,
    /// How fast the tilt wanders while the device is held still, rad/√s (random-walk density of
    /// the holding tilt model). Default 0.3°/√s.
    pub rest_tilt_rate: f32,
    /// Declination, rad, positive east: added to the magnetic heading, so that heading and
    /// quaternion refer to true north. Default 0 (magnetic north). See `geomagnetic` (feature
    /// `wmm`).
    pub declination: f32,
    /// The undisturbed field, if known (e.g. from the WMM); `None` learns it at start-up.
    pub magnetic_reference: Option<MagneticReference>,
    /// Magnetic disturbance detection.
    pub magnetic_gate: MagneticGateSettings,
    /// Acceleration detection.
    pub acceleration_gate: AccelerationGateSettings,
}

impl ECompassSettings {
    /// Defaults for samples at `sample_rate` Hz in `frame`.
    pub fn new(sample_rate: f32, frame: Frame) -> Self {
        Self {
            sample_rate,
            frame,
            magnetometer_noise: 0.5,
            accelerometer_noise: 0.05,
            expected_angular_rate: FRAC_PI_2,
            turn_onset_time: 0.25,
            rest_rate_noise: 0.2f32.to_radians(),
            rest_tilt_rate: 0.3f32.to_radians(),
            declination: 0.0,
            magnetic_reference: None,
            magnetic_gate: MagneticGateSettings::default(),
            acceleration_gate: AccelerationGateSettings::default(),
        }
    }
}

impl Default for ECompassSettings {
    /// 50 Hz, NED.
    fn default() -> Self {
        Self::new(50.0, Frame::Ned)
    }
}

/// The estimate after one sample.
///
/// Roll and pitch are methods: they are computed from the estimated "down" direction only when
/// asked for (two arctangents that most callers, e.g. a batch of quaternions, never read).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ECompassOutput {
    /// Orientation, rotating body vectors into the earth frame of the settings (north = magnetic
    /// north plus the configured declination).
    pub orientation: Quat,
    /// Heading of the body x axis, rad in `[0, 2π)`, clockwise from (magnetic + declination)
    /// north.
    pub heading: f32,
    /// 1σ uncertainty of `heading`, rad.
    pub heading_sigma: f32,
    /// Estimated turn rate (rate of change of heading), rad/s, positive clockwise from above.
    pub turn_rate: f32,
    /// The magnetometer disagrees with the reference field; the heading is being held.
    pub magnetic_disturbance: bool,
    /// |a| departs from g; the accelerometer is trusted less.
    pub accelerating: bool,
    /// The tilt filter's down vector in the NED (FRD) body frame (unit to its rounding), from
    /// which `orientation`, [`ECompassOutput::roll`] and [`ECompassOutput::pitch`] are composed.
    down: Vec3,
}

impl ECompassOutput {
    /// The orientation as scalar-first `[w, x, y, z]` (the order of VQF, BROAD and the Python
    /// bindings), with `w ≥ 0`.
    #[inline]
    pub fn quaternion_wxyz(&self) -> [f32; 4] {
        let q = if self.orientation.w < 0.0 {
            -self.orientation
        } else {
            self.orientation
        };
        [q.w, q.x, q.y, q.z]
    }

    /// Roll, rad in `(−π, π]`, positive right side down (0 within ~0.00006° of pitch ±90°,
    /// where roll is undefined). The roll of `orientation`.
    pub fn roll(&self) -> f32 {
        let d = self.unit_down();
        if horizontal_length(d) > MIN_HORIZONTAL_DOWN {
            atan2(d.y, d.z)
        } else {
            0.0
        }
    }

    /// Pitch, rad in `[−π/2, π/2]`, positive nose up. The pitch of `orientation`.
    pub fn pitch(&self) -> f32 {
        let d = self.unit_down();
        atan2(-d.x, horizontal_length(d))
    }

    /// The down vector normalised (the filter's is unit only to its own rounding).
    fn unit_down(&self) -> Vec3 {
        normalized(self.down).unwrap_or(Vec3::Z)
    }
}

/// `√(d_y² + d_z²)` of a unit down vector in FRD: the cosine of the pitch.
#[inline]
fn horizontal_length(d: Vec3) -> f32 {
    libm::sqrtf(d.y * d.y + d.z * d.z)
}

/// Within ~0.00006° of pitch ±90° (`cos pitch` below this) roll is undefined, and `y/ρ`, `z/ρ`
/// (squares near the subnormal range) are no longer a unit pair: roll is taken as 0 there.
const MIN_HORIZONTAL_DOWN: f32 = 1e-6;

/// The quaternion (body → earth of `frame`) of the attitude with down vector `d` (NED/FRD
/// body frame, any length) and `heading` (rad): `EulerAngles::to_quat` (yaw · pitch · roll)
/// with roll and pitch those of `d`, their half-angle sines and cosines taken from `d` itself
/// instead of `atan2` and `sincosf`, those of the half heading from the f32 [`sin_cos`]
/// (within 1 ulp of `libm::sincosf`, whose f64 kernels a Cortex-M4F emulates).
///
/// With `L = |d|` and `ρ = √(d_y² + d_z²)` (cos pitch = ρ/L, cos roll = d_z/ρ), the half-angle
/// formulas `cos(a/2) = √((1 + cos a)/2)`, `sin(a/2) = sin a / (2 cos(a/2))` become
/// `cos(p/2) = (L + ρ)/w₂`, `sin(p/2) = −d_x/w₂` with `w₂ = √(2L(L + ρ))`, and for the roll
/// `cos(r/2) = (ρ + d_z)/w`, `sin(r/2) = d_y/w` with `w = √(2ρ(ρ + d_z))` (for `d_z ≥ 0`; for
/// `d_z < 0` the well-conditioned pair is `sin(r/2) = ±(ρ − d_z)/w`, `cos(r/2) = |d_y|/w`,
/// `w = √(2ρ(ρ − d_z))`): four square roots and one division (`1/(w·w₂)`), and since all of
/// them are invariant to the length of `d`, the quaternion is unit even where `d` is not
/// exactly (the fuzzer once found |q| = 0.997 from formulas that assumed it).
///
/// The three elementary quaternions have two zero components each, so the two products are
/// written out without the terms that are exactly zero (each component the same sum of the
/// same two rounded products as in `glam`'s general product, and so is the NED → ENU
/// conversion, `NED_TO_ENU · q · FRD_TO_FLU` of `Frame::convert_orientation`).
#[inline(always)]
fn compose_orientation(d: Vec3, heading: f32, frame: Frame) -> Quat {
    let rho = horizontal_length(d);
    let length = libm::sqrtf(d.x * d.x + rho * rho);
    let lp = length + rho;
    let w2 = libm::sqrtf(2.0 * length * lp);
    // Within ~0.00006° of pitch ±90° roll is undefined: roll = 0 there (as `roll()`).
    let (sr, cr, inv_w2) = if rho > MIN_HORIZONTAL_DOWN * length {
        let t = rho + d.z.abs();
        let w = libm::sqrtf(2.0 * rho * t);
        let inv = 1.0 / (w * w2);
        let inv_w = inv * w2;
        let (sr, cr) = if d.z >= 0.0 {
            (d.y * inv_w, t * inv_w)
        } else {
            ((t * inv_w).copysign(d.y), d.y.abs() * inv_w)
        };
        (sr, cr, inv * w)
    } else {
        (0.0, 1.0, 1.0 / w2)
    };
    // cos pitch = ρ/L ≥ 0, so pitch/2 is within ±45° and its cosine ≥ 0.7.
    let cp = lp * inv_w2;
    let sp = -d.x * inv_w2;
    let (sy, cy) = sin_cos(heading * 0.5);
    // yaw · pitch = (0, 0, sy, cy) · (0, sp, 0, cp), as (x, y, z, w).
    let (ax, ay, az, aw) = (-(sy * sp), cy * sp, sy * cp, cy * cp);
    // · roll = (sr, 0, 0, cr).
    let (qx, qy, qz, qw) = (
        aw * sr + ax * cr,
        ay * cr + az * sr,
        az * cr - ay * sr,
        aw * cr - ax * sr,
    );
    match frame {
        Frame::Ned => Quat::from_xyzw(qx, qy, qz, qw),
        Frame::Enu => {
            // NED_TO_ENU = (s, s, 0, 0) (s = 1/√2) times q, then times FRD_TO_FLU = (1, 0, 0, 0).
            let s = core::f32::consts::FRAC_1_SQRT_2;
            let (tx, ty, tz, tw) = (
                s * qw + s * qz,
                s * qw - s * qz,
                s * qy - s * qx,
                -(s * qx) - s * qy,
            );
            Quat::from_xyzw(tw, tz, -ty, -tx)
        }
    }
}

/// Time constant of the manoeuvre detector: the fading-memory mean of the normalised
/// innovations, s. Short enough to catch a turn within a few samples, long enough that white
/// noise (and a walking step's sway) averages out.
const MANOEUVRE_TIME_CONSTANT: f32 = 0.1;
/// Detector level (in σ of a normalised innovation) above which the filter opens up for a
/// manoeuvre (≈ 3σ of the detector under white noise).
const MANOEUVRE_THRESHOLD: f32 = 1.3;
/// Smallest |cos pitch| used in the measurement variance (≈ 89.9°): beyond it the heading of
/// the x axis is undefined and updates are effectively ignored.
const MIN_COS_PITCH: f32 = 1.7e-3;

/// Once the tilt filter has seen motion it stays open this long, s: a hand-held device that
/// wobbles keeps wobbling, and a tilt filter that closes between two sways lags the next one.
const TILT_MOVING_HANG_TIME: f32 = 1.0;

/// Samples of measurements and states kept: the re-fit at the start of a manoeuvre uses the last
/// `REFIT` measurements (0.12 s at 50 Hz); the onset of a magnetic disturbance rolls the heading
/// back by `HISTORY` samples (0.16 s at 50 Hz), discarding what the gate caught too late.
const HISTORY: usize = 8;
/// Measurements used by the re-fit.
const REFIT: usize = 6;
/// While the heading is held (no usable magnetometer), the turn-rate estimate decays to zero
/// with this time constant, s: without a gyroscope nothing says the turn goes on. (Samples only
/// the field-change test holds out do not decay the rate: see `HeadingFilter::step`.)
const HOLD_RATE_TIME: f32 = 0.5;

/// Time constant of the fast mean of |B| and of the dip in the field-change test, s (a magnet
/// that appears within 0.1–0.2 s).
const FIELD_CHANGE_FAST_TIME: f32 = 0.03;
/// Time constant of the slow mean, s: the memory of the manoeuvre detector, so that a magnet
/// fading in over a second is judged on as much evidence as the heading change it causes.
const FIELD_CHANGE_SLOW_TIME: f32 = MANOEUVRE_TIME_CONSTANT;
/// Time constant of the long mean (the baseline) of |B| and of the dip, s. A steady offset from
/// the reference (a slightly wrong learned reference, a steel building) is absorbed by it within
/// a few seconds; a field that is still moving is not.
const FIELD_CHANGE_LONG_TIME: f32 = 1.0;
/// Level (in σ of the short-minus-long difference under white noise) above which |B| or the dip
/// is moving faster than the magnetometer's noise explains.
const FIELD_CHANGE_THRESHOLD: f32 = 3.0;
/// Lower level of the field-change test at which the start of a manoeuvre is postponed.
const FIELD_CHANGE_DOUBT: f32 = 1.2;
/// The levels as bounds on the squared statistic, so that the filter needs no square root:
/// `sqrtf(x) > FIELD_CHANGE_THRESHOLD` ⇔ `x > FIELD_CHANGE_THRESHOLD_SQUARED` and the same for
/// the doubt, for every `x ≥ 0`, `∞` and NaN. Each bound is the largest f32 whose correctly
/// rounded square root is not above the level (9 exactly, and one ulp above `1.2f32²`, which
/// is rounded); since a correctly rounded square root is monotone, that single boundary decides
/// every input (unit test `squared_levels_decide_as_the_square_roots`).
const FIELD_CHANGE_THRESHOLD_SQUARED: f32 = 9.0;
/// See [`FIELD_CHANGE_THRESHOLD_SQUARED`]: `f32::from_bits(0x3fb8_51ed)` ≈ 1.4400002.
const FIELD_CHANGE_DOUBT_SQUARED: f32 = f32::from_bits(0x3fb8_51ed);
/// The tilt filter's detector test `|m| · (1/√2) > MANOEUVRE_THRESHOLD` as a bound on `|m|²`
/// (largest f32 for which the rounded `sqrtf(x) · FRAC_1_SQRT_2` is not above the threshold;
/// both roundings are monotone, so it decides every input as the original test does).
const TILT_DETECTOR_SQUARED: f32 = f32::from_bits(0x4058_51ec);
// Each bound is at or one ulp above the rounded square of its level (the unit test pins it).
const _: () = assert!(
    FIELD_CHANGE_THRESHOLD * FIELD_CHANGE_THRESHOLD == FIELD_CHANGE_THRESHOLD_SQUARED
        && FIELD_CHANGE_DOUBT * FIELD_CHANGE_DOUBT < FIELD_CHANGE_DOUBT_SQUARED
        && 2.0 * MANOEUVRE_THRESHOLD * MANOEUVRE_THRESHOLD < TILT_DETECTOR_SQUARED
);
/// Longest postponement of a manoeuvre's start while the field moves, samples.
const MAX_POSTPONE: u8 = 2;
/// Longest postponement of a slow manoeuvre's start (re-fitted rate below a third of the
/// expected angular rate), samples: waiting costs at most `rate · dt` of lag per sample.
const MAX_SLOW_POSTPONE: u8 = 5;
/// Slow manoeuvres are postponed only this long after the last manoeuvre started, s.
const SETTLE_TIME: f32 = 2.0;
/// A turn is established when its estimated rate is this many of its σ away from zero: then a
/// sample that only the field-change test holds out is predicted at that rate (a short gap), not
/// held with a decaying rate.
const ESTABLISHED_TURN: f32 = 3.0;

/// [`wrap_2pi`] without `fmodf` for the angles the filters produce (within (−2π, 4π)), and the
/// general version otherwise. Bit for bit the same value: for `angle` in [2π, 4π) the
/// subtraction is exact (Sterbenz), as is `fmodf`; below 0 both add 2π once.
#[inline]
fn wrap(angle: f32) -> f32 {
    use core::f32::consts::TAU;
    if (0.0..TAU).contains(&angle) {
        angle + 0.0
    } else if (TAU..2.0 * TAU).contains(&angle) {
        angle - TAU
    } else if (-TAU..0.0).contains(&angle) {
        let wrapped = angle + TAU;
        if wrapped >= TAU {
            0.0
        } else {
            wrapped
        }
    } else {
        wrap_2pi(angle)
    }
}

/// `v.try_normalize()` (the same value: `v · (1/|v|)`, `None` unless that factor is positive
/// and finite) with the check written as two comparisons, which `is_finite() && > 0` does not
/// compile to.
#[inline(always)]
fn normalized(v: Vec3) -> Option<Vec3> {
    let recip = 1.0 / v.length();
    (recip > 0.0 && recip < f32::INFINITY).then(|| v * recip)
}

/// `x`, or 0 where |x| < 10⁻³⁰. For the quantities that decay geometrically while the heading
/// is held (the turn rate, the manoeuvre detector): after a long hold (about 80 s at 285 Hz)
/// they would reach the subnormal range, where every operation on them costs x86 tens of
/// cycles (measured: the heading filter 17 % slower on BROAD trial 10). 10⁻³⁰ rad/s or σ is
/// zero for every purpose here.
#[inline(always)]
fn flush_tiny(x: f32) -> f32 {
    if x.abs() < 1e-30 {
        0.0
    } else {
        x
    }
}

/// `x.max(floor)` for a `floor` that is neither NaN nor ±0: the same value (a NaN `x` gives
/// `floor`, as `max` does; equal non-zero floats have equal bits), as one `maxss` on x86
/// instead of `max`'s NaN handling (four more instructions).
#[inline(always)]
fn at_least(x: f32, floor: f32) -> f32 {
    if x > floor {
        x
    } else {
        floor
    }
}

/// [`angle_diff`] through [`wrap`]: the same value bit for bit.
#[inline]
fn diff(a: f32, b: f32) -> f32 {
    wrap(a - b + core::f32::consts::PI) - core::f32::consts::PI
}

/// The heading filter: constant turn rate, process noise raised during manoeuvres.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HeadingFilter {
    /// `[heading (rad, [0, 2π)), turn rate (rad/s)]`.
    x: Vector2<f32>,
    p: Matrix2<f32>,
    /// Fading-memory mean of the normalised heading innovations.
    detector: f32,
    /// Whether the detector is above its threshold.
    manoeuvring: bool,
    /// Angular-acceleration noise densities while holding and while turning, rad²/s³.
    q: [f32; 2],
    /// Sample interval, s.
    dt: f32,
    /// Per-sample process noise `[dt³/3, dt²/2, dt]·q` while holding and while turning.
    q_step: [[f32; 3]; 2],
    /// Per-sample rate decay while holding without a measurement.
    hold_decay: f32,
    /// Smoothing factor of the manoeuvre detector per sample.
    alpha: f32,
    /// The last measurements `(heading rad, variance rad²)`; variance 0 marks a gap.
    history: [(f32, f32); HISTORY],
    /// The state before each of those measurements.
    past: [(Vector2<f32>, Matrix2<f32>); HISTORY],
    /// Index of the newest entry of `history`.
    newest: usize,
    /// Samples for which the start of a manoeuvre has been postponed.
    postponed: u8,
    /// A manoeuvre whose re-fitted rate is below this (rad/s) is "slow".
    slow_rate: f32,
    /// Samples since the last manoeuvre started (saturating).
    manoeuvre_age: u16,
    /// Whether the last manoeuvre started after at least [`SETTLE_TIME`] without one.
    manoeuvre_from_rest: bool,
    /// Samples since a manoeuvre last started from rest (saturating).
    since_start_from_rest: u16,
    /// Whether the last sample was taken while the field was moving.
    suspect: bool,
}

impl HeadingFilter {
    fn new(
        dt: f32,
        heading: f32,
        variance: f32,
        q: [f32; 2],
        rate_variance: f32,
        slow_rate: f32,
    ) -> Self {
        let mut history = [(0.0, 0.0); HISTORY];
        history[0] = (heading, variance);
        let x = Vector2::new(heading, 0.0);
        let p = Matrix2::new(variance, 0.0, 0.0, rate_variance);
        Self {
            x,
            p,
            past: [(x, p); HISTORY],
            detector: 0.0,
            manoeuvring: false,
            q,
            dt,
            q_step: q.map(|q| [q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt]),
            hold_decay: libm::expf(-dt / HOLD_RATE_TIME),
            alpha: dt / (dt + MANOEUVRE_TIME_CONSTANT),
            history,
            newest: 0,
            postponed: 0,
            slow_rate,
            manoeuvre_age: u16::MAX,
            manoeuvre_from_rest: false,
            since_start_from_rest: u16::MAX,
            suspect: false,
        }
    }

    /// One step: predict by `dt`, update with `measurement = Some((heading, variance))`.
    ///
    /// `field_change`: the squared normalised change of |B| and dip, fast and slow
    /// ([`FieldChange::update_squared`]; the levels below are compared as squares).
    /// Above [`FIELD_CHANGE_THRESHOLD`] the measurement is kept for a later re-fit but not used
    /// (during an established turn, [`ESTABLISHED_TURN`], the state is predicted at its turn
    /// rate, which does not decay as in a gate hold), no manoeuvre is started, and one that
    /// started from rest within the last `HISTORY` samples is undone. At rest (no manoeuvre for
    /// [`SETTLE_TIME`]) a manoeuvre that would start now is postponed (holding meanwhile, so that the gate can catch a magnet first) by
    /// up to [`MAX_POSTPONE`] samples unless the slow field change is below
    /// [`FIELD_CHANGE_DOUBT`], and by up to [`MAX_SLOW_POSTPONE`] samples if its re-fitted rate
    /// is slow.
    ///
    /// The 2×2 products are written out (with `F = [[1, dt], [0, decay]]` and the Joseph form's
    /// `I − KH = [[1 − k₀, 0], [−k₁, 1]]`); they give the same values as the full products.
    fn step(&mut self, measurement: Option<(f32, f32)>, field_change: [f32; 2]) {
        let dt = self.dt;
        // `max(a, b) > t` as `a > t || b > t` (the same for NaN: `max` ignores it, `>` is false).
        let suspect = field_change[0] > FIELD_CHANGE_THRESHOLD_SQUARED
            || field_change[1] > FIELD_CHANGE_THRESHOLD_SQUARED;
        let doubt = field_change[1] > FIELD_CHANGE_DOUBT_SQUARED;
        if suspect
            && !self.suspect
            && self.manoeuvre_from_rest
            && usize::from(self.manoeuvre_age) < HISTORY
        {
            // The field began to move just after a manoeuvre started: the "manoeuvre" is
            // probably a magnet fading in. Undo it (the measurements stay for a re-fit, should
            // it be a turn after all).
            let history = self.history;
            self.roll_back();
            self.history = history;
        }
        self.suspect = suspect;
        self.manoeuvre_age = self.manoeuvre_age.saturating_add(1);
        self.since_start_from_rest = self.since_start_from_rest.saturating_add(1);
        self.newest = (self.newest + 1) % HISTORY;
        self.history[self.newest] = measurement.unwrap_or((0.0, 0.0));
        self.past[self.newest] = (self.x, self.p);
        // Holding without a measurement: the rate decays (a Gauss-Markov rate). Not while a
        // turn is established and only the field-change test holds the sample out: that is a
        // gap of a few samples (and 2–3 % of all samples are its false alarms), in which the
        // turn goes on as estimated; decaying the rate there made every slow turn lag. A rate
        // that is not clearly non-zero (at rest, or a "turn" a magnet began, which is undone
        // above or at the gate's roll-back) still decays.
        let turning = self.x[1] * self.x[1] > ESTABLISHED_TURN * ESTABLISHED_TURN * self.p[(1, 1)];
        let held_out = suspect && measurement.is_some() && turning;
        let measurement = measurement.filter(|_| !suspect);
        let q = self.q_step[usize::from(self.manoeuvring)];
        let decay = if measurement.is_some() || held_out {
            1.0
        } else {
            self.hold_decay
        };
        // x ← F x, P ← F P Fᵀ + Q.
        let (x0, x1) = (self.x[0], self.x[1]);
        self.x = Vector2::new(x0 + dt * x1, flush_tiny(decay * x1));
        let p = &self.p;
        let (a00, a01) = (p[(0, 0)] + dt * p[(1, 0)], p[(0, 1)] + dt * p[(1, 1)]);
        let (a10, a11) = (decay * p[(1, 0)], decay * p[(1, 1)]);
        self.p = Matrix2::new(
            a00 + a01 * dt + q[0],
            a01 * decay + q[1],
            a10 + a11 * dt + q[1],
            a11 * decay + q[2],
        );
        let alpha = self.alpha;
        if let Some((z, r)) = measurement {
            let nu = diff(z, self.x[0]);
            let s = self.p[(0, 0)] + r;
            let normalised = nu / libm::sqrtf(s);
            let detector = self.detector + alpha * (normalised - self.detector);
            if !self.manoeuvring && detector.abs() > MANOEUVRE_THRESHOLD {
                // A manoeuvre would start. If the field is moving, or the re-fit says the
                // heading stepped rather than turned (a slow rate, so that waiting costs
                // little), hold this sample and keep the evidence: the next samples decide,
                // and the gate may catch a magnet meanwhile. The re-fit still uses this one.
                // (Not just after a turn: there a slow correction of the turn's end is normal.)
                let settled = f32::from(self.manoeuvre_age) * dt > SETTLE_TIME;
                let slow = settled && self.fit().is_some_and(|(x, _)| x[1].abs() < self.slow_rate);
                let limit = if slow {
                    MAX_SLOW_POSTPONE
                } else {
                    MAX_POSTPONE
                };
                if settled && (doubt || slow) && self.postponed < limit {
                    self.postponed += 1;
                    self.detector = detector;
                    self.x[0] = wrap(self.x[0]);
                    return;
                }
            }
            let (k0, k1) = (self.p[(0, 0)] / s, self.p[(1, 0)] / s);
            self.x = Vector2::new(self.x[0] + k0 * nu, self.x[1] + k1 * nu);
            // Joseph form keeps P symmetric and positive in f32.
            let p = &self.p;
            let (c00, c01) = ((1.0 - k0) * p[(0, 0)], (1.0 - k0) * p[(0, 1)]);
            let (c10, c11) = (-k1 * p[(0, 0)] + p[(1, 0)], -k1 * p[(0, 1)] + p[(1, 1)]);
            self.p = Matrix2::new(
                c00 * (1.0 - k0) + k0 * k0 * r,
                c00 * -k1 + c01 + k0 * k1 * r,
                c10 * (1.0 - k0) + k1 * k0 * r,
                c10 * -k1 + c11 + k1 * k1 * r,
            );
            self.detector = detector;
        } else {
            // No information: the detector forgets.
            self.detector = flush_tiny(self.detector - alpha * self.detector);
        }
        let manoeuvring = if suspect {
            self.manoeuvring
        } else {
            self.detector.abs() > MANOEUVRE_THRESHOLD
        };
        if measurement.is_some() {
            self.postponed = 0;
        }
        if manoeuvring && !self.manoeuvring {
            self.manoeuvre_from_rest = f32::from(self.manoeuvre_age) * dt > SETTLE_TIME;
            if self.manoeuvre_from_rest {
                self.since_start_from_rest = 0;
            }
            self.manoeuvre_age = 0;
            // The filter has lagged behind the manoeuvre while the detector built up: start
            // again from a straight-line fit to the last few measurements.
            self.refit();
        }
        self.manoeuvring = manoeuvring;
        self.x[0] = wrap(self.x[0]);
        let off_diagonal = (self.p[(0, 1)] + self.p[(1, 0)]) * 0.5;
        self.p[(0, 1)] = off_diagonal;
        self.p[(1, 0)] = off_diagonal;
    }

    /// Undoes the last `HISTORY` samples (they were taken while a disturbance built up that the
    /// gate had not yet caught) and replaces them by holding.
    fn roll_back(&mut self) {
        let dt = self.dt;
        let oldest = (self.newest + 1) % HISTORY;
        let (mut x, p) = self.past[oldest];
        if f32::from(self.since_start_from_rest) * dt < SETTLE_TIME {
            // A "turn" that began from rest shortly before a disturbance was most likely the
            // disturbance fading in: hold the heading, do not extrapolate its rate.
            x[1] = 0.0;
        }
        self.x = x;
        self.p = p;
        self.detector = 0.0;
        self.manoeuvring = false;
        for _ in 0..HISTORY {
            self.step(None, [0.0; 2]);
        }
    }

    /// Weighted least-squares fit of heading and rate to the recent measurements.
    fn refit(&mut self) {
        if let Some((x, p)) = self.fit() {
            self.x = x;
            self.p = p;
        }
    }

    /// The re-fitted state and covariance, if the recent measurements allow a fit.
    fn fit(&self) -> Option<(Vector2<f32>, Matrix2<f32>)> {
        let dt = self.dt;
        let (z0, _) = self.history[self.newest];
        let (mut s0, mut s1, mut s2, mut y0, mut y1) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
        let mut n = 0;
        for k in 0..REFIT {
            let (z, r) = self.history[(self.newest + HISTORY - k) % HISTORY];
            if r <= 0.0 {
                continue;
            }
            let w = 1.0 / r;
            let t = -(k as f32) * dt;
            let y = angle_diff(z, z0);
            s0 += w;
            s1 += w * t;
            s2 += w * t * t;
            y0 += w * y;
            y1 += w * t * y;
            n += 1;
        }
        let det = s0 * s2 - s1 * s1;
        if n < 3 || det.is_nan() || det <= 0.0 || self.history[self.newest].1 <= 0.0 {
            return None;
        }
        // The fit, relative to the newest measurement z0.
        let fit = Vector2::new((s2 * y0 - s1 * y1) / det, (s0 * y1 - s1 * y0) / det);
        let fit_information = Matrix2::new(s0, s1, s1, s2);
        // The prior, widened by what the turning model allows over the window: it is biased by
        // the lag, but it still carries the long-term average the short fit lacks.
        let span = REFIT as f32 * dt;
        let q = self.q[1];
        let widened = self.p
            + Matrix2::new(
                q * span * span * span / 3.0,
                q * span * span / 2.0,
                q * span * span / 2.0,
                q * span,
            );
        let prior = Vector2::new(angle_diff(self.x[0], z0), self.x[1]);
        let prior_information = widened.try_inverse()?;
        let p = (fit_information + prior_information).try_inverse()?;
        let x = p * (fit_information * fit + prior_information * prior);
        x.iter()
            .chain(p.iter())
            .all(|v| v.is_finite())
            .then(|| (Vector2::new(z0 + x[0], x[1]), p))
    }

    /// Whether the next [`HeadingFilter::step`] may undo a manoeuvre (roll back, rewriting the
    /// whole history): a superset of the condition at its start. Every other path of `step`
    /// changes only the scalar state and the next slot of the ring buffers
    /// ([`HeadingFilter::checkpoint`]); the unit test `a_checkpoint_restores_every_step` checks
    /// both on turns and magnets.
    #[inline]
    fn may_roll_back(&self) -> bool {
        !self.suspect && self.manoeuvre_from_rest && usize::from(self.manoeuvre_age) < HISTORY
    }

    /// What a step without a roll-back changes: the scalar state and the ring-buffer slot the
    /// step will overwrite.
    #[inline]
    fn checkpoint(&self) -> HeadingCheckpoint {
        let slot = (self.newest + 1) % HISTORY;
        HeadingCheckpoint {
            x: self.x,
            p: self.p,
            detector: self.detector,
            manoeuvring: self.manoeuvring,
            newest: self.newest,
            postponed: self.postponed,
            manoeuvre_age: self.manoeuvre_age,
            manoeuvre_from_rest: self.manoeuvre_from_rest,
            since_start_from_rest: self.since_start_from_rest,
            suspect: self.suspect,
            history: self.history[slot],
            past: self.past[slot],
        }
    }

    /// The state at `c` (taken just before the step that is undone).
    fn restore(&mut self, c: &HeadingCheckpoint) {
        let slot = (c.newest + 1) % HISTORY;
        self.x = c.x;
        self.p = c.p;
        self.detector = c.detector;
        self.manoeuvring = c.manoeuvring;
        self.newest = c.newest;
        self.postponed = c.postponed;
        self.manoeuvre_age = c.manoeuvre_age;
        self.manoeuvre_from_rest = c.manoeuvre_from_rest;
        self.since_start_from_rest = c.since_start_from_rest;
        self.suspect = c.suspect;
        self.history[slot] = c.history;
        self.past[slot] = c.past;
    }

    /// Heading (rad), its variance (rad²) and the turn rate (rad/s).
    fn estimate(&self) -> (f32, f32, f32) {
        (self.x[0], self.p[(0, 0)], self.x[1])
    }
}

/// The part of a [`HeadingFilter`] that a step without a roll-back changes (the settings-derived
/// constants never change).
#[derive(Clone, Copy, Debug)]
struct HeadingCheckpoint {
    x: Vector2<f32>,
    p: Matrix2<f32>,
    detector: f32,
    manoeuvring: bool,
    newest: usize,
    postponed: u8,
    manoeuvre_age: u16,
    manoeuvre_from_rest: bool,
    since_start_from_rest: u16,
    suspect: bool,
    /// `history` and `past` at `(newest + 1) % HISTORY`, the slot the step overwrites.
    history: (f32, f32),
    past: (Vector2<f32>, Matrix2<f32>),
}

/// The tilt filter's vectors: `Vec3A` where it has SIMD lanes (SSE2), whose operations are lane
/// for lane the same IEEE operations in the same order as `Vec3`'s (also the dot product,
/// `(x² + y²) + z²`), hence the same values for fewer instructions; `Vec3` elsewhere (on a
/// Cortex-M4F the padded `Vec3A` only costs copies).
#[cfg(target_feature = "sse2")]
type TiltVector = Vec3A;
#[cfg(not(target_feature = "sse2"))]
type TiltVector = Vec3;

/// The tilt filter: the unit down vector as an isotropic random walk, process noise raised
/// while the device tilts.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TiltFilter {
    /// The unit down vector.
    down: TiltVector,
    /// Per-axis variance of the direction, rad².
    variance: f32,
    /// Fading-memory mean of the normalised (tangent) innovation vectors.
    detector: TiltVector,
    /// Time left in the moving mode, s.
    moving_for: f32,
    /// Random-walk densities while holding and while moving, rad²/s.
    q: [f32; 2],
    /// Smoothing factor of the manoeuvre detector per sample.
    alpha: f32,
}

impl TiltFilter {
    fn new(dt: f32, down: Vec3, variance: f32, q: [f32; 2]) -> Self {
        Self {
            down: down.into(),
            variance,
            detector: TiltVector::ZERO,
            moving_for: 0.0,
            q,
            alpha: dt / (dt + MANOEUVRE_TIME_CONSTANT),
        }
    }

    fn step(&mut self, dt: f32, measured_down: Vec3, r: f32) {
        // A 2-D innovation: |m| of white noise is larger than in 1-D by √2 on average.
        // That is `|m| · (1/√2) > MANOEUVRE_THRESHOLD`, compared without the square root.
        if self.detector.length_squared() > TILT_DETECTOR_SQUARED {
            self.moving_for = TILT_MOVING_HANG_TIME;
        } else {
            self.moving_for = (self.moving_for - dt).max(0.0);
        }
        let q = if self.moving_for > 0.0 {
            self.q[1]
        } else {
            self.q[0]
        };
        let p = self.variance + q * dt;
        let s = p + r;
        let nu = TiltVector::from(measured_down) - self.down;
        // Only the part tangent to the sphere is information about the direction.
        let nu = nu - self.down * nu.dot(self.down);
        let k = p / s;
        let down = self.down + nu * k;
        let squared = down.length_squared();
        if (squared - 1.0).abs() <= 1e-4 {
            // Nearly every step: one Newton step of 1/√x from 1, `(3 − x)/2`, which is within
            // (3/8)(x − 1)² < 4·10⁻⁹ of it here (below f32's resolution), instead of a square
            // root and a division.
            self.down = down * (1.5 - 0.5 * squared);
        } else {
            // `normalized` (`try_normalize`) on `TiltVector`.
            let recip = 1.0 / libm::sqrtf(squared);
            if recip > 0.0 && recip < f32::INFINITY {
                self.down = down * recip;
            }
        }
        self.variance = (1.0 - k) * p;
        self.detector += (nu / libm::sqrtf(s) - self.detector) * self.alpha;
    }

    fn down(&self) -> Vec3 {
        self.down.into()
    }
}

/// Is |B| or the dip moving? A turn leaves both constant, a magnet that fades in does not.
///
/// For |B| and for the dip: the difference of a short exponential mean and a long one (the
/// baseline, [`FIELD_CHANGE_LONG_TIME`]), in units of its standard deviation under white noise —
/// a rate test that ignores a steady offset. Two short means, [`FIELD_CHANGE_FAST_TIME`] for a
/// magnet that appears within a tenth of a second and [`FIELD_CHANGE_SLOW_TIME`] for one that
/// fades in over a second (more samples, less noise); the statistic is the larger of the two
/// root-sum-squares over |B| and dip (≈ χ with 2 degrees of freedom under white noise).
///
/// Each mean starts as the plain average of the samples so far (its smoothing factor is at least
/// `1/n` for the `n`-th sample) and the standard deviation of each difference is tracked from
/// the weights the means actually give to past samples, not taken from their steady state: at
/// start-up, and after [`FieldChange::settle`] made the baseline the fast mean, the baseline is
/// still young and noisy, and the steady-state normalisation called that noise a change (in the
/// main example from 0.12 s to 0.84 s without a break, holding the heading filter without
/// measurements while it should converge on the turn).
#[derive(Clone, Copy, Debug, PartialEq)]
struct FieldChange {
    /// Fast, slow and long means of `[|B| µT, dip rad]`; `None` before the first sample.
    means: Option<[[f32; 2]; 3]>,
    /// Smoothing factors of the fast, slow and long mean per sample (steady state).
    alpha: [f32; 3],
    /// Sums over past samples of the products of the means' weights, for unit white noise:
    /// `[fast², slow², long², fast·long, slow·long]`.
    weights: [f32; 5],
    /// Samples averaged into the baseline since the start or the last settle (saturating).
    samples: u16,
    /// The reciprocal variance of `fast − long` and of `slow − long` for unit white noise.
    unit_information: [f32; 2],
    /// The weights have reached their steady state (an update leaves them unchanged to the
    /// bit): from then on `alpha` and `unit_information` are constants and are not recomputed.
    steady: bool,
}

/// A cache of the last [`YoungStep`]. Not state: whatever it holds is a true input → result
/// pair of a pure function, so it changes no result; a rejected sample need not restore it
/// (copying it into every sample's undo information cost ~15 ns per `update`), and two caches
/// compare equal, so that an estimator's `==` still means "the same state".
#[derive(Clone, Copy, Debug)]
struct YoungStepCache(Option<YoungStep>);

impl PartialEq for YoungStepCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// One update of a young [`FieldChange`]'s weights: a pure function of the weights and the
/// sample count before it (the steady-state factors are constants), so that when both are the
/// same bits as last time, so are its results.
#[derive(Clone, Copy, Debug, PartialEq)]
struct YoungStep {
    /// Input: the weights' bits and the sample count.
    weight_bits: [u32; 5],
    samples: u16,
    /// Results: the smoothing factors used, the new weights, `unit_information`, `steady`.
    alpha: [f32; 3],
    weights: [f32; 5],
    unit_information: [f32; 2],
    steady: bool,
}

impl FieldChange {
    fn new(dt: f32) -> Self {
        Self {
            means: None,
            alpha: [
                dt / (dt + FIELD_CHANGE_FAST_TIME),
                dt / (dt + FIELD_CHANGE_SLOW_TIME),
                dt / (dt + FIELD_CHANGE_LONG_TIME),
            ],
            weights: [1.0; 5],
            samples: 0,
            unit_information: [1.0; 2],
            steady: false,
        }
    }

    /// The weight update of a young baseline, from the state before it.
    #[inline(always)]
    fn young_step(&self) -> YoungStep {
        let samples = self.samples.saturating_add(1);
        // While young, a mean is the plain average of what it has seen.
        let young = 1.0 / f32::from(samples);
        let alpha = self.alpha.map(|a| at_least(a, young));
        // Each update scales the old weights by (1 − a) and gives the new sample the
        // weight a.
        let keep = alpha.map(|a| 1.0 - a);
        let [ff, ss, ll, fl, sl] = self.weights;
        let weights = [
            keep[0] * keep[0] * ff + alpha[0] * alpha[0],
            keep[1] * keep[1] * ss + alpha[1] * alpha[1],
            keep[2] * keep[2] * ll + alpha[2] * alpha[2],
            keep[0] * keep[2] * fl + alpha[0] * alpha[2],
            keep[1] * keep[2] * sl + alpha[1] * alpha[2],
        ];
        let [ff, ss, ll, fl, sl] = weights;
        YoungStep {
            weight_bits: self.weights.map(f32::to_bits),
            samples: self.samples,
            alpha,
            weights,
            // var(short − long) = Σ (w_short − w_long)² for unit white noise.
            unit_information: [
                1.0 / at_least(ff + ll - 2.0 * fl, f32::MIN_POSITIVE),
                1.0 / at_least(ss + ll - 2.0 * sl, f32::MIN_POSITIVE),
            ],
            steady: weights == self.weights && alpha == self.alpha,
        }
    }

    /// Takes `[|B|, dip]` with their 1σ noise and returns the normalised change.
    #[cfg(test)]
    fn update(&mut self, value: [f32; 2], sigma: [f32; 2]) -> [f32; 2] {
        self.update_squared(value, sigma.map(|s| information(s * s)), &mut None)
            .map(libm::sqrtf)
    }

    /// [`FieldChange::update`] as squares, from the noise as information (reciprocal variance,
    /// [`information`]) instead of σ: the squares of the normalised changes, which the heading
    /// filter compares with squared levels, without a square root or a division per sample.
    ///
    /// `last_young_step`: a cache of the last [`YoungStep`] (see there), kept outside the
    /// filter's state so that undo information need not copy it: whatever it holds, it is a
    /// true input → result pair of the pure function, so it changes no result.
    #[inline(always)]
    fn update_squared(
        &mut self,
        value: [f32; 2],
        information: [f32; 2],
        last_young_step: &mut Option<YoungStep>,
    ) -> [f32; 2] {
        if self.means.is_none() {
            // Every mean is this one sample (weight 1).
            self.means = Some([value; 3]);
            self.weights = [1.0; 5];
            self.samples = 1;
            return [0.0; 2];
        }
        let alpha = if self.steady {
            self.alpha
        } else {
            let step = match *last_young_step {
                Some(last)
                    if last.samples == self.samples
                        && last.weight_bits == self.weights.map(f32::to_bits) =>
                {
                    last
                }
                _ => {
                    let step = self.young_step();
                    *last_young_step = Some(step);
                    step
                }
            };
            self.samples = self.samples.saturating_add(1);
            self.weights = step.weights;
            self.unit_information = step.unit_information;
            self.steady = step.steady;
            step.alpha
        };
        let Some(means) = self.means.as_mut() else {
            return [0.0; 2]; // (set above)
        };
        for (mean, a) in means.iter_mut().zip(alpha) {
            for i in 0..2 {
                mean[i] += a * (value[i] - mean[i]);
            }
        }
        // (Δ|B|² · I_B + Δdip² · I_dip) · I_unit: finite information and squares keep every
        // product free of 0 · ∞, so the squares are never NaN.
        let mut squares = [0.0f32; 2];
        for ((short, unit), square) in means[..2]
            .iter()
            .zip(self.unit_information)
            .zip(&mut squares)
        {
            let (db, dd) = (short[0] - means[2][0], short[1] - means[2][1]);
            *square = (db * db * information[0] + dd * dd * information[1]) * unit;
        }
        squares
    }

    /// Takes the present field as the baseline (while the gate holds the heading anyway, so
    /// that the field's return to normal is not mistaken for a new change).
    fn settle(&mut self) {
        if let Some(means) = self.means.as_mut() {
            means[1] = means[0];
            means[2] = means[0];
            // All three means now weigh the past as the fast one does; the baseline goes on as
            // the average of as many samples as the fast mean effectively holds.
            let ff = self.weights[0];
            self.weights = [ff; 5];
            self.samples = (1.0 / ff) as u16;
            self.steady = false;
        }
    }
}

/// `1/variance`, at most 10³⁰: the weight of a squared deviation in the field-change test.
/// The bound keeps the statistic's products finite or +∞ (never `0 · ∞`), so that a noise
/// setting near zero makes every change significant instead of NaN.
#[inline(always)]
fn information(variance: f32) -> f32 {
    (1.0 / variance).min(1e30)
}

/// The heading side's filters exist once the first valid sample has arrived.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Filters {
    heading: HeadingFilter,
    field_change: FieldChange,
}

/// What one sample usually changes in the [`Filters`], kept so that a rejected sample can be
/// undone.
///
/// A heading step changes the scalar part of the [`HeadingFilter`] and one slot of its ring
/// buffers ([`HeadingCheckpoint`]): copying the whole filter (its 8-sample history, ~0.5 KB) for
/// every sample cost as much as a tenth of the update. A roll-back rewrites the whole history:
/// before a sample in which one may happen ([`Filters::needs_whole_copy`]) the whole filters are
/// copied instead.
#[derive(Clone, Copy, Debug)]
struct Checkpoint {
    heading: HeadingCheckpoint,
    field_change: FieldChange,
}

impl Filters {
    /// Whether the next sample may change more than a [`Checkpoint`] keeps; `onset`: the gate
    /// flags a new disturbance, so that the heading filter rolls back.
    #[inline]
    fn needs_whole_copy(&self, onset: bool) -> bool {
        onset || self.heading.may_roll_back()
    }

    /// What a sample without a roll-back changes.
    #[inline]
    fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            heading: self.heading.checkpoint(),
            field_change: self.field_change,
        }
    }

    /// The state at `checkpoint`.
    fn restore(&mut self, checkpoint: &Checkpoint) {
        self.heading.restore(&checkpoint.heading);
        self.field_change = checkpoint.field_change;
    }
}

/// The heading side of the estimator: the gates, the field-change test and the heading filter.
/// It decides whether a sample is accepted; it never reads the tilt side.
#[derive(Clone, Debug, PartialEq)]
struct HeadingSide {
    dt: f32,
    magnetic_gate: MagneticGate,
    acceleration_gate: AccelerationGate,
    filters: Option<Filters>,
    /// Variance of the measured down direction at rest (|a| within the acceleration gate's
    /// tolerance), rad²: `(σ_acc / g)²`.
    rest_tilt_var: f32,
    /// The acceleration gate's smoothing factor per sample (`AccelerationGate::smoothing`).
    acc_alpha: f32,
    /// The information (reciprocal variance) of a |B| sample, µT⁻²: `1/σ_mag²` ([`information`]).
    field_information: f32,
    /// The field-change test's cache of its last young step (`FieldChange::update_squared`).
    young_step_cache: YoungStepCache,
}

/// The tilt side: the tilt filter, which takes every sample the heading side accepted (the
/// measured down and the variance the acceleration gate gave it), and the last complete
/// output.
#[derive(Clone, Debug, PartialEq)]
struct TiltSide {
    dt: f32,
    /// Random-walk densities of the tilt filter while holding and while moving, rad²/s.
    q: [f32; 2],
    filter: Option<TiltFilter>,
    last: Option<ECompassOutput>,
}

impl TiltSide {
    /// Takes an accepted sample; the filter's down vector (body frame of the settings).
    #[inline(always)]
    fn step(&mut self, measured_down: Vec3, tilt_var: f32) -> Vec3 {
        match self.filter.as_mut() {
            Some(f) => f.step(self.dt, measured_down, tilt_var),
            None => self.filter = Some(TiltFilter::new(self.dt, measured_down, tilt_var, self.q)),
        }
        self.filter.as_ref().map_or(measured_down, TiltFilter::down)
    }
}

/// The eCompass estimator. See the [module documentation](self) for the model.
///
/// The whole state is plain data (`Clone`, `PartialEq`): a rejected sample provably leaves it
/// unchanged, and a copy can be taken to try something.
#[derive(Clone, Debug, PartialEq)]
pub struct ECompass {
    settings: ECompassSettings,
    heading: HeadingSide,
    tilt: TiltSide,
}

impl ECompass {
    /// A new estimator. It initialises itself from the first valid sample.
    ///
    /// Settings out of range are brought into range (a sample rate ≤ 0 or non-finite becomes
    /// 50 Hz, negative noises become their absolute values), so that construction cannot fail.
    pub fn new(settings: ECompassSettings) -> Self {
        let mut s = settings;
        if !(s.sample_rate.is_finite() && s.sample_rate > 0.0) {
            s.sample_rate = 50.0;
        }
        let positive = |v: f32, default: f32| {
            if v.is_finite() && v.abs() > 0.0 {
                v.abs()
            } else {
                default
            }
        };
        s.magnetometer_noise = positive(s.magnetometer_noise, 0.5);
        s.accelerometer_noise = positive(s.accelerometer_noise, 0.05);
        s.expected_angular_rate = positive(s.expected_angular_rate, FRAC_PI_2);
        s.turn_onset_time = positive(s.turn_onset_time, 0.25);
        s.rest_rate_noise = positive(s.rest_rate_noise, 0.2f32.to_radians());
        s.rest_tilt_rate = positive(s.rest_tilt_rate, 0.3f32.to_radians());
        if !s.declination.is_finite() {
            s.declination = 0.0;
        }
        let magnetic_gate = match s.magnetic_reference {
            Some(r) => MagneticGate::with_reference(s.magnetic_gate, r),
            None => MagneticGate::new(s.magnetic_gate),
        };
        let dt = 1.0 / s.sample_rate;
        let omega = s.expected_angular_rate;
        Self {
            settings: s,
            heading: HeadingSide {
                dt,
                magnetic_gate,
                acceleration_gate: AccelerationGate::new(s.acceleration_gate),
                acc_alpha: AccelerationGate::new(s.acceleration_gate).smoothing(dt),
                young_step_cache: YoungStepCache(None),
                field_information: information(s.magnetometer_noise * s.magnetometer_noise),
                filters: None,
                rest_tilt_var: {
                    let excess = 0.0f32;
                    let tilt_sigma = libm::sqrtf(
                        s.accelerometer_noise * s.accelerometer_noise + excess * excess,
                    ) / s.acceleration_gate.gravity;
                    tilt_sigma * tilt_sigma
                },
            },
            tilt: TiltSide {
                dt,
                // Moving tilt: a random walk of 2·Ω·dt per sample (hand sway peaks at about
                // twice the typical turn rate), i.e. the filter follows the accelerometer.
                q: [
                    s.rest_tilt_rate * s.rest_tilt_rate,
                    4.0 * omega * omega * dt,
                ],
                filter: None,
                last: None,
            },
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &ECompassSettings {
        &self.settings
    }

    /// The last estimate, `None` before the first valid sample.
    pub fn output(&self) -> Option<ECompassOutput> {
        self.tilt.last
    }

    /// The magnetic reference in use (`None` while still learning it).
    pub fn magnetic_reference(&self) -> Option<MagneticReference> {
        self.heading.magnetic_gate.reference()
    }

    /// Sets the magnetic reference (e.g. once the WMM field at the user's position is known).
    pub fn set_magnetic_reference(&mut self, reference: MagneticReference) {
        self.heading.magnetic_gate.set_reference(reference);
    }

    /// Sets the declination (rad, positive east) added to the magnetic heading.
    /// A non-finite value is ignored.
    pub fn set_declination(&mut self, declination: f32) {
        if declination.is_finite() {
            self.settings.declination = declination;
            if let (Some(filters), Some(tilt), Some(last)) =
                (self.heading.filters, self.tilt.filter, self.tilt.last)
            {
                let filtered =
                    Filtered::new(&filters, last.magnetic_disturbance, last.accelerating, 0.0);
                self.tilt.last = Some(filtered.composed(&self.settings, tilt.down()));
            }
        }
    }

    /// Starts again from the next sample (keeps the settings and a given magnetic reference).
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// Processes one pair of calibrated samples: `acc` specific force (m/s²) and `mag` field
    /// (µT), both in the body frame of the settings' frame.
    ///
    /// # Errors
    /// A non-finite, zero-length or absurdly large vector, or a field parallel to gravity
    /// ([`SampleError`]).
    /// The estimator's state is then exactly as before the call.
    pub fn update(&mut self, acc: Vec3, mag: Vec3) -> Result<ECompassOutput, SampleError> {
        let measurement = Measurement::new(&self.settings, acc, mag)?;
        let filtered = self.heading.apply::<true>(&self.settings, &measurement)?;
        let down = self.tilt.step(measurement.down, filtered.tilt_var);
        let out = filtered.composed(&self.settings, down);
        self.tilt.last = Some(out);
        Ok(out)
    }

    /// [`ECompass::update`] on each pair `(acc[i], mag[i])` in turn, with each result written
    /// to `results[i]`: the same results and the same final state, bit for bit. Rows beyond
    /// the shortest of the three slices are left alone; returns the number of rows processed.
    /// The rows may be `Vec3`, `[f32; 3]` or `[f64; 3]` ([`BatchVector`]).
    ///
    /// Faster than the loop: it works through blocks of 32 rows in three stages — what each
    /// sample says on its own ([`ECompassSettings::measure_batch`]: validation, the square
    /// roots, divisions and arctangents of the tilt compensation), then the gates and the
    /// heading filter, sample after sample ([`FilterStage::filter_batch`]), then the tilt
    /// filter and the output quaternions ([`FinishStage::finish_batch`]) — so that the
    /// independent samples' long-latency arithmetic of the first and last stage overlaps
    /// instead of waiting on the filters. (The stages are public so that a caller with threads
    /// can run them as a pipeline: [`ECompass::stages`].)
    ///
    /// ```
    /// use ecompass_core::conventions::{EarthField, Frame};
    /// use ecompass_core::ecompass::{ECompass, ECompassSettings};
    /// use ecompass_core::tilt::SampleError;
    ///
    /// let acc = vec![Frame::Ned.gravity_specific_force(); 100];
    /// let mut mag = vec![EarthField::default().vector(Frame::Ned); 100];
    /// mag[7] = glam::Vec3::ZERO; // rejected, as `update` would
    /// let mut one_by_one = ECompass::new(ECompassSettings::default());
    /// let mut batched = one_by_one.clone();
    /// let mut results = vec![Err(SampleError::FieldAlongGravity); 100];
    /// assert_eq!(batched.update_batch(&acc, &mag, &mut results), 100);
    /// for (i, (a, m)) in acc.iter().zip(&mag).enumerate() {
    ///     assert_eq!(one_by_one.update(*a, *m), results[i]);
    /// }
    /// assert!(results[7].is_err());
    /// assert_eq!(one_by_one, batched);
    /// ```
    // Not inlined into callers: its loops get the same code, and so the same speed, in every
    // program (inlined into a large function, the filter was measured 30 % slower).
    #[inline(never)]
    pub fn update_batch<V: BatchVector>(
        &mut self,
        acc: &[V],
        mag: &[V],
        results: &mut [Result<ECompassOutput, SampleError>],
    ) -> usize {
        let n = acc.len().min(mag.len()).min(results.len());
        let mut measured = [MeasuredSample::EMPTY; BLOCK];
        for ((acc, mag), results) in acc[..n]
            .chunks(BLOCK)
            .zip(mag[..n].chunks(BLOCK))
            .zip(results[..n].chunks_mut(BLOCK))
        {
            let measured = &mut measured[..acc.len()];
            self.settings.measure_batch(acc, mag, measured);
            self.update_block(measured, results);
        }
        n
    }

    /// Stages 2 and 3 of [`ECompass::update_batch`] on one block, on one thread: both sides
    /// take each sample in the same pass (their independent arithmetic overlaps), then the
    /// quaternions are composed.
    #[inline(always)]
    fn update_block(
        &mut self,
        measured: &[MeasuredSample],
        results: &mut [Result<ECompassOutput, SampleError>],
    ) {
        let settings = &self.settings;
        // No undo information per sample: one copy of the state per block instead. Should the
        // defensive check reject a sample (never for sane settings), the block is done again
        // from that copy, sample by sample with undo.
        let before = (self.heading.clone(), self.tilt.clone());
        let mut undo_needed = false;
        for (result, m) in results.iter_mut().zip(measured) {
            *result = match &m.0 {
                Ok(m) => match self.heading.apply::<false>(settings, m) {
                    Ok(f) => Ok(f.output(settings, self.tilt.step(m.down, f.tilt_var))),
                    Err(err) => {
                        undo_needed = true;
                        Err(err)
                    }
                },
                Err(err) => Err(*err),
            };
            if undo_needed {
                break;
            }
        }
        if undo_needed {
            (self.heading, self.tilt) = before;
            for (result, m) in results.iter_mut().zip(measured) {
                *result = match &m.0 {
                    Ok(m) => self
                        .heading
                        .apply::<true>(settings, m)
                        .map(|f| f.output(settings, self.tilt.step(m.down, f.tilt_var))),
                    Err(err) => Err(*err),
                };
            }
        }
        finish_in_place(settings.frame, results);
        if let Some(last) = results.iter().rev().find_map(|r| r.ok()) {
            self.tilt.last = Some(last);
        }
    }

    /// The estimator's two sides, for running [`ECompass::update_batch`]'s stages yourself, e.g.
    /// as a pipeline on two threads: the heading side ([`FilterStage`]: the gates, the
    /// field-change test and the heading filter) decides which samples are accepted and never
    /// reads the tilt side ([`FinishStage`]: the tilt filter, the outputs and their
    /// quaternions), which takes what the heading side accepted. Fed the same rows in the same
    /// order (stage 1 being [`ECompassSettings::measure_batch`] with these settings), they give
    /// `update`'s results and leave its state, bit for bit.
    ///
    /// ```
    /// use ecompass_core::conventions::{EarthField, Frame};
    /// use ecompass_core::ecompass::{ECompass, ECompassSettings, FilteredSample, MeasuredSample};
    /// use ecompass_core::tilt::SampleError;
    ///
    /// let acc = vec![Frame::Ned.gravity_specific_force(); 10];
    /// let mag = vec![EarthField::default().vector(Frame::Ned); 10];
    /// let mut compass = ECompass::new(ECompassSettings::default());
    /// let mut reference = compass.clone();
    /// let mut measured = vec![MeasuredSample::EMPTY; 10];
    /// let mut filtered = vec![FilteredSample::EMPTY; 10];
    /// let mut results = vec![Err(SampleError::FieldAlongGravity); 10];
    /// let (mut filter, mut finish) = compass.stages();
    /// filter.settings().measure_batch(&acc, &mag, &mut measured); // stage 1
    /// filter.filter_batch(&measured, &mut filtered); // stage 2 (one thread)
    /// finish.finish_batch(&measured, &filtered, &mut results); // stage 3 (another)
    /// for (i, (a, m)) in acc.iter().zip(&mag).enumerate() {
    ///     assert_eq!(reference.update(*a, *m), results[i]);
    /// }
    /// assert_eq!(compass, reference);
    /// ```
    pub fn stages(&mut self) -> (FilterStage<'_>, FinishStage<'_>) {
        (
            FilterStage {
                settings: &self.settings,
                side: &mut self.heading,
            },
            FinishStage {
                settings: &self.settings,
                side: &mut self.tilt,
            },
        )
    }
}

/// Stage 2 of a batch ([`ECompass::stages`]): the gates, the field-change test and the heading
/// filter.
#[derive(Debug)]
pub struct FilterStage<'a> {
    settings: &'a ECompassSettings,
    side: &'a mut HeadingSide,
}

impl FilterStage<'_> {
    /// The estimator's settings (for [`ECompassSettings::measure_batch`]).
    pub fn settings(&self) -> &ECompassSettings {
        self.settings
    }

    /// Each sample measured by [`ECompassSettings::measure_batch`] in turn through the gates
    /// and the heading filter, its result into `filtered[i]` (a rejected sample changes
    /// nothing). Returns the number of samples processed (the shorter slice's length).
    // Not inlined into callers: its loops get the same code, and so the same speed, in every
    // program (inlined into a large function, the filter was measured 30 % slower).
    #[inline(never)]
    pub fn filter_batch(
        &mut self,
        measured: &[MeasuredSample],
        filtered: &mut [FilteredSample],
    ) -> usize {
        let n = measured.len().min(filtered.len());
        for (measured, filtered) in measured[..n]
            .chunks(BLOCK)
            .zip(filtered[..n].chunks_mut(BLOCK))
        {
            self.filter_block(measured, filtered);
        }
        n
    }

    /// The heading side on one block of at most [`BLOCK`] samples, each result stored in
    /// `out` at the sample's index.
    #[inline(always)]
    fn filter_block(&mut self, measured: &[MeasuredSample], out: &mut [FilteredSample]) {
        let settings = self.settings;
        let side = &mut *self.side;
        // The filters without undo information per sample: one copy of the state per block
        // instead. Should the defensive check reject a sample (never for sane settings), the
        // block is done again from that copy, sample by sample with undo.
        let before = side.clone();
        let mut undo_needed = false;
        for (slot, m) in out.iter_mut().zip(measured) {
            let result = match &m.0 {
                Ok(m) => side.apply::<false>(settings, m),
                Err(err) => Err(*err),
            };
            if m.0.is_ok() && result.is_err() {
                undo_needed = true;
                break;
            }
            slot.0 = result;
        }
        if undo_needed {
            *side = before;
            for (slot, m) in out.iter_mut().zip(measured) {
                slot.0 = match &m.0 {
                    Ok(m) => side.apply::<true>(settings, m),
                    Err(err) => Err(*err),
                };
            }
        }
    }
}

/// Stage 3 of a batch ([`ECompass::stages`]): the tilt filter and the outputs.
#[derive(Debug)]
pub struct FinishStage<'a> {
    settings: &'a ECompassSettings,
    side: &'a mut TiltSide,
}

impl FinishStage<'_> {
    /// The tilt filter takes each sample that [`FilterStage::filter_batch`] accepted, in turn
    /// (`measured[i]` and `filtered[i]`: the same rows in the same order), and `results[i]`
    /// receives what [`ECompass::update`] returns, quaternion and all. Returns the number of
    /// rows processed (the shortest slice's length).
    // Not inlined into callers: its loops get the same code, and so the same speed, in every
    // program (inlined into a large function, the filter was measured 30 % slower).
    #[inline(never)]
    pub fn finish_batch(
        &mut self,
        measured: &[MeasuredSample],
        filtered: &[FilteredSample],
        results: &mut [Result<ECompassOutput, SampleError>],
    ) -> usize {
        let n = measured.len().min(filtered.len()).min(results.len());
        let settings = self.settings;
        for ((result, m), f) in results[..n].iter_mut().zip(measured).zip(filtered) {
            *result = match (&m.0, &f.0) {
                (Ok(m), Ok(f)) => Ok(f.output(settings, self.side.step(m.down, f.tilt_var))),
                (Err(err), _) | (_, Err(err)) => Err(*err),
            };
        }
        finish_in_place(settings.frame, &mut results[..n]);
        if let Some(last) = results[..n].iter().rev().find_map(|r| r.ok()) {
            self.side.last = Some(last);
        }
        n
    }
}

impl HeadingSide {
    /// The stateful part of [`ECompass::update`] on the heading side: the gates and the
    /// filters take the sample. With `UNDO` a rejected sample leaves the state as it was;
    /// without, the caller must restore the state it kept.
    #[inline(always)]
    fn apply<const UNDO: bool>(
        &mut self,
        s: &ECompassSettings,
        m: &Measurement,
    ) -> Result<Filtered, SampleError> {
        let measured_heading = m.heading;
        let dt = self.dt;
        // The gates change in place; the copies restore them should the defensive check below
        // reject the sample.
        let gates = UNDO.then(|| (self.acceleration_gate.clone(), self.magnetic_gate.clone()));
        let was_disturbed = self.magnetic_gate.is_disturbed();
        let acc_status = self
            .acceleration_gate
            .update_magnitude_smoothed(self.acc_alpha, m.acc_length);
        let gravity = s.acceleration_gate.gravity;
        let down_sigma = acc_status.down_sigma(s.accelerometer_noise, gravity);
        let mag_status = self
            .magnetic_gate
            .update_measured(dt, m.strength, m.dip, down_sigma);

        let down_var = down_sigma * down_sigma;
        // The tilt filter trusts the direction of each sample unless |a| departs from g by more
        // than the gate's tolerance: a vertical acceleration changes |a| but not the direction,
        // a horizontal one the direction but hardly |a|, so neither | |a| − g | nor its recent
        // level measures the tilt error of a walking device, whose sway is signal to follow.
        // Only bumps beyond the tolerance are down-weighted.
        let excess =
            (acc_status.deviation.abs() - s.acceleration_gate.acceleration_tolerance).max(0.0);
        // Within the tolerance (nearly always) the variance is the settings' constant, taken
        // from `new`: the same expression, hence the same value, without the square root.
        let tilt_var = if excess > 0.0 {
            let tilt_sigma =
                libm::sqrtf(s.accelerometer_noise * s.accelerometer_noise + excess * excess)
                    / gravity;
            tilt_sigma * tilt_sigma
        } else {
            self.rest_tilt_var
        };
        // Measurement variance of the heading (see the module docs).
        let r_heading = m.field_term + down_var * m.geometry;
        // Dividing by a weight of exactly 1 (an undisturbed field: nearly always) is the
        // identity, so the division is skipped then.
        let weight = mag_status.weight;
        let heading_measurement = (weight > 0.0).then(|| {
            let r = if weight == 1.0 {
                r_heading
            } else {
                r_heading / weight
            };
            (measured_heading, r)
        });

        // The filters change in place; what a step changes is kept only for the defensive check
        // below: usually a `Checkpoint`, the whole filters only before a roll-back (two
        // variables, so that the large copy is made only then), neither while there are no
        // filters yet.
        let mut whole_backup = None;
        let mut backup = None;
        match self.filters.as_mut() {
            None => {
                let omega = s.expected_angular_rate;
                let q_heading = [
                    s.rest_rate_noise * s.rest_rate_noise,
                    omega * omega / s.turn_onset_time,
                ];
                self.filters = Some(Filters {
                    heading: HeadingFilter::new(
                        dt,
                        wrap_2pi(measured_heading),
                        // Until the first clean sample the heading is unknown.
                        heading_measurement
                            .map_or(core::f32::consts::PI * core::f32::consts::PI, |m| m.1),
                        q_heading,
                        omega * omega,
                        omega / 3.0,
                    ),
                    field_change: FieldChange::new(dt),
                });
            }
            Some(f) => {
                let onset = mag_status.disturbed && !was_disturbed;
                if UNDO {
                    if f.needs_whole_copy(onset) {
                        whole_backup = Some(*f);
                    } else {
                        backup = Some(f.checkpoint());
                    }
                }
                if onset {
                    f.heading.roll_back();
                }
                // The dip is measured against the raw "down": its noise has both parts.
                let change = f.field_change.update_squared(
                    [mag_status.field_strength, mag_status.dip],
                    [
                        self.field_information,
                        information(m.strength_term + down_var),
                    ],
                    &mut self.young_step_cache.0,
                );
                if mag_status.disturbed {
                    f.field_change.settle();
                }
                f.heading.step(heading_measurement, change);
            }
        }
        // The quaternion is finite exactly when the heading is (it is composed from a finite
        // unit vector and the half heading's sine and cosine), so checking the heading is
        // checking the output.
        let out = self
            .filters
            .as_ref()
            .map(|f| Filtered::new(f, mag_status.disturbed, acc_status.accelerating, tilt_var))
            .filter(|out| out.is_finite(s.declination));
        let Some(out) = out else {
            // Defensive: never let NaN into the state. Unreachable for validated input.
            if let Some(gates) = gates {
                match (whole_backup, backup, self.filters.as_mut()) {
                    (Some(whole), _, _) => self.filters = Some(whole),
                    (None, Some(checkpoint), Some(f)) => f.restore(&checkpoint),
                    _ => self.filters = None,
                }
                (self.acceleration_gate, self.magnetic_gate) = gates;
            }
            return Err(SampleError::NotFinite(Sensor::Magnetometer));
        };
        Ok(out)
    }
}

/// Rows per block of the batch stages: the heading side keeps one copy of its state per block
/// (instead of undo information per sample), and the measured block stays in L1.
const BLOCK: usize = 32;

/// One sample as [`ECompassSettings::measure_batch`] measured it on its own (validated, its
/// tilt compensation done), or why it was rejected: the input of the batch stages.
#[derive(Clone, Copy, Debug)]
pub struct MeasuredSample(Result<Measurement, SampleError>);

impl MeasuredSample {
    /// A placeholder to fill a buffer with (a rejected sample).
    pub const EMPTY: Self = Self(Err(SampleError::FieldAlongGravity));
}

/// One sample's result from the heading side ([`FilterStage::filter_batch`]), which
/// [`FinishStage::finish_batch`] completes, or why it was rejected.
#[derive(Clone, Copy, Debug)]
pub struct FilteredSample(Result<Filtered, SampleError>);

impl FilteredSample {
    /// A placeholder to fill a buffer with (a rejected sample).
    pub const EMPTY: Self = Self(Err(SampleError::FieldAlongGravity));
}

/// What the heading side says after a sample: the output's heading part, and the variance
/// the acceleration gate gives the sample's down direction (for the tilt filter). The
/// declination, the σ's square root, the frame conversion and the quaternion are left to the
/// last stage.
#[derive(Clone, Copy, Debug)]
struct Filtered {
    /// Magnetic heading, rad in `[0, 2π)`.
    heading: f32,
    /// Its variance, rad².
    variance: f32,
    /// Turn rate, rad/s.
    turn_rate: f32,
    /// Variance of the measured down direction, rad² (the tilt filter's `R`).
    tilt_var: f32,
    magnetic_disturbance: bool,
    accelerating: bool,
}

impl Filtered {
    #[inline(always)]
    fn new(f: &Filters, magnetic_disturbance: bool, accelerating: bool, tilt_var: f32) -> Self {
        let (heading, variance, turn_rate) = f.heading.estimate();
        Self {
            heading,
            variance,
            turn_rate,
            tilt_var,
            magnetic_disturbance,
            accelerating,
        }
    }

    /// Whether [`Filtered::output`] has a finite heading and σ (then the quaternion is finite
    /// too: it is composed from a finite unit vector and the half heading's sine and cosine):
    /// `wrap` keeps finite angles finite, and `√max(var, 0)` is finite unless `var` is +∞.
    #[inline(always)]
    fn is_finite(&self, declination: f32) -> bool {
        (self.heading + declination).is_finite() && self.variance != f32::INFINITY
    }

    /// The complete output with the tilt filter's `down` (body frame of the settings): what
    /// `update` returns. (The batch composes its quaternions four at a time instead.)
    #[inline(always)]
    fn composed(&self, settings: &ECompassSettings, down: Vec3) -> ECompassOutput {
        let mut out = self.output(settings, down);
        out.orientation = compose_orientation(out.down, out.heading, settings.frame);
        out
    }

    /// The output with the tilt filter's `down` (body frame of the settings), without its
    /// `orientation` (identity).
    #[inline(always)]
    fn output(&self, settings: &ECompassSettings, down: Vec3) -> ECompassOutput {
        // Unit to the filter's rounding: `compose_orientation` does not need more, `roll()` and
        // `pitch()` normalise it.
        ECompassOutput {
            orientation: Quat::IDENTITY,
            heading: wrap(self.heading + settings.declination),
            heading_sigma: libm::sqrtf(self.variance.max(0.0)),
            turn_rate: self.turn_rate,
            magnetic_disturbance: self.magnetic_disturbance,
            accelerating: self.accelerating,
            down: settings.frame.convert_body_vector(down, Frame::Ned),
        }
    }
}

impl ECompassSettings {
    /// The first stage of [`ECompass::update_batch`]: validates each pair `(acc[i], mag[i])`
    /// (m/s², µT, body frame) and does the arithmetic that depends on it alone, into
    /// `measured[i]`. A pure function of the settings; use the estimator's
    /// ([`ECompass::settings`]: out-of-range values repaired). Returns the number of rows
    /// processed (the shortest slice's length).
    ///
    /// Four samples at a time in SIMD lanes where the platform has them (the same values as
    /// one by one).
    // Not inlined into callers: its loops get the same code, and so the same speed, in every
    // program (inlined into a large function, the filter was measured 30 % slower).
    #[inline(never)]
    pub fn measure_batch<V: BatchVector>(
        &self,
        acc: &[V],
        mag: &[V],
        measured: &mut [MeasuredSample],
    ) -> usize {
        let n = acc.len().min(mag.len()).min(measured.len());
        let four = n / 4 * 4;
        for ((m, a), b) in measured[..four]
            .chunks_exact_mut(4)
            .zip(acc[..four].chunks_exact(4))
            .zip(mag[..four].chunks_exact(4))
        {
            measure4(self, a, b, m);
        }
        for ((m, a), b) in measured[four..n]
            .iter_mut()
            .zip(&acc[four..n])
            .zip(&mag[four..n])
        {
            *m = MeasuredSample(Measurement::new(self, a.to_vec3(), b.to_vec3()));
        }
        n
    }
}

/// A 3-vector row as [`ECompassSettings::measure_batch`] reads it: `glam::Vec3`, `[f32; 3]`,
/// or `[f64; 3]` (rounded to f32 as it is read, e.g. straight from a numpy buffer: no converted
/// copy of the input).
pub trait BatchVector: Copy {
    /// The vector in f32.
    fn to_vec3(self) -> Vec3;
}

impl BatchVector for Vec3 {
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        self
    }
}

impl BatchVector for [f32; 3] {
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        Vec3::from_array(self)
    }
}

impl BatchVector for [f64; 3] {
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        Vec3::new(self[0] as f32, self[1] as f32, self[2] as f32)
    }
}

/// Composes the quaternion of every accepted estimate in `results`, four at a time where four
/// consecutive rows were accepted (nearly always).
#[inline(always)]
fn finish_in_place(frame: Frame, results: &mut [Result<ECompassOutput, SampleError>]) {
    for results in results.chunks_mut(4) {
        if let [Ok(a), Ok(b), Ok(c), Ok(d)] = results {
            compose4([a, b, c, d], frame);
        } else {
            for out in results.iter_mut().flatten() {
                out.orientation = compose_orientation(out.down, out.heading, frame);
            }
        }
    }
}

/// [`compose_orientation`] for four outputs at once, in `glam::Vec4` lanes: the same
/// operations lane for lane, hence the same quaternions bit for bit (a lane whose half heading
/// needs `libm::sincosf` is composed by `compose_orientation` itself).
#[inline(always)]
fn compose4(out: [&mut ECompassOutput; 4], frame: Frame) {
    use crate::fastmath::sin_cos4;
    use glam::Vec4;
    let lanes =
        |f: fn(&ECompassOutput) -> f32| Vec4::new(f(out[0]), f(out[1]), f(out[2]), f(out[3]));
    let (dx, dy, dz) = (
        lanes(|o| o.down.x),
        lanes(|o| o.down.y),
        lanes(|o| o.down.z),
    );
    let heading = lanes(|o| o.heading);
    let two = Vec4::splat(2.0);
    let rho = (dy * dy + dz * dz).sqrt();
    let length = (dx * dx + rho * rho).sqrt();
    let lp = length + rho;
    let w2 = (two * length * lp).sqrt();
    let roll_defined = rho.cmpgt(length * MIN_HORIZONTAL_DOWN);
    let t = rho + dz.abs();
    let w = (two * rho * t).sqrt();
    let inv = Vec4::ONE / (w * w2);
    let inv_w = inv * w2;
    let dz_positive = dz.cmpge(Vec4::ZERO);
    let sr = Vec4::select(dz_positive, dy * inv_w, (t * inv_w).copysign(dy));
    let cr = Vec4::select(dz_positive, t * inv_w, dy.abs() * inv_w);
    let sr = Vec4::select(roll_defined, sr, Vec4::ZERO);
    let cr = Vec4::select(roll_defined, cr, Vec4::ONE);
    let inv_w2 = Vec4::select(roll_defined, inv * w, Vec4::ONE / w2);
    let cp = lp * inv_w2;
    let sp = -dx * inv_w2;
    let (sy, cy, ok) = sin_cos4(heading * 0.5);
    let (ax, ay, az, aw) = (-(sy * sp), cy * sp, sy * cp, cy * cp);
    let (qx, qy, qz, qw) = (
        aw * sr + ax * cr,
        ay * cr + az * sr,
        az * cr - ay * sr,
        aw * cr - ax * sr,
    );
    let (qx, qy, qz, qw) = match frame {
        Frame::Ned => (qx, qy, qz, qw),
        Frame::Enu => {
            let s = Vec4::splat(core::f32::consts::FRAC_1_SQRT_2);
            let (tx, ty, tz, tw) = (
                s * qw + s * qz,
                s * qw - s * qz,
                s * qy - s * qx,
                -(s * qx) - s * qy,
            );
            (tw, tz, -ty, -tx)
        }
    };
    // Lanes read from arrays: indexing a `Vec4` by a variable is a jump table on x86.
    let (qx, qy, qz, qw) = (qx.to_array(), qy.to_array(), qz.to_array(), qw.to_array());
    for (i, o) in out.into_iter().enumerate() {
        o.orientation = if ok & (1 << i) != 0 {
            Quat::from_xyzw(qx[i], qy[i], qz[i], qw[i])
        } else {
            compose_orientation(o.down, o.heading, frame)
        };
    }
}

/// [`Measurement::new`] for four samples at once, in `glam::Vec4` lanes (SSE2 on x86-64, plain
/// f32 elsewhere): the same operations in the same order on each lane, hence the same values
/// bit for bit (each lane of an SSE2 operation rounds as its scalar form). A lane that fails
/// any check, or whose arctangent needs `libm::atan2f` (zero or infinite arguments), is done
/// again by `Measurement::new`, so that errors and special cases are exactly its own.
#[inline(always)]
fn measure4<V: BatchVector>(
    settings: &ECompassSettings,
    acc: &[V],
    mag: &[V],
    out: &mut [MeasuredSample],
) {
    use glam::Vec4;
    // (Each lane converts the one component it reads.)
    let lanes = |v: &[V], f: fn(Vec3) -> f32| {
        Vec4::new(
            f(v[0].to_vec3()),
            f(v[1].to_vec3()),
            f(v[2].to_vec3()),
            f(v[3].to_vec3()),
        )
    };
    let (ax, ay, az) = (
        lanes(acc, |v| v.x),
        lanes(acc, |v| v.y),
        lanes(acc, |v| v.z),
    );
    let (mx, my, mz) = (
        lanes(mag, |v| v.x),
        lanes(mag, |v| v.y),
        lanes(mag, |v| v.z),
    );
    // Lane masks as bits (bit i: lane i): glam's mask types differ between its SIMD and scalar
    // builds, their bitmasks do not.
    let finite = [ax, ay, az, mx, my, mz]
        .iter()
        .fold(0b1111, |m, v| m & v.is_finite_mask().bitmask());
    let zero = Vec4::ZERO;
    let infinity = Vec4::splat(f32::INFINITY);
    // `unit_and_length` of both.
    let acc_squared = ax * ax + ay * ay + az * az;
    let acc_length = acc_squared.sqrt();
    let acc_recip = Vec4::ONE / acc_length;
    let mag_squared = mx * mx + my * my + mz * mz;
    let mag_length = mag_squared.sqrt();
    let mag_recip = Vec4::ONE / mag_length;
    let valid_recip = (acc_recip.cmpgt(zero)
        & acc_recip.cmplt(infinity)
        & mag_recip.cmpgt(zero)
        & mag_recip.cmplt(infinity))
    .bitmask();
    let (dx, dy, dz) = (-(ax * acc_recip), -(ay * acc_recip), -(az * acc_recip));
    let (ux, uy, uz) = (mx * mag_recip, my * mag_recip, mz * mag_recip);
    // east = down × unit mag, north = east × down.
    let (ex, ey, ez) = (dy * uz - uy * dz, dz * ux - uz * dx, dx * uy - ux * dy);
    let east_squared = ex * ex + ey * ey + ez * ez;
    let has_east = east_squared.cmpgt(Vec4::splat(1e-6)).bitmask();
    let east_recip = Vec4::ONE / east_squared.sqrt();
    let (ex, ey, ez) = (ex * east_recip, ey * east_recip, ez * east_recip);
    let nx = ey * dz - dy * ez;
    let in_range = (acc_length.cmple(Vec4::splat(MAX_ACCELERATION))
        & mag_length.cmple(Vec4::splat(MAX_FIELD))
        // `unit_and_length`'s zero-length test, on the squares.
        & acc_squared.cmpgt(Vec4::splat(f32::MIN_POSITIVE))
        & mag_squared.cmpgt(Vec4::splat(f32::MIN_POSITIVE)))
    .bitmask();
    let vertical = mx * dx + my * dy + mz * dz;
    let (hx, hy, hz) = (mx - dx * vertical, my - dy * vertical, mz - dz * vertical);
    let horizontal = (hx * hx + hy * hy + hz * hz).sqrt().max(Vec4::splat(1e-6));
    let (dip, dip_ok) = atan2x4(vertical, horizontal);
    let (heading, heading_ok) = atan2x4(ex, nx);
    let tan_dip = vertical / horizontal;
    let cos2_pitch = (Vec4::ONE - dx * dx).max(Vec4::splat(MIN_COS_PITCH * MIN_COS_PITCH));
    let tan2_pitch = dx * dx / cos2_pitch;
    let sigma2 = Vec4::splat(settings.magnetometer_noise * settings.magnetometer_noise);
    let field_term = sigma2 / (horizontal * horizontal);
    let geometry = tan_dip * tan_dip + tan2_pitch;
    let strength_term = sigma2 / (mag_length * mag_length);
    let ok = finite & valid_recip & has_east & in_range & dip_ok & heading_ok;
    // Lanes read from arrays: indexing a `Vec4` by a variable is a jump table on x86.
    let [dx, dy, dz, acc_length, mag_length, dip, heading, field_term, geometry, strength_term] = [
        dx,
        dy,
        dz,
        acc_length,
        mag_length,
        dip,
        heading,
        field_term,
        geometry,
        strength_term,
    ]
    .map(|v| v.to_array());
    for (i, out) in out.iter_mut().enumerate() {
        out.0 = if ok & (1 << i) != 0 {
            Ok(Measurement {
                down: Vec3::new(dx[i], dy[i], dz[i]),
                acc_length: acc_length[i],
                strength: mag_length[i],
                dip: dip[i],
                heading: heading[i],
                field_term: field_term[i],
                geometry: geometry[i],
                strength_term: strength_term[i],
            })
        } else {
            Measurement::new(settings, acc[i].to_vec3(), mag[i].to_vec3())
        };
    }
}

/// [`atan2`] on four lanes, with the lanes it computed as bits (bit i: lane i; the others need
/// `libm::atan2f`: zero, infinite or NaN arguments).
#[inline(always)]
fn atan2x4(y: glam::Vec4, x: glam::Vec4) -> (glam::Vec4, u32) {
    use crate::fastmath::{ATAN_POLY as C, TAN_PI_8};
    use core::f32::consts::{FRAC_PI_4, PI};
    use glam::Vec4;
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.cmpgt(ax);
    let num = Vec4::select(swap, ax, ay);
    let den = Vec4::select(swap, ay, ax);
    let ok = (den.cmpgt(Vec4::ZERO) & den.cmplt(Vec4::splat(f32::INFINITY))).bitmask();
    let t = num / den;
    let big = t.cmpgt(Vec4::splat(TAN_PI_8));
    let u = Vec4::select(big, (t - Vec4::ONE) / (t + Vec4::ONE), t);
    let base = Vec4::select(big, Vec4::splat(FRAC_PI_4), Vec4::ZERO);
    let z = u * u;
    let c = |k: usize| Vec4::splat(C[k]);
    let poly = c(0) + z * (c(1) + z * (c(2) + z * (c(3) + z * (c(4) + z * c(5)))));
    let a = base + u * poly;
    let a = Vec4::select(swap, Vec4::splat(FRAC_PI_2) - a, a);
    let a = Vec4::select(x.cmplt(Vec4::ZERO), Vec4::splat(PI) - a, a);
    (a.copysign(y), ok)
}

/// What one sample says on its own, before any state is involved: validated, with the square
/// roots, divisions and arctangents of the tilt compensation done.
#[derive(Clone, Copy, Debug)]
struct Measurement {
    /// The measured unit down vector (body frame).
    down: Vec3,
    /// |acc|, m/s².
    acc_length: f32,
    /// |B|, µT.
    strength: f32,
    /// The dip, rad.
    dip: f32,
    /// The tilt-compensated heading, rad in (−π, π].
    heading: f32,
    /// `σ_mag²/H²`: the magnetometer's part of the heading's measurement variance, rad².
    field_term: f32,
    /// `tan² I + tan² θ`: what multiplies `σ_down²` in the heading's measurement variance.
    geometry: f32,
    /// `σ_mag²/|B|²`: the magnetometer's part of the dip's variance, rad².
    strength_term: f32,
}

impl Measurement {
    /// Validates one sample and does the arithmetic that depends on it alone.
    #[inline(always)]
    fn new(settings: &ECompassSettings, acc: Vec3, mag: Vec3) -> Result<Self, SampleError> {
        // Everything that can fail happens before any state changes.
        let ([north, east, measured_down], acc_length, mag_length) =
            earth_axes_and_lengths(acc, mag)?;
        // Squares of absurd (finite) readings would overflow inside the filters and gates.
        if acc_length > MAX_ACCELERATION {
            return Err(SampleError::OutOfRange(Sensor::Accelerometer));
        }
        if mag_length > MAX_FIELD {
            return Err(SampleError::OutOfRange(Sensor::Magnetometer));
        }
        // The gates' own checks (`AccelerationGate::update`, `MagneticGate::update`) hold here:
        // `earth_axes_and_lengths` has rejected non-finite and (near-)zero vectors.
        // |B| and the dip as `MagneticGate::update` measures them; the dip as atan2 of the
        // vertical and horizontal components (the same angle as its asin of the vertical
        // fraction, better conditioned near ±90°, and needed for `R` anyway).
        let vertical = mag.dot(measured_down);
        let horizontal = (mag - measured_down * vertical).length().max(1e-6);
        let strength = mag_length;
        let dip = atan2(vertical, horizontal);
        let heading = atan2(east.x, north.x);
        let tan_dip = vertical / horizontal;
        let dx = measured_down.x;
        let cos2_pitch = (1.0 - dx * dx).max(MIN_COS_PITCH * MIN_COS_PITCH);
        let tan2_pitch = dx * dx / cos2_pitch;
        let sigma_mag = settings.magnetometer_noise;
        Ok(Self {
            down: measured_down,
            acc_length,
            strength,
            dip,
            heading,
            field_term: sigma_mag * sigma_mag / (horizontal * horizontal),
            geometry: tan_dip * tan_dip + tan2_pitch,
            strength_term: sigma_mag * sigma_mag / (strength * strength),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    /// A deterministic pseudo-noise in ±2° (no rand in the core's unit tests).
    fn noise(k: u32) -> f32 {
        let x = k.wrapping_mul(2_654_435_761).rotate_left(13) as f32 / u32::MAX as f32;
        (x - 0.5) * 4f32.to_radians()
    }

    /// The circular innovation makes the heading filter exactly invariant under a rotation of
    /// all measurements: 359° → 1° is handled precisely like 179° → 181°.
    /// A long hold (no magnetometer: the rate and the detector decay geometrically) ends with
    /// both exactly zero, not in the subnormal range, where x86 arithmetic is slow (BROAD
    /// trial 10 holds for two minutes).
    #[test]
    fn a_long_hold_decays_the_rate_to_zero_not_to_subnormal_values() {
        let dt = 1.0 / 285.7;
        let r = 1e-4;
        let mut filter = HeadingFilter::new(dt, 1.0, r, [1e-5, 10.0], 1.0, 0.5);
        // A turn at 0.3 rad/s, then 150 s without measurements.
        for k in 1..300 {
            filter.step(Some((wrap_2pi(1.0 + 0.3 * k as f32 * dt), r)), [0.0; 2]);
        }
        assert!(filter.x[1] > 0.1 && filter.detector != 0.0);
        for k in 0..(150.0 / dt) as u32 {
            filter.step(None, [0.0; 2]);
            for v in [filter.x[1], filter.detector] {
                assert!(v == 0.0 || v.is_normal(), "step {k}: {v:e}");
            }
        }
        assert_eq!((filter.x[1], filter.detector), (0.0, 0.0));
    }

    #[test]
    fn heading_filter_is_invariant_under_a_shift_of_180_degrees() {
        let q = [1e-5, 10.0];
        let truth = |k: u32| -> f32 {
            // Hold at −1°, cross north at 1°/s, hold at +1°, back; and a fast 90° turn.
            let t = k as f32 * 0.02;
            let deg = match t {
                t if t < 2.0 => -1.0,
                t if t < 4.0 => -1.0 + (t - 2.0),
                t if t < 6.0 => 1.0,
                t if t < 8.0 => 1.0 - (t - 6.0),
                t if t < 10.0 => -1.0,
                t if t < 11.0 => -1.0 + 90.0 * (t - 10.0),
                _ => 89.0,
            };
            deg.to_radians()
        };
        let r = (1.5f32.to_radians()).powi(2);
        let mut a = HeadingFilter::new(0.02, wrap_2pi(truth(0) + noise(0)), r, q, 1.0, 0.5);
        let mut b = HeadingFilter::new(0.02, wrap_2pi(truth(0) + noise(0) + PI), r, q, 1.0, 0.5);
        let mut worst = 0.0f32;
        for k in 1..700 {
            let z = truth(k) + noise(k);
            a.step(Some((wrap_2pi(z), r)), [0.0; 2]);
            b.step(Some((wrap_2pi(z + PI), r)), [0.0; 2]);
            let (ha, va, ra) = a.estimate();
            let (hb, vb, rb) = b.estimate();
            assert!((0.0..core::f32::consts::TAU).contains(&ha));
            worst = worst.max(angle_diff(hb, ha + PI).abs());
            assert!((va - vb).abs() <= 1e-4 * va && (ra - rb).abs() < 1e-3);
            // And it follows: no excursion anywhere near the crossings.
            if k > 100 && !(500..560).contains(&k) {
                assert!(angle_diff(ha, truth(k)).abs() < 2f32.to_radians(), "k {k}");
            }
        }
        // f32 rounding of angles near 0 vs near π only.
        assert!(worst < 1e-4, "{worst}");
    }

    /// A deterministic, roughly Gaussian pseudo-noise of unit σ (Irwin–Hall, 12 uniforms).
    fn gaussian(state: &mut u32) -> f32 {
        let mut sum = 0.0;
        for _ in 0..12 {
            *state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            sum += (*state >> 8) as f32 / (1u32 << 24) as f32;
        }
        sum - 6.0
    }

    /// The squared levels decide as the square roots did: each bound is the largest f32 whose
    /// test is false (its next float's is true), which, the rounded functions being monotone,
    /// decides every input; spot checks over the whole range and the special values.
    #[test]
    fn squared_levels_decide_as_the_square_roots() {
        let next_up = |x: f32| f32::from_bits(x.to_bits() + 1);
        type Test = fn(f32) -> bool;
        let tests: [(Test, f32); 3] = [
            (
                |x| libm::sqrtf(x) > FIELD_CHANGE_THRESHOLD,
                FIELD_CHANGE_THRESHOLD_SQUARED,
            ),
            (
                |x| libm::sqrtf(x) > FIELD_CHANGE_DOUBT,
                FIELD_CHANGE_DOUBT_SQUARED,
            ),
            (
                |x| libm::sqrtf(x) * core::f32::consts::FRAC_1_SQRT_2 > MANOEUVRE_THRESHOLD,
                TILT_DETECTOR_SQUARED,
            ),
        ];
        for (original, bound) in tests {
            assert!(!original(bound) && original(next_up(bound)));
            let mut x = bound;
            for _ in 0..1000 {
                x = f32::from_bits(x.to_bits() - 1);
            }
            // Around the bound, then every 4099th float of [0, ∞].
            let near = (0..2001).map(|k| f32::from_bits(x.to_bits() + k));
            let wide = (0..f32::INFINITY.to_bits())
                .step_by(4099)
                .map(f32::from_bits);
            let special = [0.0, -0.0, f32::MIN_POSITIVE, f32::INFINITY, f32::NAN];
            for x in near.chain(wide).chain(special) {
                assert_eq!(original(x), x > bound, "{x:e}");
            }
        }
    }

    /// The cached young step gives the same statistics and state, bit for bit, as computing
    /// every step (through start-up, holds with a settle per sample, and recovery), and it is
    /// used: while the hold goes on its input repeats.
    #[test]
    fn the_young_step_cache_changes_nothing() {
        let sigma = [0.5, 0.011];
        let mut state = 5u32;
        let mut cached = FieldChange::new(0.0035);
        let mut fresh = cached;
        let mut cache = None;
        let mut hits = 0;
        for k in 0..6000 {
            let v = [
                50.0 + sigma[0] * gaussian(&mut state),
                1.15 + sigma[1] * gaussian(&mut state),
            ];
            let before = cache;
            let a = cached.update_squared(v, sigma, &mut cache);
            let b = fresh.update_squared(v, sigma, &mut None);
            if before.is_some() && before == cache && !cached.steady {
                hits += 1;
            }
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "sample {k}");
            // Held (settled every sample) for 300 samples out of every 1000.
            if k % 1000 >= 700 {
                cached.settle();
                fresh.settle();
            }
            assert_eq!(cached, fresh, "sample {k}");
        }
        assert!(hits > 1000, "{hits} cache hits");
    }

    /// The field-change statistic is normalised (≈ χ with 2 degrees of freedom under white
    /// noise), rarely crosses its threshold on noise alone, sees a 0.2 s ramp of 4σ in |B| within
    /// the ramp and forgets a steady offset.
    #[test]
    fn field_change_is_normalised_and_sees_a_ramp_but_not_an_offset() {
        let dt = 0.02;
        let sigma = [0.5, 0.011];
        let mut fc = FieldChange::new(dt);
        let mut state = 7u32;
        let (mut mean_square, mut over, n) = ([0.0f32; 2], 0, 20_000);
        let noise = |state: &mut u32| {
            [
                50.0 + sigma[0] * gaussian(state),
                1.15 + sigma[1] * gaussian(state),
            ]
        };
        fc.update(noise(&mut state), sigma);
        for _ in 0..n {
            let z = fc.update(noise(&mut state), sigma);
            for i in 0..2 {
                mean_square[i] += z[i] * z[i] / n as f32;
            }
            if z[0].max(z[1]) > FIELD_CHANGE_THRESHOLD {
                over += 1;
            }
        }
        for m in mean_square {
            assert!((m - 2.0).abs() < 0.3, "E[χ²] {m}, expected 2");
        }
        let rate = over as f32 / n as f32;
        assert!(rate < 0.03, "false alarms in {rate}");

        // |B| ramps down by 2 µT (4σ) over 0.2 s (10 samples).
        let mut seen = None;
        for k in 1..=10 {
            let mut v = noise(&mut state);
            v[0] -= 0.2 * k as f32;
            let z = fc.update(v, sigma);
            if seen.is_none() && z[0].max(z[1]) > FIELD_CHANGE_THRESHOLD {
                seen = Some(k);
            }
        }
        assert!(seen.is_some(), "ramp not seen within the ramp");
        // The new field stays: from 4 s on it is (about) as quiet as white noise.
        let mut late_over = 0;
        for k in 0..500 {
            let mut v = noise(&mut state);
            v[0] -= 2.0;
            let z = fc.update(v, sigma);
            if z[0].max(z[1]) > FIELD_CHANGE_THRESHOLD && k >= 200 {
                late_over += 1;
            }
        }
        let late_rate = late_over as f32 / 300.0;
        assert!(late_rate < 2.0 * rate + 0.01, "{late_rate} vs {rate}");
    }

    /// From the first sample on (a young baseline) and right after a settle, the field-change
    /// statistic is as normalised as in its steady state: over many fresh starts, the first
    /// second (50 samples) has E[χ²] ≈ 2 and few false alarms.
    #[test]
    fn field_change_is_normalised_from_the_first_sample() {
        let dt = 0.02;
        let sigma = [0.5, 0.011];
        let mut state = 11u32;
        let (mut sum, mut over, mut n) = (0.0f32, 0u32, 0u32);
        let (mut settled_sum, mut settled_n) = (0.0f32, 0u32);
        for _ in 0..1000 {
            let mut fc = FieldChange::new(dt);
            let draw = |state: &mut u32| {
                [
                    50.0 + sigma[0] * gaussian(state),
                    1.15 + sigma[1] * gaussian(state),
                ]
            };
            fc.update(draw(&mut state), sigma);
            for _ in 0..50 {
                let z = fc.update(draw(&mut state), sigma);
                sum += z[0] * z[0] + z[1] * z[1];
                n += 2;
                if z[0].max(z[1]) > FIELD_CHANGE_THRESHOLD {
                    over += 1;
                }
            }
            // The gate held the heading for a while (the field sat 3 µT lower); it is over.
            for _ in 0..20 {
                let mut v = draw(&mut state);
                v[0] -= 3.0;
                fc.update(v, sigma);
                fc.settle();
            }
            for _ in 0..50 {
                let mut v = draw(&mut state);
                v[0] -= 3.0;
                let z = fc.update(v, sigma);
                settled_sum += z[0] * z[0] + z[1] * z[1];
                settled_n += 2;
            }
        }
        let mean_square = sum / n as f32;
        let rate = over as f32 / (n / 2) as f32;
        let settled = settled_sum / settled_n as f32;
        std::println!(
            "first second: E[χ²] {mean_square:.2}, alarms {:.2} %; after a settle: E[χ²] \
             {settled:.2}",
            100.0 * rate
        );
        assert!(
            (mean_square - 2.0).abs() < 0.3,
            "first second: E[χ²] {mean_square}"
        );
        assert!(rate < 0.03, "first second: false alarms in {rate}");
        assert!(
            (settled - 2.0).abs() < 0.3,
            "after a settle: E[χ²] {settled}"
        );
    }

    /// The composed quaternion is the one `EulerAngles::to_quat` gives (to f32 rounding), also
    /// upside down and at pitch ±90°.
    #[test]
    fn composed_orientation_matches_euler_angles() {
        use crate::conventions::EulerAngles;
        for frame in [Frame::Ned, Frame::Enu] {
            let mut compass = ECompass::new(ECompassSettings::new(50.0, frame));
            let mut state = 5u32;
            for _ in 0..5000 {
                let mut draw = |scale: f32| {
                    state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    ((state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * scale
                };
                let euler = EulerAngles {
                    roll: draw(PI),
                    pitch: draw(FRAC_PI_2),
                    yaw: wrap_2pi(draw(PI)),
                };
                let q = euler.to_quat(frame);
                let acc = q.inverse() * frame.gravity_specific_force();
                let mag = q.inverse() * crate::conventions::EarthField::default().vector(frame);
                compass.reset();
                let out = compass.update(acc, mag).unwrap();
                let expected = EulerAngles {
                    roll: out.roll(),
                    pitch: out.pitch(),
                    yaw: out.heading,
                }
                .to_quat(frame);
                assert!(
                    out.orientation.dot(expected).abs() > 1.0 - 1e-6,
                    "{euler:?}"
                );
                assert!((out.orientation.length() - 1.0).abs() < 1e-6);
                assert!(out.orientation.dot(q).abs() > 1.0 - 1e-5, "{euler:?}");
            }
        }
    }

    /// A rejected sample is undone from a `Checkpoint` unless `Filters::needs_whole_copy` said
    /// a whole copy was needed: on turns from rest, magnets that fade in just after a turn
    /// started (the field-change test's undo) and magnets the gate catches (its roll-back), the
    /// checkpoint restores every other step exactly, and the roll-backs it does not cover happen.
    #[test]
    fn a_checkpoint_restores_every_step() {
        use crate::conventions::{EarthField, EulerAngles};
        let frame = Frame::Ned;
        let field = EarthField::default().vector(frame);
        let (mut plain, mut whole, mut undone_by_field, mut undone_by_gate) = (0, 0, 0, 0);
        for (offset, magnet) in (0..12).flat_map(|k| [(k, 4.0), (k, 12.0), (k, 40.0)]) {
            let mut compass = ECompass::new(ECompassSettings::new(50.0, frame));
            let mut state = 3 + offset as u32;
            for k in 0..400 {
                let t = k as f32 * 0.02;
                // At rest for 3 s, then a 90°/s turn for 1 s.
                let yaw = 0.5 + FRAC_PI_2 * (t - 3.0).clamp(0.0, 1.0);
                let q = EulerAngles {
                    roll: 0.1,
                    pitch: -0.2,
                    yaw,
                }
                .to_quat(frame);
                // A magnet fading in over 0.1 s, `offset` samples after the turn began.
                let onset = 3.0 + offset as f32 * 0.02;
                let ramp = ((t - onset) / 0.1).clamp(0.0, 1.0);
                let bump = Vec3::new(0.3, 0.5, 0.8) * (magnet * ramp);
                let mut noise = || 0.3 * gaussian(&mut state);
                let mag = q.inverse() * (field + bump) + Vec3::new(noise(), noise(), noise());
                let acc = q.inverse() * frame.gravity_specific_force()
                    + Vec3::new(noise(), noise(), noise()) * 0.1;
                let before = compass.clone();
                compass.update(acc, mag).unwrap();
                let (Some(old), Some(new)) = (before.heading.filters, compass.heading.filters)
                else {
                    continue;
                };
                let onset = compass.heading.magnetic_gate.is_disturbed()
                    && !before.heading.magnetic_gate.is_disturbed();
                if old.needs_whole_copy(onset) {
                    whole += 1;
                    let rewritten = (0..HISTORY)
                        .filter(|&i| old.heading.past[i] != new.heading.past[i])
                        .count();
                    if rewritten > 1 {
                        if onset {
                            undone_by_gate += 1;
                        } else {
                            undone_by_field += 1;
                        }
                    }
                } else {
                    plain += 1;
                    let mut restored = new;
                    restored.restore(&old.checkpoint());
                    assert_eq!(
                        restored, old,
                        "offset {offset}, magnet {magnet}, sample {k}"
                    );
                }
            }
        }
        assert!(plain > 10 * whole, "{plain} plain, {whole} whole");
        assert!(
            undone_by_field > 0 && undone_by_gate > 0,
            "{undone_by_field} {undone_by_gate}"
        );
    }

    /// `update_batch` gives what the `update` loop gives, row for row, and the same final state:
    /// with valid and invalid rows mixed in, and with an absurd magnetometer noise (10³⁰ µT)
    /// that makes the filter's variance overflow, so that the defensive check rejects samples
    /// inside blocks and the batch must undo and redo them.
    #[test]
    fn update_batch_and_its_stages_are_the_update_loop() {
        use crate::conventions::{EarthField, EulerAngles};
        use std::{vec, vec::Vec};
        let frame = Frame::Enu;
        let n = 200;
        let mut state = 9u32;
        let (mut acc, mut mag) = (Vec::new(), Vec::new());
        for k in 0..n {
            let q = EulerAngles {
                roll: 0.2,
                pitch: 0.1,
                yaw: 0.03 * k as f32,
            }
            .to_quat(frame);
            let mut noise = || 0.2 * gaussian(&mut state);
            acc.push(q.inverse() * frame.gravity_specific_force() + Vec3::splat(0.1 * noise()));
            mag.push(q.inverse() * EarthField::default().vector(frame) + Vec3::splat(noise()));
        }
        mag[3] = Vec3::ZERO;
        acc[40] = Vec3::NAN;
        mag[41] = Vec3::new(f32::INFINITY, 0.0, 0.0);
        acc[77] = Vec3::splat(1e30);
        for noise in [0.5, 1e30] {
            let settings = ECompassSettings {
                magnetometer_noise: noise,
                ..ECompassSettings::new(50.0, frame)
            };
            let mut one_by_one = ECompass::new(settings);
            let mut batched = ECompass::new(settings);
            let mut results = vec![Err(SampleError::FieldAlongGravity); n];
            assert_eq!(batched.update_batch(&acc, &mag, &mut results), n);
            // The stages as a pipeline would run them, in uneven chunks.
            let mut staged = ECompass::new(settings);
            let mut staged_results = vec![Err(SampleError::FieldAlongGravity); n];
            let (mut filter, mut finish) = staged.stages();
            let mut start = 0;
            for len in [7, 33, 64, 1, 95] {
                let rows = start..start + len;
                let mut measured = vec![MeasuredSample::EMPTY; len];
                let mut filtered = vec![FilteredSample::EMPTY; len];
                filter.settings().measure_batch(
                    &acc[rows.clone()],
                    &mag[rows.clone()],
                    &mut measured,
                );
                assert_eq!(filter.filter_batch(&measured, &mut filtered), len);
                finish.finish_batch(&measured, &filtered, &mut staged_results[rows]);
                start += len;
            }
            assert_eq!(start, n);
            assert_eq!(staged_results, results, "noise {noise}");
            assert_eq!(staged, batched, "noise {noise}");
            let mut rejected_by_check = 0;
            for (i, (a, m)) in acc.iter().zip(&mag).enumerate() {
                let expected = one_by_one.update(*a, *m);
                assert_eq!(expected, results[i], "noise {noise}, row {i}");
                if expected == Err(SampleError::NotFinite(Sensor::Magnetometer))
                    && a.is_finite()
                    && m.is_finite()
                {
                    rejected_by_check += 1;
                }
            }
            assert_eq!(one_by_one, batched, "noise {noise}");
            // The absurd noise does reach the defensive check; the sane one never.
            assert_eq!(rejected_by_check > 0, noise > 1.0, "noise {noise}");
        }
    }

    /// The composed quaternion does not depend on the length of the down vector: unit and the
    /// same for `d` and `d · 0.7`, `d · 1.3` — level, tilted, upside down and within 0.001° of
    /// pitch ±90°.
    #[test]
    fn composed_orientation_is_unit_for_any_length_of_down() {
        let mut state = 21u32;
        for k in 0..20_000 {
            let mut draw = || {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
            };
            let d = match k % 4 {
                0 => Vec3::new(draw(), draw(), draw()),
                1 => Vec3::new(draw() * 1e-3, draw(), -1.0),
                2 => Vec3::new(1.0, draw() * 2e-5, draw() * 2e-5),
                _ => Vec3::new(-1.0, draw() * 1e-8, draw() * 1e-8),
            };
            let Some(d) = normalized(d) else { continue };
            let heading = (draw() + 1.0) * PI;
            let q = compose_orientation(d, heading, Frame::Ned);
            assert!((q.length() - 1.0).abs() < 1e-6, "{d:?}");
            for scale in [0.7, 1.3] {
                let scaled = compose_orientation(d * scale, heading, Frame::Ned);
                assert!((scaled.length() - 1.0).abs() < 1e-6, "{d:?} {scale}");
                assert!(scaled.dot(q).abs() > 1.0 - 1e-6, "{d:?} {scale}");
            }
        }
    }

    /// Four samples in SIMD lanes give `Measurement::new`'s results bit for bit, errors
    /// included: random attitudes and fields, and lanes with zero, tiny, huge, infinite and NaN
    /// components, fields along gravity and a vertical x axis (where the arctangent needs libm).
    #[test]
    fn four_lanes_measure_like_one() {
        use std::format;
        let settings = ECompassSettings::default();
        let mut state = 17u32;
        let mut draw = |scale: f32| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * scale
        };
        let special = [
            Vec3::ZERO,
            Vec3::new(0.0, 0.0, 9.8),
            Vec3::new(1e-30, 0.0, 0.0),
            Vec3::new(2e5, 0.0, 0.0),
            Vec3::new(f32::INFINITY, 1.0, 0.0),
            Vec3::new(0.0, f32::NAN, 1.0),
            Vec3::new(9.8, 0.0, 0.0),
            Vec3::new(-0.0, 1.17e-38, -2.6e-23),
        ];
        let mut lanes_checked = 0;
        for k in 0..20_000 {
            let mut pick = |k: usize, scale: f32| {
                if k.is_multiple_of(7) {
                    special[(k / 7) % special.len()]
                } else {
                    Vec3::new(draw(scale), draw(scale), draw(scale))
                }
            };
            let acc: [Vec3; 4] = core::array::from_fn(|i| pick(k * 4 + i, 12.0));
            let mag: [Vec3; 4] = core::array::from_fn(|i| {
                if (k + i).is_multiple_of(11) {
                    acc[i] * 3.0 // along gravity
                } else {
                    pick(k * 4 + i + 3, 60.0)
                }
            });
            let mut out = [MeasuredSample::EMPTY; 4];
            measure4(&settings, &acc, &mag, &mut out);
            for i in 0..4 {
                let one = Measurement::new(&settings, acc[i], mag[i]);
                assert_eq!(
                    format!("{:?}", out[i].0),
                    format!("{one:?}"),
                    "{:?} {:?}",
                    acc[i],
                    mag[i]
                );
                lanes_checked += 1;
            }
        }
        assert_eq!(lanes_checked, 80_000);
    }

    /// Four quaternions in SIMD lanes are `compose_orientation`'s bit for bit, in both frames:
    /// random down vectors (not quite unit), pitch ±90°, upside down, and headings outside
    /// [0, 2π) whose half needs libm.
    #[test]
    fn four_lanes_compose_like_one() {
        use std::format;
        let mut state = 29u32;
        let mut draw = |scale: f32| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * scale
        };
        for frame in [Frame::Ned, Frame::Enu] {
            for k in 0..20_000 {
                let mut four: [ECompassOutput; 4] = core::array::from_fn(|i| {
                    let down = match (k + i) % 5 {
                        0 => Vec3::new(1.0, draw(1e-7), draw(1e-7)),
                        1 => Vec3::new(draw(0.1), draw(0.1), -1.0),
                        _ => Vec3::new(draw(1.0), draw(1.0), draw(1.0)),
                    };
                    let heading = if (k + i).is_multiple_of(13) {
                        draw(20.0)
                    } else {
                        (draw(1.0) + 1.0) * PI
                    };
                    ECompassOutput {
                        orientation: Quat::IDENTITY,
                        heading,
                        heading_sigma: 0.0,
                        turn_rate: 0.0,
                        magnetic_disturbance: false,
                        accelerating: false,
                        down: down * (1.0 + draw(1e-6)),
                    }
                });
                let expected = four.map(|o| compose_orientation(o.down, o.heading, frame));
                let [a, b, c, d] = &mut four;
                compose4([a, b, c, d], frame);
                for (o, e) in four.iter().zip(expected) {
                    assert_eq!(format!("{:?}", o.orientation), format!("{e:?}"), "{o:?}");
                }
            }
        }
    }

    #[test]
    fn settings_out_of_range_are_repaired_not_fatal() {
        let s = ECompassSettings {
            sample_rate: f32::NAN,
            magnetometer_noise: -0.4,
            turn_onset_time: 0.0,
            ..ECompassSettings::default()
        };
        let e = ECompass::new(s);
        assert_eq!(e.settings().sample_rate, 50.0);
        assert_eq!(e.settings().magnetometer_noise, 0.4);
        assert_eq!(e.settings().turn_onset_time, 0.25);
    }
}
