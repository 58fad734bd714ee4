//! Motions: the true orientation and linear acceleration of the simulated device over time.
//!
//! Every motion is a [`Trajectory`]: a function of time giving the body → NED orientation and the
//! linear acceleration (NED, m/s², gravity excluded). The simulator derives the gyroscope from the
//! orientation and the accelerometer from orientation and linear acceleration, so they can never
//! disagree with the truth.
use glam::{DQuat, DVec3};
use std::f64::consts::TAU;
use std::fmt;
use std::sync::Arc;
use std::vec::Vec;

/// A physical attitude as roll, pitch and heading, radians.
///
/// Pitch is positive nose up, roll positive right side down, heading clockwise from true north,
/// whichever output frame the simulator uses (see [`crate::conventions`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Rotation about the body x axis, rad.
    pub roll: f64,
    /// Elevation of the body x axis, rad.
    pub pitch: f64,
    /// Heading of the body x axis, rad, clockwise from true north.
    pub heading: f64,
}

impl Pose {
    /// A pose from roll, pitch and heading in degrees.
    pub fn deg(roll_deg: f64, pitch_deg: f64, heading_deg: f64) -> Self {
        Self {
            roll: roll_deg.to_radians(),
            pitch: pitch_deg.to_radians(),
            heading: heading_deg.to_radians(),
        }
    }

    /// The body (FRD) → NED orientation of this pose (Z-Y-X sequence).
    pub fn to_ned(self) -> DQuat {
        DQuat::from_rotation_z(self.heading)
            * DQuat::from_rotation_y(self.pitch)
            * DQuat::from_rotation_x(self.roll)
    }
}

/// A time-parametrised motion of the device. Implement it to simulate a motion of your own.
pub trait Trajectory {
    /// Orientation at time `t` (s): rotates FRD body vectors into NED.
    fn orientation(&self, t: f64) -> DQuat;
    /// Linear (non-gravitational) acceleration of the sensor at time `t`, NED, m/s².
    fn linear_acceleration(&self, _t: f64) -> DVec3 {
        DVec3::ZERO
    }
}

/// A segment of constant body angular rate, for [`Motion::Rates`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateSegment {
    /// How long the rate is held, s.
    pub duration: f64,
    /// Body-frame (FRD) angular rate, rad/s.
    pub rate: DVec3,
}

/// A turn of a vehicle, for [`Motion::Vehicle`]: the heading changes by `angle` over `duration`
/// with a raised-cosine yaw-rate profile (smooth start and stop).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turn {
    /// Start time, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Heading change, rad (positive = right turn, clockwise seen from above).
    pub angle: f64,
}

/// The motions the simulator knows. All angles in radians, rates in rad/s.
#[derive(Clone)]
pub enum Motion {
    /// Holding one pose.
    Static(Pose),
    /// A sequence of static poses, each held for `hold` s, joined by smooth (smoothstep-slerp)
    /// transitions of `transition` s. After the last pose the device stays there.
    Poses {
        /// The poses, in order.
        poses: Vec<Pose>,
        /// Time each pose is held, s.
        hold: f64,
        /// Time of each transition between poses, s.
        transition: f64,
    },
    /// A calibration tumble that takes the device through all orientations: roll turns
    /// continuously, pitch swings between ±`pitch_amplitude`, heading turns continuously.
    Tumble {
        /// Roll rate, rad/s.
        roll_rate: f64,
        /// Pitch swing amplitude, rad.
        pitch_amplitude: f64,
        /// Angular frequency of the pitch swing, rad/s.
        pitch_frequency: f64,
        /// Heading rate, rad/s.
        heading_rate: f64,
    },
    /// A level turntable (rotation about the vertical), optionally mounted tilted and wobbling.
    Turntable {
        /// Heading at t = 0, rad.
        initial_heading: f64,
        /// Rotation rate, rad/s (positive clockwise seen from above).
        rate: f64,
        /// Fixed mounting roll, rad.
        roll: f64,
        /// Fixed mounting pitch, rad.
        pitch: f64,
        /// Amplitude of a slow roll/pitch wobble, rad (0 for a perfect table).
        wobble: f64,
    },
    /// Walking with the device in hand: tilt wobble and linear acceleration at the step rate.
    HandHeldWalk {
        /// Mean heading, rad.
        heading: f64,
        /// Amplitude of the roll and pitch wobble, rad.
        wobble_amplitude: f64,
        /// Wobble frequency, Hz (roll at this frequency, pitch at 1.37 × it).
        wobble_frequency: f64,
        /// Step frequency, Hz.
        step_frequency: f64,
        /// Amplitude of the linear acceleration, m/s²: a vector of this length turning in the
        /// vertical plane of the walking direction once per step (surge and heave).
        linear_acceleration: f64,
    },
    /// A level vehicle at constant speed making turns; the centripetal acceleration is simulated.
    Vehicle {
        /// Heading at t = 0, rad.
        initial_heading: f64,
        /// Speed, m/s.
        speed: f64,
        /// The turns, in any order (they may overlap).
        turns: Vec<Turn>,
    },
    /// Arbitrary rate profile: starting at `initial`, piecewise-constant body rates; the device
    /// holds still after the last segment.
    Rates {
        /// Starting pose.
        initial: Pose,
        /// The segments, in order.
        segments: Vec<RateSegment>,
    },
    /// Any motion of your own.
    Custom(Arc<dyn Trajectory + Send + Sync>),
}

