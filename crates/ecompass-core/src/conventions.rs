//! The one set of conventions every module of ecompass uses.
//!
//! **Units.** Magnetic field in µT, acceleration in m/s², angular rate in rad/s, time in s.
//! Angles are radians; functions ending in `_deg` take or return degrees.
//!
//! **Frames.** [`Frame::Ned`] (the default) pairs a North-East-Down earth frame with a
//! Forward-Right-Down body frame; [`Frame::Enu`] pairs East-North-Up with Forward-Left-Up. In both,
//! the body x axis points forward and a level device has its body z axis along the earth z axis.
//! "North" is true (geographic) north; the magnetic field vector carries the declination.
//!
//! **Quaternions** rotate body-frame vectors into the earth frame: `v_earth = q * v_body`.
//!
//! **Accelerometer** readings are specific force (what real chips report): at rest the reading is
//! `−g` expressed in the body frame, i.e. `+9.81 m/s²` along whichever axis points up. Level and at
//! rest that is `(0, 0, −9.81)` in NED and `(0, 0, +9.81)` in ENU.
//!
//! **Heading** is the compass heading of the body x axis: the angle from north to the horizontal
//! projection of x, clockwise seen from above, in `[0, 2π)` (`[0°, 360°)`), in either frame.
//! **Pitch** is positive nose (x) up, **roll** positive right side down; both frames agree.
//!
//! ```
//! use ecompass_core::conventions::{Frame, heading_deg, specific_force_at_rest};
//! use glam::{Quat, Vec3};
//!
//! // Level, facing east: heading 90°, in NED and in ENU.
//! let east_ned = Quat::from_rotation_z(core::f32::consts::FRAC_PI_2);
//! assert!((heading_deg(east_ned, Frame::Ned) - 90.0).abs() < 1e-4);
//! let east_enu = Frame::Ned.convert_orientation(east_ned, Frame::Enu);
//! assert!((heading_deg(east_enu, Frame::Enu) - 90.0).abs() < 1e-4);
//!
//! // At rest and level, the accelerometer reads +g on the axis that points up.
//! let acc = specific_force_at_rest(Quat::IDENTITY, Frame::Ned);
//! assert!((acc - Vec3::new(0.0, 0.0, -9.80665)).length() < 1e-5);
//! ```
use crate::fastmath::{asin, atan2};
use core::f32::consts::{PI, TAU};
use glam::{Quat, Vec3};

/// Standard gravity, m/s² (the conventional value, used as the nominal |g|).
pub const STANDARD_GRAVITY: f32 = 9.80665;

/// The earth frame and the matching body frame of an estimator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Frame {
    /// North-East-Down earth frame, Forward-Right-Down body frame (the default).
    #[default]
    Ned,
    /// East-North-Up earth frame, Forward-Left-Up body frame.
    Enu,
}

/// NED → ENU earth frame: swap north and east, negate down. A proper rotation
/// (180° about (1, 1, 0)/√2), so it can be written as a quaternion.
const NED_TO_ENU: Quat = Quat::from_xyzw(
    core::f32::consts::FRAC_1_SQRT_2,
    core::f32::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
);
/// FRD → FLU body frame: 180° about x.
const FRD_TO_FLU: Quat = Quat::from_xyzw(1.0, 0.0, 0.0, 0.0);

impl Frame {
    /// Unit vector pointing to true north, in this earth frame.
    pub const fn north(self) -> Vec3 {
        match self {
            Frame::Ned => Vec3::X,
            Frame::Enu => Vec3::Y,
        }
    }

    /// Unit vector pointing east, in this earth frame.
    pub const fn east(self) -> Vec3 {
        match self {
            Frame::Ned => Vec3::Y,
            Frame::Enu => Vec3::X,
        }
    }

    /// Unit vector pointing down (along gravity), in this earth frame.
    pub const fn down(self) -> Vec3 {
        match self {
            Frame::Ned => Vec3::Z,
            Frame::Enu => Vec3::NEG_Z,
        }
    }

    /// Unit vector pointing up, in this earth frame.
    pub const fn up(self) -> Vec3 {
        match self {
            Frame::Ned => Vec3::NEG_Z,
            Frame::Enu => Vec3::Z,
        }
    }

    /// The specific force a resting accelerometer measures, expressed in this earth frame, m/s²:
    /// `STANDARD_GRAVITY` along [`Frame::up`].
    pub fn gravity_specific_force(self) -> Vec3 {
        self.up() * STANDARD_GRAVITY
    }

