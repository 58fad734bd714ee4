//! Rest detection: "the device is still" is a measurement of the gyroscope bias (a resting gyro
//! reads its bias plus noise), so the filters learn the bias in seconds whenever the device rests.
//!
//! The device counts as at rest when, for [`FusionSettings::rest_time`] without a break, the
//! bias-corrected low-pass gyro rate stays below [`FusionSettings::rest_gyro_threshold`], each gyro
//! sample stays within that threshold of the low-pass rate, and each accelerometer sample stays
//! within [`FusionSettings::rest_acc_threshold`] of the low-pass specific force. The low-pass
//! filters (first order, 0.5 s) see through the noise; the deviation tests catch a slow, steady
//! turn that would otherwise look like a biased gyro.
//!
//! ```
//! use ecompass_core::conventions::Frame;
//! use ecompass_core::fusion::{rest::RestDetector, FusionSettings};
//! use glam::Vec3;
//!
//! let settings = FusionSettings::new(100.0, Frame::Ned);
//! let mut rest = RestDetector::default();
//! let acc = Vec3::new(0.0, 0.0, -9.81);
//! let gyr = Vec3::new(0.01, 0.0, 0.0); // 0.6 °/s of bias
//! let at_rest = (0..200).map(|_| rest.update(gyr, acc, Vec3::ZERO, &settings)).last();
//! assert_eq!(at_rest, Some(true));
//! // A jolt ends the rest at once.
//! assert!(!rest.update(gyr, acc + Vec3::new(2.0, 0.0, 0.0), Vec3::ZERO, &settings));
//! ```
use super::FusionSettings;
use glam::Vec3;

/// Time constant of the low-pass filters of the rest detector, s.
const REST_FILTER_TAU: f32 = 0.5;

/// Detects periods of rest from gyroscope and accelerometer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestDetector {
    gyr_lp: Vec3,
    acc_lp: Vec3,
    still_time: f32,
    primed: bool,
}

impl RestDetector {
    /// Feeds one sample (gyro rad/s, accelerometer m/s², current bias estimate rad/s); returns
    /// whether the device is at rest.
    pub fn update(&mut self, gyr: Vec3, acc: Vec3, bias: Vec3, settings: &FusionSettings) -> bool {
        self.update_with(gyr, acc, bias, &RestConstants::new(settings))
    }

    /// [`RestDetector::update`] with the constants of the settings computed once.
    pub(crate) fn update_with(
        &mut self,
        gyr: Vec3,
        acc: Vec3,
        bias: Vec3,
        k: &RestConstants,
    ) -> bool {
        if !self.primed {
            self.gyr_lp = gyr;
            self.acc_lp = acc;
            self.primed = true;
        }
        self.gyr_lp += (gyr - self.gyr_lp) * k.alpha;
        self.acc_lp += (acc - self.acc_lp) * k.alpha;
        let still = (self.gyr_lp - bias).length_squared() < k.gyro_threshold2
            && (gyr - self.gyr_lp).length_squared() < k.gyro_threshold2
            && (acc - self.acc_lp).length_squared() < k.acc_threshold2;
        if still {
            self.still_time += k.dt;
        } else {
            self.still_time = 0.0;
        }
        self.still_time >= k.rest_time
    }

    /// Whether the device has been still for at least the rest time.
    pub fn is_rest(&self, settings: &FusionSettings) -> bool {
        self.still_time >= settings.rest_time
    }
}

/// What [`RestDetector::update`] needs of the settings, computed once per filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RestConstants {
    dt: f32,
    /// Gain of the low-pass filters per sample.
    alpha: f32,
    /// Squared thresholds, (rad/s)² and (m/s²)².
    gyro_threshold2: f32,
    acc_threshold2: f32,
    rest_time: f32,
}

impl RestConstants {
    pub(crate) fn new(settings: &FusionSettings) -> Self {
        let (th_g, th_a) = (settings.rest_gyro_threshold, settings.rest_acc_threshold);
        Self {
            dt: settings.dt(),
            alpha: (settings.dt() / REST_FILTER_TAU).min(1.0),
            gyro_threshold2: th_g * th_g,
            acc_threshold2: th_a * th_a,
            rest_time: settings.rest_time,
        }
    }
}