impl fmt::Debug for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Motion::Static(p) => f.debug_tuple("Static").field(p).finish(),
            Motion::Poses {
                poses,
                hold,
                transition,
            } => f
                .debug_struct("Poses")
                .field("poses", poses)
                .field("hold", hold)
                .field("transition", transition)
                .finish(),
            Motion::Tumble { .. } => f.write_str("Tumble"),
            Motion::Turntable { rate, .. } => f
                .debug_struct("Turntable")
                .field("rate", rate)
                .finish_non_exhaustive(),
            Motion::HandHeldWalk { heading, .. } => f
                .debug_struct("HandHeldWalk")
                .field("heading", heading)
                .finish_non_exhaustive(),
            Motion::Vehicle { speed, turns, .. } => f
                .debug_struct("Vehicle")
                .field("speed", speed)
                .field("turns", turns)
                .finish_non_exhaustive(),
            Motion::Rates { initial, segments } => f
                .debug_struct("Rates")
                .field("initial", initial)
                .field("segments", segments)
                .finish(),
            Motion::Custom(_) => f.write_str("Custom(..)"),
        }
    }
}

impl Default for Motion {
    /// Level, facing north, at rest.
    fn default() -> Self {
        Motion::Static(Pose::default())
    }
}

impl Motion {
    /// The calibration tumble at the rates of a person turning a device by hand (up to about
    /// 125°/s). In 60 s every direction of the field and of gravity, seen from the body, comes
    /// within about 20° of a sample (the frequencies were chosen for that).
    pub fn tumble() -> Self {
        Motion::Tumble {
            roll_rate: TAU / 4.1,
            pitch_amplitude: 78f64.to_radians(),
            pitch_frequency: TAU / 6.3,
            heading_rate: TAU / 15.7,
        }
    }

    /// A level turntable turning at `rate_deg_s` °/s from heading 0.
    pub fn turntable(rate_deg_s: f64) -> Self {
        Self::wobbling_turntable(rate_deg_s, 0.0)
    }

    /// A turntable turning at `rate_deg_s` °/s from heading 0, its roll and pitch wobbling by
    /// ±`wobble_deg` (see [`Motion::Turntable`]).
    pub fn wobbling_turntable(rate_deg_s: f64, wobble_deg: f64) -> Self {
        Motion::Turntable {
            initial_heading: 0.0,
            rate: rate_deg_s.to_radians(),
            roll: 0.0,
            pitch: 0.0,
            wobble: wobble_deg.to_radians(),
        }
    }

    /// A hand-held walk heading `heading_deg`: ±10° wobble at 1.5 Hz, 1 m/s² at 1.8 steps/s.
    pub fn hand_held_walk(heading_deg: f64) -> Self {
        Motion::HandHeldWalk {
            heading: heading_deg.to_radians(),
            wobble_amplitude: 10f64.to_radians(),
            wobble_frequency: 1.5,
            step_frequency: 1.8,
            linear_acceleration: 1.0,
        }
    }
}

/// Raised-cosine blend 0 → 1 with a continuous first derivative.
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Heading offset accumulated by a raised-cosine turn at time `t`.
fn turn_heading(turn: &Turn, t: f64) -> f64 {
    if turn.duration <= 0.0 {
        return if t >= turn.start { turn.angle } else { 0.0 };
    }
    let s = (t - turn.start).clamp(0.0, turn.duration);
    let d = turn.duration;
    turn.angle / d * (s - d / TAU * (TAU * s / d).sin())
}

/// Heading rate of a raised-cosine turn at time `t`, rad/s.
fn turn_rate(turn: &Turn, t: f64) -> f64 {
    let s = t - turn.start;
    if turn.duration <= 0.0 || s < 0.0 || s > turn.duration {
        return 0.0;
    }
    turn.angle / turn.duration * (1.0 - (TAU * s / turn.duration).cos())
}

