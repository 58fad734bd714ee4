//! The eCompass estimator: the source paper's Kalman-filtered, tilt-compensated compass.
//!
//! [`ECompass`] takes calibrated accelerometer and magnetometer samples (no gyroscope) and gives
//! orientation, heading, roll, pitch, an honest heading uncertainty σ and disturbance flags.
//!
//! # The model
//!
//! Without a gyroscope nothing measures rotation directly, so every filter of this kind trades
//! noise against lag. A single fixed Kalman filter cannot both smooth a compass at rest (narrow
//! bandwidth) and follow a 90°/s turn (wide bandwidth). The eCompass therefore runs, for the
//! heading and for the tilt, an **interacting multiple model** (IMM) filter of two Kalman
//! filters, a *holding* one and a *turning* one, and lets the measurements decide, sample by
//! sample, how likely each is (Blom & Bar-Shalom 1988):
//!
//! * **Heading filter** — state `[ψ, ψ̇]` (heading, rad; turn rate, rad/s), constant-rate model
//!   driven by white angular acceleration. Holding: the turn rate wanders by
//!   [`ECompassSettings::rest_rate_noise`] per √s. Turning: the rate can reach
//!   [`ECompassSettings::expected_angular_rate`] within [`ECompassSettings::turn_onset_time`].
//!   The measurement is the tilt-compensated heading of the raw sample
//!   ([`crate::tilt::tilt_compensated_heading`]); the innovation is taken on the circle
//!   ([`crate::conventions::angle_diff`]), so crossing north is nothing special. Its variance
//!   follows from the sensor noise and the geometry, per sample:
//!   `R = σ_mag²/H² + σ_down²·(tan² I + tan² θ)` with `H` the horizontal field, `I` the dip,
//!   `θ` the pitch and `σ_down` the uncertainty of "down" reported by the acceleration gate
//!   (the accelerometer noise at rest, more while the device accelerates).
//! * **Tilt filter** — state: the unit "down" vector in the body frame, an isotropic random walk.
//!   Holding: it wanders by [`ECompassSettings::rest_tilt_rate`]; moving: by
//!   `expected_angular_rate`. The measurement is `−acc/|acc|` with variance `σ_down²`.
//!
//! The two filters are coupled only through the geometry of `R`. Roll and pitch come from the
//! filtered down vector, heading from the heading filter, and the quaternion from both.
//!
//! # Disturbances
//!
//! A [`MagneticGate`] compares |B| and the dip with a reference (learned during the first second,
//! or given, e.g. from the World Magnetic Model); while they disagree the heading filter only
//! predicts — it holds the heading, its σ grows — and [`ECompassOutput::magnetic_disturbance`] is
//! set. An [`AccelerationGate`] compares |a| with g; linear acceleration raises `σ_down`, which
//! down-weights the accelerometer in the tilt filter and the heading measurements through `R`;
//! [`ECompassOutput::accelerating`] is set.
//!
//! ```
//! use ecompass_core::conventions::{EarthField, EulerAngles, Frame};
//! use ecompass_core::ecompass::{ECompass, ECompassSettings};
//!
//! let mut compass = ECompass::new(ECompassSettings::new(50.0, Frame::Ned));
//! // A device at rest, heading 120°, pitched up 10°.
//! let q = EulerAngles { roll: 0.0, pitch: 0.17, yaw: 120f32.to_radians() }.to_quat(Frame::Ned);
//! let acc = q.inverse() * Frame::Ned.gravity_specific_force();
//! let mag = q.inverse() * EarthField::default().vector(Frame::Ned);
//! let mut out = compass.update(acc, mag).unwrap();
//! for _ in 0..100 {
//!     out = compass.update(acc, mag).unwrap();
//! }
//! assert!((out.heading.to_degrees() - 120.0).abs() < 0.01);
//! assert!((out.pitch - 0.17).abs() < 1e-4);
//! assert!(!out.magnetic_disturbance && !out.accelerating);
//! // Bad input is refused and changes nothing.
//! assert!(compass.update(acc, glam::Vec3::ZERO).is_err());
//! ```
use crate::conventions::{angle_diff, wrap_2pi, EulerAngles, Frame};
use crate::gating::{
    AccelerationGate, AccelerationGateSettings, MagneticGate, MagneticGateSettings,
    MagneticReference,
};
use crate::tilt::{earth_axes_in_body, roll_pitch_from_down, SampleError};
use core::f32::consts::FRAC_PI_2;
use glam::{Quat, Vec3};
use nalgebra::{Matrix2, Vector2};

