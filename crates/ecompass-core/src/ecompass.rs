//! The eCompass estimator: the source paper's Kalman-filtered, tilt-compensated compass.
//!
//! [`ECompass`] takes calibrated accelerometer and magnetometer samples (no gyroscope) and gives
//! orientation, heading, roll, pitch, an honest heading uncertainty σ and disturbance flags.
//!
//! # The model
//!
//! The paper's block diagram (sensors → calibration → Kalman filter → tilt compensation →
//! heading) does not say what the filter estimates. Here it is two small Kalman filters:
//!
//! * **Heading filter** — state `[ψ, ψ̇]` (magnetic heading, rad; turn rate, rad/s), a
//!   constant-turn-rate model driven by white angular acceleration. The measurement is the
//!   tilt-compensated heading of the raw sample ([`crate::tilt::tilt_compensated_heading`]); the
//!   innovation is taken on the circle ([`crate::conventions::angle_diff`]) and the state is kept
//!   in `[0, 2π)`, so crossing north is nothing special (a unit test shows the filter is exactly
//!   invariant under a 180° shift of all measurements). The measurement variance follows from the
//!   sensor noise and the geometry, per sample: `R = σ_mag²/H² + σ_down²·(tan² I + tan² θ)` with
//!   `H` the measured horizontal field, `I` the dip, `θ` the pitch and `σ_down` the uncertainty of
//!   "down" that the acceleration gate reports (the accelerometer noise at rest, more while the
//!   device accelerates).
//! * **Tilt filter** — state: the unit "down" vector in the body frame (isotropic random walk);
//!   measurement `−acc/|acc|` with variance `σ_down²`. Roll and pitch come from it.
//!
//! Without a gyroscope nothing measures rotation, so such a filter trades noise against lag: one
//! fixed process noise cannot both smooth a compass at rest and follow a 90°/s turn. Both
//! filters therefore **adapt their process noise** (a manoeuvre detector in the manner of
//! Bar-Shalom's adaptive trackers): a fading-memory mean of the normalised innovations
//! (0.1 s) is ≈ 0 while the model fits; above 1.3 (≈ 4σ of its value under white noise) the
//! filter switches from the *holding* noise ([`ECompassSettings::rest_rate_noise`],
//! [`ECompassSettings::rest_tilt_rate`]) to the *turning* noise (a rate of
//! [`ECompassSettings::expected_angular_rate`] reached within
//! [`ECompassSettings::turn_onset_time`]). At the moment a heading manoeuvre is detected the
//! filter has already lagged for a few samples, so its state is re-fitted to the last 0.12 s of
//! measurements (a weighted straight-line fit, fused with the widened prior). The quaternion is
//! composed from roll, pitch and heading.
//!
//! # Disturbances
//!
//! A [`MagneticGate`] compares |B| and the dip with a reference (learned during the first second,
//! or given, e.g. from the World Magnetic Model). At the first disturbed sample the heading
//! filter rolls back 8 samples (0.16 s at 50 Hz), discarding what the magnet already bent before
//! the gate saw it, and from then on only predicts — it holds the heading (the turn rate decays
//! with a 0.5 s time constant), its σ grows — and [`ECompassOutput::magnetic_disturbance`] is
//! set until the field has agreed with the reference again for the gate's recovery time. An
//! [`AccelerationGate`] compares |a| with g; linear acceleration raises `σ_down`, which
//! down-weights the accelerometer in the tilt filter and the heading measurements through `R`;
//! [`ECompassOutput::accelerating`] is set.
//!
//! Limits (physics, not tuning): a magnet that adds a *horizontal* field perpendicular to the
//! Earth's changes |B| and the dip only to second order, and without a gyroscope a slow one is
//! indistinguishable from a turn; the σ of a held heading assumes the device keeps still; near
//! pitch ±90° the heading of the x axis is undefined and `R` grows as `tan² θ`, so the heading
//! is held there.
//!
//! # Batch use
//!
//! [`ECompass::update`] is the whole API; a batch (e.g. the Python bindings'
//! `update_batch(acc, mag) -> (N, 4)`) is a loop over it with
//! [`ECompassOutput::quaternion_wxyz`].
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
    /// (the angular-acceleration noise density of the holding model). Default 0.2°/s/√s.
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
            rest_rate_noise: 0.2f32.to_radians(),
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