impl Trajectory for Motion {
    fn orientation(&self, t: f64) -> DQuat {
        match self {
            Motion::Static(pose) => pose.to_ned(),
            Motion::Poses {
                poses,
                hold,
                transition,
            } => {
                let Some(first) = poses.first() else {
                    return DQuat::IDENTITY;
                };
                let period = (hold + transition).max(f64::MIN_POSITIVE);
                let k = (t.max(0.0) / period).floor();
                let idx = k as usize;
                if idx + 1 >= poses.len() {
                    return poses.last().unwrap_or(first).to_ned();
                }
                let into = t - k * period;
                if into <= *hold {
                    poses[idx].to_ned()
                } else {
                    let blend = smoothstep((into - hold) / transition.max(f64::MIN_POSITIVE));
                    poses[idx].to_ned().slerp(poses[idx + 1].to_ned(), blend)
                }
            }
            Motion::Tumble {
                roll_rate,
                pitch_amplitude,
                pitch_frequency,
                heading_rate,
            } => Pose {
                roll: roll_rate * t,
                pitch: pitch_amplitude * (pitch_frequency * t).sin(),
                heading: heading_rate * t,
            }
            .to_ned(),
            Motion::Turntable {
                initial_heading,
                rate,
                roll,
                pitch,
                wobble,
            } => Pose {
                roll: roll + wobble * (TAU * 0.13 * t).sin(),
                pitch: pitch + wobble * (TAU * 0.21 * t + 1.0).sin(),
                heading: initial_heading + rate * t,
            }
            .to_ned(),
            Motion::HandHeldWalk {
                heading,
                wobble_amplitude,
                wobble_frequency,
                ..
            } => Pose {
                roll: wobble_amplitude * (TAU * wobble_frequency * t).sin(),
                pitch: wobble_amplitude * (TAU * 1.37 * wobble_frequency * t + 0.5).sin(),
                heading: *heading,
            }
            .to_ned(),
            Motion::Vehicle {
                initial_heading,
                turns,
                ..
            } => {
                let heading =
                    initial_heading + turns.iter().map(|turn| turn_heading(turn, t)).sum::<f64>();
                DQuat::from_rotation_z(heading)
            }
            Motion::Rates { initial, segments } => {
                let mut q = initial.to_ned();
                let mut remaining = t.max(0.0);
                for segment in segments {
                    let step = remaining.min(segment.duration.max(0.0));
                    q *= quat_from_rotation_vector(segment.rate * step);
                    remaining -= step;
                    if remaining <= 0.0 {
                        break;
                    }
                }
                q.normalize()
            }
            Motion::Custom(trajectory) => trajectory.orientation(t),
        }
    }

    fn linear_acceleration(&self, t: f64) -> DVec3 {
        match self {
            Motion::HandHeldWalk {
                heading,
                step_frequency,
                linear_acceleration,
                ..
            } => {
                let phase = TAU * step_frequency * t;
                let forward = DVec3::new(heading.cos(), heading.sin(), 0.0);
                // Heave along NED z: down is +z.
                linear_acceleration * (forward * phase.sin() + DVec3::Z * phase.cos())
            }
            Motion::Vehicle {
                initial_heading,
                speed,
                turns,
            } => {
                let heading =
                    initial_heading + turns.iter().map(|turn| turn_heading(turn, t)).sum::<f64>();
                let rate: f64 = turns.iter().map(|turn| turn_rate(turn, t)).sum();
                // Centripetal: towards the inside of the turn, i.e. body right for a right turn.
                let right = DVec3::new(-heading.sin(), heading.cos(), 0.0);
                right * (speed * rate)
            }
            Motion::Custom(trajectory) => trajectory.linear_acceleration(t),
            _ => DVec3::ZERO,
        }
    }
}

/// exp map: the rotation by `|v|` rad about `v`.
pub(crate) fn quat_from_rotation_vector(v: DVec3) -> DQuat {
    let angle = v.length();
    if angle < 1e-12 {
        // First-order expansion keeps tiny rotations exact to f64 rounding.
        return DQuat::from_xyzw(v.x * 0.5, v.y * 0.5, v.z * 0.5, 1.0).normalize();
    }
    DQuat::from_axis_angle(v / angle, angle)
}

/// log map: the rotation vector (axis × angle, rad) of `q`, taking the shorter way round.
pub(crate) fn rotation_vector(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let xyz = DVec3::new(q.x, q.y, q.z);
    let s = xyz.length();
    if s < 1e-15 {
        return xyz * 2.0;
    }
    let angle = 2.0 * s.atan2(q.w);
    xyz * (angle / s)
}