/// Settings of the [`ECompass`]. Every field has a physical unit and a default that works for a
/// typical MEMS compass; build them with [`ECompassSettings::new`] and struct-update syntax.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ECompassSettings {
    /// Sample rate of the paired accelerometer + magnetometer samples, Hz.
    pub sample_rate: f32,
    /// Earth and body frame of the inputs and of the output quaternion.
    pub frame: Frame,
    /// Magnetometer white noise, µT (1σ per axis, after calibration). Default 0.5 µT.
    pub magnetometer_noise: f32,
    /// Accelerometer white noise, m/s² (1σ per axis). Default 0.05 m/s².
    pub accelerometer_noise: f32,
    /// The fastest turn rate the filter should follow without lag, rad/s. Default 90°/s.
    pub expected_angular_rate: f32,
    /// Time in which a turn reaches `expected_angular_rate`, s. Default 0.25 s.
    pub turn_onset_time: f32,
    /// How much the turn rate wanders while the device is held still, rad/s per √s
    /// (the angular-acceleration noise density of the holding model). Default 0.3°/s/√s.
    pub rest_rate_noise: f32,
    /// How fast the tilt wanders while the device is held still, rad/√s (random-walk density of
    /// the holding tilt model). Default 0.3°/√s.
    pub rest_tilt_rate: f32,
    /// Declination, rad, positive east: added to the magnetic heading, so that heading and
    /// quaternion refer to true north. Default 0 (magnetic north). See `geomagnetic` (feature
    /// `wmm`).
    pub declination: f32,
    /// The undisturbed field, if known (e.g. from the WMM); `None` learns it at start-up.
    pub magnetic_reference: Option<MagneticReference>,
    /// Magnetic disturbance detection.
    pub magnetic_gate: MagneticGateSettings,
    /// Acceleration detection.
    pub acceleration_gate: AccelerationGateSettings,
}

impl ECompassSettings {
    /// Defaults for samples at `sample_rate` Hz in `frame`.
    pub fn new(sample_rate: f32, frame: Frame) -> Self {
        Self {
            sample_rate,
            frame,
            magnetometer_noise: 0.5,
            accelerometer_noise: 0.05,
            expected_angular_rate: FRAC_PI_2,
            turn_onset_time: 0.25,
            rest_rate_noise: 0.3f32.to_radians(),
            rest_tilt_rate: 0.3f32.to_radians(),
            declination: 0.0,
            magnetic_reference: None,
            magnetic_gate: MagneticGateSettings::default(),
            acceleration_gate: AccelerationGateSettings::default(),
        }
    }
}

impl Default for ECompassSettings {
    /// 50 Hz, NED.
    fn default() -> Self {
        Self::new(50.0, Frame::Ned)
    }
}

/// The estimate after one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ECompassOutput {
    /// Orientation, rotating body vectors into the earth frame of the settings (north = magnetic
    /// north plus the configured declination).
    pub orientation: Quat,
    /// Heading of the body x axis, rad in `[0, 2π)`, clockwise from (magnetic + declination)
    /// north.
    pub heading: f32,
    /// Roll, rad, positive right side down.
    pub roll: f32,
    /// Pitch, rad, positive nose up.
    pub pitch: f32,
    /// 1σ uncertainty of `heading`, rad.
    pub heading_sigma: f32,
    /// Estimated turn rate (rate of change of heading), rad/s, positive clockwise from above.
    pub turn_rate: f32,
    /// The magnetometer disagrees with the reference field; the heading is being held.
    pub magnetic_disturbance: bool,
    /// |a| departs from g; the accelerometer is trusted less.
    pub accelerating: bool,
}

