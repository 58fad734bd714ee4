//! The measurement models: the first orientation, the tilt and heading residuals, the sample check.
use super::*;
use crate::fastmath::{length, try_normalize};

/// The orientation (body → earth in `frame`) from one accelerometer sample and, if given, one
/// magnetometer sample (magnetic north; heading 0 without one). `None` if `acc` is too small.
pub fn initial_orientation(acc: Vec3, mag: Option<Vec3>, frame: Frame) -> Option<Quat> {
    let up = acc.try_normalize()?;
    // A horizontal reference in the body: the field's horizontal part, or body x, or body y.
    let horizontal = |v: Vec3| (v - up * v.dot(up)).try_normalize();
    let north = mag
        .and_then(horizontal)
        .or_else(|| horizontal(Vec3::X))
        .or_else(|| horizontal(Vec3::Y))?;
    let east = north.cross(up);
    // Columns of the earth → body matrix are the earth axes in the body; transpose for body → earth.
    let earth_to_body = match frame {
        Frame::Ned => Mat3::from_cols(north, east, -up),
        Frame::Enu => Mat3::from_cols(east, north, up),
    };
    Some(Quat::from_mat3(&earth_to_body.transpose()).normalize())
}

/// The rotation vector (earth frame, horizontal) that carries the measured gravity direction
/// `R(q)·â` onto "up": `≈ (δθ_x, δθ_y)`. `None` if `acc` is zero.
pub fn tilt_residual(q: Quat, acc: Vec3, frame: Frame) -> Option<[f32; 2]> {
    Some(tilt_residual_unit(q, try_normalize(acc)?, frame))
}

/// [`tilt_residual`] of the unit vector `acc_unit` (normalised once for all the UKF's sigma
/// points).
pub(crate) fn tilt_residual_unit(q: Quat, acc_unit: Vec3, frame: Frame) -> [f32; 2] {
    let u = q * acc_unit;
    let up = frame.up();
    let axis = u.cross(up);
    let s = length(axis);
    let c = u.dot(up);
    // The small-angle series needs no guard against s = 0; atan2(s, c)/s does.
    let scale = if s > 1e-9 || c > 0.0 {
        angle_per_sine(s, c)
    } else {
        1.0
    };
    [axis.x * scale, axis.y * scale]
}

/// The rotation about the earth z axis (rad) that carries the horizontal part of the measured
/// field `R(q)·m` onto magnetic north (`declination` east of true north): `≈ δθ_z`. Also returns
/// the horizontal field strength (µT). `None` if the field has no horizontal part.
pub fn heading_residual(q: Quat, mag: Vec3, frame: Frame, declination: f32) -> Option<(f32, f32)> {
    heading_residual_to(q, mag, frame, heading_reference(frame, declination))
}

/// Magnetic north as a unit vector `[cos φ, sin φ]` in the horizontal plane (angle `φ`
/// counter-clockwise about +z from north), for [`heading_residual_to`]: computed once per filter.
pub(crate) fn heading_reference(frame: Frame, declination: f32) -> [f32; 2] {
    // Declination is clockwise from above: about +z that is −D in ENU (z up), +D in NED.
    let phi_ref = -frame.up().z * declination;
    let (sin, cos) = crate::sincos::sin_cos(phi_ref);
    [cos, sin]
}

/// [`heading_residual`] with magnetic north given as [`heading_reference`]: the angle from the
/// measured horizontal field to the reference, as `atan2` of their cross and dot products (no
/// absolute heading, no wrap; the small-angle series for the usual small residual).
pub(crate) fn heading_residual_to(
    q: Quat,
    mag: Vec3,
    frame: Frame,
    reference: [f32; 2],
) -> Option<(f32, f32)> {
    heading_residual_earth(q * mag, frame, reference)
}

/// [`heading_residual_to`] of the field already in the earth frame, `m = R(q)·mag`.
#[inline(always)]
pub(crate) fn heading_residual_earth(
    m: Vec3,
    frame: Frame,
    reference: [f32; 2],
) -> Option<(f32, f32)> {
    let north = frame.north();
    let left = Vec3::Z.cross(north); // 90° counter-clockwise about +z from north
    let (mn, ml) = (m.dot(north), m.dot(left));
    let horizontal = crate::fpu::sqrt(mn * mn + ml * ml);
    if horizontal.is_nan() || horizontal <= 1e-6 * length(m) || horizontal <= 0.0 {
        return None;
    }
    // φ_ref − φ with (cos φ, sin φ) = (mn, ml)/|B_h|: sin and cos of the difference, times |B_h|.
    let [cr, sr] = reference;
    let sin = sr * mn - cr * ml;
    let cos = cr * mn + sr * ml;
    Some((small_atan2(sin, cos), horizontal))
}

/// The sensitivity of [`heading_residual`] to the horizontal attitude error `(δθ_x, δθ_y)`:
/// `r ≈ δθ_z + h_x·δθ_x + h_y·δθ_y` with `h = −B_z·B_h/|B_h|²`, `B = R(q)·m` the measured field in
/// the earth frame. A tilt error about magnetic north swings the field's vertical part into the
/// horizontal and turns the measured heading by `tan(dip)` times the tilt error (2.2× at a 66°
/// dip): the magnetometer's heading is not independent of the tilt, and a filter that treats it
/// as such mistakes tilt errors (and the gyro bias that causes them) for heading errors.
/// `None` if the field has no horizontal part.
pub fn heading_tilt_sensitivity(q: Quat, mag: Vec3) -> Option<[f32; 2]> {
    heading_tilt_sensitivity_earth(q * mag)
}

/// [`heading_tilt_sensitivity`] of the field already in the earth frame, `m = R(q)·mag`.
#[inline(always)]
pub(crate) fn heading_tilt_sensitivity_earth(m: Vec3) -> Option<[f32; 2]> {
    let h2 = m.x * m.x + m.y * m.y;
    if h2.is_nan() || h2 <= 1e-12 * m.length_squared() || h2 <= 0.0 {
        return None;
    }
    let f = -m.z / h2;
    Some([f * m.x, f * m.y])
}

/// The earth-frame z component of `R(q)·v` (the third row of the rotation matrix times `v`):
/// a rate about earth +z without the whole rotation.
#[inline(always)]
pub(crate) fn rotated_z(q: Quat, v: Vec3) -> f32 {
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    2.0 * (x * z - w * y) * v.x + 2.0 * (y * z + w * x) * v.y + (1.0 - 2.0 * (x * x + y * y)) * v.z
}

/// Checks one sample: finite and within physical range (the limits keep every intermediate
/// product, e.g. `|a|²`, far from f32 overflow).
pub(crate) fn check_sample(gyr: Vec3, acc: Vec3, mag: Option<Vec3>) -> Result<(), FusionError> {
    let finite = gyr.is_finite() && acc.is_finite() && mag.is_none_or(|m| m.is_finite());
    if !finite {
        return Err(FusionError::NonFiniteInput);
    }
    let in_range = gyr.abs().max_element() <= 1e4
        && acc.abs().max_element() <= 1e5
        && mag.is_none_or(|m| m.abs().max_element() <= 1e6);
    if !in_range {
        return Err(FusionError::OutOfRange);
    }
    Ok(())
}
