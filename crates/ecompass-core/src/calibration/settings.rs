//! The settings of the magnetometer calibration, and their thresholds by name (for bindings
//! and command lines).
use crate::conventions::{EarthField, Frame};
use core::fmt;

/// Settings of the magnetometer calibration. Every field has a physical meaning; `default()`
/// suits a hand-held device on Earth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationSettings {
    /// Smallest plausible field strength, µT (default 15: the weakest geomagnetic field is
    /// about 22 µT, and soft iron may shrink it a little).
    pub min_field_strength: f32,
    /// Largest plausible field strength, µT (default 100: the strongest is about 67 µT).
    pub max_field_strength: f32,
    /// Thinnest sample cloud a 3-D model accepts: the ratio of the smallest to the largest
    /// principal standard deviation of the readings (default 0.13). It measures how far from
    /// level a turn goes, nearly whatever the dip: a level turntable with ±3° wobble gives
    /// about 0.05, ±8° 0.12, ±15° 0.21, an aircraft rolling ±25° at every heading 0.15, a
    /// half-sphere of directions 0.5. Below it `Auto` fits the planar model, which absorbs the
    /// vertical field's cross-coupling in its centre; a 3-D fit must determine that coupling
    /// from the tilts, and on the simulator it is the better of the two only from about ±10°
    /// of wobble (±8°: planar 1.9° of heading error against the full model's 3.4–5.0°; ±15°:
    /// 8.5° against 3.8–4.2°).
    pub min_thickness: f32,
    /// Largest standard error of the hard-iron offset, along its worst-determined direction,
    /// that a 3-D model accepts, % of the field strength (default 1, i.e. 0.5 µT at 50 µT, a
    /// heading error of about 0.6° at the worst tilt): the directions' Gauss–Newton dilution
    /// (the sphere's `(JᵀJ)⁻¹`) times the best shape's residual σ, so it grows with the noise
    /// and shrinks with √n and with the tilt range. A second guard beside
    /// [`min_thickness`](Self::min_thickness), for thick but noisy turns about one axis (6–13 %
    /// on a robot's turns, 2 % on a ±3° turntable); the aircraft cap gives 0.02 %, a hand-held
    /// sphere 0.01–0.3 %. Beyond it `Auto` fits the planar model.
    pub max_offset_uncertainty: f32,
    /// Streaming calibrator only: the thinnest cloud (as [`min_thickness`](Self::min_thickness))
    /// whose sphere centre the store trusts to sort samples into direction regions (default
    /// 0.2, about a device tilted ±30° at every heading; before that, samples are kept in
    /// arrival order).
    pub min_recentre_thickness: f32,
    /// Coverage the hard-iron and axis-aligned models need: fraction of the 54 equal-area
    /// regions of field directions that hold a sample (default 0.1: a cap of about 50°).
    pub min_coverage: f32,
    /// Coverage the full model needs (default 0.1). The directions a cap of samples leaves
    /// unseen are held by a weak prior that the soft iron is isotropic (a ridge toward the
    /// sphere, see the module docs), so a cap needs no more coverage for the full model than
    /// for the hard-iron one.
    pub min_coverage_full: f32,
    /// Coverage the planar model needs: fraction of the twelve 30° sectors of the turn circle
    /// that hold a sample (default 0.75).
    pub min_planar_coverage: f32,
    /// Largest angle, degrees, between the planar fit's turn axis found in the data (the
    /// samples' direction of smallest spread) and a sensor axis for the fit to take that sensor
    /// axis instead (default 30). A level device turns about its own vertical axis, while soft
    /// iron tilts the plane of its readings by a few degrees; a turn axis further from every
    /// sensor axis (a board mounted at an angle) is used as found.
    pub planar_axis_tolerance: f32,
    /// Largest accepted fit error (see [`MagCalibration::fit_error`](super::MagCalibration::fit_error)), % of the field strength
    /// (default 5: about 2.5 µT RMS at 50 µT, several times a MEMS magnetometer's noise; a
    /// disturbed or non-ellipsoidal data set is refused with [`CalibrationError::PoorFit`](super::CalibrationError::PoorFit)).
    pub max_fit_error: f32,
    /// Largest accepted fit error of the planar model, % of the horizontal intensity (default
    /// 35: a tilt wobble mixes the vertical field into the horizontal circle, about
    /// `tan(dip) · θ_rms` — 7 % for a ±3° wobble at a 66° dip, 26 % for ±8° — which spreads the
    /// residuals but hardly biases a level heading).
    pub max_planar_fit_error: f32,
    /// Scale of the Cauchy loss in units of the robust residual σ (default 4: 98 % efficiency
    /// on Gaussian noise; a sample 10 σ off the ellipsoid keeps 14 % of the weight of a good
    /// one, 30 σ off 2 %).
    pub outlier_scale: f32,
    /// The Earth's field at the site, if known (e.g. from the WMM): used by the planar model to
    /// resolve the vertical offset and the field strength. Default `None`.
    pub known_field: Option<EarthField>,
    /// Frame convention of the body axes, for the sign of the vertical field in the planar
    /// model (default NED, body z down).
    pub frame: Frame,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        Self {
            min_field_strength: 15.0,
            max_field_strength: 100.0,
            min_thickness: 0.13,
            max_offset_uncertainty: 1.0,
            min_recentre_thickness: 0.2,
            min_coverage: 0.1,
            min_coverage_full: 0.1,
            min_planar_coverage: 0.75,
            planar_axis_tolerance: 30.0,
            max_fit_error: 5.0,
            max_planar_fit_error: 35.0,
            outlier_scale: 4.0,
            known_field: None,
            frame: Frame::Ned,
        }
    }
}

