//! Sensor error models: what turns the true field, specific force and rate into raw readings.
//!
//! Every sensor applies, in this order, in the output body frame:
//! 1. the deterministic distortion (soft iron / scale and cross-axis matrix, then offset),
//! 2. white Gaussian noise with the configured per-sample σ,
//! 3. quantisation to the resolution (round to nearest multiple; 0 = off),
//! 4. saturation at ± full scale per axis (∞ = off).
//!
//! The magnetometer reads `m = soft_iron · b + hard_iron (+ noise …)` where `b` is the field at
//! the sensor. A perfect calibration therefore finds `hard_iron` and a correction `W` with
//! `W · soft_iron` a rotation (a pure symmetric `W` recovers it exactly when `soft_iron` is
//! symmetric).
use glam::{DMat3, DVec3};

/// Magnetometer errors. Units µT.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagErrors {
    /// Hard-iron offset added to every reading, µT.
    pub hard_iron: DVec3,
    /// Soft-iron matrix applied to the field (any 3×3: scale, cross-coupling, and a rotation of
    /// the magnetometer relative to the accelerometer). Identity for none.
    pub soft_iron: DMat3,
    /// White noise σ per axis and per sample, µT.
    pub noise_sigma: f64,
    /// Resolution (one LSB), µT; 0 for none.
    pub resolution: f64,
    /// Full scale per axis, µT; `f64::INFINITY` for none.
    pub full_scale: f64,
    /// Rate of new readings, Hz; `f64::INFINITY` for a new reading with every sample. A
    /// magnetometer slower than the sample rate is read anyway and returns its last reading
    /// again (sample and hold), as the BROAD recordings show: 29 % of their magnetometer
    /// samples repeat the one before.
    pub output_rate: f64,
}

/// Accelerometer errors. Units m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccErrors {
    /// Offset added to every reading, m/s².
    pub bias: DVec3,
    /// Scale-factor and cross-axis matrix applied to the true specific force (identity = ideal).
    pub scale: DMat3,
    /// White noise σ per axis and per sample, m/s².
    pub noise_sigma: f64,
    /// Resolution (one LSB), m/s²; 0 for none.
    pub resolution: f64,
    /// Full scale per axis, m/s²; `f64::INFINITY` for none.
    pub full_scale: f64,
}

/// Gyroscope errors. Units rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroErrors {
    /// Bias at t = 0, rad/s.
    pub bias: DVec3,
    /// Bias random walk, rad/s/√s: every sample adds N(0, (σ_rw·√dt)²) per axis to the bias.
    pub bias_random_walk: f64,
    /// Scale-factor and cross-axis matrix (identity = ideal).
    pub scale: DMat3,
    /// White noise σ per axis and per sample, rad/s.
    pub noise_sigma: f64,
    /// Resolution (one LSB), rad/s; 0 for none.
    pub resolution: f64,
    /// Full scale per axis, rad/s; `f64::INFINITY` for none.
    pub full_scale: f64,
}

impl MagErrors {
    /// A perfect magnetometer.
    pub const IDEAL: Self = Self {
        hard_iron: DVec3::ZERO,
        soft_iron: DMat3::IDENTITY,
        noise_sigma: 0.0,
        resolution: 0.0,
        full_scale: f64::INFINITY,
        output_rate: f64::INFINITY,
    };
}

impl AccErrors {
    /// A perfect accelerometer.
    pub const IDEAL: Self = Self {
        bias: DVec3::ZERO,
        scale: DMat3::IDENTITY,
        noise_sigma: 0.0,
        resolution: 0.0,
        full_scale: f64::INFINITY,
    };
}

impl GyroErrors {
    /// A perfect gyroscope.
    pub const IDEAL: Self = Self {
        bias: DVec3::ZERO,
        bias_random_walk: 0.0,
        scale: DMat3::IDENTITY,
        noise_sigma: 0.0,
        resolution: 0.0,
        full_scale: f64::INFINITY,
    };
}

impl Default for MagErrors {
    /// A typical uncalibrated board: 0.3 µT noise, 0.15 µT LSB (LIS2MDL-like), ±4900 µT range,
    /// no hard or soft iron (set those per test).
    fn default() -> Self {
        Self {
            noise_sigma: 0.3,
            resolution: 0.15,
            full_scale: 4900.0,
            ..Self::IDEAL
        }
    }
}

impl Default for AccErrors {
    /// A typical MEMS accelerometer at ±4 g: 0.02 m/s² noise, 0.0012 m/s² (≈ 0.12 mg)
    /// LSB, no bias or scale error (set those per test).
    fn default() -> Self {
        Self {
            noise_sigma: 0.02,
            resolution: 0.0012,
            full_scale: 4.0 * 9.80665,
            ..Self::IDEAL
        }
    }
}

impl Default for GyroErrors {
    /// A typical MEMS gyroscope at ±2000 °/s: 0.003 rad/s noise, 70 m°/s LSB, bias random walk
    /// 1e-4 rad/s/√s; no initial bias (set it per test).
    fn default() -> Self {
        Self {
            noise_sigma: 0.003,
            resolution: 0.07f64.to_radians(),
            bias_random_walk: 1e-4,
            full_scale: 2000f64.to_radians(),
            ..Self::IDEAL
        }
    }
}

/// Quantises then saturates one axis.
pub(crate) fn digitise(value: f64, resolution: f64, full_scale: f64) -> f64 {
    let quantised = if resolution > 0.0 {
        (value / resolution).round() * resolution
    } else {
        value
    };
    quantised.clamp(-full_scale, full_scale)
}

/// Applies [`digitise`] to each axis.
pub(crate) fn digitise3(v: DVec3, resolution: f64, full_scale: f64) -> DVec3 {
    DVec3::new(
        digitise(v.x, resolution, full_scale),
        digitise(v.y, resolution, full_scale),
        digitise(v.z, resolution, full_scale),
    )
}
