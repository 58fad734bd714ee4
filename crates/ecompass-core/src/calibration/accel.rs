//! Accelerometer calibration from static poses: offset, scale and cross-axis.
//!
//! At rest an accelerometer measures gravity, `|g|` in every orientation, so the readings
//! `a = S·g_body + bias` lie on an ellipsoid exactly like a magnetometer's, with the magnitude
//! known. The same fit applies (centring, quadric, robust refinement); the correction is scaled
//! so that corrected readings have the local gravity's magnitude. Feed it the mean reading of
//! each static pose (e.g. 1 s each, found with [`RestDetector`](super::RestDetector)); six poses
//! (each axis up and down) determine the axis-aligned model, nine or more in varied
//! orientations the full one. Like the magnetometer's, the symmetric correction cannot see a
//! rotation of the sensor axes.
//!
//! ```
//! use ecompass_core::calibration::{calibrate_accel, AccelSettings, MagModel};
//! use glam::Vec3;
//! let g = 9.80665;
//! // Six poses of a sensor with gains 1.02, 0.98, 1.01 and offset (0.1, -0.2, 0.05) m/s².
//! let gain = Vec3::new(1.02, 0.98, 1.01);
//! let bias = Vec3::new(0.1, -0.2, 0.05);
//! let poses: Vec<Vec3> = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z]
//!     .iter()
//!     .map(|&u| gain * (u * g) + bias)
//!     .collect();
//! let cal = calibrate_accel(&poses, MagModel::AxisAligned, &AccelSettings::default()).unwrap();
//! assert!((cal.bias - bias).length() < 1e-3);
//! assert!((cal.apply(poses[0]) - Vec3::X * g).length() < 1e-3);
//! ```
use super::batch::fit_3d;
use super::convert::mat_from_na;
use super::quadric::to_physical;
use super::quadric::Shape;
use super::samples::spread;
use super::{CalibrationError, CalibrationSettings, MagModel};
use crate::conventions::STANDARD_GRAVITY;
use glam::{Mat3, Vec3};

/// Settings of the accelerometer calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelSettings {
    /// The local magnitude of gravity, m/s² (default standard gravity, 9.80665; it varies by
    /// ±0.03 over the Earth's surface).
    pub gravity: f32,
    /// Largest relative deviation of the raw gravity magnitude from `gravity` that is
    /// plausible, 0..1 (default 0.2, i.e. 20 % gain error).
    pub tolerance: f32,
    /// Thinnest pose cloud accepted (see [`CalibrationSettings::min_thickness`]; default 0.2).
    pub min_thickness: f32,
    /// Scale of the robust loss in units of the residual σ (default 4, see
    /// [`CalibrationSettings::outlier_scale`]).
    pub outlier_scale: f32,
}

impl Default for AccelSettings {
    fn default() -> Self {
        Self {
            gravity: STANDARD_GRAVITY,
            tolerance: 0.2,
            min_thickness: 0.2,
            outlier_scale: 4.0,
        }
    }
}

/// An accelerometer calibration: `apply(a) = correction · (a − bias)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelCalibration {
    /// Offset, m/s², sensor frame.
    pub bias: Vec3,
    /// Symmetric scale and cross-axis correction (≈ the inverse of the sensor's scale matrix).
    pub correction: Mat3,
    /// Fit error: robust RMS-equivalent of `|apply(a)| − g`, % of g.
    pub fit_error: f32,
    /// The model fitted: `HardIron` (offset + one gain), `AxisAligned` (offset + three gains) or
    /// `Full` (offset + symmetric matrix).
    pub model: MagModel,
}

impl Default for AccelCalibration {
    /// No correction.
    fn default() -> Self {
        Self {
            bias: Vec3::ZERO,
            correction: Mat3::IDENTITY,
            fit_error: 0.0,
            model: MagModel::HardIron,
        }
    }
}

impl AccelCalibration {
    /// The calibrated specific force, m/s².
    pub fn apply(&self, acc: Vec3) -> Vec3 {
        self.correction * (acc - self.bias)
    }
}

/// Calibrates an accelerometer from the mean readings of static poses (m/s², sensor frame).
///
/// `model`: `HardIron`, `AxisAligned`, `Full`, or `Auto` (the simplest that is not
/// significantly worse); `Planar` is refused with [`CalibrationError::Planar`]. The model needs
/// at least as many poses as it has parameters (4, 6 or 9).
pub fn calibrate_accel(
    poses: &[Vec3],
    model: MagModel,
    settings: &AccelSettings,
) -> Result<AccelCalibration, CalibrationError> {
    let shape = match model {
        MagModel::Auto => None,
        MagModel::HardIron => Some(Shape::HardIron),
        MagModel::AxisAligned => Some(Shape::AxisAligned),
        MagModel::Full => Some(Shape::Full),
        MagModel::Planar => {
            return Err(CalibrationError::Planar {
                thickness: 0.0,
                min: settings.min_thickness,
            })
        }
    };
    let g = settings.gravity;
    let fit_settings = CalibrationSettings {
        min_field_strength: g * (1.0 - settings.tolerance),
        max_field_strength: g * (1.0 + settings.tolerance),
        min_thickness: settings.min_thickness,
        // A handful of static poses: the thickness check guards them (the offset's standard
        // error assumes many samples of one noise).
        max_offset_uncertainty: f32::INFINITY,
        // A handful of poses cannot cover many regions; the thickness check guards the fit.
        min_coverage: 0.0,
        min_coverage_full: 0.0,
        // Static poses fit to ~0.01 %; 2 % means a moving or disturbed pose.
        max_fit_error: 2.0,
        outlier_scale: settings.outlier_scale,
        ..CalibrationSettings::default()
    };
    let Some(fit) = fit_3d(&poses, shape, &fit_settings, 1, true)? else {
        // Only reached for planar poses (all with one axis horizontal, say).
        return Err(CalibrationError::Planar {
            thickness: spread(&poses).map_or(0.0, |s| s.thickness()),
            min: settings.min_thickness,
        });
    };
    let (bias, w, radius) = to_physical(&fit.ellipsoid, &fit.spread)?;
    let model = match fit.shape {
        Shape::HardIron => MagModel::HardIron,
        Shape::AxisAligned => MagModel::AxisAligned,
        _ => MagModel::Full,
    };
    Ok(AccelCalibration {
        bias,
        correction: mat_from_na(&(w * (g / radius))),
        fit_error: 100.0 * fit.sigma,
        model,
    })
}
