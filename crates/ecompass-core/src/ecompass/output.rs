//! What the estimator says after a sample.
use super::attitude::Attitude;
use crate::conventions::{wrap_2pi, Frame};
use crate::fastmath::{atan2, atan2_2pi, max_of_number};
use glam::{Quat, Vec3};

/// The estimate after one sample.
///
/// Roll and pitch are methods: they are computed from the estimated "down" direction only when
/// asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ECompassOutput {
    /// Orientation, rotating body vectors into the earth frame of the settings (north = magnetic
    /// north plus the configured declination).
    pub orientation: Quat,
    /// Heading of the body x axis, rad in `[0, 2π)`, clockwise from (magnetic + declination)
    /// north.
    pub heading: f32,
    /// 1σ uncertainty of `heading`, rad.
    pub heading_sigma: f32,
    /// Estimated turn rate (about the vertical), rad/s, positive clockwise from above.
    pub turn_rate: f32,
    /// The field departs from the reference beyond its learned tolerance; the magnetometer is
    /// trusted less (the flag clears once the field has agreed for the recovery time).
    pub magnetic_disturbance: bool,
    /// | |a| − g | exceeds the acceleration tolerance.
    pub accelerating: bool,
    /// The down vector in the NED (FRD) body frame, unit.
    down: Vec3,
}

impl ECompassOutput {
    /// The orientation as scalar-first `[w, x, y, z]` (the order of VQF, BROAD and the Python
    /// bindings), with `w ≥ 0`.
    #[inline]
    pub fn quaternion_wxyz(&self) -> [f32; 4] {
        let q = if self.orientation.w < 0.0 {
            -self.orientation
        } else {
            self.orientation
        };
        [q.w, q.x, q.y, q.z]
    }

    /// Roll, rad in `(−π, π]`, positive right side down (0 at pitch ±90°, where roll is
    /// undefined).
    pub fn roll(&self) -> f32 {
        let d = self.down;
        if d.y * d.y + d.z * d.z > 1e-12 {
            atan2(d.y, d.z)
        } else {
            0.0
        }
    }

    /// Pitch, rad in `[−π/2, π/2]`, positive nose up.
    pub fn pitch(&self) -> f32 {
        let d = self.down;
        atan2(-d.x, crate::fpu::sqrt(d.y * d.y + d.z * d.z))
    }
}

/// The filter's estimate in its own frame (ENU, magnetic north), before the declination and
/// the frame of the settings are applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Filtered {
    /// Body FLU → ENU.
    orientation: Quat,
    /// Magnetic heading, rad in `[0, 2π)`.
    heading: f32,
    /// rad².
    heading_variance: f32,
    /// rad/s, clockwise positive.
    turn_rate: f32,
    magnetic_disturbance: bool,
    accelerating: bool,
}

impl Filtered {
    #[inline]
    pub fn new(a: &Attitude, magnetic_disturbance: bool, accelerating: bool) -> Self {
        let x = a.orientation * Vec3::X;
        Self {
            orientation: a.orientation,
            heading: atan2_2pi(x.x, x.y),
            heading_variance: a.heading_variance(),
            turn_rate: -a.rate.z,
            magnetic_disturbance,
            accelerating,
        }
    }

    /// The output in `frame`, with `declination` (rad) applied as the rotation `rotation`
    /// (about the vertical, ENU).
    #[inline]
    pub fn output(&self, frame: Frame, declination: f32, rotation: Quat) -> ECompassOutput {
        // Without a declination the rotation is the identity (the product would be the same
        // but for the signs of zeros), and the heading, already wrapped and never −0, is its
        // own wrap.
        let (enu, heading) = if declination == 0.0 {
            (self.orientation, self.heading)
        } else {
            (
                rotation * self.orientation,
                wrap_2pi(self.heading + declination),
            )
        };
        let down_flu = self.orientation.inverse() * Vec3::NEG_Z;
        ECompassOutput {
            orientation: Frame::Enu.convert_orientation(enu, frame),
            heading,
            // The variance is finite (the attitude step checks it).
            heading_sigma: crate::fpu::sqrt(max_of_number(self.heading_variance, 0.0)),
            turn_rate: self.turn_rate,
            magnetic_disturbance: self.magnetic_disturbance,
            accelerating: self.accelerating,
            down: Frame::Enu.convert_body_vector(down_flu, Frame::Ned),
        }
    }
}
