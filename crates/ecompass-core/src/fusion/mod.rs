//! Gyro-aided orientation: an error-state EKF and a USQUE-style UKF that estimate the orientation
//! and the gyroscope bias from gyroscope, accelerometer and (optionally) magnetometer.
//!
//! Both filters share one process model and one set of measurement models and policies
//! ([`models`]), written once:
//!
//! * gyro integration, with a process noise from the gyro's noise density, its scale error times
//!   the turn rate, and its bias random walk;
//! * the accelerometer as a measurement of the gravity direction, after a low-pass filter in a
//!   quasi-inertial frame ([`models::GravityFilter`], the idea of VQF) that averages linear
//!   acceleration out; down-weighted by the deviation of its `|a|` from g, skipped beyond
//!   [`FusionSettings::acc_rejection`]; it never turns the heading;
//! * the magnetometer as a *heading-only* measurement (its gain on roll and pitch is zero, so a
//!   magnet cannot tilt the estimate), gated by field strength and dip with hold, recovery and
//!   re-learning (the crate's shared [`MagneticGate`](crate::gating::MagneticGate)) and by its
//!   heading innovation;
//! * rest detection ([`rest`]) that turns "the device is still" into a measurement of the bias;
//! * initialisation from one accelerometer (+ magnetometer) sample; a 6-D mode when no
//!   magnetometer sample is given (the heading σ then says the heading is unknown); NED and ENU;
//! * recovery from a lost attitude: a shock (| |a| − g | beyond
//!   [`FusionSettings::shock_threshold`]) widens the attitude covariance by the gyro's whole
//!   rotation; after a burst of shocks with fast rotation (saturated readings) the filter
//!   re-initialises from the next still sample (keeping the gyro bias and the magnetic
//!   reference; the heading from the first field the gate accepts).
//!
//! Disturbances (linear acceleration, magnetic anomalies, the scale error) are not white: the
//! settings give their RMS and a correlation time, and the filters weigh `N` correlated samples
//! as what they are worth ([`FusionSettings::disturbance_time`]). The behaviour therefore does
//! not change with the sample rate.
//!
//! The state is the orientation `q` (body → earth) and the gyro bias `b` (body frame, rad/s). The
//! 6-state error is `[δθ, δb]` with `q_true = exp(δθ) ⊗ q` (the attitude error in the **earth**
//! frame): its vertical component is the heading error and its horizontal components the
//! inclination error, so the reported σ come straight from the covariance.
//!
//! ```
//! use ecompass_core::conventions::{specific_force_at_rest, EarthField, EulerAngles, Frame};
//! use ecompass_core::fusion::{Ekf, FusionSettings};
//! use glam::Vec3;
//!
//! let frame = Frame::Ned;
//! let mut ekf = Ekf::new(FusionSettings::new(100.0, frame));
//! // A resting device, heading 30°, whose gyroscope has a 0.5 °/s bias on z.
//! let q = EulerAngles { roll: 0.0, pitch: 0.0, yaw: 30f32.to_radians() }.to_quat(frame);
//! let acc = specific_force_at_rest(q, frame);
//! let mag = q.inverse() * EarthField::default().vector(frame);
//! let gyr = Vec3::new(0.0, 0.0, 0.5f32.to_radians());
//! for _ in 0..1000 {
//!     ekf.update(gyr, acc, Some(mag)).unwrap();
//! }
//! let estimate = ekf.estimate();
//! assert!(estimate.rest);
//! assert!((estimate.euler().yaw.to_degrees() - 30.0).abs() < 0.5);
//! assert!((estimate.gyro_bias.z.to_degrees() - 0.5).abs() < 0.05);
//! // A non-finite sample is rejected and changes nothing.
//! assert!(ekf.update(Vec3::NAN, acc, Some(mag)).is_err());
//! assert_eq!(ekf.estimate(), estimate);
//! ```
use crate::conventions::{EulerAngles, Frame};
use crate::gating::MagneticGateSettings;
use crate::rest::RestSettings;
use glam::{Quat, Vec3};

