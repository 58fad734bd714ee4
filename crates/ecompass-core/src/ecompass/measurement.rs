//! One sample as the filter sees it: validated, its directions and lengths, and the variances
//! of those directions (the only place they are computed).
use super::settings::{ECompassSettings, Tuning};
use crate::conventions::Frame;
use crate::tilt::{unit_pair, SampleError, Sensor};
use glam::Vec3;

/// Largest accepted |acc|, m/s² (10⁴ g; as the fusion filters).
const MAX_ACCELERATION: f32 = 1e5;
/// Largest accepted |mag|, µT.
const MAX_FIELD: f32 = 1e6;

/// A validated sample in the filter's body frame (FLU).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Measurement {
    /// Unit specific force (points up at rest).
    pub acc: Vec3,
    /// Unit field.
    pub mag: Vec3,
    /// |acc|, m/s².
    pub acc_length: f32,
    /// |mag|, µT.
    pub mag_length: f32,
}

impl Measurement {
    /// Validates `acc` (m/s²) and `mag` (µT), body frame of `frame`.
    pub fn new(frame: Frame, acc: Vec3, mag: Vec3) -> Result<Self, SampleError> {
        let pair = unit_pair(acc, mag)?;
        if pair.acc_length > MAX_ACCELERATION {
            return Err(SampleError::OutOfRange(Sensor::Accelerometer));
        }
        if pair.mag_length > MAX_FIELD {
            return Err(SampleError::OutOfRange(Sensor::Magnetometer));
        }
        Ok(Self {
            acc: frame.convert_body_vector(pair.acc, Frame::Enu),
            mag: frame.convert_body_vector(pair.mag, Frame::Enu),
            acc_length: pair.acc_length,
            mag_length: pair.mag_length,
        })
    }
}

/// The measurement variances of one sample's directions, rad².
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Variances {
    /// Of each horizontal component of the unit specific force (the tilt it reads).
    pub gravity: f32,
    /// Of each component of the unit field perpendicular to it, before any disturbance.
    pub field: f32,
}

/// The noise model: the sensors' white noise relative to the vectors' lengths, plus the
/// errors that stay after calibration and the linear acceleration the level of `(|a| − g)²`
/// reveals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct NoiseModel {
    /// `(σ_acc / g)²`, rad².
    gravity_noise: f32,
    /// `(σ_acc / g)² + allowance²`, rad².
    gravity_floor: f32,
    /// `ratio / g²`, rad² per (m/s²)².
    per_level: f32,
    /// `σ_mag²`, µT².
    field_noise: f32,
    /// `residual²`, rad².
    field_floor: f32,
}

impl NoiseModel {
    pub fn new(settings: &ECompassSettings) -> Self {
        let t: &Tuning = &settings.tuning;
        let g2 = t.gravity * t.gravity;
        let acc = settings.acc_noise;
        Self {
            gravity_noise: acc * acc / g2,
            gravity_floor: acc * acc / g2
                + t.linear_acceleration_allowance * t.linear_acceleration_allowance,
            per_level: t.sideways_acceleration_ratio / g2,
            field_noise: settings.mag_noise * settings.mag_noise,
            field_floor: t.field_direction_residual * t.field_direction_residual,
        }
    }

    /// The variances of a sample with field strength `mag_length` (µT) while the mean of
    /// `(|a| − g)²` is `acceleration_level` ((m/s²)²).
    #[inline]
    pub fn variances(&self, mag_length: f32, acceleration_level: f32) -> Variances {
        Variances {
            gravity: self.gravity_floor + self.per_level * acceleration_level,
            field: self.field_noise / (mag_length * mag_length) + self.field_floor,
        }
    }

    /// Variance of the measured down direction from the accelerometer's noise and the
    /// acceleration level alone (without the allowance for unmodelled errors), rad²: the
    /// dip's share of it.
    #[inline]
    pub fn dip_variance(&self, acceleration_level: f32) -> f32 {
        self.gravity_noise + self.per_level * acceleration_level
    }

    /// Variance of the relative field strength `(|B| − B_ref)/B_ref` from noise alone.
    #[inline]
    pub fn relative_strength_noise(&self, reference_strength: f32) -> f32 {
        self.field_noise / (reference_strength * reference_strength)
    }
}

/// One sample as [`ECompassSettings::measure_batch`] measured it on its own (validated, its
/// directions and lengths), or why it was rejected: the input of the batch stages.
#[derive(Clone, Copy, Debug)]
pub struct MeasuredSample(pub(super) Result<Measurement, SampleError>);

impl MeasuredSample {
    /// A placeholder to fill a buffer with (a rejected sample).
    pub const EMPTY: Self = Self(Err(SampleError::FieldAlongGravity));
}

/// A 3-vector row as [`ECompassSettings::measure_batch`] reads it: `glam::Vec3`, `[f32; 3]`,
/// or `[f64; 3]` (rounded to f32 as it is read, e.g. straight from a numpy buffer).
pub trait BatchVector: Copy {
    /// The vector in f32.
    fn to_vec3(self) -> Vec3;
}

impl BatchVector for Vec3 {
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        self
    }
}

impl BatchVector for [f32; 3] {
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        Vec3::from_array(self)
    }
}

impl BatchVector for [f64; 3] {
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        Vec3::new(self[0] as f32, self[1] as f32, self[2] as f32)
    }
}

impl ECompassSettings {
    /// The first stage of [`ECompass::update_batch`](super::ECompass::update_batch): validates
    /// each pair `(acc[i], mag[i])` (m/s², µT, body frame) into `measured[i]`. A pure function
    /// of the frame. Returns the number of rows processed (the shortest slice's length).
    pub fn measure_batch<V: BatchVector>(
        &self,
        acc: &[V],
        mag: &[V],
        measured: &mut [MeasuredSample],
    ) -> usize {
        let n = acc.len().min(mag.len()).min(measured.len());
        for ((m, a), b) in measured[..n].iter_mut().zip(acc).zip(mag) {
            *m = MeasuredSample(Measurement::new(self.frame, a.to_vec3(), b.to_vec3()));
        }
        n
    }
}
