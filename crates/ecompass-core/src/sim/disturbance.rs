//! Disturbances: magnets, acceleration bursts and vibration, each with a time envelope.
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// When a disturbance acts: from `start` for `duration` seconds, fading in and out with
/// raised-cosine ramps of `ramp` seconds (0 for a step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Envelope {
    /// Start time, s.
    pub start: f64,
    /// Total duration including both ramps, s.
    pub duration: f64,
    /// Duration of the fade-in and of the fade-out, s.
    pub ramp: f64,
}

impl Envelope {
    /// The strength of the disturbance at time `t`, in `[0, 1]`.
    pub fn level(&self, t: f64) -> f64 {
        let s = t - self.start;
        if s < 0.0 || s > self.duration {
            return 0.0;
        }
        let ramp = self.ramp.min(self.duration / 2.0);
        if ramp <= 0.0 {
            return 1.0;
        }
        let edge = s.min(self.duration - s);
        if edge >= ramp {
            1.0
        } else {
            0.5 * (1.0 - (PI * edge / ramp).cos())
        }
    }

    /// Whether the disturbance is acting at all at time `t`.
    pub fn active(&self, t: f64) -> bool {
        self.level(t) > 0.0
    }
}

/// Where a magnetic anomaly is fixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnomalyFrame {
    /// A magnet fixed in the world (a passing car, a steel desk): the anomaly is an earth-frame
    /// vector added to the ambient field, and the board's soft iron distorts it like the Earth's.
    Earth,
    /// A magnet carried with the device (a phone speaker, a tool): a body-frame vector added to
    /// the reading after soft iron, i.e. extra hard iron while it lasts.
    Body,
}

/// A disturbance of the simulated measurements. Vectors are in the simulator's output frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Disturbance {
    /// A magnet approaching and leaving: `field` µT added at full strength.
    Magnet {
        /// Time profile.
        envelope: Envelope,
        /// Anomaly at full strength, µT, in the frame given by `frame`.
        field: DVec3,
        /// Earth- or body-fixed.
        frame: AnomalyFrame,
    },
    /// A burst of linear acceleration (earth frame, m/s²) that the accelerometer feels; the
    /// orientation is unaffected.
    AccelerationBurst {
        /// Time profile.
        envelope: Envelope,
        /// Linear acceleration at full strength, earth frame, m/s².
        acceleration: DVec3,
    },
    /// Vibration of the housing: a sinusoidal linear acceleration along body axes.
    Vibration {
        /// Time profile.
        envelope: Envelope,
        /// Amplitude per body axis, m/s².
        amplitude: DVec3,
        /// Frequency, Hz (the axes are 120° apart in phase).
        frequency: f64,
    },
}

impl Disturbance {
    /// The envelope of this disturbance.
    pub fn envelope(&self) -> &Envelope {
        match self {
            Disturbance::Magnet { envelope, .. }
            | Disturbance::AccelerationBurst { envelope, .. }
            | Disturbance::Vibration { envelope, .. } => envelope,
        }
    }
}

/// Vibration acceleration of one axis set at time `t`.
pub(crate) fn vibration(amplitude: DVec3, frequency: f64, t: f64) -> DVec3 {
    let phase = TAU * frequency * t;
    DVec3::new(
        amplitude.x * phase.sin(),
        amplitude.y * (phase + TAU / 3.0).sin(),
        amplitude.z * (phase + 2.0 * TAU / 3.0).sin(),
    )
}