    /// Re-expresses an earth-frame vector of this frame in frame `to`.
    pub fn convert_earth_vector(self, v: Vec3, to: Frame) -> Vec3 {
        match (self, to) {
            (Frame::Ned, Frame::Ned) | (Frame::Enu, Frame::Enu) => v,
            // The map is its own inverse.
            _ => Vec3::new(v.y, v.x, -v.z),
        }
    }

    /// Re-expresses a body-frame vector (FRD for NED, FLU for ENU) in the body frame of `to`.
    pub fn convert_body_vector(self, v: Vec3, to: Frame) -> Vec3 {
        match (self, to) {
            (Frame::Ned, Frame::Ned) | (Frame::Enu, Frame::Enu) => v,
            _ => Vec3::new(v.x, -v.y, -v.z),
        }
    }

    /// Re-expresses an orientation (body → earth of this frame) as body → earth of frame `to`.
    /// The physical attitude is unchanged: heading, roll and pitch stay the same.
    pub fn convert_orientation(self, q: Quat, to: Frame) -> Quat {
        match (self, to) {
            (Frame::Ned, Frame::Ned) | (Frame::Enu, Frame::Enu) => q,
            // Both maps are 180° rotations, hence self-inverse.
            _ => swap_frames(q),
        }
    }
}

/// `NED_TO_ENU * q * FRD_TO_FLU` with the products by the constants' zeros and ones left out,
/// for an eighth of the arithmetic: a non-zero component is one rounded sum of two rounded
/// products either way, so the bits are the same; a zero one takes its sign from the products
/// by zero, hence the full products then.
#[inline]
fn swap_frames(q: Quat) -> Quat {
    let s = core::f32::consts::FRAC_1_SQRT_2;
    let (sx, sy, sz, sw) = (s * q.x, s * q.y, s * q.z, s * q.w);
    let swapped = Quat::from_xyzw(-(sx + sy), sy - sx, -(sw - sz), -(sw + sz));
    if swapped.x == 0.0 || swapped.y == 0.0 || swapped.z == 0.0 || swapped.w == 0.0 {
        NED_TO_ENU * q * FRD_TO_FLU
    } else {
        swapped
    }
}

/// Roll, pitch and yaw (Z-Y-X, aerospace sequence), radians.
///
/// `yaw` is the heading in `[0, 2π)`; `pitch` in `[−π/2, π/2]`, positive nose up; `roll` in
/// `(−π, π]`, positive right side down. The same physical attitude gives the same angles in NED
/// and in ENU.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EulerAngles {
    /// Rotation about the body x axis, rad (right side down is positive).
    pub roll: f32,
    /// Elevation of the body x axis above the horizon, rad.
    pub pitch: f32,
    /// Heading of the body x axis, clockwise from north, rad in `[0, 2π)`.
    pub yaw: f32,
}

impl EulerAngles {
    /// Euler angles of an orientation `q` (body → earth in `frame`).
    ///
    /// The formulas use the rotation-matrix entries scaled by |q|², so a quaternion that is not
    /// exactly unit (e.g. after f32 rounding) gives the angles of its normalised self.
    pub fn from_quat(q: Quat, frame: Frame) -> Self {
        let q = frame.convert_orientation(q, Frame::Ned);
        let (w, x, y, z) = (q.w, q.x, q.y, q.z);
        let norm_sq = w * w + x * x + y * y + z * z;
        let roll = atan2(2.0 * (w * x + y * z), w * w - x * x - y * y + z * z);
        let sin_pitch = (2.0 * (w * y - z * x) / norm_sq).clamp(-1.0, 1.0);
        let pitch = asin(sin_pitch);
        Self {
            roll,
            pitch,
            yaw: ned_yaw(q),
        }
    }

    /// The orientation (body → earth in `frame`) with these angles.
    pub fn to_quat(self, frame: Frame) -> Quat {
        let ned = Quat::from_rotation_z(self.yaw)
            * Quat::from_rotation_y(self.pitch)
            * Quat::from_rotation_x(self.roll);
        Frame::Ned.convert_orientation(ned, frame)
    }
}

/// Heading of the body x axis for orientation `q` (body → earth in `frame`): radians in
/// `[0, 2π)`, clockwise from north.
pub fn heading(q: Quat, frame: Frame) -> f32 {
    ned_yaw(frame.convert_orientation(q, Frame::Ned))
}

/// The yaw of [`EulerAngles::from_quat`] of a NED orientation (the roll and pitch not computed:
/// their arithmetic was not all optimised away).
fn ned_yaw(q: Quat) -> f32 {
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    wrap_2pi(atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z))
}

