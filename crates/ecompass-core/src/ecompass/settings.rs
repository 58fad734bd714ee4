//! What a user sets ([`ECompassSettings`]) and every other number of the model ([`Tuning`]).
use crate::conventions::Frame;
use crate::gating::MagneticReference;

/// Settings of the [`ECompass`](super::ECompass). Every field has a physical unit and a default
/// that works for a typical calibrated MEMS compass; build them with [`ECompassSettings::new`]
/// and struct-update syntax.
///
/// ```
/// use ecompass_core::conventions::Frame;
/// use ecompass_core::ecompass::{ECompassSettings, Tuning};
///
/// let settings = ECompassSettings {
///     magnetometer_noise: 0.3,
///     tuning: Tuning { recovery_time: 1.0, ..Tuning::default() },
///     ..ECompassSettings::new(100.0, Frame::Enu)
/// };
/// assert_eq!(settings.tuning.learning_time, 1.0);
/// ```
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
    /// Declination, rad, positive east: added to the magnetic heading, so that heading and
    /// quaternion refer to true north. Default 0 (magnetic north). See `geomagnetic` (feature
    /// `wmm`).
    pub declination: f32,
    /// The undisturbed field, if known (e.g. from the WMM); `None` learns it during
    /// [`Tuning::learning_time`] after the first sample.
    pub magnetic_reference: Option<MagneticReference>,
    /// The model's other numbers; the defaults were chosen on real recordings (BROAD) and on the
    /// simulator together.
    pub tuning: Tuning,
}

impl ECompassSettings {
    /// Defaults for samples at `sample_rate` Hz in `frame`.
    pub fn new(sample_rate: f32, frame: Frame) -> Self {
        Self {
            sample_rate,
            frame,
            magnetometer_noise: 0.5,
            accelerometer_noise: 0.05,
            declination: 0.0,
            magnetic_reference: None,
            tuning: Tuning::default(),
        }
    }
}

impl Default for ECompassSettings {
    /// 50 Hz, NED.
    fn default() -> Self {
        Self::new(50.0, Frame::Ned)
    }
}

/// Every number of the eCompass model besides the sensor's noise: how the device is expected to
/// move, how the accelerometer and the field are trusted, how a disturbance is recognised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tuning {
    /// Local gravity, m/s². Default 9.81.
    pub gravity: f32,
    /// RMS angular rate about a horizontal axis while the device is being tilted, rad/s
    /// (the moving model's Gauss–Markov rate). Default 1.0 rad/s.
    pub tilt_rate: f32,
    /// Correlation time of that rate, s. Default 0.1 s.
    pub tilt_rate_time: f32,
    /// RMS turn rate (about the vertical) while the device is turning, rad/s. Default 0.55 rad/s.
    pub turn_rate: f32,
    /// Correlation time of the turn rate, s. Default 0.2 s.
    pub turn_rate_time: f32,
    /// Angular-acceleration noise density while the device keeps still, rad/s per √s (the rest
    /// model: a constant rate that may wander this much). Default 0.01.
    pub rest_rate_noise: f32,
    /// Tilt error the accelerometer's direction always carries, rad (unmodelled small linear
    /// accelerations, the accelerometer's calibration). Default 0.03 rad.
    pub linear_acceleration_allowance: f32,
    /// How much more linear-acceleration power a moving hand puts sideways than along gravity
    /// (`(|a| − g)²` measures only the latter). Default 2.
    pub sideways_acceleration_ratio: f32,
    /// Time constant of the mean of `(|a| − g)²`, s. Default 0.3 s.
    pub acceleration_level_time: f32,
    /// `| |a| − g |` above this sets [`ECompassOutput::accelerating`](super::ECompassOutput),
    /// m/s² (a flag only: the variance follows the level continuously). Default 0.5 m/s².
    pub acceleration_tolerance: f32,
    /// Direction error a calibrated field always carries, rad (residual soft iron, misalignment
    /// between the accelerometer and the magnetometer). Default 0.015 rad.
    pub field_direction_residual: f32,
    /// Time constant of the manoeuvre detector's mean of normalised innovations, s. Default 0.1 s.
    pub manoeuvre_time: f32,
    /// Mean normalised innovation above which the device is taken to be moving (about 4σ of the
    /// mean's spread under white noise). Default 1.0.
    pub manoeuvre_threshold: f32,
    /// How long the moving model stays on after the last evidence of motion, s. Default 1 s.
    pub manoeuvre_hold: f32,
    /// Low-passed estimated rate above which the device counts as moving, rad/s. Default 0.05.
    pub rest_rate: f32,
    /// Time constant of that low-pass, s. Default 0.3 s.
    pub rate_time: f32,
    /// Samples re-filtered with the moving model when motion is detected (the detector lags
    /// the motion's start by about this much). At most [`MAX_ONSET_SAMPLES`]. Default 8.
    pub onset_samples: usize,
    /// Angular rate a motion may have reached by the time it is detected, rad/s (added to the
    /// rate's uncertainty when the samples are re-filtered). Default π/2.
    pub onset_rate: f32,
    /// Time after the first sample over which |B| and the dip are averaged into the magnetic
    /// reference (when none is given), s. Default 1 s.
    pub learning_time: f32,
    /// Time constant of the learned spread of |B| and dip around the reference, s. Default 10 s.
    pub spread_time: f32,
    /// A field is out of tolerance beyond this many learned spreads (plus its noise). Default 4.
    pub tolerance_spreads: f32,
    /// Smallest spread assumed, relative (|B|) or rad (dip). Default 0.005.
    pub spread_floor: f32,
    /// Out of tolerance, the field direction's variance grows by `(gain · excess)²`, excess
    /// relative (|B|) or in rad (dip). Default 10.
    pub rejection_gain: f32,
    /// The disturbance flag clears after the field has been within tolerance this long, s.
    /// Default 0.5 s.
    pub recovery_time: f32,
}