impl ECompassOutput {
    /// The orientation as scalar-first `[w, x, y, z]` (the order of VQF, BROAD and the Python
    /// bindings), with `w ≥ 0`.
    pub fn quaternion_wxyz(&self) -> [f32; 4] {
        let q = if self.orientation.w < 0.0 {
            -self.orientation
        } else {
            self.orientation
        };
        [q.w, q.x, q.y, q.z]
    }
}

/// Time constant of the manoeuvre detector: the fading-memory mean of the normalised
/// innovations, s. Short enough to catch a turn within a few samples, long enough that white
/// noise (and a walking step's sway) averages out.
const MANOEUVRE_TIME_CONSTANT: f32 = 0.1;
/// Detector level (in σ of a normalised innovation) above which the filter opens up for a
/// manoeuvre (≈ 3σ of the detector under white noise).
const MANOEUVRE_THRESHOLD: f32 = 1.3;
/// Smallest |cos pitch| used in the measurement variance (≈ 89.9°): beyond it the heading of
/// the x axis is undefined and updates are effectively ignored.
const MIN_COS_PITCH: f32 = 1.7e-3;

/// Once the tilt filter has seen motion it stays open this long, s: a hand-held device that
/// wobbles keeps wobbling, and a tilt filter that closes between two sways lags the next one.
const TILT_MOVING_HANG_TIME: f32 = 1.0;

/// Samples of measurements and states kept: the re-fit at the start of a manoeuvre uses the last
/// `REFIT` measurements (0.12 s at 50 Hz); the onset of a magnetic disturbance rolls the heading
/// back by `HISTORY` samples (0.16 s at 50 Hz), discarding what the gate caught too late.
const HISTORY: usize = 8;
/// Measurements used by the re-fit.
const REFIT: usize = 6;
/// While the heading is held (no usable magnetometer), the turn-rate estimate decays to zero
/// with this time constant, s: without a gyroscope nothing says the turn goes on.
const HOLD_RATE_TIME: f32 = 0.5;

/// The heading filter: constant turn rate, process noise raised during manoeuvres.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HeadingFilter {
    /// `[heading (rad, [0, 2π)), turn rate (rad/s)]`.
    x: Vector2<f32>,
    p: Matrix2<f32>,
    /// Fading-memory mean of the normalised heading innovations.
    detector: f32,
    /// Whether the detector is above its threshold.
    manoeuvring: bool,
    /// Angular-acceleration noise densities while holding and while turning, rad²/s³.
    q: [f32; 2],
    /// The last measurements `(heading rad, variance rad²)`; variance 0 marks a gap.
    history: [(f32, f32); HISTORY],
    /// The state before each of those measurements.
    past: [(Vector2<f32>, Matrix2<f32>); HISTORY],
    /// Index of the newest entry of `history`.
    newest: usize,
}

impl HeadingFilter {
    fn new(heading: f32, variance: f32, q: [f32; 2], rate_variance: f32) -> Self {
        let mut history = [(0.0, 0.0); HISTORY];
        history[0] = (heading, variance);
        let x = Vector2::new(heading, 0.0);
        let p = Matrix2::new(variance, 0.0, 0.0, rate_variance);
        Self {
            x,
            p,
            past: [(x, p); HISTORY],
            detector: 0.0,
            manoeuvring: false,
            q,
            history,
            newest: 0,
        }
    }

    /// One step: predict by `dt`, update with `measurement = Some((heading, variance))`.
    fn step(&mut self, dt: f32, measurement: Option<(f32, f32)>) {
        self.newest = (self.newest + 1) % HISTORY;
        self.history[self.newest] = measurement.unwrap_or((0.0, 0.0));
        self.past[self.newest] = (self.x, self.p);
        let q = if self.manoeuvring {
            self.q[1]
        } else {
            self.q[0]
        };
        // Holding without a measurement: the rate decays (a Gauss-Markov rate).
        let rate_decay = if measurement.is_some() {
            1.0
        } else {
            libm::expf(-dt / HOLD_RATE_TIME)
        };
        let f = Matrix2::new(1.0, dt, 0.0, rate_decay);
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
        let manoeuvring = self.detector.abs() > MANOEUVRE_THRESHOLD;
        if manoeuvring && !self.manoeuvring {
            // The filter has lagged behind the manoeuvre while the detector built up: start
            // again from a straight-line fit to the last few measurements.
            self.refit(dt);
        }
        self.manoeuvring = manoeuvring;
        self.x[0] = wrap_2pi(self.x[0]);
        self.p = (self.p + self.p.transpose()) * 0.5;
    }

