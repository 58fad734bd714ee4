//! Disturbances: how far the field departs from the reference its calibration leaves, and how
//! much the device accelerates.
//!
//! A real calibration leaves |B| and the dip varying with orientation by several per cent, so a
//! fixed tolerance either flags a clean rotation as a magnet or misses real magnets. Here the
//! tolerance is learned: an exponentially weighted spread of the relative |B| deviation and of
//! the dip deviation (in sine units) around the reference, each sample clipped at the tolerance
//! so that a magnet cannot widen it (a robust, Huber-like mean). Beyond the tolerance the
//! field is not thrown away but trusted less — its direction's variance grows with the square
//! of the excess — so that a hold cannot outlast a rotation that the field, disturbed or not,
//! still shows. The dip is measured against the filter's down, whose uncertainty (and the
//! accelerometer's, under acceleration) is part of the dip's tolerance: a swinging dip
//! under acceleration does not read as a magnet.
use super::measurement::{Measurement, NoiseModel};
use super::settings::{smoothing, ECompassSettings};
use crate::fastmath::{max, max_of_number, min};
use crate::gating::MagneticReference;

/// The tolerance's numbers, derived once from the settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct DisturbanceCoefficients {
    learning_samples: u32,
    spread_alpha: f32,
    spreads_squared: f32,
    floor_squared: f32,
    gain_squared: f32,
    recovery_time: f32,
    dt: f32,
    level_alpha: f32,
    gravity: f32,
    acceleration_tolerance: f32,
}

impl DisturbanceCoefficients {
    /// The extra field variance of the most disturbed field (both excesses at their cap), rad².
    pub fn most_disturbed_extra(&self) -> f32 {
        2.0 * self.gain_squared
    }

    pub fn new(s: &ECompassSettings) -> Self {
        let t = &s.tuning;
        let dt = 1.0 / s.sample_rate;
        Self {
            learning_samples: ((t.learning_time * s.sample_rate) as u32).max(1),
            spread_alpha: smoothing(dt, t.spread_time),
            spreads_squared: t.tolerance_spreads * t.tolerance_spreads,
            floor_squared: t.spread_floor * t.spread_floor,
            gain_squared: t.rejection_gain * t.rejection_gain,
            recovery_time: t.recovery_time,
            dt,
            level_alpha: smoothing(dt, t.acceleration_level_time),
            gravity: t.gravity,
            acceleration_tolerance: t.acceleration_tolerance,
        }
    }
}

/// The undisturbed field: |B| (µT) and the sine of its elevation (negative where the field
/// points down, i.e. `−sin dip`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Reference {
    pub strength: f32,
    pub sin_elevation: f32,
    pub cos_elevation: f32,
}

impl Reference {
    fn new(strength: f32, sin_elevation: f32) -> Self {
        Self {
            strength,
            sin_elevation,
            cos_elevation: crate::fpu::sqrt(max(1.0 - sin_elevation * sin_elevation, 0.0)),
        }
    }

    pub fn from_public(r: MagneticReference) -> Self {
        Self::new(r.field_strength, -crate::sincos::sin(r.dip))
    }

    pub fn to_public(self) -> MagneticReference {
        MagneticReference::new(self.strength, libm::asinf(-self.sin_elevation))
    }
}

/// What the field says about itself at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Assessment {
    /// rad² to add to the field direction's variance.
    pub field_extra: f32,
    pub disturbed: bool,
}

/// The state: the reference (or its running sums while it is learned), the learned spreads,
/// the flag and the mean of `(|a| − g)²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Disturbance {
    reference: Option<Reference>,
    learned: u32,
    sum_strength: f32,
    sum_sin_elevation: f32,
    /// Mean squared relative |B| deviation and squared dip-sine deviation; negative until the
    /// first comparison (then they start at the noise).
    spread_strength: f32,
    spread_dip: f32,
    disturbed: bool,
    /// The previous sample was out of tolerance (initially true: before the first comparison
    /// nothing has agreed with the reference yet).
    was_out: bool,
    agreeing_for: f32,
    /// Mean of `(|a| − g)²`, (m/s²)².
    pub acceleration_level: f32,
    pub accelerating: bool,
}

impl Disturbance {
    pub fn new(reference: Option<MagneticReference>) -> Self {
        Self {
            reference: reference.map(Reference::from_public),
            learned: 0,
            sum_strength: 0.0,
            sum_sin_elevation: 0.0,
            spread_strength: -1.0,
            spread_dip: -1.0,
            disturbed: false,
            was_out: true,
            agreeing_for: 0.0,
            acceleration_level: 0.0,
            accelerating: false,
        }
    }

    /// The reference in use (`None` while learning).
    pub fn reference(&self) -> Option<Reference> {
        self.reference
    }

