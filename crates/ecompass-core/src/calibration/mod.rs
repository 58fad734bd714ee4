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
//! | [`MagCalibrator`] | streaming calibrator for firmware: 4 KiB, coverage and gap feedback |
//! | [`calibrate_accel`] | accelerometer offset, scale and cross-axis from static poses |
//! | [`GyroBiasEstimator`] | gyroscope bias from periods of rest, with its rest detector |
//! | [`RecordError`] | why a stored record was rejected |
//!
//! How the batch fit works: the samples are centred and scaled (so that f32 suffices), the
//! corrected general quadric is fitted by algebraic least squares (with the trace constraint
//! `a + b + c = 3`), then refined by robust Levenberg–Marquardt on the distance of the samples
//! from the ellipsoid `|W (m − v)| = B` (a Cauchy loss, so outliers do not drag it). Before any
//! of this the data must be finite, spread in 3-D (not a point, line or plane) and cover enough
//! of the sphere for the model; after it, `W` must be positive definite, the field strength
//! plausible and the fit error below the limit.
//! Every failure is a [`CalibrationError`] saying why.
// `!(x > y)` is used on purpose throughout: unlike `x <= y` it is also true when `x` is NaN,
// so a NaN can never pass a validity check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod accel;
mod batch;
mod convert;
mod eigen;
mod error;
mod gyro_bias;
mod planar;
mod quadric;
mod record;
mod refine;
mod regions;
mod samples;
mod streaming;

pub use accel::{calibrate_accel, AccelCalibration, AccelSettings};
pub use error::CalibrationError;
pub use gyro_bias::{GyroBiasEstimator, GyroBiasSettings, GyroCalibration, RestDetector};
pub use record::{RecordError, RECORD_LEN};
pub use regions::{region_centre, REGION_COUNT};
pub use streaming::{BodyAxis, Gaps, MagCalibrator, Quality, STORE_CAPACITY};

use crate::conventions::{EarthField, Frame};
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
    /// principal standard deviation of the readings (default 0.2; a level turntable with ±3°
    /// wobble gives about 0.05, a half-sphere of directions about 0.5).
    pub min_thickness: f32,
    /// Coverage the hard-iron and axis-aligned models need: fraction of the 54 equal-area
    /// regions of field directions that hold a sample (default 0.2).
    pub min_coverage: f32,
    /// Coverage the full model needs (default 0.35; a device tilted up to ±60° without turning
    /// upside down covers about half the sphere).
    pub min_coverage_full: f32,
    /// Coverage the planar model needs: fraction of the twelve 30° sectors of the horizontal
    /// circle that hold a sample (default 0.75).
    pub min_planar_coverage: f32,
    /// Largest accepted fit error (see [`MagCalibration::fit_error`]), % of the field strength
    /// (default 5: about 2.5 µT RMS at 50 µT, several times a MEMS magnetometer's noise; a
    /// disturbed or non-ellipsoidal data set is refused with [`CalibrationError::PoorFit`]).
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
            min_thickness: 0.2,
            min_coverage: 0.2,
            min_coverage_full: 0.35,
            min_planar_coverage: 0.75,
            max_fit_error: 5.0,
            max_planar_fit_error: 35.0,
            outlier_scale: 4.0,
            known_field: None,
            frame: Frame::Ned,
        }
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
    batch::calibrate_set(samples, model, settings)
}
