//! Magnetic disturbance gating by field norm and dip angle, with a recovery policy.
//!
//! The undisturbed Earth field has a fixed strength and a fixed dip (angle below the horizon) at
//! a site, whatever the device's orientation. A magnet or a steel object nearby changes one or
//! both; the magnetometer is then not used (the heading runs on the gyroscope, and its σ grows).
//! The reference norm and dip are learnt from the data: from the first sample, then tracked slowly
//! while undisturbed. A new field that stays steady (norm and dip within the tolerances of a
//! candidate) for [`FusionSettings::new_field_time`] becomes the new reference: that is the
//! recovery after a long disturbance (a magnet that stays, a new room).
//!
//! ```
//! use ecompass_core::conventions::Frame;
//! use ecompass_core::fusion::{mag_gate::MagGate, FusionSettings};
//!
//! let settings = FusionSettings::new(10.0, Frame::Ned);
//! let mut gate = MagGate::default();
//! assert!(gate.check(50.0, 1.15, &settings)); // the first sample sets the reference
//! assert!(!gate.check(65.0, 1.15, &settings)); // +30 % field strength: disturbed
//! // ... but if the new field stays, it is accepted after `new_field_time`.
//! let accepted = (0..210).map(|_| gate.check(65.0, 1.15, &settings)).last();
//! assert_eq!(accepted, Some(true));
//! ```
//!
//! Written here rather than shared with the eCompass filter's gating because that module did not
//! exist when the fusion filters were written; the policy is the same idea (norm + dip against a
//! learnt reference, acceptance of a steady new field) and the two should be unified.
use super::FusionSettings;

/// Time constant with which the reference follows an undisturbed field, as a multiple of
/// `new_field_time` (slow, so that a creeping disturbance is not learnt).
const REFERENCE_TRACKING: f32 = 1.0;

/// Norm-and-dip gate of the magnetometer with a recovery timer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MagGate {
    reference: Option<(f32, f32)>,
    candidate: (f32, f32),
    candidate_time: f32,
}

impl MagGate {
    /// Checks one magnetometer sample of strength `norm` (µT) and dip `dip` (rad, positive below
    /// the horizon); returns whether it is usable.
    pub fn check(&mut self, norm: f32, dip: f32, settings: &FusionSettings) -> bool {
        let Some((ref_norm, ref_dip)) = self.reference else {
            self.reference = Some((norm, dip));
            self.candidate = (norm, dip);
            return true;
        };
        let dt = settings.dt();
        let close = |(n, d): (f32, f32)| {
            libm::fabsf(norm - n) <= settings.field_norm_tolerance * n
                && libm::fabsf(dip - d) <= settings.dip_tolerance
        };
        if close((ref_norm, ref_dip)) {
            let alpha = (dt / (REFERENCE_TRACKING * settings.new_field_time).max(dt)).min(1.0);
            self.reference = Some((
                ref_norm + alpha * (norm - ref_norm),
                ref_dip + alpha * (dip - ref_dip),
            ));
            self.candidate = (norm, dip);
            self.candidate_time = 0.0;
            return true;
        }
        // Disturbed: is it a steady new field?
        if close(self.candidate) {
            self.candidate_time += dt;
            let alpha = (dt / settings.new_field_time.max(dt)).min(1.0);
            self.candidate.0 += alpha * (norm - self.candidate.0);
            self.candidate.1 += alpha * (dip - self.candidate.1);
        } else {
            self.candidate = (norm, dip);
            self.candidate_time = 0.0;
        }
        if self.candidate_time >= settings.new_field_time {
            self.reference = Some(self.candidate);
            self.candidate_time = 0.0;
            return true;
        }
        false
    }

    /// The reference field strength (µT) and dip (rad), once known.
    pub fn reference(&self) -> Option<(f32, f32)> {
        self.reference
    }
}
