//! The rest anchor: the attitude of a still device from before a magnet could have bent it.
//!
//! A magnet brought to a device at rest turns the measured field before |B| or the dip leave
//! their tolerance, and a field that turns is, to a compass without a gyroscope, a turn. Once
//! the disturbance is flagged, the heading it bent is known to be wrong; what it was before the
//! magnet came is known too, if the device has not moved since. So the estimator keeps two
//! snapshots of its attitude, taken while the field agrees with the reference and the
//! accelerometer shows a still device: a candidate, and the previous candidate (the anchor),
//! which is between [`Tuning::anchor_time`](super::Tuning::anchor_time) and twice that old.
//! When the disturbance is flagged and the accelerometer's direction has kept within
//! [`Tuning::still_tilt`](super::Tuning::still_tilt) of the anchor's since it was taken, the
//! attitude goes back to the anchor. A magnet that takes less than `anchor_time` from its first
//! effect to the flag bends nothing that lasts.
//!
//! The accelerometer cannot see a turn about the vertical: a device turned at rest while a
//! magnet arrives goes back to its heading of up to `2 · anchor_time` before. Any tilt, any
//! acceleration, or a field out of tolerance for long enough to be flagged ends the anchor.
use super::attitude::Attitude;
use super::settings::ECompassSettings;
use glam::{Quat, Vec3};

/// The anchor's numbers, derived once from the settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct AnchorCoefficients {
    /// Age at which the candidate becomes the anchor, s.
    promote_after: f32,
    /// `cos` of the largest tilt from the snapshot's accelerometer direction.
    cos_still: f32,
    dt: f32,
}

impl AnchorCoefficients {
    pub fn new(s: &ECompassSettings) -> Self {
        let t = &s.tuning;
        Self {
            promote_after: t.anchor_time,
            cos_still: crate::sincos::cos(t.still_tilt.min(core::f32::consts::PI)),
            dt: 1.0 / s.sample_rate,
        }
    }
}

/// The accelerometer direction (unit specific force, body) a still device had, if one was
/// taken. (A flag rather than an `Option`: the compiler copies an `Option` of the 16-byte-aligned
/// snapshot with its padding, byte-misaligned, which cost the Cortex-M4 more than the rest of
/// the anchor.)
#[derive(Clone, Copy, Debug, PartialEq)]
struct StillDirection {
    acc: Vec3,
    taken: bool,
}

impl StillDirection {
    const NONE: Self = Self {
        acc: Vec3::ZERO,
        taken: false,
    };

    /// Taken, and the device has kept within the still tilt of it.
    #[inline]
    fn still(&self, c: &AnchorCoefficients, s: &Stillness) -> bool {
        self.taken && !s.accelerating && self.acc.dot(s.acc) >= c.cos_still
    }
}

/// An orientation and rate, and the direction they were taken with.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Snapshot {
    orientation: Quat,
    rate: Vec3,
    direction: StillDirection,
}

impl Snapshot {
    const NONE: Self = Self {
        orientation: Quat::IDENTITY,
        rate: Vec3::ZERO,
        direction: StillDirection::NONE,
    };
}

/// The two snapshots and the candidate's age.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct RestAnchor {
    anchor: Snapshot,
    candidate: Snapshot,
    /// Seconds since the candidate was taken.
    age: f32,
    /// After a restore, while the disturbance lasts: the direction of the still device.
    pinned: StillDirection,
}

impl Default for RestAnchor {
    fn default() -> Self {
        Self {
            anchor: Snapshot::NONE,
            candidate: Snapshot::NONE,
            age: 0.0,
            pinned: StillDirection::NONE,
        }
    }
}

/// What the sample was like, for the anchor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Stillness {
    /// Unit specific force, body frame.
    pub acc: Vec3,
    /// `| |a| − g |` beyond its tolerance.
    pub accelerating: bool,
    /// The field agrees with the reference at this sample.
    pub field_agrees: bool,
}

impl RestAnchor {
    /// Whether the heading is pinned to a restored anchor for this sample: a restore happened,
    /// the disturbance has not cleared (`disturbed`) and the device has kept still since.
    #[inline]
    pub fn is_pinned(&self, c: &AnchorCoefficients, s: &Stillness, disturbed: bool) -> bool {
        disturbed && self.pinned.still(c, s)
    }

    /// Follows one accepted sample that restored nothing, with `attitude` the filter's attitude
    /// after it and `pinned` what [`RestAnchor::is_pinned`] said of the sample.
    #[inline]
    pub fn observe(
        &mut self,
        c: &AnchorCoefficients,
        attitude: &Attitude,
        s: Stillness,
        pinned: bool,
    ) {
        if !pinned {
            self.pinned.taken = false;
        }
        if !self.anchor.direction.still(c, &s) {
            self.anchor.direction.taken = false;
        }
        if !self.candidate.direction.still(c, &s) {
            self.candidate.direction.taken = false;
        }
        self.age += c.dt;
        if !s.field_agrees || s.accelerating {
            return;
        }
        let promote = self.candidate.direction.taken && self.age >= c.promote_after;
        if promote {
            self.anchor = self.candidate;
        }
        if promote || !self.candidate.direction.taken {
            self.candidate = Snapshot {
                orientation: attitude.orientation,
                rate: attitude.rate,
                direction: StillDirection {
                    acc: s.acc,
                    taken: true,
                },
            };
            self.age = 0.0;
        }
    }

