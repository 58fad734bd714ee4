//! The validity checks a fit is judged by: coverage, field range, fit error.
use super::convert::vec_from_na;
use super::quadric::{algebraic_fit, scatter, Shape};
use super::regions::RegionSet;
use super::samples::{spread, SampleSet, Spread};
use super::{CalibrationError, CalibrationSettings};
use nalgebra::Vector3;

/// Coverage (fraction of the 54 equal-area regions) of the samples around `centre`
/// (normalised coordinates).
pub(crate) fn coverage_around(set: &dyn SampleSet, spread: &Spread, centre: &Vector3<f32>) -> f32 {
    let c = vec_from_na(centre);
    let mut regions = RegionSet::default();
    for i in 0..set.count() {
        regions.insert(spread.normalise(set.sample(i)) - c);
    }
    regions.coverage()
}

/// Coverage of the samples around their algebraic sphere's centre, if it can be fitted.
pub(super) fn sphere_coverage(set: &dyn SampleSet) -> Option<f32> {
    let spread = spread(set).ok()?;
    let sphere = algebraic_fit(&scatter(set, &spread), Shape::HardIron).ok()?;
    Some(coverage_around(set, &spread, &sphere.centre))
}

/// Minimum coverage a shape needs.
pub(super) fn coverage_needed(shape: Shape, settings: &CalibrationSettings) -> f32 {
    match shape {
        Shape::Full => settings.min_coverage_full,
        _ => settings.min_coverage,
    }
}

/// Refuses a fit whose error (`sigma_fraction`, a fraction) exceeds `max` percent.
pub(crate) fn check_fit(sigma_fraction: f32, max: f32) -> Result<(), CalibrationError> {
    let fit_error = 100.0 * sigma_fraction;
    if fit_error <= max {
        Ok(())
    } else {
        Err(CalibrationError::PoorFit { fit_error, max })
    }
}

pub(crate) fn check_range(field: f32, min: f32, max: f32) -> Result<(), CalibrationError> {
    if field.is_finite() && field >= min && field <= max {
        Ok(())
    } else {
        Err(CalibrationError::FieldOutOfRange {
            field_strength: field,
            min,
            max,
        })
    }
}