/// [`heading`] in degrees, `[0°, 360°)`.
pub fn heading_deg(q: Quat, frame: Frame) -> f32 {
    wrap_360_deg(heading(q, frame).to_degrees())
}

/// The accelerometer reading (specific force, body frame, m/s²) of a device at rest with
/// orientation `q` in `frame`.
pub fn specific_force_at_rest(q: Quat, frame: Frame) -> Vec3 {
    q.inverse() * frame.gravity_specific_force()
}

/// `x mod m` in `[0, m]` (`f32::rem_euclid` needs std).
///
/// Angles are almost always within one period of the range: there `fmodf` (a loop in
/// software on a Cortex-M) returns `x` or `x − m`, and both are computed exactly here (`x − m`
/// is exact for `m ≤ x ≤ 2m`), so the result is the same bit for bit.
fn rem_euclid(x: f32, m: f32) -> f32 {
    if (0.0..m).contains(&x) {
        return x + 0.0;
    }
    if (m..2.0 * m).contains(&x) {
        return x - m;
    }
    if (-m..0.0).contains(&x) {
        return x + m;
    }
    let r = crate::fastmath::fmod(x, m);
    if r < 0.0 {
        r + m
    } else {
        // `+ 0.0` turns −0.0 into +0.0.
        r + 0.0
    }
}

/// Wraps an angle into `[0, 2π)`.
pub fn wrap_2pi(angle: f32) -> f32 {
    let wrapped = rem_euclid(angle, TAU);
    // Can round to exactly TAU for tiny negative inputs.
    if wrapped >= TAU {
        0.0
    } else {
        wrapped
    }
}

/// Wraps an angle into `[−π, π)`.
pub fn wrap_pi(angle: f32) -> f32 {
    wrap_2pi(angle + PI) - PI
}

/// Wraps an angle in degrees into `[0°, 360°)`.
pub fn wrap_360_deg(angle_deg: f32) -> f32 {
    let wrapped = rem_euclid(angle_deg, 360.0);
    if wrapped >= 360.0 {
        0.0
    } else {
        wrapped
    }
}

/// The signed smallest difference `a − b` between two angles, radians in `[−π, π)`.
/// Use it for heading errors so that 359° vs 1° is 2°, not 358°.
pub fn angle_diff(a: f32, b: f32) -> f32 {
    let d = a - b;
    if d.is_finite() {
        wrap_pi(d)
    } else {
        // Two finite angles whose difference overflows (e.g. ±f32::MAX): wrap each first.
        wrap_pi(wrap_2pi(a) - wrap_2pi(b))
    }
}

/// The Earth's magnetic field at a site, described the way geomagnetic models give it.
///
/// ```
/// use ecompass_core::conventions::{EarthField, Frame};
/// let field = EarthField::from_degrees(50.0, 66.0, 0.0);
/// let v = field.vector(Frame::Ned);
/// assert!((v.length() - 50.0).abs() < 1e-4);
/// assert!(v.z > 0.0); // northern hemisphere: the field points down
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EarthField {
    /// Total intensity |B|, µT (25–65 µT on Earth).
    pub intensity: f32,
    /// Inclination (dip), rad: angle below the horizontal, positive when the field points down
    /// (northern hemisphere).
    pub inclination: f32,
    /// Declination, rad: angle from true north to magnetic north, positive east.
    pub declination: f32,
}

impl Default for EarthField {
    /// A mid-latitude site (roughly central Europe): 50 µT, dip 66°, declination 0°.
    fn default() -> Self {
        Self::from_degrees(50.0, 66.0, 0.0)
    }
}

impl EarthField {
    /// Builds a field from intensity (µT), inclination and declination (degrees).
    pub fn from_degrees(intensity: f32, inclination_deg: f32, declination_deg: f32) -> Self {
        Self {
            intensity,
            inclination: inclination_deg.to_radians(),
            declination: declination_deg.to_radians(),
        }
    }

    /// Horizontal intensity, µT.
    pub fn horizontal_intensity(&self) -> f32 {
        self.intensity * crate::sincos::cos(self.inclination)
    }