    /// Undoes the last `HISTORY` samples (they were taken while a disturbance built up that the
    /// gate had not yet caught) and replaces them by holding.
    fn roll_back(&mut self, dt: f32) {
        let oldest = (self.newest + 1) % HISTORY;
        let (x, p) = self.past[oldest];
        self.x = x;
        self.p = p;
        self.detector = 0.0;
        self.manoeuvring = false;
        for _ in 0..HISTORY {
            self.step(dt, None);
        }
    }

    /// Weighted least-squares fit of heading and rate to the recent measurements.
    fn refit(&mut self, dt: f32) {
        let (z0, _) = self.history[self.newest];
        let (mut s0, mut s1, mut s2, mut y0, mut y1) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
        let mut n = 0;
        for k in 0..REFIT {
            let (z, r) = self.history[(self.newest + HISTORY - k) % HISTORY];
            if r <= 0.0 {
                continue;
            }
            let w = 1.0 / r;
            let t = -(k as f32) * dt;
            let y = angle_diff(z, z0);
            s0 += w;
            s1 += w * t;
            s2 += w * t * t;
            y0 += w * y;
            y1 += w * t * y;
            n += 1;
        }
        let det = s0 * s2 - s1 * s1;
        if n < 3 || det.is_nan() || det <= 0.0 || self.history[self.newest].1 <= 0.0 {
            return;
        }
        // The fit, relative to the newest measurement z0.
        let fit = Vector2::new((s2 * y0 - s1 * y1) / det, (s0 * y1 - s1 * y0) / det);
        let fit_information = Matrix2::new(s0, s1, s1, s2);
        // The prior, widened by what the turning model allows over the window: it is biased by
        // the lag, but it still carries the long-term average the short fit lacks.
        let span = REFIT as f32 * dt;
        let q = self.q[1];
        let widened = self.p
            + Matrix2::new(
                q * span * span * span / 3.0,
                q * span * span / 2.0,
                q * span * span / 2.0,
                q * span,
            );
        let prior = Vector2::new(angle_diff(self.x[0], z0), self.x[1]);
        let Some(prior_information) = widened.try_inverse() else {
            return;
        };
        let Some(p) = (fit_information + prior_information).try_inverse() else {
            return;
        };
        let x = p * (fit_information * fit + prior_information * prior);
        if x.iter().chain(p.iter()).all(|v| v.is_finite()) {
            self.x = Vector2::new(z0 + x[0], x[1]);
            self.p = p;
        }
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
    /// Time left in the moving mode, s.
    moving_for: f32,
    /// Random-walk densities while holding and while moving, rad²/s.
    q: [f32; 2],
}

impl TiltFilter {
    fn new(down: Vec3, variance: f32, q: [f32; 2]) -> Self {
        Self {
            down,
            variance,
            detector: Vec3::ZERO,
            moving_for: 0.0,
            q,
        }
    }