/// Time constant of the manoeuvre detector: the fading-memory mean of the normalised
/// innovations, s. Short enough to catch a turn within a few samples, long enough that white
/// noise (and a walking step's sway) averages out.
const MANOEUVRE_TIME_CONSTANT: f32 = 0.1;
/// Detector level (in σ of a normalised innovation) below which the filter holds and above
/// twice which it fully opens up for a turn; linear in between.
const MANOEUVRE_THRESHOLD: f32 = 1.0;
/// Smallest |cos pitch| used in the measurement variance (≈ 89.9°): beyond it the heading of
/// the x axis is undefined and updates are effectively ignored.
const MIN_COS_PITCH: f32 = 1.7e-3;

/// How far the detector statistic `|m|` says the filter should open up: 0 (hold) … 1 (turn).
fn manoeuvre_level(m: f32) -> f32 {
    if m > MANOEUVRE_THRESHOLD { 1.0 } else { 0.0 }
}

/// The heading filter: constant turn rate, process noise raised during manoeuvres.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HeadingFilter {
    /// `[heading (rad, [0, 2π)), turn rate (rad/s)]`.
    x: Vector2<f32>,
    p: Matrix2<f32>,
    /// Fading-memory mean of the normalised heading innovations.
    detector: f32,
    /// Angular-acceleration noise densities while holding and while turning, rad²/s³.
    q: [f32; 2],
}

impl HeadingFilter {
    fn new(heading: f32, variance: f32, q: [f32; 2], rate_variance: f32) -> Self {
        Self {
            x: Vector2::new(heading, 0.0),
            p: Matrix2::new(variance, 0.0, 0.0, rate_variance),
            detector: 0.0,
            q,
        }
    }

    /// One step: predict by `dt`, update with `measurement = Some((heading, variance))`.
    fn step(&mut self, dt: f32, measurement: Option<(f32, f32)>) {
        let level = manoeuvre_level(self.detector.abs());
        let q = self.q[0] + level * (self.q[1] - self.q[0]);
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let q_mat = Matrix2::new(
            q * dt * dt * dt / 3.0,
            q * dt * dt / 2.0,
            q * dt * dt / 2.0,
            q * dt,
        );
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q_mat;
        let alpha = dt / (dt + MANOEUVRE_TIME_CONSTANT);
        if let Some((z, r)) = measurement {
            let nu = angle_diff(z, self.x[0]);
            let s = self.p[(0, 0)] + r;
            let k = Vector2::new(self.p[(0, 0)], self.p[(1, 0)]) / s;
            self.x += k * nu;
            // Joseph form keeps P symmetric and positive in f32.
            let i_kh = Matrix2::new(1.0 - k[0], 0.0, -k[1], 1.0);
            self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * r;
            self.detector += alpha * (nu / libm::sqrtf(s) - self.detector);
        } else {
            // No information: the detector forgets.
            self.detector -= alpha * self.detector;
        }
        self.x[0] = wrap_2pi(self.x[0]);
        self.p = (self.p + self.p.transpose()) * 0.5;
    }

    /// Heading (rad), its variance (rad²) and the turn rate (rad/s).
    fn estimate(&self) -> (f32, f32, f32) {
        (self.x[0], self.p[(0, 0)], self.x[1])
    }
}

/// The tilt filter: the unit down vector as an isotropic random walk, process noise raised
/// while the device tilts.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TiltFilter {
    down: Vec3,
    /// Per-axis variance of the direction, rad².
    variance: f32,
    /// Fading-memory mean of the normalised (tangent) innovation vectors.
    detector: Vec3,
    /// Random-walk densities while holding and while moving, rad²/s.
    q: [f32; 2],
}

impl TiltFilter {
    fn new(down: Vec3, variance: f32, q: [f32; 2]) -> Self {
        Self {
            down,
            variance,
            detector: Vec3::ZERO,
            q,
        }
    }