pub mod ekf;
mod error;
pub mod filter;
pub mod latency;
pub mod models;
/// Rest detection (the crate's shared [`crate::rest`]).
pub use crate::rest;
pub mod ukf;

pub use ekf::Ekf;
pub use error::FusionError;
pub use filter::{Filter, Kernel};
pub use ukf::Ukf;

const DEG: f32 = core::f32::consts::PI / 180.0;

/// Settings of both filters. Every field is a physical quantity of the sensors or of the motion;
/// [`FusionSettings::new`] gives defaults for a consumer-grade MEMS IMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusionSettings {
    /// Sample rate of the fused samples, Hz.
    pub sample_rate: f32,
    /// Earth and body frame of inputs and outputs.
    pub frame: Frame,
    /// Gyroscope angle random walk (white-noise density), rad/s/√Hz. MEMS gyros: 0.004–0.015 °/s/√Hz.
    pub gyro_noise_density: f32,
    /// Gyroscope rate error that grows with the turn rate (scale factor, misalignment and
    /// g-sensitivity together), dimensionless fraction of `|ω|`. Modelled as extra attitude
    /// process noise while the device turns, correlated over
    /// [`disturbance_time`](Self::disturbance_time).
    pub gyro_scale_error: f32,
    /// Tilt rate error of fast turns, per (rad/s)² of turn rate, s/rad: the gyro errors that
    /// grow faster than the turn rate (cross-axis and scale non-linearity, g×ω, a rate that
    /// changes within a sample), as a process noise of roll and pitch only, `(c·|ω|²)²`
    /// correlated over [`disturbance_time`](Self::disturbance_time). Slow turns (a hand-held
    /// walk, a turning table) leave the tilt to the gyro and a sustained linear acceleration
    /// cannot tilt it; in fast turns (hundreds of °/s) the accelerometer keeps its pull on the
    /// tilt, as a complementary filter's fixed time constant does. Default 0.02 s/rad (a 2 %
    /// rate error at 1 rad/s, 10 % at 5 rad/s); chosen on real data, leave-one-trial-out.
    pub turn_tilt_error: f32,
    /// Upper bound of the fraction `c·|ω|` of [`turn_tilt_error`](Self::turn_tilt_error): the
    /// tilt rate error is at most this fraction of the turn rate. Default 0.1.
    pub turn_tilt_error_max: f32,
    /// Gyroscope bias random walk (bias stability), rad/s/√s. Default 0.005 °/s/√s: the
    /// zero-rate offset of a consumer MEMS gyro follows its temperature (0.01–0.05 °/s per K),
    /// so it wanders by hundredths of °/s per minute, not thousandths.
    pub gyro_bias_random_walk: f32,
    /// Standard deviation of the gyroscope bias before anything is learnt, rad/s: the spread of
    /// the turn-on zero-rate offset of the gyro type (default 3 °/s, consumer MEMS).
    pub gyro_bias_sigma: f32,
    /// Accelerometer white noise, standard deviation of one sample, m/s².
    pub acc_noise: f32,
    /// Linear acceleration left after the low-pass filter (a velocity change over the filter
    /// time), m/s² (RMS): extra measurement noise of the gravity direction, correlated over
    /// [`acc_filter_time`](Self::acc_filter_time). An upper bound: the filters use the smaller
    /// linear acceleration that kept its direction over the recent
    /// [`disturbance_time`](Self::disturbance_time) (oscillations such as walking steps average
    /// out behind the low-pass and leave nothing).
    pub linear_acceleration_allowance: f32,
    /// Time constant of the low-pass filter of the specific force in a quasi-inertial frame, s
    /// (see [`models::GravityFilter`]): linear accelerations shorter than this average out.
    /// Shorter while the gyro bias is still unknown (start-up without a rest): the frame is
    /// carried by the bias-corrected gyro, so the output lags gravity by the bias's σ times the
    /// filter time, while a shorter filter leaves more linear acceleration behind; the filters
    /// then average over the time at which the two together are least (the linear acceleration
    /// being the accelerometer's noise and the sustained linear acceleration seen recently).
    pub acc_filter_time: f32,
    /// Deviation of the filtered `|a|` from g, m/s², above which the accelerometer sample is not used at all.
    pub acc_rejection: f32,
    /// Magnetometer white noise, standard deviation of one sample, µT.
    pub mag_noise: f32,
    /// How much older a magnetometer sample is than the gyroscope sample it comes with, s
    /// (its latency: half the magnetometer's output period when it is read faster and held,
    /// plus its internal filtering). The filters turn the reading forward by the gyro's rate
    /// over that time; at 450 °/s, 7 ms of lag is a 3° heading error pulling against the gyro.
    /// Default 0 (samples taken together); set it for a magnetometer slower than the gyro.
    pub mag_delay: f32,
    /// Learning of the magnetometer's latency from the data ([`models::MagDelayLearning`]): the
    /// delay the filters use starts at [`mag_delay`](Self::mag_delay) and follows what the heading
    /// residuals in fast turns show.
    pub mag_delay_learning: models::MagDelayLearning,
    /// Typical residual magnetic error after calibration (small anomalies, soft iron left over),
    /// µT (RMS): extra measurement noise of the heading, correlated over
    /// [`disturbance_time`](Self::disturbance_time). An upper bound: the filters use the recent
    /// field-strength error against the magnetic gate's reference (×√2 for the direction error
    /// it cannot see) when that is smaller; the full value while the gate is still learning.
    pub mag_disturbance_allowance: f32,
    /// Correlation time of the disturbances, s: how long a linear acceleration, a magnetic anomaly
    /// or a gyro scale error keeps its direction. A disturbance of RMS σ and correlation time τ
    /// weighs like white noise of density `σ·√(2τ)`, so `N` samples within τ do not count as `N`
    /// independent measurements (and the filter behaves the same at any sample rate).
    pub disturbance_time: f32,
    /// Magnetic declination, rad, east positive: with it the heading is true, without it magnetic.
    pub declination: f32,
    /// Magnetic disturbance gate: field strength and dip tolerances, learning, recovery and
    /// re-learning times (the shared [`MagneticGateSettings`]; its `relearn_time` also ends a
    /// rejection by the heading innovation gate).
    pub mag_gate: MagneticGateSettings,
    /// Heading innovation, in standard deviations of its real spread (heading σ, magnetometer noise
    /// and disturbance allowance), above which a magnetometer sample is treated as disturbed
    /// even if its norm and dip look right.
    pub heading_gate: f32,
    /// Rest detection (the shared [`RestSettings`]): here the bias is being learnt, so the
    /// low-pass rate less the bias estimate must stay within the gyro deviation.
    pub rest: RestSettings,
    /// Standard deviation of the angular rate of a device "at rest" (tremor, vibration of the
    /// table), rad/s, per sample: the noise of the zero-rate measurement of the gyro bias on top of
    /// the gyro's own noise.
    pub rest_rate_allowance: f32,
    /// Standard deviation of roll and pitch right after initialisation from one sample, rad.
    pub initial_tilt_sigma: f32,
    /// Standard deviation of the heading right after initialisation from one sample, rad.
    pub initial_heading_sigma: f32,
    /// Deviation of |a| from g, m/s², beyond which a sample counts as a shock or a saturated
    /// reading: the gyro may then be as wrong as its whole reading, so the attitude variance
    /// grows by the sample's rotation `(|ω|·dt)²`. Default 30 m/s² (≈ 3 g).
    pub shock_threshold: f32,
}