    /// The field vector in the earth frame `frame` (true-north axes), µT.
    pub fn vector(&self, frame: Frame) -> Vec3 {
        let h = self.horizontal_intensity();
        let (east, north) = crate::sincos::sin_cos(self.declination);
        let (east, north) = (h * east, h * north);
        let down = self.intensity * crate::sincos::sin(self.inclination);
        frame.north() * north + frame.east() * east + frame.down() * down
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn frame_swap_is_the_full_product_bit_for_bit() {
        use super::*;
        use core::f32::consts::FRAC_1_SQRT_2;
        use std::vec::Vec;
        let mut rng = crate::test_rng::Lcg::new(7);
        let mut next = || rng.symmetric();
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            FRAC_1_SQRT_2,
            -FRAC_1_SQRT_2,
            1e-30,
        ];
        let mut quats: Vec<Quat> = (0..20_000)
            .map(|_| Quat::from_xyzw(next(), next(), next(), next()))
            .collect();
        for &x in &special {
            for &y in &special {
                quats.push(Quat::from_xyzw(x, y, -x, y));
                quats.push(Quat::from_xyzw(x, -y, y, x));
                quats.push(Quat::from_xyzw(0.0, x, y, 1.0));
            }
        }
        for q in quats {
            let (got, want) = (swap_frames(q), NED_TO_ENU * q * FRD_TO_FLU);
            let bits = |q: Quat| q.to_array().map(f32::to_bits);
            assert_eq!(bits(got), bits(want), "{q:?}");
        }
    }

    use super::*;
    use core::f32::consts::FRAC_PI_2;

