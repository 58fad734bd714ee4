//! Tilt compensation: roll, pitch and heading from one accelerometer and one magnetometer sample.
//!
//! **Roll and pitch** come from the accelerometer alone (at rest it measures `−g`):
//! with `d` the unit "down" vector in the FRD body frame (`d = −acc/|acc|`),
//! `roll = atan2(d_y, d_z)` and `pitch = atan2(−d_x, √(d_y² + d_z²))`. Both use `atan2` and
//! the square root that the source paper's eqs. (3)–(4) leave out.
//!
//! **Heading** uses the vector formulation, which has no Euler-angle singularity: with
//! `east = down × field` and `north = east × down` (all in body coordinates), the heading of the
//! body x axis is `atan2(east_x, north_x)`. It holds in any right-handed body frame, so NED/FRD
//! and ENU/FLU give the same heading for the same physical attitude, and it stays well-behaved up
//! to a few hundredths of a degree from pitch ±90°, where the heading of the x axis itself stops
//! being defined. The same three vectors give the whole attitude as a rotation matrix
//! ([`tilt_compensated_orientation`], the TRIAD construction), with no singularity at all.
//!
//! The paper's printed eqs. (6)–(7) are wrong (see DESIGN.md §1); the integration test
//! `tests/tilt.rs` shows by how much.
//!
//! ```
//! use ecompass_core::conventions::Frame;
//! use ecompass_core::tilt::{roll_pitch, tilt_compensated_heading};
//! use glam::Vec3;
//! // Level (NED body), field pointing north and down: heading 0, no tilt.
//! let acc = Vec3::new(0.0, 0.0, -9.81);
//! let mag = Vec3::new(20.0, 0.0, 45.0);
//! let h = tilt_compensated_heading(acc, mag).unwrap();
//! assert!(h.abs() < 1e-6);
//! let (roll, pitch) = roll_pitch(acc, Frame::Ned).unwrap();
//! assert!(roll.abs() < 1e-6 && pitch.abs() < 1e-6);
//! ```
use crate::conventions::{wrap_2pi, Frame};
use core::fmt;
use glam::{Mat3, Quat, Vec3};

/// Which sensor a rejected sample came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sensor {
    /// The accelerometer.
    Accelerometer,
    /// The magnetometer.
    Magnetometer,
}

/// Why a sample cannot be used. Estimators that reject a sample leave their state unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SampleError {
    /// The sensor's vector contains NaN or ±∞.
    NotFinite(Sensor),
    /// The sensor's vector has zero length, so it has no direction.
    ZeroLength(Sensor),
    /// The field is (nearly) parallel to gravity: no horizontal component, no heading
    /// (at a magnetic pole, or with a grossly wrong calibration).
    FieldAlongGravity,
    /// The sensor's vector is finite but beyond any physical reading (estimators only:
    /// |acc| > 10⁵ m/s² or |mag| > 10⁶ µT, as in the fusion filters).
    OutOfRange(Sensor),
}

impl fmt::Display for SampleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = |s: &Sensor| match s {
            Sensor::Accelerometer => "accelerometer",
            Sensor::Magnetometer => "magnetometer",
        };
        match self {
            SampleError::NotFinite(s) => write!(f, "{} sample is not finite", name(s)),
            SampleError::ZeroLength(s) => write!(f, "{} sample has zero length", name(s)),
            SampleError::FieldAlongGravity => {
                f.write_str("magnetic field is parallel to gravity: heading undefined")
            }
            SampleError::OutOfRange(s) => {
                write!(f, "{} sample is beyond any physical range", name(s))
            }
        }
    }
}

impl core::error::Error for SampleError {}

/// Checks one sample of a sensor and returns its unit vector.
/// [`unit`] and the length of `v`: the same unit vector as `try_normalize` (`v · (1/|v|)`).
#[inline(always)]
fn unit_and_length(v: Vec3, sensor: Sensor) -> Result<(Vec3, f32), SampleError> {
    // A square strictly between the smallest normal and infinity: every component is finite,
    // and the root's reciprocal positive and finite. Below |v| ≈ 1.1·10⁻¹⁹ the squares are
    // subnormal and the direction would come out non-unit (a vector of 10⁻²³ normalised to
    // length 0.7): physically such a reading is zero; beyond |v| ≈ 1.8·10¹⁹ the square is
    // infinite.
    let squared = v.length_squared();
    if squared > f32::MIN_POSITIVE && squared < f32::INFINITY {
        let length = crate::fpu::sqrt(squared);
        return Ok((v * (1.0 / length), length));
    }
    Err(unit_error(v, sensor))
}

