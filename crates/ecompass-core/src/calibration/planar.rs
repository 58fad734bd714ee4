//! Planar calibration: a level turntable, a car, a boat, a robot — turns about one axis only.
//!
//! Turns about one axis sweep the field's component across that axis around a circle while its
//! component along the axis stays constant, so the readings lie in a plane and no 3-D model is
//! determined (the 3-D fits refuse them with [`CalibrationError::UndeterminedOffset`] or
//! [`CalibrationError::Planar`]). What *is* determined is the ellipse in the turn plane. The
//! turn axis is found in the data, not assumed: the direction of the samples' smallest spread,
//! taken as the nearest sensor axis when within
//! [`planar_axis_tolerance`](super::CalibrationSettings::planar_axis_tolerance) of one (soft
//! iron tilts the plane of the readings a little, while a level device turns about its own
//! axis), so a board mounted on its side, or a log whose axes a driver swapped, is fitted in
//! its own plane. For a device level about that axis the raw in-plane reading is
//! `S₂ b_h + (h_h + s_a B_a)`, an ellipse whose centre absorbs the axial field's
//! cross-coupling, so the 2-D fit gives exactly what a heading about that axis needs. It is
//! fitted like the 3-D case (algebraic conic with trace constraint, then the robust geometric
//! refinement), in the plane's coordinates, and rotated back into the sensor frame.
//!
//! The offset along the axis cannot be seen from such data. With a known field (intensity and
//! inclination, e.g. from the World Magnetic Model) the calibration is scaled so that the
//! circle has the known horizontal intensity, the axial gain is taken as the mean in-plane gain,
//! and the axial offset is chosen so that the device reads the known vertical component along
//! the axis: with the frame convention's sign when the axis is the sensor's z axis, otherwise with the sign that leaves the smaller offset (which way is down cannot be
//! told from a turn). `|apply(m)|` then reads the known intensity. Without a known field the
//! axial offset is assumed 0 and the axial gain 1, and `field_strength` is the horizontal
//! intensity seen: use such a calibration for headings about the turn axis only.
use super::batch::{check_fit, check_range};
use super::convert::mat_from_na;
use super::quadric::{algebraic_fit, scatter, Shape};
use super::refine::refine;
use super::report::{CalibrationReport, Checks};
use super::samples::{spread, InPlane, SampleSet};
use super::{CalibrationError, CalibrationSettings, MagCalibration, MagModel};
use glam::{Mat3, Vec3};
use nalgebra::{Matrix2, Matrix3};

/// Circle sectors for the planar coverage (30° each).
const SECTORS: usize = 12;

/// The turn axis of samples whose smallest spread is along `normal`: the sensor axis nearest
/// to it if within `tolerance_deg`, else `normal` itself; pointing along its largest sensor
/// component.
fn turn_axis(normal: Vec3, tolerance_deg: f32) -> Vec3 {
    let largest = normal.abs().max_element();
    let n = if normal.to_array().contains(&largest) {
        normal
    } else {
        -normal
    };
    let cos_tolerance = crate::sincos::cos(tolerance_deg.to_radians());
    [Vec3::X, Vec3::Y, Vec3::Z]
        .into_iter()
        .find(|axis| n.dot(*axis) >= cos_tolerance)
        .unwrap_or(n)
}

/// The turn plane about unit `axis`: columns `e1, e2, axis`, a right-handed basis, the sensor
/// axes themselves for a turn about the sensor z axis.
fn turn_plane(axis: Vec3) -> Mat3 {
    let reference = if axis.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    let e1 = (reference - axis * reference.dot(axis)).normalize();
    Mat3::from_cols(e1, axis.cross(e1), axis)
}

