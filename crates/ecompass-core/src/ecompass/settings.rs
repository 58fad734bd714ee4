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
///     mag_noise: 0.3,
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
    pub mag_noise: f32,
    /// Accelerometer white noise, m/s² (1σ per axis). Default 0.05 m/s².
    pub acc_noise: f32,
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
            mag_noise: 0.5,
            acc_noise: 0.05,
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
    /// Correlation time of that rate, s. Default 0.07 s.
    pub tilt_rate_time: f32,
    /// RMS turn rate (about the vertical) while the device is turning, rad/s. Default 0.55 rad/s.
    pub turn_rate: f32,
    /// Correlation time of the turn rate, s. Default 0.2 s.
    pub turn_rate_time: f32,
    /// Angular-acceleration noise density while the device keeps still, rad/s per √s (the rest
    /// model: a constant rate that may wander this much). Default 0.01.
    pub rest_rate_noise: f32,
    /// Angular-acceleration noise density of a steady turn, rad/s per √s: the model about the
    /// vertical while the estimated turn rate exceeds [`Tuning::rest_rate`] and the device is not
    /// accelerating (a turntable, a vehicle; a hand's turn comes with linear acceleration and
    /// takes the turning model). Default 0.1.
    pub cruise_rate_noise: f32,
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
    /// A low-passed turn rate counts as a turn only if its square is at least this many times
    /// the variance of the rate about it over the same time: a rate that follows noise (the
    /// sway of a walk) keeps changing sign, a turn keeps it. Default 0.5 (the mean at least 0.7
    /// of its spread).
    pub turn_consistency: f32,
    /// Pitch of the body's forward (x) axis, rad, up to which the heading keeps still while the
    /// device tilts about a tilted axis; steeper, the heading (the forward axis's azimuth) is
    /// ill-defined and the turn this implies is taken as at this pitch. Default π/3.
    pub steep_pitch: f32,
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
    /// How old the rest anchor is at least, s: at a disturbance's onset the attitude goes back
    /// to the one taken this long (up to twice this long) before, if the device has kept still
    /// since. Longer covers magnets that approach more slowly; it also reaches back further
    /// across a turn about the vertical, which the accelerometer cannot see. Default 1.5 s.
    pub anchor_time: f32,
    /// Largest change of the accelerometer's direction for the device to count as still since
    /// the anchor was taken, rad (a few times the direction's noise). Default 0.05 rad.
    pub still_tilt: f32,
}

/// The per-sample factor of a one-pole low-pass (fading mean) with time constant `tau` s at
/// sample interval `dt` s.
pub(super) fn smoothing(dt: f32, tau: f32) -> f32 {
    dt / (dt + tau)
}

/// Whether `r` describes a field: a positive finite strength and a dip within ±90°.
pub(super) fn is_field(r: &MagneticReference) -> bool {
    r.field_strength.is_finite()
        && r.field_strength > 0.0
        && r.dip.is_finite()
        && r.dip.abs() < core::f32::consts::FRAC_PI_2
}

/// The longest onset history (samples) the estimator keeps.
pub const MAX_ONSET_SAMPLES: usize = 16;

/// The values a [`Tuning`] field accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
}

/// One real-valued [`Tuning`] field by name (for bindings and command lines).
#[derive(Clone, Copy, Debug)]
pub struct TuningField {
    /// The field's name, as in the struct.
    pub name: &'static str,
    /// What it accepts.
    pub bound: Bound,
    get: fn(&Tuning) -> f32,
    put: fn(&mut Tuning, f32),
}

impl TuningField {
    /// The field's value in `tuning`.
    pub fn value(&self, tuning: &Tuning) -> f32 {
        (self.get)(tuning)
    }
}

macro_rules! fields {
    ($($name:ident: $bound:ident),* $(,)?) => {
        [$(TuningField {
            name: stringify!($name),
            bound: Bound::$bound,
            get: |t| t.$name,
            put: |t, v| t.$name = v,
        }),*]
    };
}

/// Every real-valued field of [`Tuning`] (all but [`Tuning::onset_samples`]).
pub const TUNING_FIELDS: [TuningField; 28] = fields![
    gravity: Positive,
    tilt_rate: Positive,
    tilt_rate_time: Positive,
    turn_rate: Positive,
    turn_rate_time: Positive,
    rest_rate_noise: Positive,
    cruise_rate_noise: Positive,
    linear_acceleration_allowance: NonNegative,
    sideways_acceleration_ratio: NonNegative,
    acceleration_level_time: Positive,
    acceleration_tolerance: Positive,
    field_direction_residual: NonNegative,
    manoeuvre_time: Positive,
    manoeuvre_threshold: Positive,
    manoeuvre_hold: NonNegative,
    rest_rate: Positive,
    rate_time: Positive,
    turn_consistency: NonNegative,
    steep_pitch: NonNegative,
    onset_rate: NonNegative,
    learning_time: NonNegative,
    spread_time: Positive,
    tolerance_spreads: Positive,
    spread_floor: NonNegative,
    rejection_gain: NonNegative,
    recovery_time: NonNegative,
    anchor_time: Positive,
    still_tilt: NonNegative,
];