impl FusionSettings {
    /// Defaults for a consumer MEMS IMU sampled at `sample_rate` Hz in `frame`.
    pub fn new(sample_rate: f32, frame: Frame) -> Self {
        Self {
            sample_rate,
            frame,
            gyro_noise_density: 0.01 * DEG,
            gyro_scale_error: 0.005,
            turn_tilt_error: 0.02,
            turn_tilt_error_max: 0.1,
            // Near the simulator's typical MEMS gyro (1e-4 rad/s/√s = 0.0057 °/s/√s) and the
            // value leave-one-trial-out chooses on BROAD (BENCHMARKS.md, issue 16); at 0.001 the
            // bias estimate lagged the drift, and the tilt with it.
            gyro_bias_random_walk: 0.005 * DEG,
            // Consumer MEMS gyros specify a zero-rate offset of ±1–3 °/s (some ±5) at turn-on:
            // 1 °/s was a typical device, not the spread of the population. A prior that is too
            // tight makes the bias covariance shrink on the first seconds' (weak) evidence and
            // then learn a larger bias only slowly in motion (with no rest to measure it).
            gyro_bias_sigma: 2.0 * DEG,
            acc_noise: 0.05,
            linear_acceleration_allowance: 0.5,
            acc_filter_time: 3.0,
            acc_rejection: 3.0,
            mag_noise: 0.5,
            mag_delay: 0.0,
            mag_delay_learning: models::MagDelayLearning::default(),
            mag_disturbance_allowance: 3.0,
            disturbance_time: 1.0,
            declination: 0.0,
            // 10 % of a 50 µT field: wider than the gyro-less eCompass's 2.5 µT, because here the
            // gyro carries the heading, the disturbance allowance down-weights a bent field and
            // the heading innovation gate catches what turns it.
            mag_gate: MagneticGateSettings {
                field_strength_tolerance: 5.0,
                ..MagneticGateSettings::default()
            },
            heading_gate: 3.0,
            rest: RestSettings {
                gyro_deviation: 2.0 * DEG,
                acc_deviation: 0.5,
                max_rate: 2.0 * DEG,
                filter_time: 0.5,
                min_rest_time: 1.5,
            },
            rest_rate_allowance: 0.02 * DEG,
            initial_tilt_sigma: 5.0 * DEG,
            initial_heading_sigma: 15.0 * DEG,
            shock_threshold: 30.0,
        }
    }

