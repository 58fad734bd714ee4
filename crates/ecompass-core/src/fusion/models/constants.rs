//! The per-sample constants of the settings, computed once per filter.
use super::*;

/// The per-sample constants of the settings that the policies and the process noise use,
/// computed once per filter (each by the expression the per-sample code used, so the
/// arithmetic of a sample is unchanged). Kept by the filter beside its [`Policy`], not in it:
/// the policy is copied before every sample (to undo a failed one), the constants need not be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SampleConstants {
    /// Sample period, s.
    pub dt: f32,
    /// [`correlation`] of the settings.
    pub correlation: f32,
    /// Gyro noise density², (rad/s)²/Hz.
    pub gyro_noise2: f32,
    /// Bias process noise over one sample, (rad/s)².
    pub bias_process: f32,
    /// Variance of the zero-rate residual at rest, (rad/s)².
    pub rest_var: f32,
    /// Gain of the rest detector's low-pass means per sample.
    pub rest_smoothing: f32,
    /// Correlation inflation of the filtered accelerometer.
    pub acc_inflation: f32,
    /// Accelerometer noise², (m/s²)².
    pub acc_noise2: f32,
    /// Magnetometer noise², µT².
    pub mag_noise2: f32,
    /// Decay of the magnetic error level per sample.
    pub mag_decay: f32,
    /// Weight of the given latency in the learnt one ([`DelayEstimator::delay`]), (rad/s)².
    pub delay_prior_weight: f32,
    /// Gain of the latency regression's recent means per sample.
    pub delay_contrast_gain: f32,
    /// Gain of the latency regression's means per sample of evidence.
    pub delay_gain: f32,
    /// The gravity filter's gains.
    pub gravity: GravityConstants,
}

impl SampleConstants {
    pub(crate) fn new(settings: &FusionSettings) -> Self {
        let s = settings;
        Self {
            dt: s.dt(),
            correlation: correlation(s),
            gyro_noise2: s.gyro_noise_density * s.gyro_noise_density,
            bias_process: s.gyro_bias_random_walk * s.gyro_bias_random_walk * s.dt(),
            rest_var: s.gyro_noise_density * s.gyro_noise_density * s.sample_rate
                + s.rest_rate_allowance * s.rest_rate_allowance,
            rest_smoothing: s.rest.smoothing(s.dt()),
            acc_inflation: (2.0 * s.acc_filter_time * s.sample_rate).max(1.0),
            acc_noise2: s.acc_noise * s.acc_noise,
            mag_noise2: s.mag_noise * s.mag_noise,
            mag_decay: (s.dt() / s.disturbance_time.max(s.dt())).min(1.0),
            delay_prior_weight: {
                let l = &s.mag_delay_learning;
                l.min_rate * l.min_rate * (s.dt() / l.learning_time.max(s.dt()))
            },
            delay_contrast_gain: (s.dt() / s.mag_delay_learning.contrast_time.max(s.dt())).min(1.0),
            delay_gain: (s.dt() / s.mag_delay_learning.learning_time.max(s.dt())).min(1.0),
            gravity: GravityConstants::new(s),
        }
    }
}
