//! A deterministic simulator of accelerometer, gyroscope and magnetometer, with known truth.
//!
//! Feature `sim` (uses std). Every test, example, driver test and the Python bindings share it.
//! The same [`SimConfig`] (including its `seed`) always gives bit-identical samples.
//!
//! Truth is computed in f64; the simulated sensor readings are f32, as the core consumes them.
//!
//! * **Gyroscope**: the exact discrete derivative of the orientation. Sample `k` holds the constant
//!   body rate that carries the orientation at sample `k − 1` to that at sample `k`, so
//!   integrating `q_k = q_{k−1} ⊗ exp(ω_k·dt)` from the true `q_0` reproduces the truth (up to the
//!   f32 rounding of the readings). It differs from the instantaneous rate by O(dt²).
//! * **Accelerometer**: specific force `q⁻¹ (a_linear − g)`, i.e. `+g` on the up axis at rest.
//! * **Magnetometer**: `soft_iron · b + hard_iron` with `b` the field at the sensor, see
//!   [`sensors`].
//!
//! ```
//! use ecompass_core::sim::{Motion, SimConfig};
//! let config = SimConfig { duration: 2.0, motion: Motion::tumble(), ..SimConfig::default() };
//! let samples = config.simulate();
//! assert_eq!(samples.len(), 200); // 100 Hz by default
//! let first = &samples[0];
//! assert!((first.truth.field_body.length() - 50.0).abs() < 1e-9);
//! ```
pub mod device;
pub mod disturbance;
pub mod motion;
pub mod presets;
pub mod sensors;

pub use disturbance::{AnomalyFrame, Disturbance, Envelope};
pub use motion::{Motion, Pose, RateSegment, Trajectory, Turn};
pub use sensors::{AccErrors, GyroErrors, MagErrors};

use crate::conventions::{EarthField, Frame};
use glam::{DQuat, DVec3, Quat, Vec3};
use motion::rotation_vector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use sensors::digitise3;
use std::f64::consts::TAU;
use std::vec::Vec;

/// Standard gravity in f64, m/s² (the same value as
/// [`conventions::STANDARD_GRAVITY`](crate::conventions::STANDARD_GRAVITY)).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Everything the simulator needs. Build it with struct-update syntax from `default()`.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Seed of the noise generator.
    pub seed: u64,
    /// Sample rate, Hz.
    pub sample_rate: f64,
    /// Length of the run, s.
    pub duration: f64,
    /// Output frame of all vectors and quaternions (and of the vectors given in this config).
    pub frame: Frame,
    /// The Earth's field at the site.
    pub field: EarthField,
    /// The device's motion.
    pub motion: Motion,
    /// Magnetometer errors.
    pub mag: MagErrors,
    /// Accelerometer errors.
    pub acc: AccErrors,
    /// Gyroscope errors.
    pub gyr: GyroErrors,
    /// Disturbances of the measurements.
    pub disturbances: Vec<Disturbance>,
}

impl Default for SimConfig {
    /// 10 s at 100 Hz, NED, a mid-latitude field (50 µT, dip 66°), at rest and level, ideal
    /// sensors, seed 0.
    fn default() -> Self {
        Self {
            seed: 0,
            sample_rate: 100.0,
            duration: 10.0,
            frame: Frame::Ned,
            field: EarthField::default(),
            motion: Motion::default(),
            mag: MagErrors::IDEAL,
            acc: AccErrors::IDEAL,
            gyr: GyroErrors::IDEAL,
            disturbances: Vec::new(),
        }
    }
}

impl SimConfig {
    /// Number of samples the run produces.
    pub fn sample_count(&self) -> usize {
        if !(self.sample_rate > 0.0 && self.duration > 0.0) {
            return 0;
        }
        (self.duration * self.sample_rate).round() as usize
    }

    /// A streaming simulator over this configuration.
    pub fn simulator(&self) -> Simulator<'_> {
        Simulator::new(self)
    }

    /// All samples of the run.
    pub fn simulate(&self) -> Vec<Sample> {
        self.simulator().collect()
    }
}

/// The truth behind one sample, in the configuration's output frame, f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    /// Orientation: rotates body vectors into the earth frame.
    pub orientation: DQuat,
    /// Body angular rate, rad/s (what a perfect gyroscope reads).
    pub angular_rate: DVec3,
    /// Linear acceleration of the sensor, earth frame, m/s² (gravity excluded).
    pub linear_acceleration: DVec3,
    /// Specific force, body frame, m/s² (what a perfect accelerometer reads).
    pub specific_force: DVec3,
    /// The undisturbed Earth field, earth frame, µT.
    pub field_earth: DVec3,
    /// The undisturbed Earth field in the body frame, µT: what a perfect calibration recovers
    /// when no magnet is near.
    pub field_body: DVec3,
    /// Magnetic anomaly at the sensor, body frame, µT: the earth-fixed anomaly rotated into the
    /// body plus the body-fixed one (before soft iron).
    pub anomaly: DVec3,
    /// The gyroscope bias at this sample, rad/s.
    pub gyro_bias: DVec3,
    /// Heading of the body x axis from true north, rad in `[0, 2π)`.
    pub heading: f64,
    /// Heading of the body x axis from magnetic north, rad in `[0, 2π)`.
    pub magnetic_heading: f64,
    /// Roll, rad (right side down positive).
    pub roll: f64,
    /// Pitch, rad (nose up positive).
    pub pitch: f64,
    /// Whether any magnetic disturbance acts on this sample.
    pub mag_disturbed: bool,
    /// Whether the sensor has a linear acceleration other than zero on this sample.
    pub accelerating: bool,
}

