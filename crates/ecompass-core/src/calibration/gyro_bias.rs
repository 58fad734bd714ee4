//! Gyroscope bias from periods of rest, and the rest detector that finds them.
//!
//! A gyroscope at rest reads its bias plus noise. The [`RestDetector`] declares rest when, for
//! `min_rest_time`, the gyroscope and the accelerometer stay close to their own low-pass means
//! (so slow drift of the bias does not break rest, but any motion or vibration does) and the
//! gyroscope's magnitude is small enough to be a bias. The [`GyroBiasEstimator`] averages the
//! gyroscope over the current rest period and keeps the result when motion resumes.
//!
//! ```
//! use ecompass_core::calibration::{GyroBiasEstimator, GyroBiasSettings};
//! use glam::Vec3;
//! let mut estimator = GyroBiasEstimator::new(GyroBiasSettings::default());
//! let bias = Vec3::new(0.01, -0.02, 0.004);
//! for k in 0..300 {
//!     let wiggle = if k % 2 == 0 { 0.002 } else { -0.002 }; // stand-in for noise
//!     let gyr = bias + Vec3::splat(wiggle);
//!     estimator.update(gyr, Vec3::new(0.0, 0.0, -9.81), 0.01).unwrap();
//! }
//! let found = estimator.calibration().unwrap();
//! assert!((found.bias - bias).length() < 1e-3);
//! ```
use super::CalibrationError;
use glam::Vec3;

/// Settings of the rest detector and the bias estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroBiasSettings {
    /// Largest deviation of the gyroscope from its low-pass mean at rest, rad/s (default 0.03
    /// ≈ 1.7°/s: about 5 σ of a typical MEMS gyroscope's noise per axis at 100 Hz).
    pub rest_gyro_deviation: f32,
    /// Largest deviation of the accelerometer from its low-pass mean at rest, m/s² (default
    /// 0.3: hand tremor exceeds it, sensor noise does not).
    pub rest_acc_deviation: f32,
    /// Largest gyroscope magnitude that can be a bias, rad/s (default 0.2 ≈ 11°/s; a slow,
    /// steady turn above it is never taken for rest).
    pub max_bias: f32,
    /// Time constant of the low-pass means, s (default 0.5).
    pub filter_time: f32,
    /// How long the thresholds must hold before rest is declared, s (default 1.0).
    pub min_rest_time: f32,
}

impl Default for GyroBiasSettings {
    fn default() -> Self {
        Self {
            rest_gyro_deviation: 0.03,
            rest_acc_deviation: 0.3,
            max_bias: 0.2,
            filter_time: 0.5,
            min_rest_time: 1.0,
        }
    }
}

/// Largest gyroscope reading accepted per axis, rad/s (far beyond any MEMS range, ±35 rad/s).
const MAX_RATE: f32 = 1.0e4;
/// Largest accelerometer reading accepted per axis, m/s² (far beyond any MEMS range, ±16 g).
const MAX_ACC: f32 = 1.0e5;

/// Detects rest from the gyroscope and the accelerometer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestDetector {
    settings: GyroBiasSettings,
    mean_gyr: Vec3,
    mean_acc: Vec3,
    started: bool,
    still_for: f32,
}

impl RestDetector {
    /// A detector that has seen nothing yet.
    pub fn new(settings: GyroBiasSettings) -> Self {
        Self {
            settings,
            mean_gyr: Vec3::ZERO,
            mean_acc: Vec3::ZERO,
            started: false,
            still_for: 0.0,
        }
    }