/// Why [`unit_and_length`] refused `v`: a NaN or infinite component, else a length of zero
/// (or beyond any square).
#[cold]
#[inline(never)]
fn unit_error(v: Vec3, sensor: Sensor) -> SampleError {
    if v.is_finite() {
        SampleError::ZeroLength(sensor)
    } else {
        SampleError::NotFinite(sensor)
    }
}

pub(crate) fn unit(v: Vec3, sensor: Sensor) -> Result<Vec3, SampleError> {
    unit_and_length(v, sensor).map(|(unit, _)| unit)
}

/// The earth axes north, east and down as unit vectors in body coordinates, from a specific
/// force `acc` and a field `mag` (the TRIAD construction). Magnetic north when `mag` is the
/// measured field.
///
/// # Errors
/// See [`SampleError`].
pub fn earth_axes_in_body(acc: Vec3, mag: Vec3) -> Result<[Vec3; 3], SampleError> {
    unit_pair(acc, mag).map(|pair| earth_axes_of(&pair))
}

/// One validated accelerometer + magnetometer pair, as the estimators take it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UnitPair {
    /// Unit specific force (points up at rest).
    pub acc: Vec3,
    /// |acc|, m/s².
    pub acc_length: f32,
    /// Unit field.
    pub mag: Vec3,
    /// |mag|, µT.
    pub mag_length: f32,
    /// `down × unit field`: east, of length cos(dip).
    east: Vec3,
}

/// Validates a pair: finite, non-zero vectors and a field not parallel to gravity.
#[inline]
pub(crate) fn unit_pair(acc: Vec3, mag: Vec3) -> Result<UnitPair, SampleError> {
    let (acc, acc_length) = unit_and_length(acc, Sensor::Accelerometer)?;
    let (mag, mag_length) = unit_and_length(mag, Sensor::Magnetometer)?;
    let east = mag.cross(acc);
    // |down × mag| = cos(dip); below ~0.06° from vertical the direction of east is noise.
    if east.length_squared() <= 1e-6 {
        return Err(SampleError::FieldAlongGravity);
    }
    Ok(UnitPair {
        acc,
        acc_length,
        mag,
        mag_length,
        east,
    })
}

/// [`earth_axes_in_body`] of a validated pair.
fn earth_axes_of(pair: &UnitPair) -> [Vec3; 3] {
    let down = -pair.acc;
    let east = pair.east.normalize();
    [east.cross(down), east, down]
}

/// Magnetic heading of the body x axis, radians in `[0, 2π)`, from a specific-force sample `acc`
/// (m/s²) and a calibrated field sample `mag` (µT), both in the body frame (either frame).
///
/// Add the declination for the true heading.
///
/// # Errors
/// Non-finite or zero-length inputs, or a field parallel to gravity (see [`SampleError`]).
pub fn tilt_compensated_heading(acc: Vec3, mag: Vec3) -> Result<f32, SampleError> {
    let [north, east, _] = earth_axes_in_body(acc, mag)?;
    Ok(wrap_2pi(libm::atan2f(east.x, north.x)))
}

/// Roll and pitch (radians) of a device whose accelerometer reads `acc` (specific force, body
/// frame of `frame`, m/s²), assuming it does not accelerate.
///
/// Roll in `(−π, π]`, positive right side down; pitch in `[−π/2, π/2]`, positive nose up; the
/// same numbers in NED and ENU for the same physical attitude.
///
/// # Errors
/// [`SampleError::NotFinite`] or [`SampleError::ZeroLength`] for the accelerometer.
pub fn roll_pitch(acc: Vec3, frame: Frame) -> Result<(f32, f32), SampleError> {
    let down = -unit(acc, Sensor::Accelerometer)?;
    Ok(roll_pitch_from_down(
        frame.convert_body_vector(down, Frame::Ned),
    ))
}

/// Roll and pitch from the unit down vector in FRD body coordinates.
pub(crate) fn roll_pitch_from_down(d: Vec3) -> (f32, f32) {
    let roll = libm::atan2f(d.y, d.z);
    let pitch = libm::atan2f(-d.x, crate::fpu::sqrt(d.y * d.y + d.z * d.z));
    (roll, pitch)
}