/// One simulated sample: the sensor readings and the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time, s (`index / sample_rate`).
    pub time: f64,
    /// Accelerometer reading (specific force), body frame, m/s².
    pub acc: Vec3,
    /// Gyroscope reading, body frame, rad/s.
    pub gyr: Vec3,
    /// Magnetometer reading, body frame, µT.
    pub mag: Vec3,
    /// What really happened.
    pub truth: Truth,
}

impl Sample {
    /// The true orientation in f32, as the core's estimators report theirs.
    pub fn orientation(&self) -> Quat {
        self.truth.orientation.as_quat().normalize()
    }
}

/// The streaming simulator: an iterator of [`Sample`]s.
pub struct Simulator<'a> {
    config: &'a SimConfig,
    rng: ChaCha8Rng,
    index: usize,
    count: usize,
    gyro_bias: DVec3,
    /// The magnetometer's last new reading and the index of its output period
    /// ([`MagErrors::output_rate`]).
    held_mag: Option<(i64, DVec3)>,
    /// Disturbance vectors converted to NED once.
    disturbances_ned: Vec<Disturbance>,
}

impl<'a> Simulator<'a> {
    /// Starts a run.
    pub fn new(config: &'a SimConfig) -> Self {
        let disturbances_ned = config
            .disturbances
            .iter()
            .map(|d| match *d {
                Disturbance::Magnet {
                    envelope,
                    field,
                    frame: AnomalyFrame::Earth,
                } => Disturbance::Magnet {
                    envelope,
                    field: earth_to_ned(config.frame, field),
                    frame: AnomalyFrame::Earth,
                },
                Disturbance::AccelerationBurst {
                    envelope,
                    acceleration,
                } => Disturbance::AccelerationBurst {
                    envelope,
                    acceleration: earth_to_ned(config.frame, acceleration),
                },
                Disturbance::Vibration {
                    envelope,
                    amplitude,
                    frequency,
                } => Disturbance::Vibration {
                    envelope,
                    amplitude: body_to_frd(config.frame, amplitude),
                    frequency,
                },
                // Body-fixed magnets stay in the output body frame: applied after soft iron.
                other => other,
            })
            .collect();
        Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            index: 0,
            count: config.sample_count(),
            gyro_bias: config.gyr.bias,
            held_mag: None,
            disturbances_ned,
        }
    }

    fn gaussian3(&mut self, sigma: f64) -> DVec3 {
        // Always draw, so that the stream of one sensor does not depend on another's σ being 0.
        let x: f64 = StandardNormal.sample(&mut self.rng);
        let y: f64 = StandardNormal.sample(&mut self.rng);
        let z: f64 = StandardNormal.sample(&mut self.rng);
        DVec3::new(x, y, z) * sigma
    }

    fn sample_at(&mut self, index: usize) -> Sample {
        let cfg = self.config;
        let frame = cfg.frame;
        let dt = 1.0 / cfg.sample_rate;
        let t = index as f64 * dt;

        // Truth in NED / FRD.
        let q = cfg.motion.orientation(t).normalize();
        let q_prev = cfg.motion.orientation(t - dt).normalize();
        let rate_frd = rotation_vector(q_prev.inverse() * q) / dt;

        let mut linear_ned = cfg.motion.linear_acceleration(t);
        let mut anomaly_ned = DVec3::ZERO;
        let mut anomaly_body_out = DVec3::ZERO;
        let mut mag_disturbed = false;
        for d in &self.disturbances_ned {
            let level = d.envelope().level(t);
            if level <= 0.0 {
                continue;
            }
            match *d {
                Disturbance::Magnet {
                    field,
                    frame: AnomalyFrame::Earth,
                    ..
                } => {
                    anomaly_ned += field * level;
                    mag_disturbed = true;
                }
                Disturbance::Magnet {
                    field,
                    frame: AnomalyFrame::Body,
                    ..
                } => {
                    anomaly_body_out += field * level;
                    mag_disturbed = true;
                }
                Disturbance::AccelerationBurst { acceleration, .. } => {
                    linear_ned += acceleration * level;
                }
                Disturbance::Vibration {
                    amplitude,
                    frequency,
                    ..
                } => {
                    linear_ned += q * (disturbance::vibration(amplitude, frequency, t) * level);
                }
            }
        }
        let gravity_ned = DVec3::new(0.0, 0.0, STANDARD_GRAVITY);
        let specific_force_frd = q.inverse() * (linear_ned - gravity_ned);
        let field_ned = field_vector_ned(&cfg.field);
        let field_frd = q.inverse() * field_ned;
        let field_at_sensor_frd = q.inverse() * (field_ned + anomaly_ned);

        // Into the output frame.
        let orientation = quat_from_ned(frame, q);
        let angular_rate = frd_to_body(frame, rate_frd);
        let specific_force = frd_to_body(frame, specific_force_frd);
        let field_body = frd_to_body(frame, field_frd);
        let field_at_sensor = frd_to_body(frame, field_at_sensor_frd);

        // Sensor readings, in a fixed order of random draws.
        let mag_noise = self.gaussian3(cfg.mag.noise_sigma);
        let acc_noise = self.gaussian3(cfg.acc.noise_sigma);
        let gyr_noise = self.gaussian3(cfg.gyr.noise_sigma);
        let walk = self.gaussian3(cfg.gyr.bias_random_walk * dt.sqrt());

        let mag = digitise3(
            cfg.mag.soft_iron * field_at_sensor + cfg.mag.hard_iron + anomaly_body_out + mag_noise,
            cfg.mag.resolution,
            cfg.mag.full_scale,
        );
        // A slower magnetometer repeats its reading until its next output period.
        let mag = if cfg.mag.output_rate.is_finite() && cfg.mag.output_rate > 0.0 {
            let period = (t * cfg.mag.output_rate).floor() as i64;
            match self.held_mag {
                Some((held_period, held)) if held_period == period => held,
                _ => {
                    self.held_mag = Some((period, mag));
                    mag
                }
            }
        } else {
            mag
        };
        let acc = digitise3(
            cfg.acc.scale * specific_force + cfg.acc.bias + acc_noise,
            cfg.acc.resolution,
            cfg.acc.full_scale,
        );
        let gyro_bias = self.gyro_bias;
        let gyr = digitise3(
            cfg.gyr.scale * angular_rate + gyro_bias + gyr_noise,
            cfg.gyr.resolution,
            cfg.gyr.full_scale,
        );
        self.gyro_bias += walk;

        let (roll, pitch, heading) = euler_ned(q);
        let magnetic_heading = (heading - cfg.field.declination as f64).rem_euclid(TAU);
        Sample {
            time: t,
            acc: acc.as_vec3(),
            gyr: gyr.as_vec3(),
            mag: mag.as_vec3(),
            truth: Truth {
                orientation,
                angular_rate,
                linear_acceleration: ned_to_earth(frame, linear_ned),
                specific_force,
                field_earth: ned_to_earth(frame, field_ned),
                field_body,
                anomaly: field_at_sensor - field_body + anomaly_body_out,
                gyro_bias,
                heading,
                magnetic_heading,
                roll,
                pitch,
                mag_disturbed,
                accelerating: linear_ned.length() > 0.0,
            },
        }
    }
}