/// The longest onset history (samples) the estimator keeps.
pub const MAX_ONSET_SAMPLES: usize = 16;

impl Default for Tuning {
    fn default() -> Self {
        Self {
            gravity: 9.81,
            tilt_rate: 1.0,
            tilt_rate_time: 0.1,
            turn_rate: 0.55,
            turn_rate_time: 0.2,
            rest_rate_noise: 0.01,
            linear_acceleration_allowance: 0.03,
            sideways_acceleration_ratio: 2.0,
            acceleration_level_time: 0.3,
            acceleration_tolerance: 0.5,
            field_direction_residual: 0.015,
            manoeuvre_time: 0.1,
            manoeuvre_threshold: 1.0,
            manoeuvre_hold: 1.0,
            rest_rate: 0.05,
            rate_time: 0.3,
            onset_samples: 8,
            onset_rate: core::f32::consts::FRAC_PI_2,
            learning_time: 1.0,
            spread_time: 10.0,
            tolerance_spreads: 4.0,
            spread_floor: 0.005,
            rejection_gain: 10.0,
            recovery_time: 0.5,
        }
    }
}

impl ECompassSettings {
    /// The settings with every out-of-range value replaced by its default (a sample rate ≤ 0 or
    /// non-finite becomes 50 Hz, a negative noise its absolute value), so that construction
    /// cannot fail.
    pub(super) fn repaired(self) -> Self {
        fn positive(v: f32, default: f32) -> f32 {
            if v.is_finite() && v != 0.0 {
                v.abs()
            } else {
                default
            }
        }
        fn non_negative(v: f32, default: f32) -> f32 {
            if v.is_finite() {
                v.abs()
            } else {
                default
            }
        }
        let d = Tuning::default();
        let t = self.tuning;
        let tuning = Tuning {
            gravity: positive(t.gravity, d.gravity),
            tilt_rate: positive(t.tilt_rate, d.tilt_rate),
            tilt_rate_time: positive(t.tilt_rate_time, d.tilt_rate_time),
            turn_rate: positive(t.turn_rate, d.turn_rate),
            turn_rate_time: positive(t.turn_rate_time, d.turn_rate_time),
            rest_rate_noise: positive(t.rest_rate_noise, d.rest_rate_noise),
            linear_acceleration_allowance: non_negative(
                t.linear_acceleration_allowance,
                d.linear_acceleration_allowance,
            ),
            sideways_acceleration_ratio: non_negative(
                t.sideways_acceleration_ratio,
                d.sideways_acceleration_ratio,
            ),
            acceleration_level_time: positive(t.acceleration_level_time, d.acceleration_level_time),
            acceleration_tolerance: positive(t.acceleration_tolerance, d.acceleration_tolerance),
            field_direction_residual: non_negative(
                t.field_direction_residual,
                d.field_direction_residual,
            ),
            manoeuvre_time: positive(t.manoeuvre_time, d.manoeuvre_time),
            manoeuvre_threshold: positive(t.manoeuvre_threshold, d.manoeuvre_threshold),
            manoeuvre_hold: non_negative(t.manoeuvre_hold, d.manoeuvre_hold),
            rest_rate: positive(t.rest_rate, d.rest_rate),
            rate_time: positive(t.rate_time, d.rate_time),
            onset_samples: t.onset_samples.min(MAX_ONSET_SAMPLES),
            onset_rate: non_negative(t.onset_rate, d.onset_rate),
            learning_time: non_negative(t.learning_time, d.learning_time),
            spread_time: positive(t.spread_time, d.spread_time),
            tolerance_spreads: positive(t.tolerance_spreads, d.tolerance_spreads),
            spread_floor: non_negative(t.spread_floor, d.spread_floor),
            rejection_gain: non_negative(t.rejection_gain, d.rejection_gain),
            recovery_time: non_negative(t.recovery_time, d.recovery_time),
        };
        let reference = self.magnetic_reference.filter(|r| {
            r.field_strength.is_finite()
                && r.field_strength > 0.0
                && r.dip.is_finite()
                && r.dip.abs() < core::f32::consts::FRAC_PI_2
        });
        Self {
            sample_rate: if self.sample_rate.is_finite() && self.sample_rate > 0.0 {
                self.sample_rate
            } else {
                50.0
            },
            frame: self.frame,
            magnetometer_noise: positive(self.magnetometer_noise, 0.5),
            accelerometer_noise: positive(self.accelerometer_noise, 0.05),
            declination: if self.declination.is_finite() {
                self.declination
            } else {
                0.0
            },
            magnetic_reference: reference,
            tuning,
        }
    }
}
