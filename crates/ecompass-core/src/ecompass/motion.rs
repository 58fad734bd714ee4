//! The manoeuvre detector: is the device being tilted, is it turning?
//!
//! Without a gyroscope no single process noise both smooths a compass at rest and follows a
//! turn, so the attitude filter has two rate models per axis group and this detector chooses
//! (an adaptive tracker in the manner of Bar-Shalom). While the rest model fits, the
//! normalised innovations are white and their fading mean stays near 0; a motion the model
//! does not follow makes them consistently one-signed. A rate estimate that stays above the
//! rest rate is evidence too. Tilting and turning are detected separately: a heading can keep
//! still while the device rocks, and the other way round.
use super::attitude::{Innovations, RateModels};
use super::covariance::AxisModel;
use super::settings::{smoothing, ECompassSettings};
use crate::fastmath::max_of_number;
use glam::Vec3;

/// The detector's numbers, derived once from the settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct MotionCoefficients {
    /// Smoothing factor of the innovations' fading mean, per sample.
    innovation_alpha: f32,
    /// Smoothing factor of the rate's low-pass, per sample.
    rate_alpha: f32,
    /// The threshold on the heading innovations' fading mean (σ units).
    threshold: f32,
    /// The threshold on the tilt innovations' fading means, squared and summed over the three:
    /// `3 · threshold²`.
    tilt_threshold_squared: f32,
    rest_rate_squared: f32,
    /// A turn's rate is consistent: mean² ≥ this × its variance.
    turn_consistency: f32,
    /// Moving-model hold, s.
    hold: f32,
    dt: f32,
    /// The horizontal axes' rate models, at rest and tilting.
    horizontal: [AxisModel; 2],
    /// The vertical axis's rate models, in the order of [`Modes::vertical`]: at rest;
    /// cruising (a steady turn: a constant rate, a little noisier than at rest); turning
    /// steadily (the turning model without the pull of its rate towards zero: a turn with no
    /// linear acceleration, a turntable, a vehicle, a swivel chair, keeps its rate); turning
    /// (a hand's); held (the field is disturbed: the rate decays as in a turn, and nothing
    /// drives it).
    vertical: [AxisModel; 5],
}

impl MotionCoefficients {
    pub fn new(s: &ECompassSettings) -> Self {
        let t = &s.tuning;
        let dt = 1.0 / s.sample_rate;
        let gauss_markov = |sigma: f32, tau: f32| AxisModel {
            decay: libm::expf(-dt / tau),
            noise: 2.0 * sigma * sigma / tau,
        };
        let rest = AxisModel {
            decay: 1.0,
            noise: t.rest_rate_noise * t.rest_rate_noise,
        };
        let turning = gauss_markov(t.turn_rate, t.turn_rate_time);
        Self {
            innovation_alpha: smoothing(dt, t.manoeuvre_time),
            rate_alpha: smoothing(dt, t.rate_time),
            threshold: t.manoeuvre_threshold,
            tilt_threshold_squared: 3.0 * t.manoeuvre_threshold * t.manoeuvre_threshold,
            rest_rate_squared: t.rest_rate * t.rest_rate,
            turn_consistency: t.turn_consistency,
            hold: t.manoeuvre_hold,
            dt,
            horizontal: [rest, gauss_markov(t.tilt_rate, t.tilt_rate_time)],
            vertical: [
                rest,
                AxisModel {
                    decay: 1.0,
                    noise: t.cruise_rate_noise * t.cruise_rate_noise,
                },
                AxisModel {
                    decay: 1.0,
                    ..turning
                },
                turning,
                AxisModel {
                    decay: libm::expf(-dt / t.turn_rate_time),
                    noise: t.rest_rate_noise * t.rest_rate_noise,
                },
            ],
        }
    }
}

/// Which models are on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Modes {
    pub tilting: bool,
    pub turning: bool,
    /// Turning steadily (a rate, no linear acceleration; `turning` overrides it).
    pub cruising: bool,
    /// Linear acceleration within the last hold: the motion is a hand's, whose rate reverts.
    pub accelerated: bool,
    /// The field is out of tolerance: the heading is held (overrides `turning`).
    pub holding: bool,
}

impl Modes {
    /// The vertical axis's model, as an index into [`MotionCoefficients`]' list: held
    /// overrides turning, which is a hand's with linear acceleration and steady without,
    /// which overrides cruising, else at rest. (An index, so that the choice is a few integer
    /// selects and one load rather than a chain of branches and copies.)
    fn vertical(self) -> usize {
        if self.holding {
            4
        } else if self.turning {
            2 + self.accelerated as usize
        } else {
            self.cruising as usize
        }
    }

