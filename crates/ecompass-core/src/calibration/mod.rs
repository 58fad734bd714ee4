//! Calibration: magnetometer hard and soft iron (batch, streaming, planar), accelerometer offset
//! and scale, gyroscope bias, and a fixed-size record to keep them in flash.
//!
//! A magnetometer near iron reads `m = S·b + h`: the hard-iron offset `h` shifts the sphere of
//! readings, the soft iron `S` stretches it into an ellipsoid. A [`MagCalibration`] undoes it,
//! `apply(m) = W·(m − hard_iron)`, with `W` the symmetric soft-iron correction, so that
//! `|apply(m)| ≈ field_strength` in every orientation.
//!
//! ```
//! use ecompass_core::calibration::{calibrate, CalibrationSettings, MagModel};
//! use glam::{Mat3, Vec3};
//!
//! // Readings of a 48 µT field in 200 directions, on a board with hard and soft iron.
//! let soft = Mat3::from_cols(
//!     Vec3::new(1.2, 0.1, 0.0),
//!     Vec3::new(0.1, 0.9, 0.0),
//!     Vec3::new(0.0, 0.0, 1.0),
//! );
//! let hard = Vec3::new(25.0, -40.0, 10.0);
//! let golden = core::f32::consts::PI * (3.0 - 5f32.sqrt());
//! let samples: Vec<Vec3> = (0..200)
//!     .map(|k| {
//!         let z = 1.0 - (k as f32 + 0.5) / 100.0;
//!         let r = (1.0 - z * z).sqrt();
//!         let b = 48.0 * Vec3::new(r * (golden * k as f32).cos(), r * (golden * k as f32).sin(), z);
//!         soft * b + hard
//!     })
//!     .collect();
//!
//! let cal = calibrate(&samples, MagModel::Auto, &CalibrationSettings::default()).unwrap();
//! assert_eq!(cal.model, MagModel::Full);
//! assert!((cal.hard_iron - hard).length() < 0.01);
//! // Every corrected reading has the same length again.
//! for m in &samples {
//!     assert!((cal.apply(*m).length() - cal.field_strength).abs() < 0.01);
//! }
//! // Kept in 64 bytes with a CRC, e.g. in flash:
//! let bytes = cal.to_bytes();
//! assert_eq!(ecompass_core::calibration::MagCalibration::from_bytes(&bytes).unwrap(), cal);
//! ```
//!
//! | item | what |
//! |---|---|
//! | [`calibrate`] | batch fit of a slice of samples, with the model of your choice or [`MagModel::Auto`] |
//! | [`calibrate_report`] | the same with the fit's quality, and with [`Validity::Warn`] a fit that fails a check |
//! | [`CalibrationSettings`] | every threshold, documented; [`THRESHOLDS`] by name |
//! | [`MagCalibrator`] | streaming calibrator for firmware: 4 KiB, coverage and gap feedback |
//! | [`calibrate_accel`] | accelerometer offset, scale and cross-axis from static poses |
//! | [`GyroBiasEstimator`] | gyroscope bias from periods of rest, with its rest detector |
//! | [`RecordError`] | why a stored record was rejected |
//!
//! How the batch fit works: the samples are centred and scaled (so that f32 suffices), the
//! corrected general quadric is fitted by algebraic least squares (with the trace constraint
//! `a + b + c = 3`), then refined by robust Levenberg–Marquardt on the distance of the samples
//! from the ellipsoid `|W (m − v)| = B` (a Cauchy loss, so outliers do not drag it). A weak
//! prior that the soft iron is isotropic (a ridge toward the sphere) holds the directions a cap
//! of samples leaves unseen, so an aircraft rolling ±25° at every heading gets a 3-D fit, not a
//! planar one. Validity follows the data: the samples must be finite and spread in 3-D, and
//! the hard-iron offset must be determined — its standard error, from the directions' geometry
//! and the fit's noise, below [`CalibrationSettings::max_offset_uncertainty`]; turns about one
//! axis leave it undetermined along that axis, and [`MagModel::Auto`] then fits the planar
//! model about the axis found in the data. After the fit, `W` must be positive definite, the
//! field strength plausible and the fit error below the limit.
//! Every failure is a [`CalibrationError`] saying why.
// `!(x > y)` is used on purpose throughout: unlike `x <= y` it is also true when `x` is NaN,
// so a NaN can never pass a validity check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod accel;
mod batch;
mod convert;
mod dilution;
mod eigen;
mod error;
mod feedback;
mod gyro_bias;
mod moments;
mod planar;
mod quadric;
mod record;
mod refine;
mod regions;
mod report;
mod samples;
mod settings;
mod store;
mod streaming;
mod validity;

pub use accel::{calibrate_accel, AccelCalibration, AccelSettings};
pub use error::CalibrationError;
pub use gyro_bias::{
    GyroBiasEstimator, GyroBiasSettings, GyroCalibration, RestDetector, RestSettings,
};
pub use record::{RecordError, RECORD_LEN};
pub use regions::{region_centre, REGION_COUNT};
pub use report::{CalibrationReport, Warnings, MAX_WARNINGS};
pub use settings::{CalibrationSettings, Limit, SettingError, Threshold, THRESHOLDS};
pub use store::STORE_CAPACITY;
pub use streaming::{BodyAxis, Gaps, MagCalibrator, Quality};

use glam::{Mat3, Vec3};

