//! Disturbance gating: does the magnetometer see the Earth's field, does the accelerometer see
//! gravity?
//!
//! Two small, independent gates that any estimator can use (the eCompass filter of
//! [`crate::ecompass`] and the gyro-aided filters do):
//!
//! * [`MagneticGate`] compares each field sample with a [`MagneticReference`] — the field
//!   strength |B| and the dip angle the site's undisturbed field has — either given (e.g. from the
//!   World Magnetic Model) or learned over the first [`MagneticGateSettings::learning_time`]
//!   seconds. A magnet, a steel desk or a motor changes |B| or the dip; while they disagree the gate
//!   reports [`MagneticStatus::disturbed`] and a [`MagneticStatus::weight`] of 0, so that the
//!   estimator holds (or down-weights) its heading. The flag clears after the field has agreed
//!   again for [`MagneticGateSettings::recovery_time`]. If the field stays different but steady
//!   for [`MagneticGateSettings::relearn_time`] (the device was carried into a building, mounted
//!   in a car), the gate adopts it as the new reference: holding a heading forever on a gyro-less
//!   compass is worse than using a slightly bent field.
//! * [`AccelerationGate`] compares |a| with g. The accelerometer measures gravity only when the
//!   device does not accelerate; the gate reports the deviation, a short-time RMS level of it, an
//!   `accelerating` flag and the resulting uncertainty of the measured "down" direction
//!   ([`AccelerationStatus::down_sigma`]), which an estimator uses as measurement noise.
//!
//! Neither gate knows anything about the estimator that uses it: they take plain body-frame
//! vectors and a time step. The dip is measured against a "down" direction that the caller
//! supplies (the raw accelerometer, or a filter's estimate of gravity) together with its
//! uncertainty, which widens the dip tolerance while the caller itself is unsure where down is.
//!
//! ```
//! use ecompass_core::conventions::{EarthField, Frame};
//! use ecompass_core::gating::{MagneticGate, MagneticGateSettings, MagneticReference};
//! use glam::Vec3;
//!
//! let site = EarthField::from_degrees(50.0, 66.0, 0.0);
//! let mut gate = MagneticGate::with_reference(
//!     MagneticGateSettings::default(),
//!     MagneticReference::from_earth_field(&site),
//! );
//! let down = Frame::Ned.down(); // level device, NED body frame
//! let dt = 0.02;
//! // The undisturbed field passes...
//! let ok = gate.update(dt, site.vector(Frame::Ned), down, 0.005).unwrap();
//! assert!(!ok.disturbed && ok.weight == 1.0);
//! // ...a magnet adding 20 µT does not: its first sample is not used, the second (two in a
//! // row beyond the tolerance) raises the flag.
//! let bent = site.vector(Frame::Ned) + Vec3::new(0.0, 14.0, -14.0);
//! let first = gate.update(dt, bent, down, 0.005).unwrap();
//! assert!(!first.disturbed && first.weight == 0.0);
//! let bad = gate.update(dt, bent, down, 0.005).unwrap();
//! assert!(bad.disturbed && bad.weight == 0.0);
//! ```
use crate::conventions::{EarthField, STANDARD_GRAVITY};
use core::fmt;
use glam::Vec3;

/// Why a gate rejected its input. A rejected call leaves the gate's state unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GateError {
    /// A vector or scalar argument is NaN or infinite.
    NotFinite,
    /// A vector argument has zero length (no direction).
    ZeroLength,
    /// The time step is not positive.
    InvalidTimeStep,
}

impl fmt::Display for GateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GateError::NotFinite => "input is not finite",
            GateError::ZeroLength => "input vector has zero length",
            GateError::InvalidTimeStep => "time step must be positive and finite",
        })
    }
}

impl core::error::Error for GateError {}

/// The undisturbed field as a magnetometer can check it without knowing its heading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagneticReference {
    /// Field strength |B|, µT.
    pub field_strength: f32,
    /// Dip (inclination), rad: angle of the field below the horizontal, positive when it points
    /// down (northern hemisphere).
    pub dip: f32,
}

