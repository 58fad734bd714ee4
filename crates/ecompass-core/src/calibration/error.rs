//! Why a calibration could not be computed.
use core::fmt;

/// A calibration that could not be computed, and why. Every variant's `Display` says what went
/// wrong and what to do about it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CalibrationError {
    /// Fewer samples than the requested model needs.
    TooFewSamples {
        /// Samples the model needs.
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// A sample holds NaN or ±∞ (the sample at `index`; 0 for a streamed sample).
    NonFiniteInput {
        /// Position of the first bad sample.
        index: usize,
    },
    /// A streamed sample is beyond the range the fixed-size store can hold.
    SampleOutOfRange {
        /// The largest axis magnitude of the sample, µT.
        magnitude: f32,
        /// The store's limit per axis, µT.
        max: f32,
    },
    /// The samples span only a point (`dimensions` 0) or a line (1): the device was not rotated.
    Degenerate {
        /// 0 for (nearly) identical samples, 1 for (nearly) collinear samples.
        dimensions: u8,
    },
    /// The samples lie (nearly) in one plane, so a 3-D model cannot be fitted: the device only
    /// turned about one axis. Tilt it through other orientations, or use `MagModel::Planar`.
    Planar {
        /// Spread of the samples across the plane relative to their spread along it (the ratio
        /// of the smallest to the largest principal standard deviation).
        thickness: f32,
        /// The smallest ratio a 3-D model accepts.
        min: f32,
    },
    /// The samples do not determine the hard-iron offset in 3-D: its standard error along
    /// `axis` exceeds the limit. The device turned about (nearly) one axis only.
    UndeterminedOffset {
        /// Standard error of the offset along `axis`, % of the field strength.
        uncertainty: f32,
        /// The largest accepted, %.
        max: f32,
        /// The worst-determined direction (≈ the turn axis), unit vector, sensor frame.
        axis: [f32; 3],
    },
    /// The samples do not cover enough of the sphere of field directions for the model.
    InsufficientCoverage {
        /// Fraction of the equal-area sphere regions that hold a sample, 0..1.
        coverage: f32,
        /// The fraction the model needs.
        needed: f32,
    },
    /// Planar model: the turn does not go round enough of the circle.
    IncompleteTurn {
        /// Fraction of the twelve 30° sectors of the turn circle that hold a sample, 0..1.
        coverage: f32,
        /// The fraction the planar model needs.
        needed: f32,
    },
    /// The fitted quadric is not an ellipsoid (an eigenvalue of its matrix is not positive): the
    /// data is too noisy, too sparse or disturbed.
    NotAnEllipsoid,
    /// The samples do not lie on an ellipsoid (planar model: a horizontal ellipse) well enough:
    /// the robust fit error exceeds the limit (a magnet or iron moved relative to the sensor,
    /// the field changed during the calibration, or a "level" rotation tilted a lot).
    PoorFit {
        /// The fit error, % of the field strength.
        fit_error: f32,
        /// The largest accepted, %.
        max: f32,
    },
    /// The planar fit's horizontal intensity (no known field given) is beyond the plausible.
    HorizontalFieldOutOfRange {
        /// The fitted radius of the horizontal circle, µT.
        horizontal_intensity: f32,
        /// The largest plausible, µT (the settings' `max_field_strength`).
        max: f32,
    },
    /// The fitted field strength is outside the plausible range.
    FieldOutOfRange {
        /// The fitted field strength, µT (m/s² for an accelerometer).
        field_strength: f32,
        /// Smallest plausible value.
        min: f32,
        /// Largest plausible value.
        max: f32,
    },
    /// The normal equations are numerically singular, e.g. because of too many identical samples.
    Singular,
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TooFewSamples { needed, got } => write!(
                f,
                "too few samples: the model needs at least {needed}, got {got}; collect more while rotating the device"
            ),
            Self::NonFiniteInput { index } => write!(
                f,
                "sample {index} is not finite (NaN or infinity); check the sensor read-out"
            ),
            Self::SampleOutOfRange { magnitude, max } => write!(
                f,
                "sample component {magnitude} µT exceeds the store's ±{max} µT; check the sensor's unit and scale"
            ),
            Self::Degenerate { dimensions: 0 } => write!(
                f,
                "all samples are (nearly) the same; rotate the device through many orientations"
            ),
            Self::Degenerate { .. } => write!(
                f,
                "the samples lie on a line; rotate the device through many orientations"
            ),
            Self::Planar { thickness, min } => write!(
                f,
                "the samples lie in a plane (thickness {thickness:.3} < {min:.3}): the device turned about one axis only; tilt it through other orientations or use the planar model"
            ),
            Self::UndeterminedOffset {
                uncertainty,
                max,
                axis: [x, y, z],
            } => write!(
                f,
                "the samples do not determine the offset along the sensor axis ({x:.2}, {y:.2}, {z:.2}) (standard error {uncertainty:.1} % of the field > {max:.1} %): the device turned about that axis only; tilt it through other orientations, or use the planar model"
            ),
            Self::InsufficientCoverage { coverage, needed } => write!(
                f,
                "the samples cover {:.0} % of the directions, the model needs {:.0} %; rotate the device towards the missing directions",
                coverage * 100.0,
                needed * 100.0
            ),
            Self::IncompleteTurn { coverage, needed } => write!(
                f,
                "the turn covers {:.0} % of a full circle, the planar model needs {:.0} %; turn the device through a whole circle about its axis",
                coverage * 100.0,
                needed * 100.0
            ),
            Self::NotAnEllipsoid => write!(
                f,
                "the fit is not an ellipsoid; the data is too noisy, too sparse or magnetically disturbed: move away from magnets and iron and repeat"
            ),
            Self::PoorFit { fit_error, max } => write!(
                f,
                "the samples fit no ellipsoid well (fit error {fit_error:.2} % > {max:.2} %): a magnet or iron moved relative to the sensor, the field changed, or a level rotation was not level; move away from disturbances and repeat"
            ),
            Self::HorizontalFieldOutOfRange {
                horizontal_intensity,
                max,
            } => write!(
                f,
                "fitted horizontal field {horizontal_intensity:.1} exceeds the plausible {max:.1} µT; check the units, move away from magnetic disturbances, or widen the range in the settings"
            ),
            Self::FieldOutOfRange {
                field_strength,
                min,
                max,
            } => write!(
                f,
                "fitted field strength {field_strength:.1} is outside the plausible {min:.1}..{max:.1}; check the units, move away from magnetic disturbances, or widen the range in the settings"
            ),
            Self::Singular => write!(
                f,
                "the fit is numerically singular; collect samples in more varied orientations"
            ),
        }
    }
}

impl CalibrationError {
    /// Whether this is a failed validity check (coverage, thickness, offset uncertainty, field
    /// range, fit error), i.e. whether [`Validity::Warn`](super::Validity::Warn) would have
    /// returned the fit with this as a warning instead.
    pub fn is_validity_check(&self) -> bool {
        matches!(
            self,
            Self::Planar { .. }
                | Self::UndeterminedOffset { .. }
                | Self::InsufficientCoverage { .. }
                | Self::IncompleteTurn { .. }
                | Self::PoorFit { .. }
                | Self::FieldOutOfRange { .. }
                | Self::HorizontalFieldOutOfRange { .. }
        )
    }
}

impl core::error::Error for CalibrationError {}