/// Which magnetometer error model to fit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum MagModel {
    /// The simplest of `HardIron`, `AxisAligned`, `Full` that is not significantly worse than
    /// the richer ones (an F-test on the robust residuals), among those the data supports
    /// (enough samples and coverage); `Planar` if the data is planar.
    #[default]
    Auto,
    /// Hard-iron offset only: 3 offsets + field strength (4 parameters).
    HardIron,
    /// Offset and one gain per sensor axis (7 parameters with the field strength).
    AxisAligned,
    /// Offset and a full symmetric soft-iron correction (10 parameters with the field strength).
    Full,
    /// Level rotations only: the horizontal ellipse, see [`CalibrationSettings::known_field`].
    Planar,
}

impl MagModel {
    /// The model's code in a stored record.
    pub(crate) fn code(self) -> u8 {
        match self {
            MagModel::Auto => 0,
            MagModel::HardIron => 1,
            MagModel::AxisAligned => 2,
            MagModel::Full => 3,
            MagModel::Planar => 4,
        }
    }

    pub(crate) fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            0 => MagModel::Auto,
            1 => MagModel::HardIron,
            2 => MagModel::AxisAligned,
            3 => MagModel::Full,
            4 => MagModel::Planar,
            _ => return None,
        })
    }
}

/// A magnetometer calibration: `apply(m) = soft_iron · (m − hard_iron)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagCalibration {
    /// Hard-iron offset `v`, µT, sensor frame.
    pub hard_iron: Vec3,
    /// Symmetric soft-iron correction `W` (dimensionless). For the 3-D models `det W = 1`, so it
    /// reshapes without rescaling; for a planar fit with a known field it scales to that field.
    pub soft_iron: Mat3,
    /// The field strength `B` the corrected readings have, µT: `|W (m − v)| ≈ B`.
    pub field_strength: f32,
    /// Fit error: robust RMS-equivalent (1.4826 × median absolute) of the samples' distance
    /// from the fitted ellipsoid (≈ `|W (m − v)| − B`), in **percent** of `B`. About
    /// `100 · σ_noise / B` for a good fit (planar model: percent of the horizontal intensity).
    pub fit_error: f32,
    /// The model that was fitted (never `Auto`).
    pub model: MagModel,
}

impl Default for MagCalibration {
    /// No correction: zero offset, identity, 50 µT, no fit.
    fn default() -> Self {
        Self {
            hard_iron: Vec3::ZERO,
            soft_iron: Mat3::IDENTITY,
            field_strength: 50.0,
            fit_error: 0.0,
            model: MagModel::HardIron,
        }
    }
}

impl MagCalibration {
    /// The calibrated field, µT: `soft_iron · (mag − hard_iron)`.
    pub fn apply(&self, mag: Vec3) -> Vec3 {
        self.soft_iron * (mag - self.hard_iron)
    }
}

/// Batch magnetometer calibration of `samples` (µT, sensor frame) with `model`.
///
/// Needs at least 12 samples for the hard-iron model, 18 for axis-aligned, 27 for full and 15
/// for planar; in practice 100 or more in as many orientations as possible. Never panics: bad or
/// insufficient data gives a [`CalibrationError`] that says why.
pub fn calibrate(
    samples: &[Vec3],
    model: MagModel,
    settings: &CalibrationSettings,
) -> Result<MagCalibration, CalibrationError> {
    calibrate_report(samples, model, settings, Validity::Refuse).map(|report| report.calibration)
}

/// What a failed validity check (coverage, thickness, offset uncertainty, field range, fit
/// error: the limits of [`CalibrationSettings`]) does to a fit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Validity {
    /// The fit is refused with the failure of the model that mattered (the richest one tried);
    /// [`MagModel::Auto`] chooses among the models that pass. What [`calibrate`] does.
    #[default]
    Refuse,
    /// The fit is returned with the failed checks in [`CalibrationReport::warnings`]; `Auto`
    /// still prefers a model that passes every check. Errors that leave nothing to fit (too
    /// few, non-finite or degenerate samples, no ellipsoid) are still errors.
    Warn,
}

/// The fit with the measures its validity was judged by; with [`Validity::Warn`] also when a
/// check fails, to inspect data that [`calibrate`] refuses or to accept a fit whose quality
/// you judge yourself.
///
/// ```
/// use ecompass_core::calibration::{calibrate, calibrate_report, CalibrationError};
/// use ecompass_core::calibration::{CalibrationSettings, MagModel, Validity};
/// use glam::Vec3;
///
/// // A 50 µT sphere whose field drifts by ±8 % during the calibration.
/// let golden = core::f32::consts::PI * (3.0 - 5f32.sqrt());
/// let samples: Vec<Vec3> = (0..400)
///     .map(|k| {
///         let z = 1.0 - (k as f32 + 0.5) / 200.0;
///         let r = (1.0 - z * z).sqrt();
///         let drift = 1.0 + 0.08 * (k as f32 * 0.05).sin();
///         50.0 * drift * Vec3::new(r * (golden * k as f32).cos(), r * (golden * k as f32).sin(), z)
///     })
///     .collect();
/// let settings = CalibrationSettings::default();
/// let refused = calibrate(&samples, MagModel::Auto, &settings).unwrap_err();
/// assert!(matches!(refused, CalibrationError::PoorFit { .. }));
///
/// let report = calibrate_report(&samples, MagModel::Auto, &settings, Validity::Warn).unwrap();
/// assert_eq!(report.warnings.first(), Some(refused));
/// assert!(report.calibration.fit_error > settings.max_fit_error);
/// ```
pub fn calibrate_report(
    samples: &[Vec3],
    model: MagModel,
    settings: &CalibrationSettings,
    validity: Validity,
) -> Result<CalibrationReport, CalibrationError> {
    batch::calibrate_set(&samples, model, settings, validity == Validity::Refuse)
}