    /// At the onset of a disturbance: puts `attitude`'s orientation and rate back to the
    /// anchor's if the device has kept still since it was taken, uses the anchor up and pins
    /// the heading; whether it did (if not, nothing changes).
    #[inline]
    pub fn restore(
        &mut self,
        c: &AnchorCoefficients,
        s: &Stillness,
        attitude: &mut Attitude,
    ) -> bool {
        if !self.anchor.direction.still(c, s) {
            return false;
        }
        attitude.orientation = self.anchor.orientation;
        attitude.rate = self.anchor.rate;
        *self = Self::default();
        self.pinned = StillDirection {
            acc: s.acc,
            taken: true,
        };
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn coefficients() -> AnchorCoefficients {
        AnchorCoefficients {
            promote_after: 0.95,
            cos_still: libm::cosf(0.035),
            dt: 0.1,
        }
    }

    fn at(yaw: f32) -> Attitude {
        Attitude::new(Quat::from_rotation_z(yaw), 1e-4, 1e-4, 1e-4)
    }

    const STILL: Stillness = Stillness {
        acc: Vec3::Z,
        accelerating: false,
        field_agrees: true,
    };

    #[test]
    fn the_anchor_is_between_one_and_two_anchor_times_old() {
        let c = coefficients();
        let mut a = RestAnchor::default();
        // Samples every 0.1 s, the heading advancing 0.01 rad per sample.
        for k in 0..25 {
            a.observe(&c, &at(0.01 * k as f32), STILL, false);
        }
        // Candidate taken at sample 0, promoted at sample 10 (the candidate of sample 10
        // promoted at 20): the anchor is sample 10's attitude, 1.4 s old.
        let mut now = at(0.24);
        assert!(a.restore(&c, &STILL, &mut now));
        assert!((now.orientation.to_euler(glam::EulerRot::ZYX).0 - 0.10).abs() < 1e-5);
        // The covariance stays the current one.
        assert_eq!(now.heading_variance(), at(0.24).heading_variance());
        // Used up.
        assert!(!a.restore(&c, &STILL, &mut now));
    }

    #[test]
    fn a_tilt_or_an_acceleration_ends_it() {
        let c = coefficients();
        for disturb in [
            Stillness {
                acc: Vec3::new(0.05, 0.0, 1.0).normalize(),
                ..STILL
            },
            Stillness {
                accelerating: true,
                ..STILL
            },
        ] {
            let mut a = RestAnchor::default();
            for k in 0..25 {
                a.observe(&c, &at(0.0), if k == 22 { disturb } else { STILL }, false);
            }
            assert!(!a.restore(&c, &STILL, &mut at(1.0)));
        }
        // A small tilt (within still_tilt) does not.
        let mut a = RestAnchor::default();
        let small = Stillness {
            acc: Vec3::new(0.02, 0.0, 1.0).normalize(),
            ..STILL
        };
        for k in 0..25 {
            a.observe(&c, &at(0.0), if k % 2 == 0 { small } else { STILL }, false);
        }
        assert!(a.restore(&c, &STILL, &mut at(1.0)));
    }

    #[test]
    fn a_restore_pins_the_heading_until_the_disturbance_clears_or_the_device_moves() {
        let c = coefficients();
        let tilted = Stillness {
            acc: Vec3::new(0.1, 0.0, 1.0).normalize(),
            ..STILL
        };
        for (clears, moves) in [(true, false), (false, true)] {
            let mut a = RestAnchor::default();
            assert!(!a.is_pinned(&c, &STILL, true));
            for _ in 0..25 {
                a.observe(&c, &at(0.0), STILL, false);
            }
            assert!(a.restore(&c, &STILL, &mut at(0.3)));
            assert!(a.is_pinned(&c, &STILL, true));
            let pinned = a.is_pinned(&c, &STILL, true);
            a.observe(&c, &at(0.0), STILL, pinned);
            assert!(a.is_pinned(&c, &STILL, true));
            let s = if moves { tilted } else { STILL };
            let pinned = a.is_pinned(&c, &s, !clears);
            assert!(!pinned);
            a.observe(&c, &at(0.0), s, pinned);
            // Once released, it stays released.
            assert!(!a.is_pinned(&c, &STILL, true));
        }
    }

    #[test]
    fn no_snapshot_is_taken_while_the_field_disagrees() {
        let c = coefficients();
        let mut a = RestAnchor::default();
        let disagrees = Stillness {
            field_agrees: false,
            ..STILL
        };
        for _ in 0..30 {
            a.observe(&c, &at(0.0), disagrees, false);
        }
        assert!(!a.restore(&c, &STILL, &mut at(1.0)));
    }
}