/// The planar fit of `set` (see the module docs).
#[inline(never)] // 0.6 KB smaller out of line (Cortex-M4F)
pub(crate) fn fit(
    set: &dyn SampleSet,
    settings: &CalibrationSettings,
    strict: bool,
) -> Result<CalibrationReport, CalibrationError> {
    let n = set.count();
    let needed = 3 * Shape::Planar.parameters();
    if n < needed {
        return Err(CalibrationError::TooFewSamples { needed, got: n });
    }
    let mut checks = Checks::new(strict);
    // Finite check and spread on the full samples first (the error index refers to them).
    let raw = spread(set)?;
    let axis = turn_axis(raw.axes[2], settings.planar_axis_tolerance);
    let plane = turn_plane(axis);
    let in_plane = InPlane { set, plane };
    let sp = spread(&in_plane)?;
    let m = scatter(&in_plane, &sp);
    let start = algebraic_fit(&m, Shape::Planar)?;
    // Coverage of the circle around the fitted centre.
    let mut hit = 0u16;
    for i in 0..n {
        let x = sp.normalise(in_plane.sample(i));
        let a = libm::atan2f(x.y - start.centre.y, x.x - start.centre.x) + core::f32::consts::PI;
        let k = ((a / core::f32::consts::TAU * SECTORS as f32) as usize).min(SECTORS - 1);
        hit |= 1 << k;
    }
    let coverage = hit.count_ones() as f32 / SECTORS as f32;
    if coverage < settings.min_planar_coverage {
        checks.check(Err(CalibrationError::IncompleteTurn {
            coverage,
            needed: settings.min_planar_coverage,
        }))?;
    }
    // The shape through `black_box` (an identity): with it constant, LLVM clones the whole
    // refinement for the planar fit (6.5 KB more on a Cortex-M4F).
    let refined = refine(
        &in_plane,
        &sp,
        &start,
        core::hint::black_box(Shape::Planar),
        settings.outlier_scale,
    );
    checks.check(check_fit(
        refined.sigma_fraction,
        settings.max_planar_fit_error,
    ))?;
    let e = refined.ellipsoid;
    let w2 = Matrix2::new(e.w[(0, 0)], e.w[(0, 1)], e.w[(1, 0)], e.w[(1, 1)]) / sp.scale;
    let det2 = w2.determinant();
    if !(det2 > 0.0 && w2[(0, 0)] > 0.0) {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    // Geometric-mean radius of the raw ellipse, µT.
    let radius = 1.0 / crate::fpu::sqrt(det2);
    let centre = sp.centroid + Vec3::new(e.centre.x, e.centre.y, 0.0) * sp.scale;
    let mean_axial = (0..n).map(|i| set.sample(i).dot(axis)).sum::<f32>() / n as f32;
    let (gain, axial_gain, axial_offset, field_strength) = match settings.known_field {
        Some(field) => {
            let horizontal_intensity = field.horizontal_intensity();
            let vertical = field.vector(settings.frame).z;
            // The raw total field if the axial gain equals the mean horizontal gain.
            let seen = field.intensity * radius / horizontal_intensity;
            checks.check(check_range(
                seen,
                settings.min_field_strength,
                settings.max_field_strength,
            ))?;
            let axial_gain = horizontal_intensity / radius;
            // Turning about its own z axis, the device is level in its frame and the vertical
            // field has the frame's sign along the axis. About another axis, which way is down
            // is unknown: the sign that leaves the smaller offset is taken.
            let offset = |v: f32| mean_axial - v / axial_gain;
            let frame_sign = axis == Vec3::Z;
            let axial_offset =
                if frame_sign || libm::fabsf(offset(vertical)) <= libm::fabsf(offset(-vertical)) {
                    offset(vertical)
                } else {
                    offset(-vertical)
                };
            (
                horizontal_intensity,
                axial_gain,
                axial_offset,
                field.intensity,
            )
        }
        None => {
            if !(radius <= settings.max_field_strength) {
                checks.check(Err(CalibrationError::HorizontalFieldOutOfRange {
                    horizontal_intensity: radius,
                    max: settings.max_field_strength,
                }))?;
            }
            (radius, 1.0, 0.0, radius)
        }
    };
    let w2 = w2 * gain;
    let w_plane = Matrix3::new(
        w2[(0, 0)],
        w2[(0, 1)],
        0.0,
        w2[(1, 0)],
        w2[(1, 1)],
        0.0,
        0.0,
        0.0,
        axial_gain,
    );
    let soft_iron = plane * mat_from_na(&w_plane) * plane.transpose();
    let hard_iron = plane * Vec3::new(centre.x, centre.y, axial_offset);
    Ok(CalibrationReport {
        calibration: MagCalibration {
            hard_iron,
            soft_iron,
            field_strength,
            fit_error: 100.0 * refined.sigma_fraction,
            model: MagModel::Planar,
        },
        warnings: checks.warnings,
        coverage,
        thickness: raw.thickness(),
        offset_uncertainty: f32::INFINITY,
        turn_axis: Some(axis),
    })
}