impl MagneticReference {
    /// A reference from field strength (µT) and dip (rad).
    pub const fn new(field_strength: f32, dip: f32) -> Self {
        Self {
            field_strength,
            dip,
        }
    }

    /// The reference of a site's field (e.g. from the World Magnetic Model).
    pub fn from_earth_field(field: &EarthField) -> Self {
        Self::new(field.intensity, field.inclination)
    }
}

/// Measures |B| (µT) and the dip (rad) of `mag` relative to the unit vector `down`.
pub(crate) fn strength_and_dip(mag: Vec3, down_unit: Vec3) -> (f32, f32) {
    let strength = crate::fastmath::length(mag);
    let sin_dip = (mag.dot(down_unit) / strength).clamp(-1.0, 1.0);
    (strength, crate::fastmath::asin(sin_dip))
}

/// Settings of the [`MagneticGate`]. Every field has a physical unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagneticGateSettings {
    /// Largest accepted difference between measured and reference |B|, µT. Default 2.5 µT
    /// (5 % of a 50 µT field; ≈ 5σ of a 0.5 µT magnetometer).
    pub field_strength_tolerance: f32,
    /// Largest accepted difference between measured and reference dip, rad, when "down" is known
    /// exactly. Default 3°. It is widened by 3 × the caller's `down_sigma`.
    pub dip_tolerance: f32,
    /// Time over which the reference is learned at start-up when none is given, s. Default 1 s.
    pub learning_time: f32,
    /// Time the field must agree with the reference again before the disturbance flag clears,
    /// s. Default 0.5 s.
    pub recovery_time: f32,
    /// Samples in a row beyond a tolerance that raise the disturbance flag (default 2; at
    /// least 1). A single sample beyond is not used (its weight is 0) but is not a
    /// disturbance: a MEMS magnetometer at a few hundred hertz reads the dip to about 1° per
    /// sample, so a 3° tolerance on single samples trips about once a second, and every trip
    /// held the heading for the recovery time (a third of the time at rest on BROAD's 286 Hz).
    /// Two in a row by noise alone are ~400 times rarer; a magnet's field stays.
    pub onset_samples: u8,
    /// Time a disturbed but steady field must persist before it becomes the new reference, s.
    /// Default 20 s; `f32::INFINITY` never re-learns (use that with a trusted WMM reference when
    /// holding is better than following a bent field).
    pub relearn_time: f32,
}

impl Default for MagneticGateSettings {
    fn default() -> Self {
        Self {
            field_strength_tolerance: 2.5,
            dip_tolerance: 3f32.to_radians(),
            learning_time: 1.0,
            recovery_time: 0.5,
            onset_samples: 2,
            relearn_time: 20.0,
        }
    }
}

/// What the [`MagneticGate`] concluded about one field sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagneticStatus {
    /// The field disagrees with the reference now, or did so less than `recovery_time` ago.
    pub disturbed: bool,
    /// Trust in this sample, 0 (ignore it) … 1 (full trust). 1 while the deviation is below half
    /// the tolerance, falling linearly to 0 at the tolerance; 0 whenever `disturbed`. An
    /// estimator divides its magnetometer measurement variance by it (skipping the update at 0).
    pub weight: f32,
    /// Still learning the reference (no reference yet): the sample is trusted.
    pub learning: bool,
    /// Measured |B|, µT.
    pub field_strength: f32,
    /// Measured dip, rad.
    pub dip: f32,
    /// Measured minus reference |B|, µT (0 while learning).
    pub field_strength_error: f32,
    /// Measured minus reference dip, rad (0 while learning).
    pub dip_error: f32,
}

/// Incremental mean of field strength and dip (f32-safe: no large sums).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct FieldMean {
    strength: f32,
    dip: f32,
    strength_count: u32,
    dip_count: u32,
    time: f32,
}