    fn step(&mut self, dt: f32, measured_down: Vec3, r: f32) {
        // A 2-D innovation: |m| of white noise is larger than in 1-D by √2 on average.
        let level = manoeuvre_level(self.detector.length() * core::f32::consts::FRAC_1_SQRT_2);
        let p = self.variance + (self.q[0] + level * (self.q[1] - self.q[0])) * dt;
        let s = p + r;
        let nu = measured_down - self.down;
        // Only the part tangent to the sphere is information about the direction.
        let nu = nu - self.down * nu.dot(self.down);
        let k = p / s;
        self.down = (self.down + nu * k).try_normalize().unwrap_or(self.down);
        self.variance = (1.0 - k) * p;
        let alpha = dt / (dt + MANOEUVRE_TIME_CONSTANT);
        self.detector += (nu / libm::sqrtf(s) - self.detector) * alpha;
    }

    fn down(&self) -> Vec3 {
        self.down
    }
}

/// The filters exist once the first valid sample has arrived.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Filters {
    heading: HeadingFilter,
    tilt: TiltFilter,
}

/// The eCompass estimator. See the [module documentation](self) for the model.
///
/// The whole state is plain data (`Clone`, `PartialEq`): a rejected sample provably leaves it
/// unchanged, and a copy can be taken to try something.
#[derive(Clone, Debug, PartialEq)]
pub struct ECompass {
    settings: ECompassSettings,
    dt: f32,
    magnetic_gate: MagneticGate,
    acceleration_gate: AccelerationGate,
    filters: Option<Filters>,
    last: Option<ECompassOutput>,
}

