//! Planar calibration: a level turntable, a car, a boat — rotations about the vertical only.
//!
//! Level rotations sweep the field's horizontal component around a circle while its vertical
//! component stays constant, so the readings lie in a plane and no 3-D model is determined
//! (the fits refuse them with [`CalibrationError::Planar`]). What *is* determined is the
//! horizontal ellipse in the sensor's x–y plane (the device's z axis is taken as vertical): for a
//! level device the raw horizontal reading is `S₂ b_h + (h_h + s_z B_z)`, an ellipse whose centre
//! absorbs the vertical field's cross-coupling, so the 2-D fit gives exactly what a level heading
//! needs. It is fitted like the 3-D case (algebraic conic with trace constraint, then the robust
//! geometric refinement).
//!
//! The vertical offset cannot be seen from level data. With a known field (intensity and
//! inclination, e.g. from the World Magnetic Model) the calibration is scaled so that the
//! horizontal circle has the known horizontal intensity, the z gain is taken as the mean
//! horizontal gain, and the z offset is chosen so that a level device reads the known vertical
//! component; `|apply(m)|` then reads the known intensity. Without it, `hard_iron.z` is 0, the z
//! gain is 1 and `field_strength` is the horizontal intensity seen: use such a calibration for
//! level headings only.
use super::batch::{check_fit, check_range};
use super::convert::mat_from_na;
use super::quadric::{algebraic_fit, scatter, Shape};
use super::refine::refine;
use super::samples::{spread, Horizontal, SampleSet};
use super::{CalibrationError, CalibrationSettings, MagCalibration, MagModel};
use glam::Vec3;
use nalgebra::{Matrix2, Matrix3};

/// Circle sectors for the planar coverage (30° each).
const SECTORS: usize = 12;

/// The planar fit of `set` (see the module docs).
pub(crate) fn fit<S: SampleSet + ?Sized>(
    set: &S,
    settings: &CalibrationSettings,
) -> Result<MagCalibration, CalibrationError> {
    let n = set.count();
    let needed = 3 * Shape::Planar.parameters();
    if n < needed {
        return Err(CalibrationError::TooFewSamples { needed, got: n });
    }
    // Finite check and spread on the full samples first (the error index refers to them).
    spread(set)?;
    let horizontal = Horizontal(set);
    let sp = spread(&horizontal)?;
    let m = scatter(&horizontal, &sp);
    let start = algebraic_fit(&m, Shape::Planar)?;
    // Coverage of the circle around the fitted centre.
    let mut hit = 0u16;
    for i in 0..n {
        let x = sp.normalise(horizontal.sample(i));
        let a = libm::atan2f(x.y - start.centre.y, x.x - start.centre.x) + core::f32::consts::PI;
        let k = ((a / core::f32::consts::TAU * SECTORS as f32) as usize).min(SECTORS - 1);
        hit |= 1 << k;
    }
    let coverage = hit.count_ones() as f32 / SECTORS as f32;
    if coverage < settings.min_planar_coverage {
        return Err(CalibrationError::InsufficientCoverage {
            coverage,
            needed: settings.min_planar_coverage,
        });
    }
    let refined = refine(
        &horizontal,
        &sp,
        &start,
        Shape::Planar,
        settings.outlier_scale,
    );
    check_fit(refined.sigma_fraction, settings.max_planar_fit_error)?;
    let e = refined.ellipsoid;
    let w2 = Matrix2::new(e.w[(0, 0)], e.w[(0, 1)], e.w[(1, 0)], e.w[(1, 1)]) / sp.scale;
    let det2 = w2.determinant();
    if !(det2 > 0.0 && w2[(0, 0)] > 0.0) {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    // Geometric-mean radius of the raw ellipse, µT.
    let radius = 1.0 / libm::sqrtf(det2);
    let centre = sp.centroid + Vec3::new(e.centre.x, e.centre.y, 0.0) * sp.scale;
    let mean_z = (0..n).map(|i| set.sample(i).z).sum::<f32>() / n as f32;
    let (gain, z_gain, z_offset, field_strength) = match settings.known_field {
        Some(field) => {
            let horizontal_intensity = field.horizontal_intensity();
            let vertical = field.vector(settings.frame).z;
            // The raw total field if the z gain equals the mean horizontal gain.
            let seen = field.intensity * radius / horizontal_intensity;
            check_range(
                seen,
                settings.min_field_strength,
                settings.max_field_strength,
            )?;
            let z_gain = horizontal_intensity / radius;
            (
                horizontal_intensity,
                z_gain,
                mean_z - vertical / z_gain,
                field.intensity,
            )
        }
        None => {
            check_range(radius, 0.0, settings.max_field_strength)?;
            (radius, 1.0, 0.0, radius)
        }
    };
    let w2 = w2 * gain;
    let w = Matrix3::new(
        w2[(0, 0)],
        w2[(0, 1)],
        0.0,
        w2[(1, 0)],
        w2[(1, 1)],
        0.0,
        0.0,
        0.0,
        z_gain,
    );
    let hard_iron = Vec3::new(centre.x, centre.y, z_offset);
    Ok(MagCalibration {
        hard_iron,
        soft_iron: mat_from_na(&w),
        field_strength,
        fit_error: 100.0 * refined.sigma_fraction,
        model: MagModel::Planar,
    })
}