impl FieldMean {
    fn add(&mut self, dt: f32, strength: f32, dip: Option<f32>) {
        self.strength_count = self.strength_count.saturating_add(1);
        self.strength += (strength - self.strength) / self.strength_count as f32;
        if let Some(dip) = dip {
            self.dip_count = self.dip_count.saturating_add(1);
            self.dip += (dip - self.dip) / self.dip_count as f32;
        }
        self.time += dt;
    }

    fn reference(&self) -> Option<MagneticReference> {
        (self.strength_count > 0 && self.dip_count > 0)
            .then(|| MagneticReference::new(self.strength, self.dip))
    }
}

/// Magnetic disturbance detection by field strength and dip, with hold and recovery.
///
/// Feed it every magnetometer sample with [`MagneticGate::update`]. See the
/// [module documentation](self) for the policy.
#[derive(Clone, Debug, PartialEq)]
pub struct MagneticGate {
    settings: MagneticGateSettings,
    reference: Option<MagneticReference>,
    /// Start-up learning (used while `reference` is `None`).
    learning: FieldMean,
    disturbed: bool,
    /// Time the field has agreed with the reference since the last disagreement, s.
    agreeing_time: f32,
    /// The steady field seen while disturbed: a candidate for a new reference.
    candidate: FieldMean,
    /// Samples in a row beyond a tolerance so far.
    out_count: u8,
}

impl MagneticGate {
    /// A gate that learns its reference over the first `settings.learning_time` seconds.
    pub fn new(settings: MagneticGateSettings) -> Self {
        Self {
            settings,
            reference: None,
            learning: FieldMean::default(),
            disturbed: false,
            agreeing_time: 0.0,
            candidate: FieldMean::default(),
            out_count: 0,
        }
    }

    /// A gate with a known reference (e.g. from the World Magnetic Model).
    pub fn with_reference(settings: MagneticGateSettings, reference: MagneticReference) -> Self {
        Self {
            reference: Some(reference),
            ..Self::new(settings)
        }
    }

    /// The settings.
    pub fn settings(&self) -> &MagneticGateSettings {
        &self.settings
    }

    /// The current reference, `None` while still learning.
    pub fn reference(&self) -> Option<MagneticReference> {
        self.reference
    }

    /// Replaces the reference (e.g. once a position fix gives the WMM field) and clears the flag.
    pub fn set_reference(&mut self, reference: MagneticReference) {
        self.reference = Some(reference);
        self.disturbed = false;
        self.agreeing_time = 0.0;
        self.candidate = FieldMean::default();
    }

    /// Whether the last sample was judged disturbed.
    pub fn is_disturbed(&self) -> bool {
        self.disturbed
    }

    /// Forgets the learned reference and the disturbance state (a given reference is also
    /// forgotten: call [`MagneticGate::set_reference`] again).
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// Judges one field sample.
    ///
    /// * `dt`: time since the previous sample, s.
    /// * `mag`: calibrated field, body frame, µT.
    /// * `down`: direction of gravity in the body frame (any length; for a resting accelerometer
    ///   it is `−acc`).
    /// * `down_sigma`: 1σ uncertainty of that direction, rad (e.g.
    ///   [`AccelerationStatus::down_sigma`]); it widens the dip tolerance.
    ///
    /// # Errors
    /// Non-finite input, a zero `mag` or `down`, or a non-positive `dt`: the state is unchanged.
    pub fn update(
        &mut self,
        dt: f32,
        mag: Vec3,
        down: Vec3,
        down_sigma: f32,
    ) -> Result<MagneticStatus, GateError> {
        if !(mag.is_finite() && down.is_finite() && dt.is_finite() && down_sigma.is_finite()) {
            return Err(GateError::NotFinite);
        }
        if dt <= 0.0 {
            return Err(GateError::InvalidTimeStep);
        }
        self.update_valid(dt, mag, down, down_sigma)
            .ok_or(GateError::ZeroLength)
    }