    /// Feeds one sample (gyroscope rad/s, accelerometer m/s², `dt` s since the previous one)
    /// and returns whether the device is at rest. Non-finite input or `dt ≤ 0` is rejected
    /// ([`CalibrationError::NonFiniteInput`]), so is a reading beyond 10⁴ rad/s or 10⁵ m/s² on
    /// an axis ([`CalibrationError::SampleOutOfRange`]); either leaves the detector unchanged.
    pub fn update(&mut self, gyr: Vec3, acc: Vec3, dt: f32) -> Result<bool, CalibrationError> {
        if !(gyr.is_finite() && acc.is_finite() && dt > 0.0 && dt.is_finite()) {
            return Err(CalibrationError::NonFiniteInput { index: 0 });
        }
        // A finite but absurd reading (a glitch, a corrupted register) would overflow the
        // low-pass means to ±∞ and then NaN for good: refused like a non-finite one.
        let magnitude = (gyr.abs().max_element() / MAX_RATE).max(acc.abs().max_element() / MAX_ACC);
        if magnitude > 1.0 {
            return Err(CalibrationError::SampleOutOfRange {
                magnitude: gyr.abs().max_element().max(acc.abs().max_element()),
                max: if gyr.abs().max_element() > MAX_RATE {
                    MAX_RATE
                } else {
                    MAX_ACC
                },
            });
        }
        if !self.started {
            self.mean_gyr = gyr;
            self.mean_acc = acc;
            self.started = true;
            self.still_for = 0.0;
            return Ok(false);
        }
        let s = &self.settings;
        let alpha = (dt / s.filter_time.max(dt)).min(1.0);
        self.mean_gyr += (gyr - self.mean_gyr) * alpha;
        self.mean_acc += (acc - self.mean_acc) * alpha;
        let still = (gyr - self.mean_gyr).length() <= s.rest_gyro_deviation
            && (acc - self.mean_acc).length() <= s.rest_acc_deviation
            && gyr.length() <= s.max_bias;
        self.still_for = if still { self.still_for + dt } else { 0.0 };
        Ok(self.is_rest())
    }

    /// Whether the last sample was at rest.
    pub fn is_rest(&self) -> bool {
        self.still_for >= self.settings.min_rest_time
    }
}

/// A gyroscope calibration: the bias to subtract, rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GyroCalibration {
    /// Bias, rad/s, sensor frame.
    pub bias: Vec3,
    /// Standard error of the bias estimate (RMS over the axes), rad/s.
    pub std_error: f32,
}

impl GyroCalibration {
    /// The corrected rate, rad/s.
    pub fn apply(&self, gyr: Vec3) -> Vec3 {
        gyr - self.bias
    }
}

/// Gyroscope bias from rest periods (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroBiasEstimator {
    detector: RestDetector,
    /// Running mean and sum of squared deviations (Welford) over the current rest period.
    mean: Vec3,
    m2: Vec3,
    count: u32,
    in_rest: bool,
    last: Option<GyroCalibration>,
}

impl GyroBiasEstimator {
    /// An estimator without an estimate yet.
    pub fn new(settings: GyroBiasSettings) -> Self {
        Self {
            detector: RestDetector::new(settings),
            mean: Vec3::ZERO,
            m2: Vec3::ZERO,
            count: 0,
            in_rest: false,
            last: None,
        }
    }

    /// Feeds one sample (see [`RestDetector::update`]); returns whether it was at rest.
    pub fn update(&mut self, gyr: Vec3, acc: Vec3, dt: f32) -> Result<bool, CalibrationError> {
        let rest = self.detector.update(gyr, acc, dt)?;
        if rest {
            if !self.in_rest {
                self.mean = Vec3::ZERO;
                self.m2 = Vec3::ZERO;
                self.count = 0;
            }
            self.count = self.count.saturating_add(1);
            let delta = gyr - self.mean;
            self.mean += delta / self.count as f32;
            self.m2 += delta * (gyr - self.mean);
            if self.count >= 2 {
                let variance = self.m2 / (self.count - 1) as f32;
                let std_error = libm::sqrtf(variance.element_sum() / 3.0 / self.count as f32);
                self.last = Some(GyroCalibration {
                    bias: self.mean,
                    std_error,
                });
            }
        }
        self.in_rest = rest;
        Ok(rest)
    }

    /// Whether the last sample was at rest.
    pub fn is_rest(&self) -> bool {
        self.in_rest
    }

    /// The bias of the latest rest period (in progress or finished), `None` before the first.
    pub fn calibration(&self) -> Option<GyroCalibration> {
        self.last
    }
}