impl ECompass {
    /// A new estimator. It initialises itself from the first valid sample.
    ///
    /// Settings out of range are brought into range (a sample rate ≤ 0 or non-finite becomes
    /// 50 Hz, negative noises become their absolute values), so that construction cannot fail.
    pub fn new(settings: ECompassSettings) -> Self {
        let mut s = settings;
        if !(s.sample_rate.is_finite() && s.sample_rate > 0.0) {
            s.sample_rate = 50.0;
        }
        let positive = |v: f32, default: f32| {
            if v.is_finite() && v.abs() > 0.0 {
                v.abs()
            } else {
                default
            }
        };
        s.magnetometer_noise = positive(s.magnetometer_noise, 0.5);
        s.accelerometer_noise = positive(s.accelerometer_noise, 0.05);
        s.expected_angular_rate = positive(s.expected_angular_rate, FRAC_PI_2);
        s.turn_onset_time = positive(s.turn_onset_time, 0.25);
        s.rest_rate_noise = positive(s.rest_rate_noise, 0.3f32.to_radians());
        s.rest_tilt_rate = positive(s.rest_tilt_rate, 0.3f32.to_radians());
        if !s.declination.is_finite() {
            s.declination = 0.0;
        }
        let magnetic_gate = match s.magnetic_reference {
            Some(r) => MagneticGate::with_reference(s.magnetic_gate, r),
            None => MagneticGate::new(s.magnetic_gate),
        };
        Self {
            settings: s,
            dt: 1.0 / s.sample_rate,
            magnetic_gate,
            acceleration_gate: AccelerationGate::new(s.acceleration_gate),
            filters: None,
            last: None,
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &ECompassSettings {
        &self.settings
    }

    /// The last estimate, `None` before the first valid sample.
    pub fn output(&self) -> Option<ECompassOutput> {
        self.last
    }

    /// The magnetic reference in use (`None` while still learning it).
    pub fn magnetic_reference(&self) -> Option<MagneticReference> {
        self.magnetic_gate.reference()
    }

    /// Sets the magnetic reference (e.g. once the WMM field at the user's position is known).
    pub fn set_magnetic_reference(&mut self, reference: MagneticReference) {
        self.magnetic_gate.set_reference(reference);
    }

    /// Sets the declination (rad, positive east) added to the magnetic heading.
    /// A non-finite value is ignored.
    pub fn set_declination(&mut self, declination: f32) {
        if declination.is_finite() {
            self.settings.declination = declination;
            if let (Some(filters), Some(last)) = (self.filters, self.last) {
                self.last =
                    Some(self.compose(&filters, last.magnetic_disturbance, last.accelerating));
            }
        }
    }

    /// Starts again from the next sample (keeps the settings and a given magnetic reference).
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// Processes one pair of calibrated samples: `acc` specific force (m/s²) and `mag` field
    /// (µT), both in the body frame of the settings' frame.
    ///
    /// # Errors
    /// A non-finite or zero-length vector, or a field parallel to gravity ([`SampleError`]).
    /// The estimator's state is then exactly as before the call.
    pub fn update(&mut self, acc: Vec3, mag: Vec3) -> Result<ECompassOutput, SampleError> {
        // Everything that can fail happens before any state changes.
        let [north, east, measured_down] = earth_axes_in_body(acc, mag)?;
        let dt = self.dt;
        let s = self.settings;
        let mut acceleration_gate = self.acceleration_gate.clone();
        let mut magnetic_gate = self.magnetic_gate.clone();
        let acc_status = acceleration_gate
            .update(dt, acc)
            .map_err(|_| SampleError::ZeroLength(crate::tilt::Sensor::Accelerometer))?;
        let gravity = s.acceleration_gate.gravity;
        let down_sigma = acc_status.down_sigma(s.accelerometer_noise, gravity);
        let mag_status = magnetic_gate
            .update(dt, mag, measured_down, down_sigma)
            .map_err(|_| SampleError::ZeroLength(crate::tilt::Sensor::Magnetometer))?;

        let measured_heading = libm::atan2f(east.x, north.x);
        // Measurement variance of the heading (see the module docs).
        let vertical = mag.dot(measured_down);
        let horizontal = (mag - measured_down * vertical).length().max(1e-6);
        let tan_dip = vertical / horizontal;
        let dx = measured_down.x;
        let cos2_pitch = (1.0 - dx * dx).max(MIN_COS_PITCH * MIN_COS_PITCH);
        let tan2_pitch = dx * dx / cos2_pitch;
        let down_var = down_sigma * down_sigma;
        let sigma_mag = s.magnetometer_noise;
        let r_heading = sigma_mag * sigma_mag / (horizontal * horizontal)
            + down_var * (tan_dip * tan_dip + tan2_pitch);
        let heading_measurement =
            (mag_status.weight > 0.0).then(|| (measured_heading, r_heading / mag_status.weight));

        let filters = match self.filters {
            None => {
                let omega = s.expected_angular_rate;
                let q_heading = [
                    s.rest_rate_noise * s.rest_rate_noise,
                    omega * omega / s.turn_onset_time,
                ];
                let q_tilt = [s.rest_tilt_rate * s.rest_tilt_rate, omega * omega * dt];
                Filters {
                    heading: HeadingFilter::new(
                        wrap_2pi(measured_heading),
                        // Until the first clean sample the heading is unknown.
                        heading_measurement
                            .map_or(core::f32::consts::PI * core::f32::consts::PI, |m| m.1),
                        q_heading,
                        omega * omega,
                    ),
                    tilt: TiltFilter::new(measured_down, down_var, q_tilt),
                }
            }
            Some(mut f) => {
                f.heading.step(dt, heading_measurement);
                f.tilt.step(dt, measured_down, down_var);
                f
            }
        };
        let out = self.compose(&filters, mag_status.disturbed, acc_status.accelerating);
        if !out.orientation.is_finite() || !out.heading_sigma.is_finite() {
            // Defensive: never let NaN into the state. Unreachable for validated input.
            return Err(SampleError::NotFinite(crate::tilt::Sensor::Magnetometer));
        }
        self.filters = Some(filters);
        self.acceleration_gate = acceleration_gate;
        self.magnetic_gate = magnetic_gate;
        self.last = Some(out);
        Ok(out)
    }

    fn compose(
        &self,
        f: &Filters,
        magnetic_disturbance: bool,
        accelerating: bool,
    ) -> ECompassOutput {
        let frame = self.settings.frame;
        let (psi, var, rate) = f.heading.estimate();
        let heading = wrap_2pi(psi + self.settings.declination);
        let down_frd = frame.convert_body_vector(f.tilt.down(), Frame::Ned);
        let (roll, pitch) = roll_pitch_from_down(down_frd);
        let orientation = EulerAngles {
            roll,
            pitch,
            yaw: heading,
        }
        .to_quat(frame);
        ECompassOutput {
            orientation,
            heading,
            roll,
            pitch,
            heading_sigma: libm::sqrtf(var.max(0.0)),
            turn_rate: rate,
            magnetic_disturbance,
            accelerating,
        }
    }
}