    /// [`MagneticGate::update`] of input that passes its checks (finite, `dt > 0`), which the
    /// caller guarantees: `None` (state unchanged) for a zero `mag` or `down`.
    ///
    /// Out of line on the M4F: one copy for the checked update and the filters' gating of every
    /// sample.
    #[cfg_attr(
        not(any(target_feature = "sse2", target_feature = "neon")),
        inline(never)
    )]
    pub(crate) fn update_valid(
        &mut self,
        dt: f32,
        mag: Vec3,
        down: Vec3,
        down_sigma: f32,
    ) -> Option<MagneticStatus> {
        let down_unit = crate::fastmath::try_normalize(down)?;
        if mag.length_squared() <= f32::MIN_POSITIVE {
            return None;
        }
        let (strength, dip) = strength_and_dip(mag, down_unit);
        Some(self.update_measured(dt, strength, dip, down_sigma))
    }

    /// [`MagneticGate::update`] after validation, from the measured |B| (µT) and dip (rad):
    /// for callers that have already checked their input and computed both (the eCompass).
    #[inline(always)]
    pub(crate) fn update_measured(
        &mut self,
        dt: f32,
        strength: f32,
        dip: f32,
        down_sigma: f32,
    ) -> MagneticStatus {
        let s = &self.settings;
        let down_sigma = down_sigma.abs();
        // A dip measured against an uncertain "down" says little; learn it only from good ones.
        let dip_usable = 3.0 * down_sigma <= s.dip_tolerance;

        let Some(reference) = self.reference else {
            self.learning.add(dt, strength, dip_usable.then_some(dip));
            // Half a step of slack: summed f32 time steps fall just short of the nominal time.
            if self.learning.time + 0.5 * dt >= s.learning_time {
                self.reference = self.learning.reference();
            }
            return MagneticStatus {
                disturbed: false,
                weight: 1.0,
                learning: true,
                field_strength: strength,
                dip,
                field_strength_error: 0.0,
                dip_error: 0.0,
            };
        };

        let strength_error = strength - reference.field_strength;
        let dip_error = dip - reference.dip;
        let dip_tolerance_squared =
            s.dip_tolerance * s.dip_tolerance + 9.0 * down_sigma * down_sigma;
        // Normalised deviation: 1 at the tolerance. Well within both tolerances (nearly every
        // sample) it is below 1/2, which decides as its value would (not disturbed, weight 1):
        // it is taken as 0 then, without the square root and the divisions, and the tolerance
        // is not needed. The dip bound, 0.249 instead of 1/4 of the squared tolerance, leaves
        // room for the roundings, so that the full computation would agree exactly.
        let well_within = strength_error.abs() <= 0.5 * s.field_strength_tolerance
            && dip_error * dip_error <= 0.249 * dip_tolerance_squared;
        let (deviation, dip_tolerance) = if well_within {
            (0.0, 0.0)
        } else {
            let dip_tolerance = crate::fpu::sqrt(dip_tolerance_squared);
            let deviation = (strength_error.abs()
                / s.field_strength_tolerance.max(f32::MIN_POSITIVE))
            .max(dip_error.abs() / dip_tolerance.max(f32::MIN_POSITIVE));
            (deviation, dip_tolerance)
        };

        if deviation > 1.0 {
            self.out_count = self.out_count.saturating_add(1);
            // A lone sample beyond is not used (weight 0 below) but is neither a disturbance
            // nor, while disturbed, a restart of the recovery.
            if self.out_count >= s.onset_samples.max(1) {
                if !self.disturbed {
                    self.candidate = FieldMean::default();
                }
                self.disturbed = true;
                self.agreeing_time = 0.0;
                self.track_candidate(dt, strength, dip, dip_tolerance, dip_usable);
            }
        } else {
            self.out_count = 0;
            if self.disturbed {
                self.agreeing_time += dt;
                if self.agreeing_time + 0.5 * dt >= s.recovery_time {
                    self.disturbed = false;
                    self.candidate = FieldMean::default();
                }
            }
        }

        let weight = if self.disturbed {
            0.0
        } else {
            (2.0 - 2.0 * deviation).clamp(0.0, 1.0)
        };
        MagneticStatus {
            disturbed: self.disturbed,
            weight,
            learning: false,
            field_strength: strength,
            dip,
            field_strength_error: strength_error,
            dip_error,
        }
    }

    /// While disturbed: follows the new field; if it stays steady for `relearn_time`, adopts it.
    fn track_candidate(
        &mut self,
        dt: f32,
        strength: f32,
        dip: f32,
        dip_tolerance: f32,
        dip_usable: bool,
    ) {
        let s = self.settings;
        let c = &self.candidate;
        let steady = c.strength_count == 0
            || ((strength - c.strength).abs() <= s.field_strength_tolerance
                && (c.dip_count == 0 || (dip - c.dip).abs() <= dip_tolerance));
        if !steady {
            self.candidate = FieldMean::default();
        }
        self.candidate.add(dt, strength, dip_usable.then_some(dip));
        if self.candidate.time + 0.5 * dt >= s.relearn_time {
            if let Some(new_reference) = self.candidate.reference() {
                self.reference = Some(new_reference);
                self.disturbed = false;
                self.agreeing_time = 0.0;
                self.candidate = FieldMean::default();
            }
        }
    }
}