    pub fn models(self, c: &MotionCoefficients) -> RateModels {
        RateModels {
            horizontal: c.horizontal[self.tilting as usize],
            vertical: c.vertical[self.vertical()],
        }
    }
}

/// The moving models that have just switched on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Onset {
    pub tilting: bool,
    pub turning: bool,
}

/// The detector's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct MotionDetector {
    /// Fading means of the normalised innovations: tilt (3), heading.
    tilt_mean: [f32; 3],
    heading_mean: f32,
    /// Low-passed earth-frame rate (the vertical: the heading's), rad/s.
    rate: Vec3,
    /// Low-passed square of the heading's rate, rad²/s².
    turn_rate_sq: f32,
    /// Seconds the moving models stay on.
    tilting_for: f32,
    turning_for: f32,
    cruising_for: f32,
    accelerated_for: f32,
}

impl MotionDetector {
    /// Starts in the moving models: nothing is known about the motion yet.
    pub fn new(c: &MotionCoefficients) -> Self {
        Self {
            tilt_mean: [0.0; 3],
            heading_mean: 0.0,
            rate: Vec3::ZERO,
            turn_rate_sq: 0.0,
            tilting_for: c.hold,
            turning_for: c.hold,
            cruising_for: 0.0,
            accelerated_for: c.hold,
        }
    }

    /// The models to use, with `holding` while the field is out of tolerance.
    pub fn modes(&self, holding: bool) -> Modes {
        Modes {
            tilting: self.tilting_for > 0.0,
            turning: self.turning_for > 0.0,
            cruising: self.cruising_for > 0.0,
            accelerated: self.accelerated_for > 0.0,
            holding,
        }
    }

    /// Takes one sample's innovations and the filter's new rate (`field_suspect`: the field
    /// was out of tolerance, so its innovations are no evidence of motion — a magnet would
    /// read as a turn; `accelerating`: |a| is off gravity); returns the modes that just switched
    /// on.
    #[inline]
    pub fn update(
        &mut self,
        c: &MotionCoefficients,
        innov: &Innovations,
        rate: Vec3,
        field_suspect: bool,
        accelerating: bool,
    ) -> Onset {
        let a = c.innovation_alpha;
        let mut tilt = innov.tilt;
        let mut heading = innov.heading;
        if field_suspect {
            tilt[2] = 0.0;
            heading = 0.0;
        }
        for (mean, v) in self.tilt_mean.iter_mut().zip(tilt) {
            *mean += a * (v - *mean);
        }
        self.heading_mean += a * (heading - self.heading_mean);
        self.rate += c.rate_alpha * (rate - self.rate);
        self.turn_rate_sq += c.rate_alpha * (rate.z * rate.z - self.turn_rate_sq);
        let [t0, t1, t2] = self.tilt_mean;
        let horizontal_rate_sq = self.rate.x * self.rate.x + self.rate.y * self.rate.y;
        // `|` and `&` on the decisions rather than `||` and `&&`: every operand is computed
        // anyway, and the branches would cost more than the comparisons.
        let tilting = ((t0 * t0 + t1 * t1 + t2 * t2) > c.tilt_threshold_squared)
            | (horizontal_rate_sq > c.rest_rate_squared);
        // A rate about the vertical without linear acceleration is a steady turn (a turntable, a
        // vehicle), which a constant rate with a little more noise follows and smooths; with
        // linear acceleration it is a hand's motion, whose rate changes fast.
        // A rate that follows noise does not count: without this the turning model, once on,
        // lets the rate follow the heading's noise and that rate keeps the model on.
        let mean_sq = self.rate.z * self.rate.z;
        let rate_seen = (mean_sq > c.rest_rate_squared)
            & (mean_sq >= c.turn_consistency * (self.turn_rate_sq - mean_sq));
        let accelerated = accelerating | (self.accelerated_for > 0.0);
        let turning = (self.heading_mean.abs() > c.threshold) | (rate_seen & accelerated);
        let cruising = rate_seen;
        let before = self.modes(false);
        // A time left is finite (between 0 and the hold).
        let count = |on: bool, left: &mut f32| {
            *left = if on {
                c.hold
            } else {
                max_of_number(*left - c.dt, 0.0)
            }
        };
        count(tilting, &mut self.tilting_for);
        count(turning, &mut self.turning_for);
        count(cruising, &mut self.cruising_for);
        count(accelerating, &mut self.accelerated_for);
        let now = self.modes(false);
        Onset {
            tilting: now.tilting && !before.tilting,
            turning: now.turning && !before.turning,
        }
    }
}
