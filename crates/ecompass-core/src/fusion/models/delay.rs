//! The magnetometer's latency behind the gyroscope, learnt from the heading residuals in fast
//! turns (the online counterpart of [`latency::estimate_mag_delay`](crate::fusion::latency)).
use super::*;

/// How the filters learn the magnetometer's latency (a field of [`FusionSettings`]).
///
/// A magnetometer that lags the gyro by `τ` reads, in a turn at the vertical rate `ω_v`, a heading
/// `ω_v·τ` behind: the heading residual `r ≈ e − ω_v·(τ − τ̂)` (`e` the filter's heading error,
/// `τ̂` the latency already compensated) then correlates with `ω_v`. The filters regress the
/// uncompensated residual on `−ω_v` over the fast turns (exponentially weighted over
/// `learning_time` of turning) and turn each reading forward by the result, within
/// `[0, max_delay]`. A synchronised magnetometer learns ≈ 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagDelayLearning {
    /// Largest latency learnt, s; 0 turns the learning off ([`FusionSettings::mag_delay`] is then
    /// used as given). Default 0.05 s (a magnetometer read at 20 Hz and held, plus its filter).
    pub max_delay: f32,
    /// Time of fast turning over which the evidence is averaged, s. Default 30 s.
    pub learning_time: f32,
    /// Time over which the recent mean of the rate and of the residual is taken, s: the
    /// evidence is their change against it. Default 1 s.
    pub contrast_time: f32,
    /// Vertical turn rate below which a sample is no evidence, rad/s: the latency's heading
    /// error `ω_v·τ` must stand out of the magnetometer's noise and the heading error the filter
    /// carries (at 2 rad/s and 10 ms: 1.1°). Default 2 rad/s (115 °/s).
    pub min_rate: f32,
}

impl Default for MagDelayLearning {
    fn default() -> Self {
        Self {
            max_delay: 0.05,
            learning_time: 30.0,
            contrast_time: 1.0,
            min_rate: 2.0,
        }
    }
}

/// The running regression behind the learnt latency (residual and rate both about earth +z).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct DelayEstimator {
    /// Mean of `−r·ω_v` over the evidence (both less their recent means), rad²/s.
    residual_rate: f32,
    /// Mean of `ω_v²` over the evidence (less its recent mean), (rad/s)².
    rate2: f32,
    /// Recent mean of the uncompensated residual, rad.
    recent_residual: f32,
    /// Recent mean of the vertical rate, rad/s.
    recent_rate: f32,
    /// The latency the evidence gives so far, s ([`DelayEstimator::delay`]).
    delay: f32,
    /// Whether the recent means hold a sample (they start at the first one: a turn already
    /// under way at start-up is no change of rate).
    primed: bool,
}

impl DelayEstimator {
    /// Nothing learnt yet: the latency is `settings.mag_delay`.
    pub fn new(settings: &FusionSettings) -> Self {
        Self {
            delay: settings.mag_delay,
            ..Self::default()
        }
    }

    /// The latency to compensate, s: [`FusionSettings::mag_delay`] until turns show another
    /// (it weighs as one sample at the minimum rate).
    pub fn delay(&self) -> f32 {
        self.delay
    }

    /// Learns from an accepted sample's heading residual `residual` (rad, with the reading turned
    /// forward by `delay`, s) at the vertical rate `vertical_rate` (rad/s).
    pub fn learn(
        &mut self,
        settings: &FusionSettings,
        k: &SampleConstants,
        residual: f32,
        vertical_rate: f32,
        delay: f32,
    ) {
        let learning = &settings.mag_delay_learning;
        if learning.max_delay <= 0.0 {
            return;
        }
        // Against their recent means: in a steady turn the latency's offset `ω_v·τ` cannot be
        // told from a heading error, only a change of the rate shows it.
        let raw = residual - vertical_rate * delay;
        if !self.primed {
            (self.recent_residual, self.recent_rate, self.primed) = (raw, vertical_rate, true);
        }
        let r = raw - self.recent_residual;
        let w = vertical_rate - self.recent_rate;
        self.recent_residual += r * k.delay_contrast_gain;
        self.recent_rate += w * k.delay_contrast_gain;
        if w * w < learning.min_rate * learning.min_rate {
            return;
        }
        let gain = k.delay_gain;
        self.residual_rate += (-r * w - self.residual_rate) * gain;
        self.rate2 += (w * w - self.rate2) * gain;
        let prior = k.delay_prior_weight;
        let delay = (self.residual_rate + prior * settings.mag_delay) / (self.rate2 + prior);
        // 0/0 with no prior weight (`min_rate` 0) and no turn yet: keep what was learnt.
        if delay.is_finite() {
            self.delay = delay.clamp(0.0, learning.max_delay);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::Frame;

    #[test]
    fn no_prior_weight_and_no_turn_keep_the_delay_finite() {
        let mut settings = FusionSettings::new(100.0, Frame::Enu);
        settings.mag_delay_learning.min_rate = 0.0; // no prior weight, every sample is evidence
        settings.mag_delay = 0.004;
        let k = SampleConstants::new(&settings);
        let mut d = DelayEstimator::new(&settings);
        for _ in 0..10 {
            d.learn(&settings, &k, 0.0, 0.0, d.delay()); // no rate: 0/0
            assert_eq!(d.delay(), 0.004);
        }
    }

    #[test]
    fn a_lag_shows_in_reversing_turns() {
        // r = −ω·(τ − τ̂): a 10 ms lag, the rate reversing between ±3 rad/s every 0.5 s.
        let settings = FusionSettings::new(100.0, Frame::Enu);
        let k = SampleConstants::new(&settings);
        let mut d = DelayEstimator::new(&settings);
        for i in 0..3000 {
            let w = if (i / 50) % 2 == 0 { 3.0 } else { -3.0 };
            let used = d.delay();
            d.learn(&settings, &k, -w * (0.010 - used), w, used);
        }
        assert!((d.delay() - 0.010).abs() < 0.001, "{}", d.delay());
    }
}