/// Settings of the [`AccelerationGate`]. Every field has a physical unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelerationGateSettings {
    /// The magnitude a resting accelerometer reads, m/s². Default [`STANDARD_GRAVITY`].
    pub gravity: f32,
    /// Deviation of |a| from `gravity` above which the device counts as accelerating, m/s².
    /// Default 0.5 m/s² (≈ 0.05 g, 10σ of a 0.05 m/s² accelerometer).
    pub acceleration_tolerance: f32,
    /// Time constant of the RMS level of the deviation, s. Default 0.5 s: long enough to span a
    /// walking step, short enough to end soon after the motion.
    pub time_constant: f32,
    /// Largest deviation a single sample adds to the RMS level, m/s². Default 2 m/s² (4× the
    /// tolerance): beyond it a sample says only "accelerating" (its own deviation still sets
    /// its weight), so that the level falls back to the noise within about two seconds even
    /// after a shock or a saturated reading of hundreds of m/s².
    pub level_cap: f32,
}

impl Default for AccelerationGateSettings {
    fn default() -> Self {
        Self {
            gravity: STANDARD_GRAVITY,
            acceleration_tolerance: 0.5,
            time_constant: 0.5,
            level_cap: 2.0,
        }
    }
}

/// What the [`AccelerationGate`] concluded about one accelerometer sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelerationStatus {
    /// |a| − g of this sample, m/s².
    pub deviation: f32,
    /// RMS of |a| − g over the last `time_constant` seconds, m/s² (a measure of the linear
    /// acceleration; at rest it is the accelerometer's noise).
    pub level: f32,
    /// `max(|deviation|, level)` exceeds the tolerance: do not take the accelerometer for gravity.
    pub accelerating: bool,
    /// Trust in this sample as a gravity measurement, 0 … 1:
    /// `min(1, (tolerance / max(|deviation|, level))²)`.
    pub weight: f32,
    /// The measured |a|, m/s².
    pub magnitude: f32,
}

impl AccelerationStatus {
    /// 1σ uncertainty of the "down" direction taken from this sample, rad per axis, for an
    /// accelerometer with white noise `noise_sigma` (m/s² per axis): linear acceleration of the
    /// size the gate sees bends the measured gravity direction by about that much over g.
    pub fn down_sigma(&self, noise_sigma: f32, gravity: f32) -> f32 {
        let a = noise_sigma.abs().max(self.level).max(self.deviation.abs());
        a / gravity.max(f32::MIN_POSITIVE)
    }
}

