//! The magnetometer's latency behind the gyroscope, measured from a log: the value of
//! [`FusionSettings::mag_delay`](super::FusionSettings::mag_delay).
//!
//! A fixed field turns in the body frame as `dm/dt = m × ω`. Over a window of `W` samples the
//! field's change is compared with what the gyro of `k` samples earlier predicts, for every lag
//! `k` up to `max_lag`; the lag with the smallest mean squared difference is the latency. The
//! window spans several readings of a magnetometer that is read faster than it samples (BROAD's
//! repeats each reading about three times at 286 Hz).
//!
//! ```
//! use ecompass_core::fusion::latency::estimate_mag_delay;
//! use glam::{Quat, Vec3};
//!
//! // A swinging turn (up to 3 rad/s) sampled at 200 Hz, the magnetometer 2 samples late.
//! let (rate, field) = (200.0, Vec3::new(20.0, 0.0, 45.0));
//! let gyr: Vec<Vec3> = (0..600)
//!     .map(|i| Vec3::new(1.0, 0.5, 3.0) * (i as f32 * 0.03).sin())
//!     .collect();
//! let mut q = Quat::IDENTITY;
//! let attitude: Vec<Quat> = gyr
//!     .iter()
//!     .map(|w| {
//!         q = (q * Quat::from_scaled_axis(*w / rate)).normalize();
//!         q
//!     })
//!     .collect();
//! let mag: Vec<Vec3> = (0..600usize)
//!     .map(|i| attitude[i.saturating_sub(2)].inverse() * field)
//!     .collect();
//! let delay = estimate_mag_delay(&gyr, &mag, rate, 8).unwrap();
//! assert!((delay - 2.0 / rate).abs() < 1e-6);
//! ```
use super::FusionError;
use glam::Vec3;

/// Samples over which the field's change is taken.
const WINDOW: usize = 10;

/// The magnetometer's latency behind the gyroscope (s, a whole number of samples up to
/// `max_lag`) from a log of `gyr` (rad/s) and `mag` (µT, any calibration that keeps |B| near
/// constant) sampled at `sample_rate` Hz.
///
/// # Errors
/// [`FusionError::LengthMismatch`] for slices of different lengths,
/// [`FusionError::NonFiniteInput`] for a NaN or infinite sample or a rate that is not positive,
/// [`FusionError::InsufficientMotion`] when the log is shorter than `max_lag` plus the window (10 samples)
/// or never turns (the latency cannot be seen without rotation, nor when no lag fits 1 %
/// better than another).
pub fn estimate_mag_delay(
    gyr: &[Vec3],
    mag: &[Vec3],
    sample_rate: f32,
    max_lag: usize,
) -> Result<f32, FusionError> {
    if gyr.len() != mag.len() {
        return Err(FusionError::LengthMismatch);
    }
    let finite = gyr.iter().chain(mag).all(|v| v.is_finite());
    if !(sample_rate.is_finite() && sample_rate > 0.0 && finite) {
        return Err(FusionError::NonFiniteInput);
    }
    let n = gyr.len();
    let half = WINDOW / 2;
    if max_lag.saturating_add(WINDOW + 1) > n {
        return Err(FusionError::InsufficientMotion);
    }
    let scale = sample_rate / WINDOW as f32;
    let mut best = (f64::INFINITY, 0usize);
    let mut worst = 0.0f64;
    let mut turning = 0.0f64;
    for lag in 0..=max_lag {
        let mut sum = 0.0f64;
        let mut count = 0usize;
        // The window ending at `end` is centred on `end − half`; its gyro sample is `lag` earlier.
        for end in (WINDOW + max_lag)..n {
            let centre = end - half;
            let change = (mag[end] - mag[end - WINDOW]) * scale;
            let predicted = mag[centre].cross(gyr[centre - lag]);
            sum += f64::from((change - predicted).length_squared());
            if lag == 0 {
                turning += f64::from(predicted.length_squared());
            }
            count += 1;
        }
        let mean = sum / count as f64;
        worst = worst.max(mean);
        if mean < best.0 {
            best = (mean, lag);
        }
    }
    // Without (varying) rotation every lag predicts about the same: no latency can be told.
    if !(turning > 0.0 && worst - best.0 > 0.01 * best.0) {
        return Err(FusionError::InsufficientMotion);
    }
    Ok(best.1 as f32 / sample_rate)
}