/// What a threshold accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// Finite and > 0.
    Positive,
    /// A fraction in 0..=1.
    Fraction,
    /// An angle in 0..=90 degrees.
    Angle,
}

impl Limit {
    fn admits(self, value: f32) -> bool {
        match self {
            Limit::Positive => value.is_finite() && value > 0.0,
            Limit::Fraction => (0.0..=1.0).contains(&value),
            Limit::Angle => (0.0..=90.0).contains(&value),
        }
    }
}

/// One real-valued threshold of [`CalibrationSettings`] by name.
#[derive(Clone, Copy, Debug)]
pub struct Threshold {
    /// The field's name, as in the struct.
    pub name: &'static str,
    /// What it accepts.
    pub limit: Limit,
    get: fn(&CalibrationSettings) -> f32,
    put: fn(&mut CalibrationSettings, f32),
}

impl Threshold {
    /// The threshold's value in `settings`.
    pub fn value(&self, settings: &CalibrationSettings) -> f32 {
        (self.get)(settings)
    }
}

macro_rules! thresholds {
    ($($name:ident: $limit:ident),* $(,)?) => {
        [$(Threshold {
            name: stringify!($name),
            limit: Limit::$limit,
            get: |s| s.$name,
            put: |s, v| s.$name = v,
        }),*]
    };
}

/// Every real-valued field of [`CalibrationSettings`] (all but `known_field` and `frame`).
pub const THRESHOLDS: [Threshold; 12] = thresholds![
    min_field_strength: Positive,
    max_field_strength: Positive,
    min_thickness: Fraction,
    max_offset_uncertainty: Positive,
    min_recentre_thickness: Fraction,
    min_coverage: Fraction,
    min_coverage_full: Fraction,
    min_planar_coverage: Fraction,
    planar_axis_tolerance: Angle,
    max_fit_error: Positive,
    max_planar_fit_error: Positive,
    outlier_scale: Positive,
];

/// Why [`CalibrationSettings::set`] refused a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SettingError {
    /// No threshold has this name.
    UnknownField,
    /// The value is outside what the threshold accepts.
    OutOfRange(Limit),
    /// `min_field_strength` is not below `max_field_strength`.
    EmptyFieldRange,
}

impl fmt::Display for SettingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SettingError::UnknownField => "no such calibration threshold",
            SettingError::OutOfRange(Limit::Positive) => "must be positive and finite",
            SettingError::OutOfRange(Limit::Fraction) => "must be a fraction in 0..=1",
            SettingError::OutOfRange(Limit::Angle) => "must be an angle in 0..=90 degrees",
            SettingError::EmptyFieldRange => {
                "leaves no field strength: min_field_strength must be below max_field_strength"
            }
        })
    }
}

impl core::error::Error for SettingError {}

impl CalibrationSettings {
    /// Sets the threshold `name` (see [`THRESHOLDS`]) to `value`, checked against its
    /// [`Limit`]; on error nothing changes. Thresholds that must agree with each other are
    /// checked by [`check`](Self::check), once all are set.
    ///
    /// ```
    /// use ecompass_core::calibration::{CalibrationSettings, SettingError};
    ///
    /// let mut settings = CalibrationSettings::default();
    /// settings.set("max_fit_error", 8.0).unwrap();
    /// assert_eq!(settings.max_fit_error, 8.0);
    /// assert_eq!(settings.set("min_coverage", 1.5), Err(SettingError::OutOfRange(
    ///     ecompass_core::calibration::Limit::Fraction)));
    /// ```
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SettingError> {
        let threshold = THRESHOLDS
            .iter()
            .find(|t| t.name == name)
            .ok_or(SettingError::UnknownField)?;
        let v = value as f32;
        if !threshold.limit.admits(v) {
            return Err(SettingError::OutOfRange(threshold.limit));
        }
        (threshold.put)(self, v);
        Ok(())
    }

    /// Checks that the thresholds agree with each other (the field range is not empty).
    pub fn check(&self) -> Result<(), SettingError> {
        if self.min_field_strength < self.max_field_strength {
            Ok(())
        } else {
            Err(SettingError::EmptyFieldRange)
        }
    }
}