    fn step(&mut self, dt: f32, measured_down: Vec3, r: f32) {
        // A 2-D innovation: |m| of white noise is larger than in 1-D by √2 on average.
        if self.detector.length() * core::f32::consts::FRAC_1_SQRT_2 > MANOEUVRE_THRESHOLD {
            self.moving_for = TILT_MOVING_HANG_TIME;
        } else {
            self.moving_for = (self.moving_for - dt).max(0.0);
        }
        let q = if self.moving_for > 0.0 {
            self.q[1]
        } else {
            self.q[0]
        };
        let p = self.variance + q * dt;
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
        s.rest_rate_noise = positive(s.rest_rate_noise, 0.2f32.to_radians());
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
        // The tilt filter trusts the direction of each sample unless |a| departs from g by more
        // than the gate's tolerance: a vertical acceleration changes |a| but not the direction,
        // a horizontal one the direction but hardly |a|, so neither | |a| − g | nor its recent
        // level measures the tilt error of a walking device, whose sway is signal to follow.
        // Only bumps beyond the tolerance are down-weighted.
        let excess =
            (acc_status.deviation.abs() - s.acceleration_gate.acceleration_tolerance).max(0.0);
        let tilt_sigma =
            libm::sqrtf(s.accelerometer_noise * s.accelerometer_noise + excess * excess) / gravity;
        let tilt_var = tilt_sigma * tilt_sigma;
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
                // Moving tilt: a random walk of 2·Ω·dt per sample (hand sway peaks at about
                // twice the typical turn rate), i.e. the filter follows the accelerometer.
                let q_tilt = [
                    s.rest_tilt_rate * s.rest_tilt_rate,
                    4.0 * omega * omega * dt,
                ];
                Filters {
                    heading: HeadingFilter::new(
                        wrap_2pi(measured_heading),
                        // Until the first clean sample the heading is unknown.
                        heading_measurement
                            .map_or(core::f32::consts::PI * core::f32::consts::PI, |m| m.1),
                        q_heading,
                        omega * omega,
                    ),
                    tilt: TiltFilter::new(measured_down, tilt_var, q_tilt),
                }
            }
            Some(mut f) => {
                if mag_status.disturbed && !self.magnetic_gate.is_disturbed() {
                    f.heading.roll_back(dt);
                }
                f.heading.step(dt, heading_measurement);
                f.tilt.step(dt, measured_down, tilt_var);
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

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    /// A deterministic pseudo-noise in ±2° (no rand in the core's unit tests).
    fn noise(k: u32) -> f32 {
        let x = k.wrapping_mul(2_654_435_761).rotate_left(13) as f32 / u32::MAX as f32;
        (x - 0.5) * 4f32.to_radians()
    }

    /// The circular innovation makes the heading filter exactly invariant under a rotation of
    /// all measurements: 359° → 1° is handled precisely like 179° → 181°.
    #[test]
    fn heading_filter_is_invariant_under_a_shift_of_180_degrees() {
        let q = [1e-5, 10.0];
        let truth = |k: u32| -> f32 {
            // Hold at −1°, cross north at 1°/s, hold at +1°, back; and a fast 90° turn.
            let t = k as f32 * 0.02;
            let deg = match t {
                t if t < 2.0 => -1.0,
                t if t < 4.0 => -1.0 + (t - 2.0),
                t if t < 6.0 => 1.0,
                t if t < 8.0 => 1.0 - (t - 6.0),
                t if t < 10.0 => -1.0,
                t if t < 11.0 => -1.0 + 90.0 * (t - 10.0),
                _ => 89.0,
            };
            deg.to_radians()
        };
        let r = (1.5f32.to_radians()).powi(2);
        let mut a = HeadingFilter::new(wrap_2pi(truth(0) + noise(0)), r, q, 1.0);
        let mut b = HeadingFilter::new(wrap_2pi(truth(0) + noise(0) + PI), r, q, 1.0);
        let mut worst = 0.0f32;
        for k in 1..700 {
            let z = truth(k) + noise(k);
            a.step(0.02, Some((wrap_2pi(z), r)));
            b.step(0.02, Some((wrap_2pi(z + PI), r)));
            let (ha, va, ra) = a.estimate();
            let (hb, vb, rb) = b.estimate();
            assert!((0.0..core::f32::consts::TAU).contains(&ha));
            worst = worst.max(angle_diff(hb, ha + PI).abs());
            assert!((va - vb).abs() <= 1e-4 * va && (ra - rb).abs() < 1e-3);
            // And it follows: no excursion anywhere near the crossings.
            if k > 100 && !(500..560).contains(&k) {
                assert!(angle_diff(ha, truth(k)).abs() < 2f32.to_radians(), "k {k}");
            }
        }
        // f32 rounding of angles near 0 vs near π only.
        assert!(worst < 1e-4, "{worst}");
    }

    #[test]
    fn settings_out_of_range_are_repaired_not_fatal() {
        let s = ECompassSettings {
            sample_rate: f32::NAN,
            magnetometer_noise: -0.4,
            turn_onset_time: 0.0,
            ..ECompassSettings::default()
        };
        let e = ECompass::new(s);
        assert_eq!(e.settings().sample_rate, 50.0);
        assert_eq!(e.settings().magnetometer_noise, 0.4);
        assert_eq!(e.settings().turn_onset_time, 0.25);
    }
}