    /// Sample period, s.
    pub fn dt(&self) -> f32 {
        1.0 / self.sample_rate
    }

    /// Whether every field is finite and every noise is non-negative (the rate positive).
    pub fn is_valid(&self) -> bool {
        let values = [
            self.gyro_noise_density,
            self.gyro_scale_error,
            self.turn_tilt_error,
            self.turn_tilt_error_max,
            self.mag_delay_learning.max_delay,
            self.mag_delay_learning.learning_time,
            self.mag_delay_learning.contrast_time,
            self.mag_delay_learning.min_rate,
            self.gyro_bias_random_walk,
            self.gyro_bias_sigma,
            self.acc_noise,
            self.linear_acceleration_allowance,
            self.acc_filter_time,
            self.acc_rejection,
            self.mag_noise,
            self.mag_delay,
            self.mag_disturbance_allowance,
            self.disturbance_time,
            self.mag_gate.field_strength_tolerance,
            self.mag_gate.dip_tolerance,
            self.mag_gate.learning_time,
            self.mag_gate.recovery_time,
            self.heading_gate,
            self.rest.gyro_deviation,
            self.rest.acc_deviation,
            self.rest.max_rate,
            self.rest.filter_time,
            self.rest.min_rest_time,
            self.rest_rate_allowance,
            self.initial_tilt_sigma,
            self.initial_heading_sigma,
            self.shock_threshold,
        ];
        self.sample_rate.is_finite()
            && self.sample_rate > 0.0
            && self.declination.is_finite()
            && all_finite_non_negative(&values)
            // `f32::INFINITY` is allowed here: never re-learn a new field.
            && self.mag_gate.relearn_time >= 0.0
            && self.acc_noise + self.linear_acceleration_allowance > 0.0
            && self.mag_noise + self.mag_disturbance_allowance > 0.0
    }
}

