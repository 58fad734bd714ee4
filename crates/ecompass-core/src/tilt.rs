//! Tilt compensation: heading from one accelerometer and one magnetometer sample.
//!
//! The vector formulation has no Euler-angle singularity: with `down = −acc/|acc|` (the
//! accelerometer measures specific force, which points up), `east = down × field` and
//! `north = east × down`, all in body coordinates, the heading of the body x axis is
//! `atan2(east.x, north.x)`. It holds in any right-handed body frame, so NED/FRD and ENU/FLU give
//! the same heading for the same physical attitude.
//!
//! ```
//! use ecompass_core::tilt::tilt_compensated_heading;
//! use glam::Vec3;
//! // Level (NED body), field pointing north and down: heading 0.
//! let acc = Vec3::new(0.0, 0.0, -9.81);
//! let mag = Vec3::new(20.0, 0.0, 45.0);
//! let h = tilt_compensated_heading(acc, mag).unwrap();
//! assert!(h.abs() < 1e-6);
//! ```
use crate::conventions::wrap_2pi;
use glam::Vec3;

/// Magnetic heading of the body x axis, radians in `[0, 2π)`, from a specific-force sample `acc`
/// (m/s²) and a calibrated field sample `mag` (µT), both in the body frame.
///
/// Returns `None` when the inputs are not finite, when either vector is zero, or when the field is
/// (nearly) parallel to gravity so that no horizontal component is left.
pub fn tilt_compensated_heading(acc: Vec3, mag: Vec3) -> Option<f32> {
    if !acc.is_finite() || !mag.is_finite() {
        return None;
    }
    let down = (-acc).try_normalize()?;
    let east = down.cross(mag).try_normalize()?;
    let north = east.cross(down);
    let heading = wrap_2pi(libm::atan2f(east.x, north.x));
    heading.is_finite().then_some(heading)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::{angle_diff, specific_force_at_rest, EarthField, EulerAngles, Frame};

    #[test]
    fn matches_the_orientation_heading_in_both_frames() {
        let field = EarthField::from_degrees(50.0, 66.0, 0.0);
        for frame in [Frame::Ned, Frame::Enu] {
            for (roll, pitch, yaw) in [(0.0, 0.0, 1.0), (0.5, -0.4, 4.0), (2.8, 1.2, 5.9)] {
                let q = EulerAngles { roll, pitch, yaw }.to_quat(frame);
                let acc = specific_force_at_rest(q, frame);
                let mag = q.inverse() * field.vector(frame);
                let h = tilt_compensated_heading(acc, mag).unwrap();
                assert!(angle_diff(h, yaw).abs() < 1e-4, "{frame:?} {h} vs {yaw}");
            }
        }
    }

    #[test]
    fn rejects_degenerate_input() {
        let acc = Vec3::new(0.0, 0.0, -9.81);
        assert!(tilt_compensated_heading(Vec3::ZERO, Vec3::X).is_none());
        assert!(tilt_compensated_heading(acc, Vec3::ZERO).is_none());
        assert!(tilt_compensated_heading(acc, Vec3::new(0.0, 0.0, 30.0)).is_none());
        assert!(tilt_compensated_heading(acc, Vec3::new(f32::NAN, 0.0, 1.0)).is_none());
    }
}