    const EPS: f32 = 1e-5;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < EPS
    }

    #[test]
    fn level_device_facing_east_reads_90_degrees_in_both_frames() {
        let q = Quat::from_rotation_z(FRAC_PI_2);
        assert!((heading_deg(q, Frame::Ned) - 90.0).abs() < 1e-4);
        let enu = Frame::Ned.convert_orientation(q, Frame::Enu);
        assert!((heading_deg(enu, Frame::Enu) - 90.0).abs() < 1e-4);
        // In ENU, the forward axis of that device points along +x (east).
        assert!(close(enu * Vec3::X, Frame::Enu.east()));
    }

    #[test]
    fn heading_is_clockwise_from_north_in_0_360() {
        for deg in [0.0f32, 45.0, 135.0, 180.0, 225.0, 300.0, 359.5] {
            let q = EulerAngles {
                roll: 0.0,
                pitch: 0.0,
                yaw: deg.to_radians(),
            }
            .to_quat(Frame::Ned);
            let h = heading_deg(q, Frame::Ned);
            assert!((0.0..360.0).contains(&h));
            assert!((h - deg).abs() < 1e-3, "{h} vs {deg}");
            let qe = EulerAngles {
                roll: 0.0,
                pitch: 0.0,
                yaw: deg.to_radians(),
            }
            .to_quat(Frame::Enu);
            assert!((heading_deg(qe, Frame::Enu) - deg).abs() < 1e-3);
        }
        // Facing west: 270°, not −90°.
        let west = Quat::from_rotation_z(-FRAC_PI_2);
        assert!((heading_deg(west, Frame::Ned) - 270.0).abs() < 1e-3);
    }

    #[test]
    fn accelerometer_at_rest_reads_plus_g_on_the_up_axis() {
        let ned = specific_force_at_rest(Quat::IDENTITY, Frame::Ned);
        assert!(close(ned, Vec3::new(0.0, 0.0, -STANDARD_GRAVITY)));
        let enu = specific_force_at_rest(Quat::IDENTITY, Frame::Enu);
        assert!(close(enu, Vec3::new(0.0, 0.0, STANDARD_GRAVITY)));
        // Nose up by 90° (NED): the body x axis points up and reads +g.
        let nose_up = EulerAngles {
            roll: 0.0,
            pitch: FRAC_PI_2,
            yaw: 0.0,
        }
        .to_quat(Frame::Ned);
        let acc = specific_force_at_rest(nose_up, Frame::Ned);
        assert!(close(acc, Vec3::new(STANDARD_GRAVITY, 0.0, 0.0)), "{acc}");
    }

    #[test]
    fn quaternion_rotates_body_into_earth() {
        // Yaw 90° in NED: body forward (x) is east in the earth frame, body right (y) is south.
        let q = Quat::from_rotation_z(FRAC_PI_2);
        assert!(close(q * Vec3::X, Frame::Ned.east()));
        assert!(close(q * Vec3::Y, -Frame::Ned.north()));
    }

    #[test]
    fn pitch_nose_up_and_roll_right_down_are_positive_in_both_frames() {
        let attitude = EulerAngles {
            roll: 0.3,
            pitch: 0.2,
            yaw: 1.0,
        };
        for frame in [Frame::Ned, Frame::Enu] {
            let q = attitude.to_quat(frame);
            let forward = q * Vec3::X;
            // Nose up: the forward axis has a positive component along up.
            assert!(forward.dot(frame.up()) > 0.0);
            let right = match frame {
                Frame::Ned => Vec3::Y,
                Frame::Enu => Vec3::NEG_Y,
            };
            assert!((q * right).dot(frame.down()) > 0.0, "right side down");
            let back = EulerAngles::from_quat(q, frame);
            assert!((back.roll - 0.3).abs() < 1e-5);
            assert!((back.pitch - 0.2).abs() < 1e-5);
            assert!((back.yaw - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn euler_angles_ignore_the_quaternion_scale() {
        let q = EulerAngles {
            roll: 0.4,
            pitch: -0.9,
            yaw: 4.0,
        }
        .to_quat(Frame::Ned);
        for scale in [0.5f32, 1.0001, 3.0] {
            let e = EulerAngles::from_quat(q * scale, Frame::Ned);
            assert!((e.roll - 0.4).abs() < 1e-5 && (e.pitch + 0.9).abs() < 1e-5);
            assert!((e.yaw - 4.0).abs() < 1e-5);
        }
    }

    #[test]
    fn frame_conversions_are_consistent() {
        let q = EulerAngles {
            roll: -0.7,
            pitch: 0.4,
            yaw: 2.5,
        }
        .to_quat(Frame::Ned);
        let qe = Frame::Ned.convert_orientation(q, Frame::Enu);
        let v_body = Vec3::new(0.3, -1.2, 2.0);
        let via_ned = Frame::Ned.convert_earth_vector(q * v_body, Frame::Enu);
        let via_enu = qe * Frame::Ned.convert_body_vector(v_body, Frame::Enu);
        assert!(close(via_ned, via_enu));
        let back = Frame::Enu.convert_orientation(qe, Frame::Ned);
        assert!(back.dot(q).abs() > 1.0 - 1e-6);
        assert!(close(
            Frame::Ned.convert_earth_vector(Frame::Ned.down(), Frame::Enu),
            Frame::Enu.down()
        ));
    }

    #[test]
    fn earth_field_components() {
        let f = EarthField::from_degrees(50.0, 60.0, 10.0);
        for frame in [Frame::Ned, Frame::Enu] {
            let v = f.vector(frame);
            assert!((v.length() - 50.0).abs() < 1e-4);
            assert!((v.dot(frame.down()) - 50.0 * 60f32.to_radians().sin()).abs() < 1e-4);
            let decl = libm::atan2f(v.dot(frame.east()), v.dot(frame.north()));
            assert!((decl.to_degrees() - 10.0).abs() < 1e-4);
        }
        // Southern hemisphere: negative inclination points up.
        assert!(
            EarthField::from_degrees(40.0, -50.0, 0.0)
                .vector(Frame::Ned)
                .z
                < 0.0
        );
    }

    #[test]
    fn angle_helpers_wrap() {
        assert!(
            (angle_diff(1f32.to_radians(), 359f32.to_radians()).to_degrees() - 2.0).abs() < 1e-3
        );
        assert!((wrap_360_deg(-90.0) - 270.0).abs() < 1e-4);
        assert_eq!(wrap_2pi(-1e-9), 0.0);
        assert!(wrap_2pi(-0.0).is_sign_positive());
        assert!(wrap_2pi(-1e-9) < TAU);
        assert!((wrap_pi(3.0 * PI) + PI).abs() < 1e-5);
    }

    #[test]
    fn rem_euclid_fast_path_is_fmodf_bit_for_bit() {
        let reference = |x: f32, m: f32| {
            let r = libm::fmodf(x, m);
            if r < 0.0 {
                r + m
            } else {
                r + 0.0
            }
        };
        for m in [TAU, 360.0] {
            let edges = [0.0, -0.0, m, -m, 2.0 * m, -2.0 * m, 1e-30, -1e-30, f32::NAN];
            let sweep = (-40_000..40_000).map(|k| k as f32 * m * 7.3e-5 + 1e-7 * k as f32);
            for x in edges.into_iter().chain(sweep) {
                let (got, want) = (rem_euclid(x, m), reference(x, m));
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "{x} mod {m}: {got} vs {want}"
                );
                for y in [
                    f32::from_bits(x.to_bits().wrapping_add(1)),
                    f32::from_bits(x.to_bits().wrapping_sub(1)),
                ] {
                    let (got, want) = (rem_euclid(y, m), reference(y, m));
                    assert!(got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()));
                }
            }
        }
    }
}