/// Whether every value is finite and `>= 0` (`0 <= v < ∞`, false for NaN). A loop over a
/// slice whose length the optimiser is not shown: on the settings' array the test was unrolled
/// into 2 KB of code, run once per filter.
fn all_finite_non_negative(values: &[f32]) -> bool {
    core::hint::black_box(values)
        .iter()
        .all(|v| (0.0..f32::INFINITY).contains(v))
}

/// What the filter knows after a sample.
///
/// The Euler angles are computed on demand ([`Estimate::euler`]): a filter that only needs the
/// quaternion (a batch over a log) does not pay for three `atan2`s per sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Orientation, rotating body vectors into the earth frame of the settings.
    pub quaternion: Quat,
    /// The earth frame of `quaternion` (for [`Estimate::euler`]).
    frame: Frame,
    /// Standard deviation of the heading, rad.
    pub heading_sigma: f32,
    /// Standard deviation of the inclination (the tilt error's magnitude: `√(σ_x² + σ_y²)` of
    /// the horizontal attitude error), rad.
    pub inclination_sigma: f32,
    /// Estimated gyroscope bias, body frame, rad/s (subtracted from the readings).
    pub gyro_bias: Vec3,
    /// The device is at rest (the gyro bias is being learnt from the zero rate).
    pub rest: bool,
    /// The last magnetometer sample was rejected as disturbed (or there was none).
    pub mag_disturbed: bool,
    /// The last accelerometer sample was rejected as dominated by linear acceleration.
    pub accelerating: bool,
}

impl Estimate {
    /// Roll, pitch and heading (`yaw`), rad, of [`quaternion`](Self::quaternion) in the
    /// filter's frame ([`EulerAngles::from_quat`]).
    pub fn euler(&self) -> EulerAngles {
        EulerAngles::from_quat(self.quaternion, self.frame)
    }
}

/// What both filters do: one sample at a time, or a whole log.
///
/// ```
/// use ecompass_core::conventions::Frame;
/// use ecompass_core::fusion::{Fusion, FusionSettings, Ukf};
/// use glam::{Quat, Vec3};
///
/// // A level device at rest, 6-D: heading 0 (x north), i.e. the identity in NED.
/// let gyr = [Vec3::ZERO; 50];
/// let acc = [Vec3::new(0.0, 0.0, -9.81); 50];
/// let mut out = [Quat::IDENTITY; 50];
/// let mut ukf = Ukf::new(FusionSettings::new(50.0, Frame::Ned));
/// let rejected = ukf.update_batch(&gyr, &acc, None, &mut out).unwrap();
/// assert_eq!(rejected, 0);
/// assert!(out[49].angle_between(Quat::IDENTITY) < 1e-3);
/// ```
pub trait Fusion {
    /// Fuses one sample; see [`Ekf::update`].
    fn update(&mut self, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) -> Result<Estimate, FusionError>;

    /// The current orientation (body → earth).
    fn quaternion(&self) -> Quat;

    /// Fuses a log: `out[i]` is the orientation after sample `i` (for a rejected sample, the
    /// unchanged previous one; identity before initialisation). Returns how many samples were
    /// rejected. All slices must have the same length ([`FusionError::LengthMismatch`]
    /// otherwise, before anything is fused).
    fn update_batch(
        &mut self,
        gyr: &[Vec3],
        acc: &[Vec3],
        mag: Option<&[Vec3]>,
        out: &mut [Quat],
    ) -> Result<usize, FusionError> {
        let n = gyr.len();
        if acc.len() != n || out.len() != n || mag.is_some_and(|m| m.len() != n) {
            return Err(FusionError::LengthMismatch);
        }
        let mut rejected = 0;
        for i in 0..n {
            let m = mag.map(|m| m[i]);
            out[i] = match self.update(gyr[i], acc[i], m) {
                Ok(e) => e.quaternion,
                Err(_) => {
                    rejected += 1;
                    self.quaternion()
                }
            };
        }
        Ok(rejected)
    }
}
