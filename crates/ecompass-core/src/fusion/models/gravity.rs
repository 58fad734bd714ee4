//! The gravity filter: the specific force low-passed in a quasi-inertial frame (the idea of VQF).
use super::*;
use crate::fastmath::{length, normalize};

/// Low-pass filter of the specific force in a quasi-inertial frame (the idea of VQF, Laidig &
/// Seel 2023): rotated by the gyro-only orientation `q_I`, the accelerometer reads gravity plus a
/// linear acceleration whose mean over a time `T` is only `Δv / T`; filtering there removes the
/// linear acceleration without delaying the gravity direction. The filtered vector, rotated back
/// into the current body frame, is the accelerometer measurement of both filters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GravityFilter {
    q_inertial: Quat,
    stage1: Vec3,
    stage2: Vec3,
    /// Linear acceleration that kept its direction over the disturbance time: the mean of
    /// `specific force − filtered` (quasi-inertial frame) over that time, m/s².
    sustained: Vec3,
    /// Its magnitude, held at its peak and decaying over the filter time (as long as the
    /// filtered vector remembers it), m/s².
    level: f32,
    primed: bool,
}

impl GravityFilter {
    /// Feeds one sample (the body rotation over the sample, [`increment`]; specific force,
    /// m/s²); returns the filtered specific force in the current body frame, m/s².
    pub fn update(&mut self, settings: &FusionSettings, increment: Quat, acc: Vec3) -> Vec3 {
        let k = GravityConstants::new(settings);
        self.update_with(&k, k.alpha, increment, acc)
    }

    /// [`GravityFilter::update`] with the gains of the settings computed once and the stages'
    /// gain `alpha` of this sample ([`GravityConstants::gain`]).
    pub(crate) fn update_with(
        &mut self,
        k: &GravityConstants,
        alpha: f32,
        increment: Quat,
        acc: Vec3,
    ) -> Vec3 {
        if !self.primed {
            self.q_inertial = Quat::IDENTITY;
            self.stage1 = acc;
            self.stage2 = acc;
            self.primed = true;
            return acc;
        }
        self.q_inertial = normalize(self.q_inertial * increment);
        let a_inertial = self.q_inertial * acc;
        // Two first-order stages of τ/2 each: a critically damped second-order low-pass.
        self.stage1 += (a_inertial - self.stage1) * alpha;
        self.stage2 += (self.stage1 - self.stage2) * alpha;
        // Oscillating accelerations (steps, vibration) average out over the disturbance time and
        // leave nothing behind the low-pass; an acceleration that keeps its direction does not.
        self.sustained += (a_inertial - self.stage2 - self.sustained) * k.beta;
        self.level = length(self.sustained).max(self.level * (1.0 - k.decay));
        self.q_inertial.inverse() * self.stage2
    }

    /// The sustained linear acceleration seen recently, m/s² (see the field docs): how much of
    /// the linear-acceleration allowance is really there.
    pub fn linear_acceleration_level(&self) -> f32 {
        self.level
    }
}

/// The gains of [`GravityFilter::update`] from the settings, computed once per filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GravityConstants {
    /// Gain of each low-pass stage per sample at the settings' filter time.
    pub(crate) alpha: f32,
    /// Sample period, s.
    dt: f32,
    /// Gain of the sustained-acceleration mean per sample.
    beta: f32,
    /// Decay of the held level per sample.
    decay: f32,
}

impl GravityConstants {
    pub(crate) fn new(settings: &FusionSettings) -> Self {
        let dt = settings.dt();
        Self {
            alpha: (2.0 * dt / settings.acc_filter_time.max(dt)).min(1.0),
            dt,
            beta: (dt / settings.disturbance_time.max(dt)).min(1.0),
            decay: (dt / settings.acc_filter_time.max(dt)).min(1.0),
        }
    }

    /// The stages' gain per sample for a filter time `time` (s): `alpha`'s expression.
    pub(crate) fn gain(&self, time: f32) -> f32 {
        (2.0 * self.dt / time.max(self.dt)).min(1.0)
    }
}