impl Iterator for Simulator<'_> {
    type Item = Sample;

    fn next(&mut self) -> Option<Sample> {
        if self.index >= self.count {
            return None;
        }
        let sample = self.sample_at(self.index);
        self.index += 1;
        Some(sample)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.count - self.index;
        (left, Some(left))
    }
}

impl ExactSizeIterator for Simulator<'_> {}

/// The field vector of `field` in NED, f64.
pub fn field_vector_ned(field: &EarthField) -> DVec3 {
    let (i, d, f) = (
        field.inclination as f64,
        field.declination as f64,
        field.intensity as f64,
    );
    DVec3::new(f * i.cos() * d.cos(), f * i.cos() * d.sin(), f * i.sin())
}

/// Roll, pitch, heading (Z-Y-X) of a body → NED quaternion; heading in `[0, 2π)`.
pub fn euler_ned(q: DQuat) -> (f64, f64, f64) {
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let heading = (2.0 * (w * z + x * y))
        .atan2(1.0 - 2.0 * (y * y + z * z))
        .rem_euclid(TAU);
    (roll, pitch, heading)
}

// f64 versions of the frame maps in `conventions` (each map is its own inverse).
const NED_TO_ENU: DQuat = DQuat::from_xyzw(
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
);
const FRD_TO_FLU: DQuat = DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0);

fn quat_from_ned(frame: Frame, q: DQuat) -> DQuat {
    match frame {
        Frame::Ned => q,
        Frame::Enu => NED_TO_ENU * q * FRD_TO_FLU,
    }
}

fn ned_to_earth(frame: Frame, v: DVec3) -> DVec3 {
    match frame {
        Frame::Ned => v,
        Frame::Enu => DVec3::new(v.y, v.x, -v.z),
    }
}

fn frd_to_body(frame: Frame, v: DVec3) -> DVec3 {
    match frame {
        Frame::Ned => v,
        Frame::Enu => DVec3::new(v.x, -v.y, -v.z),
    }
}

fn earth_to_ned(frame: Frame, v: DVec3) -> DVec3 {
    ned_to_earth(frame, v)
}

fn body_to_frd(frame: Frame, v: DVec3) -> DVec3 {
    frd_to_body(frame, v)
}