/// Why [`Tuning::set`] refused a value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TuningError {
    /// No field has this name.
    UnknownField,
    /// The value is outside what the field accepts (for `onset_samples`: an integer in
    /// `0..=MAX_ONSET_SAMPLES`).
    OutOfRange(Option<Bound>),
}

impl core::fmt::Display for TuningError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TuningError::UnknownField => f.write_str("no such tuning field"),
            TuningError::OutOfRange(Some(Bound::Positive)) => {
                f.write_str("must be positive and finite")
            }
            TuningError::OutOfRange(Some(Bound::NonNegative)) => {
                f.write_str("must be finite and not negative")
            }
            TuningError::OutOfRange(None) => {
                write!(f, "must be an integer within 0..={MAX_ONSET_SAMPLES}")
            }
        }
    }
}

impl core::error::Error for TuningError {}

impl Tuning {
    /// Sets the field `name` to `value`, checked against the field's [`Bound`].
    ///
    /// ```
    /// use ecompass_core::ecompass::{Tuning, TuningError};
    /// let mut t = Tuning::default();
    /// t.set("recovery_time", 1.5).unwrap();
    /// assert_eq!(t.recovery_time, 1.5);
    /// assert!(t.set("tilt_rate", -1.0).is_err());
    /// assert_eq!(t.set("no_such", 1.0), Err(TuningError::UnknownField));
    /// ```
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), TuningError> {
        if name == "onset_samples" {
            let n = value as usize;
            if !((0.0..=MAX_ONSET_SAMPLES as f64).contains(&value) && n as f64 == value) {
                return Err(TuningError::OutOfRange(None));
            }
            self.onset_samples = n;
            return Ok(());
        }
        let field = TUNING_FIELDS
            .iter()
            .find(|f| f.name == name)
            .ok_or(TuningError::UnknownField)?;
        let v = value as f32;
        let ok = v.is_finite()
            && match field.bound {
                Bound::Positive => v > 0.0,
                Bound::NonNegative => v >= 0.0,
            };
        if !ok {
            return Err(TuningError::OutOfRange(Some(field.bound)));
        }
        (field.put)(self, v);
        Ok(())
    }
}

impl Default for Tuning {
    fn default() -> Self {
        Self {
            gravity: 9.81,
            tilt_rate: 1.0,
            tilt_rate_time: 0.07,
            turn_rate: 0.55,
            turn_rate_time: 0.2,
            rest_rate_noise: 0.01,
            cruise_rate_noise: 0.1,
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
            turn_consistency: 0.5,
            steep_pitch: core::f32::consts::FRAC_PI_3,
            onset_samples: 8,
            onset_rate: core::f32::consts::FRAC_PI_2,
            learning_time: 1.0,
            spread_time: 10.0,
            tolerance_spreads: 4.0,
            spread_floor: 0.005,
            rejection_gain: 10.0,
            recovery_time: 0.5,
            anchor_time: 1.5,
            still_tilt: 0.05,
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
        let mut tuning = self.tuning;
        let defaults = Tuning::default();
        for field in &TUNING_FIELDS {
            let (value, default) = (field.value(&tuning), field.value(&defaults));
            let repaired = match field.bound {
                Bound::Positive => positive(value, default),
                Bound::NonNegative => non_negative(value, default),
            };
            (field.put)(&mut tuning, repaired);
        }
        tuning.onset_samples = tuning.onset_samples.min(MAX_ONSET_SAMPLES);
        let reference = self.magnetic_reference.filter(is_field);
        Self {
            sample_rate: if self.sample_rate.is_finite() && self.sample_rate > 0.0 {
                self.sample_rate
            } else {
                50.0
            },
            frame: self.frame,
            mag_noise: positive(self.mag_noise, 0.5),
            acc_noise: positive(self.acc_noise, 0.05),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_field_table_names_every_field_once() {
        // 25 f32 fields and one usize, no padding beyond the usize's alignment.
        assert_eq!(
            core::mem::size_of::<Tuning>(),
            (TUNING_FIELDS.len() * 4 + core::mem::size_of::<usize>())
                .next_multiple_of(core::mem::align_of::<usize>())
        );
        let mut t = Tuning::default();
        for (i, f) in TUNING_FIELDS.iter().enumerate() {
            t.set(f.name, 100.0 + i as f64).unwrap();
        }
        for (i, f) in TUNING_FIELDS.iter().enumerate() {
            assert_eq!(f.value(&t), 100.0 + i as f32, "{}", f.name);
        }
        assert_eq!(t.set("onset_samples", 3.0), Ok(()));
        assert_eq!(t.onset_samples, 3);
        assert!(t.set("onset_samples", 2.5).is_err());
        assert!(t.set("onset_samples", 17.0).is_err());
    }

    #[test]
    fn repair_restores_defaults_only_where_a_value_is_out_of_bounds() {
        let mut s = ECompassSettings::default();
        s.tuning.tilt_rate = -2.0;
        s.tuning.learning_time = f32::NAN;
        s.tuning.manoeuvre_hold = 0.0;
        s.tuning.rest_rate = 0.0;
        let r = s.repaired().tuning;
        assert_eq!(r.tilt_rate, 2.0);
        assert_eq!(r.learning_time, Tuning::default().learning_time);
        assert_eq!(r.manoeuvre_hold, 0.0);
        assert_eq!(r.rest_rate, Tuning::default().rest_rate);
    }
}