/// The full orientation (body → earth of `frame`, magnetic north) from one accelerometer and one
/// magnetometer sample: the rotation whose rows are north, east and down (NED) in body
/// coordinates. No Euler angles, hence no singularity at pitch ±90°.
///
/// ```
/// use ecompass_core::conventions::{heading, EarthField, EulerAngles, Frame};
/// use ecompass_core::tilt::tilt_compensated_orientation;
/// let q_true = EulerAngles { roll: 0.3, pitch: -0.5, yaw: 4.0 }.to_quat(Frame::Enu);
/// let acc = q_true.inverse() * Frame::Enu.gravity_specific_force();
/// let mag = q_true.inverse() * EarthField::default().vector(Frame::Enu);
/// let q = tilt_compensated_orientation(acc, mag, Frame::Enu).unwrap();
/// assert!(q.dot(q_true).abs() > 1.0 - 1e-6);
/// ```
///
/// # Errors
/// See [`SampleError`].
pub fn tilt_compensated_orientation(
    acc: Vec3,
    mag: Vec3,
    frame: Frame,
) -> Result<Quat, SampleError> {
    let [north, east, down] = earth_axes_in_body(acc, mag)?;
    // Rows of the body → earth matrix are the earth axes in body coordinates; glam stores
    // columns, so build the transpose and transpose it.
    let to_earth = match frame {
        Frame::Ned => Mat3::from_cols(north, east, down).transpose(),
        Frame::Enu => Mat3::from_cols(east, north, -down).transpose(),
    };
    Ok(Quat::from_mat3(&to_earth).normalize())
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
                let (r, p) = roll_pitch(acc, frame).unwrap();
                assert!(angle_diff(r, roll).abs() < 1e-4 && (p - pitch).abs() < 1e-4);
                let q_est = tilt_compensated_orientation(acc, mag, frame).unwrap();
                assert!(q_est.dot(q).abs() > 1.0 - 1e-6, "{frame:?}");
            }
        }
    }

    #[test]
    fn rejects_degenerate_input() {
        use SampleError::*;
        use Sensor::*;
        let acc = Vec3::new(0.0, 0.0, -9.81);
        let h = tilt_compensated_heading;
        assert_eq!(h(Vec3::ZERO, Vec3::X), Err(ZeroLength(Accelerometer)));
        assert_eq!(h(acc, Vec3::ZERO), Err(ZeroLength(Magnetometer)));
        assert_eq!(h(acc, Vec3::new(0.0, 0.0, 30.0)), Err(FieldAlongGravity));
        assert_eq!(
            h(acc, Vec3::new(f32::NAN, 0.0, 1.0)),
            Err(NotFinite(Magnetometer))
        );
        assert_eq!(
            h(Vec3::new(0.0, f32::INFINITY, 1.0), Vec3::X),
            Err(NotFinite(Accelerometer))
        );
        assert_eq!(
            roll_pitch(Vec3::ZERO, Frame::Ned),
            Err(ZeroLength(Accelerometer))
        );
        // Subnormal vectors are as directionless as zero ones.
        assert!(h(Vec3::splat(1e-42), Vec3::X).is_err());
        // So are vectors with normal components whose squares are subnormal (found by a
        // property test: the axes came out with length 0.707).
        let tiny = Vec3::new(-0.0, 1.175_494_4e-38, -2.646_978_3e-23);
        assert_eq!(
            earth_axes_in_body(tiny, Vec3::X),
            Err(ZeroLength(Accelerometer))
        );
        assert_eq!(roll_pitch(tiny, Frame::Ned), Err(ZeroLength(Accelerometer)));
        assert_eq!(h(acc, tiny), Err(ZeroLength(Magnetometer)));
        // A finite vector whose square overflows has no usable length either; a non-finite
        // component is named as such whatever the others.
        assert_eq!(
            h(acc, Vec3::new(1e20, 0.0, 1.0)),
            Err(ZeroLength(Magnetometer))
        );
        assert_eq!(
            h(Vec3::new(f32::NEG_INFINITY, 0.0, 0.0), Vec3::X),
            Err(NotFinite(Accelerometer))
        );
        assert_eq!(
            h(acc, Vec3::new(0.0, 0.0, f32::NAN)),
            Err(NotFinite(Magnetometer))
        );
        // The smallest accepted vectors still give unit axes.
        let small = Vec3::new(0.3, -0.2, -1.0) * 2e-19;
        let axes = earth_axes_in_body(small, Vec3::new(1.0, 0.0, 1.0) * 2e-19).unwrap();
        for axis in axes {
            assert!((axis.length() - 1.0).abs() < 1e-5, "{axis}");
        }
    }
}