    /// The reference to measure against now: the given or learned one, else the running mean.
    pub fn current_reference(&self) -> Option<Reference> {
        self.reference.or_else(|| {
            (self.learned > 0).then(|| {
                let n = self.learned as f32;
                Reference::new(self.sum_strength / n, self.sum_sin_elevation / n)
            })
        })
    }

    pub fn set_reference(&mut self, r: MagneticReference) {
        self.reference = Some(Reference::from_public(r));
        self.spread_strength = -1.0;
        self.spread_dip = -1.0;
    }

    pub fn is_disturbed(&self) -> bool {
        self.disturbed
    }

    /// Updates the acceleration level with `|a|`.
    #[inline]
    pub fn accelerate(&mut self, c: &DisturbanceCoefficients, acc_length: f32) {
        let excess = acc_length - c.gravity;
        self.acceleration_level += c.level_alpha * (excess * excess - self.acceleration_level);
        self.accelerating = excess.abs() > c.acceleration_tolerance;
    }

    /// Assesses sample `m` against the reference, with `sin_elevation` the sine of the field's
    /// elevation measured against the filter's up and `down_var` (rad²) that up's uncertainty.
    /// A `repeated` reading (the magnetometer's last one again) is assessed but is no new
    /// evidence: it neither makes a second sample in a row out of tolerance nor counts again in
    /// the learned spreads.
    #[inline]
    pub fn assess(
        &mut self,
        c: &DisturbanceCoefficients,
        noise: &NoiseModel,
        m: &Measurement,
        sin_elevation: f32,
        down_var: f32,
        repeated: bool,
    ) -> Assessment {
        let Some(r) = self.reference else {
            self.sum_strength += m.mag_length;
            // Against the accelerometer's own up: unbiased at rest, where the filter's up is
            // still converging.
            self.sum_sin_elevation += m.mag.dot(m.acc);
            self.learned += 1;
            if self.learned >= c.learning_samples {
                self.reference = self.current_reference();
            }
            return Assessment {
                field_extra: 0.0,
                disturbed: false,
            };
        };
        let strength_dev = (m.mag_length - r.strength) / r.strength;
        let dip_dev = sin_elevation - r.sin_elevation;
        let strength_noise = noise.relative_strength_noise(r.strength);
        let dip_noise = strength_noise + noise.dip_variance(self.acceleration_level) + down_var;
        if self.spread_strength < 0.0 && strength_noise.is_finite() {
            self.spread_strength = strength_noise;
            self.spread_dip = strength_noise;
        }
        // A spread is never NaN (it is replaced only by a finite value).
        let tolerance_sq = |spread: f32, noise: f32| {
            c.spreads_squared * max_of_number(spread, c.floor_squared) + noise
        };
        let strength_tol_sq = tolerance_sq(self.spread_strength, strength_noise);
        let dip_tol_sq = tolerance_sq(self.spread_dip, dip_noise);
        let excess = |dev: f32, tol_sq: f32| {
            let dev_sq = dev * dev;
            if dev_sq <= tol_sq {
                0.0
            } else {
                dev.abs() - crate::fpu::sqrt(tol_sq)
            }
        };
        // Non-finite deviations or tolerances (a reference learned from a vanishing field) and
        // the excess itself are capped: such a field is simply not trusted, and nothing NaN
        // enters the state.
        let cap = |e: f32| if e.is_finite() { min(e, 1.0) } else { 1.0 };
        let strength_excess = cap(excess(strength_dev, strength_tol_sq));
        let dip_excess = cap(excess(dip_dev, dip_tol_sq));
        let out = strength_excess > 0.0 || dip_excess > 0.0;
        // The flag needs two samples in a row out of tolerance: a single one is a 4σ noise
        // excursion once in every ~10⁴ samples, a magnet stays.
        if out {
            self.disturbed |= self.was_out && !repeated;
            self.agreeing_for = 0.0;
        } else {
            if self.disturbed {
                self.agreeing_for += c.dt;
                if self.agreeing_for >= c.recovery_time {
                    self.disturbed = false;
                }
            }
            let a = c.spread_alpha;
            let spread_strength =
                self.spread_strength + a * (strength_dev * strength_dev - self.spread_strength);
            let spread_dip = self.spread_dip + a * (dip_dev * dip_dev - self.spread_dip);
            if spread_strength.is_finite() && spread_dip.is_finite() && !repeated {
                self.spread_strength = spread_strength;
                self.spread_dip = spread_dip;
            }
        }
        if !repeated {
            self.was_out = out;
        }
        Assessment {
            field_extra: c.gain_squared
                * (strength_excess * strength_excess + dip_excess * dip_excess),
            disturbed: self.disturbed,
        }
    }
}