/// Accelerometer trust by | |a| − g |.
///
/// ```
/// use ecompass_core::gating::{AccelerationGate, AccelerationGateSettings};
/// use glam::Vec3;
/// let mut gate = AccelerationGate::new(AccelerationGateSettings::default());
/// let rest = gate.update(0.02, Vec3::new(0.0, 0.0, -9.81)).unwrap();
/// assert!(!rest.accelerating);
/// // A 5 m/s² push: |a| ≈ 11 m/s², 1.2 m/s² off g.
/// let bump = gate.update(0.02, Vec3::new(5.0, 0.0, -9.81)).unwrap();
/// assert!(bump.accelerating && bump.weight < 0.2);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct AccelerationGate {
    settings: AccelerationGateSettings,
    /// Exponential mean of (|a| − g)², (m/s²)²; `None` before the first sample.
    mean_square: Option<f32>,
}

impl AccelerationGate {
    /// A gate with these settings.
    pub fn new(settings: AccelerationGateSettings) -> Self {
        Self {
            settings,
            mean_square: None,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &AccelerationGateSettings {
        &self.settings
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.mean_square = None;
    }

    /// Judges one accelerometer sample `acc` (specific force, body frame, m/s²) taken `dt`
    /// seconds after the previous one.
    ///
    /// # Errors
    /// Non-finite input, a zero `acc` or a non-positive `dt`: the state is unchanged.
    pub fn update(&mut self, dt: f32, acc: Vec3) -> Result<AccelerationStatus, GateError> {
        if !(acc.is_finite() && dt.is_finite()) {
            return Err(GateError::NotFinite);
        }
        if dt <= 0.0 {
            return Err(GateError::InvalidTimeStep);
        }
        let magnitude = acc.length();
        if magnitude <= f32::MIN_POSITIVE {
            return Err(GateError::ZeroLength);
        }
        Ok(self.update_magnitude(dt, magnitude))
    }

    /// [`AccelerationGate::update`] after validation, from the measured |a| (m/s², > 0): for
    /// callers that have already checked their input and computed it (the eCompass).
    pub(crate) fn update_magnitude(&mut self, dt: f32, magnitude: f32) -> AccelerationStatus {
        self.update_magnitude_smoothed(self.smoothing(dt), magnitude)
    }

    /// The smoothing factor of the RMS level for a time step `dt`, s.
    pub(crate) fn smoothing(&self, dt: f32) -> f32 {
        dt / (dt + self.settings.time_constant.max(0.0))
    }

    /// [`AccelerationGate::update_magnitude`] with the smoothing factor `alpha` of a fixed time
    /// step computed once ([`AccelerationGate::smoothing`]): the same values.
    #[inline]
    pub(crate) fn update_magnitude_smoothed(
        &mut self,
        alpha: f32,
        magnitude: f32,
    ) -> AccelerationStatus {
        let s = &self.settings;
        let deviation = magnitude - s.gravity;
        let capped = deviation.abs().min(s.level_cap.abs());
        let square = capped * capped;
        let mean_square = match self.mean_square {
            None => square,
            Some(m) => m + alpha * (square - m),
        };
        self.mean_square = Some(mean_square);
        let level = crate::fpu::sqrt(mean_square);
        let worst = deviation.abs().max(level);
        let tolerance = s.acceleration_tolerance;
        let weight = if worst <= tolerance {
            1.0
        } else {
            let r = tolerance / worst;
            r * r
        };
        AccelerationStatus {
            deviation,
            level,
            accelerating: worst > tolerance,
            weight,
            magnitude,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::Frame;

    const DT: f32 = 0.02;

    fn site() -> EarthField {
        EarthField::from_degrees(50.0, 66.0, 0.0)
    }

    #[test]
    fn learns_the_reference_then_flags_a_magnet_and_recovers() {
        let mut gate = MagneticGate::new(MagneticGateSettings::default());
        let b = site().vector(Frame::Ned);
        let down = Frame::Ned.down();
        for _ in 0..50 {
            let st = gate.update(DT, b, down, 0.005).unwrap();
            assert!(st.learning && !st.disturbed);
        }
        let r = gate.reference().expect("learned after 1 s");
        assert!((r.field_strength - 50.0).abs() < 1e-3);
        assert!((r.dip - 66f32.to_radians()).abs() < 1e-4);

        let bent = b + Vec3::new(0.0, 14.0, -14.0);
        // The first sample beyond is not used, the second in a row raises the flag.
        let first = gate.update(DT, bent, down, 0.005).unwrap();
        assert!(!first.disturbed && first.weight == 0.0);
        assert!(gate.update(DT, bent, down, 0.005).unwrap().disturbed);
        // Field back: still held until it has agreed for recovery_time (0.5 s = 25 samples).
        for i in 0..24 {
            let st = gate.update(DT, b, down, 0.005).unwrap();
            assert!(st.disturbed, "cleared too early at {i}");
            assert_eq!(st.weight, 0.0);
        }
        let st = gate.update(DT, b, down, 0.005).unwrap();
        assert!(!st.disturbed && st.weight == 1.0);
    }

    #[test]
    fn a_dip_change_alone_is_caught_and_an_uncertain_down_widens_the_tolerance() {
        let reference = MagneticReference::from_earth_field(&site());
        let mut gate = MagneticGate::with_reference(MagneticGateSettings::default(), reference);
        // Same strength, dip 5° lower.
        let tilted = EarthField::from_degrees(50.0, 61.0, 0.0).vector(Frame::Ned);
        let down = Frame::Ned.down();
        assert_eq!(gate.update(DT, tilted, down, 0.0).unwrap().weight, 0.0);
        assert!(gate.update(DT, tilted, down, 0.0).unwrap().disturbed);
        let mut gate = MagneticGate::with_reference(MagneticGateSettings::default(), reference);
        // While down is only known to ±3° (1σ) a 5° dip change is not evidence of a magnet.
        for _ in 0..2 {
            let st = gate.update(DT, tilted, down, 3f32.to_radians()).unwrap();
            assert!(!st.disturbed && st.weight > 0.0);
        }
    }

    #[test]
    fn a_steady_new_field_becomes_the_reference_after_relearn_time() {
        let settings = MagneticGateSettings {
            relearn_time: 2.0,
            ..MagneticGateSettings::default()
        };
        let mut gate =
            MagneticGate::with_reference(settings, MagneticReference::from_earth_field(&site()));
        let indoor = EarthField::from_degrees(42.0, 58.0, 0.0);
        let down = Frame::Ned.down();
        let mut cleared_at = None;
        for i in 0..200 {
            let st = gate
                .update(DT, indoor.vector(Frame::Ned), down, 0.0)
                .unwrap();
            // The first sample beyond the tolerance is not yet a disturbance.
            if i > 0 && !st.disturbed {
                cleared_at = Some(i);
                break;
            }
        }
        let i = cleared_at.expect("re-learned");
        assert!((100..=102).contains(&i), "after 2 s, got sample {i}");
        let r = gate.reference().unwrap();
        assert!((r.field_strength - 42.0).abs() < 1e-3);
        assert!((r.dip - 58f32.to_radians()).abs() < 1e-4);
    }

    #[test]
    fn a_lone_noisy_sample_neither_raises_the_flag_nor_restarts_the_recovery() {
        let reference = MagneticReference::from_earth_field(&site());
        let mut gate = MagneticGate::with_reference(MagneticGateSettings::default(), reference);
        let b = site().vector(Frame::Ned);
        let spike = b + Vec3::new(0.0, 0.0, 6.0);
        let down = Frame::Ned.down();
        // One spike every 0.1 s: never two in a row, never a disturbance.
        for i in 0..100 {
            let m = if i % 5 == 0 { spike } else { b };
            let st = gate.update(DT, m, down, 0.0).unwrap();
            assert!(!st.disturbed, "sample {i}");
            assert_eq!(st.weight == 0.0, i % 5 == 0, "sample {i}");
        }
        // A real disturbance, then the field back with lone spikes: the recovery still ends
        // after 0.5 s of agreeing samples (spikes neither count nor restart it).
        for _ in 0..3 {
            gate.update(DT, spike, down, 0.0).unwrap();
        }
        assert!(gate.is_disturbed());
        let mut agreeing = 0;
        for i in 0..60 {
            let m = if i % 5 == 0 { spike } else { b };
            gate.update(DT, m, down, 0.0).unwrap();
            agreeing += usize::from(i % 5 != 0);
            if !gate.is_disturbed() {
                assert_eq!(agreeing, 25, "sample {i}");
                return;
            }
        }
        panic!("never recovered");
    }

    #[test]
    fn bad_input_is_rejected_and_changes_nothing() {
        let mut gate = MagneticGate::new(MagneticGateSettings::default());
        let b = site().vector(Frame::Ned);
        gate.update(DT, b, Frame::Ned.down(), 0.0).unwrap();
        let before = gate.clone();
        assert_eq!(
            gate.update(DT, Vec3::new(f32::NAN, 0.0, 1.0), Vec3::Z, 0.0),
            Err(GateError::NotFinite)
        );
        assert_eq!(
            gate.update(DT, b, Vec3::ZERO, 0.0),
            Err(GateError::ZeroLength)
        );
        assert_eq!(
            gate.update(DT, Vec3::ZERO, Vec3::Z, 0.0),
            Err(GateError::ZeroLength)
        );
        assert_eq!(
            gate.update(0.0, b, Vec3::Z, 0.0),
            Err(GateError::InvalidTimeStep)
        );
        assert_eq!(gate, before);

        let mut acc = AccelerationGate::new(AccelerationGateSettings::default());
        acc.update(DT, Vec3::new(0.0, 0.0, -9.8)).unwrap();
        let before = acc.clone();
        assert_eq!(acc.update(DT, Vec3::ZERO), Err(GateError::ZeroLength));
        assert_eq!(
            acc.update(DT, Vec3::splat(f32::INFINITY)),
            Err(GateError::NotFinite)
        );
        assert_eq!(acc, before);
    }

    #[test]
    fn acceleration_level_tracks_the_rms_deviation() {
        let mut gate = AccelerationGate::new(AccelerationGateSettings::default());
        // |a| oscillating ±1 m/s² around g at 2 Hz: RMS ≈ 0.71 m/s².
        let mut last = None;
        for i in 0..500 {
            let t = i as f32 * DT;
            let a = STANDARD_GRAVITY + libm::sinf(core::f32::consts::TAU * 2.0 * t);
            last = Some(gate.update(DT, Vec3::new(0.0, 0.0, -a)).unwrap());
        }
        let st = last.unwrap();
        assert!(
            (st.level - core::f32::consts::FRAC_1_SQRT_2).abs() < 0.1,
            "{}",
            st.level
        );
        assert!(st.accelerating);
        assert!(
            (st.down_sigma(0.05, STANDARD_GRAVITY)
                - st.level.max(st.deviation.abs()) / STANDARD_GRAVITY)
                .abs()
                < 1e-6
        );
    }

    #[test]
    fn a_saturated_burst_is_forgotten_within_two_seconds() {
        let mut gate = AccelerationGate::new(AccelerationGateSettings::default());
        let rest = Vec3::new(0.0, 0.0, -9.81);
        for _ in 0..100 {
            assert!(!gate.update(DT, rest).unwrap().accelerating);
        }
        // 2 s at ±16 g on every axis (|a| ≈ 272 m/s²).
        for _ in 0..100 {
            let st = gate.update(DT, Vec3::splat(156.9)).unwrap();
            assert!(st.accelerating && st.weight < 1e-4);
        }
        let settled = (0..500)
            .position(|_| !gate.update(DT, rest).unwrap().accelerating)
            .expect("still accelerating 10 s after the burst");
        // With the cap at 2 m/s² the level falls from 2 to the 0.5 m/s² tolerance in
        // ln(16)·0.5 s ≈ 1.4 s; without it, from 262 m/s² in ≈ 6.3 s.
        assert!(settled as f32 * DT < 2.0, "{settled} samples");
    }
}
