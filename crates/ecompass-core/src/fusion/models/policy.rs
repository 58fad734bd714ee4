//! The update policy: per sample, which measurements are used and with what variance (rest,
//! accelerometer trust, magnetometer gating, heading innovation gate), and the estimate.
use super::*;
use crate::fastmath::{length, normalize};

/// |a| within this of g (m/s²): still enough to take the accelerometer for gravity when
/// starting afresh (a horizontal acceleration tilts it by at most acos(g / (g + 0.5)) ≈ 18° then).
const STILL: f32 = 0.5;

/// Rotation during one burst of shocks (rad, as `√Σ(|ω|·dt)²`) beyond which the attitude is
/// started afresh (20°: far more than a tap's or a bump's, a fraction of a saturated burst's).
const SHOCK_ROTATION: f32 = 0.35;

/// Which measurements one sample provides, and their variances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Plan {
    /// Variance of each component of the zero-rate residual `ω − b`, (rad/s)², when at rest.
    pub rest: Option<f32>,
    /// Variance of each tilt residual component, rad², unless rejected.
    pub acc: Option<f32>,
    /// The accelerometer measurement: the filtered specific force in the body frame, m/s².
    pub gravity: Vec3,
    /// Variance of the heading residual, rad², unless the field is disturbed (norm, dip).
    pub mag: Option<f32>,
    /// The heading residual at the planning state, rad (when `mag` is `Some`).
    pub heading: f32,
    /// The magnetometer measurement: the reading turned forward over
    /// [`FusionSettings::mag_delay`], body frame, µT (when `mag` is `Some`).
    pub field: Vec3,
    /// Its sensitivity to the horizontal attitude error ([`heading_tilt_sensitivity`]).
    pub heading_tilt: [f32; 2],
    /// Variance to add to each attitude error component before the updates, rad²: during a
    /// shock or a saturated reading the gyro may be as wrong as its whole reading, so the
    /// sample's rotation `|ω|·dt` counts as unknown (0 otherwise).
    pub attitude_inflation: f32,
}

/// The per-sample decisions both filters share: rest, accelerometer trust, magnetometer gating
/// (the crate's shared [`MagneticGate`]: field strength and dip against a learnt reference,
/// hold, recovery and re-learning of a new steady field).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Policy {
    rest: RestDetector,
    gravity: GravityFilter,
    gate: MagneticGate,
    /// Time the heading has been rejected by the innovation gate, s.
    heading_rejected_time: f32,
    /// Spread of the heading residual without the correlation inflation, rad² (for the gate).
    heading_spread: f32,
    /// Mean square of the visible field error (strength and dip against the gate's reference),
    /// µT², rising at once and decaying over the disturbance time: the evidence behind the
    /// magnetometer's disturbance allowance.
    mag_error_level: f32,
    /// The strength error (against the gate's reference) low-passed over the rest detector's
    /// filter time, µT.
    mag_error_mean: f32,
    /// Magnetic north, [`heading_reference`] of the settings' frame and declination.
    pub heading_reference: [f32; 2],
    /// Attitude variance the current burst of shocks has added, rad².
    shock_rotation: f32,
    /// Shocks came with a rotation beyond [`SHOCK_ROTATION`] (a saturated burst): the attitude
    /// and the low-pass are to be started afresh at the next still sample.
    lost: bool,
    /// Re-initialised without a usable field: the heading is to be taken from the first field
    /// the gate accepts.
    heading_unknown: bool,
    /// Whether the magnetic gate accepted the last magnetometer sample's strength and dip.
    field_accepted: bool,
    /// Flags of the last sample.
    pub flags: Flags,
    /// The magnetometer's latency learnt so far.
    delay: DelayEstimator,
}

/// Rest and disturbance flags of the last sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Flags {
    /// At rest.
    pub rest: bool,
    /// Magnetometer not used (disturbed or absent).
    pub mag_disturbed: bool,
    /// Accelerometer not used (linear acceleration).
    pub accelerating: bool,
}

impl Policy {
    /// The policies in their initial state.
    ///
    /// Out of line: one copy for the filter's construction, initialisation and
    /// re-initialisation.
    #[inline(never)]
    pub fn new(settings: &FusionSettings) -> Self {
        Self {
            rest: RestDetector::new(settings.rest),
            gravity: GravityFilter::default(),
            gate: MagneticGate::new(settings.mag_gate),
            heading_rejected_time: 0.0,
            heading_spread: 0.0,
            mag_error_level: 0.0,
            mag_error_mean: 0.0,
            heading_reference: heading_reference(settings.frame, settings.declination),
            shock_rotation: 0.0,
            lost: false,
            heading_unknown: false,
            field_accepted: false,
            flags: Flags::default(),
            delay: DelayEstimator::new(settings),
        }
    }

    /// Whether the filter is to start afresh from this sample (`acc`, m/s²): at the first still
    /// sample after a burst of shocks with fast rotation (saturated readings), or, after a
    /// re-initialisation without a usable field, once the gate accepts one. Asked once per
    /// sample, before the prediction.
    pub fn needs_reinitialisation(&self, acc: Vec3) -> bool {
        (self.lost || (self.heading_unknown && self.field_accepted))
            && libm::fabsf(length(acc) - STANDARD_GRAVITY) <= STILL
    }

    /// At a re-initialisation: forgets everything but the magnetic gate (its reference is
    /// good); `heading_known` says whether the heading came from an accepted field.
    pub fn reinitialise(&mut self, settings: &FusionSettings, heading_known: bool) {
        let gate = self.gate.clone();
        *self = Self::new(settings);
        self.gate = gate;
        self.heading_unknown = !heading_known;
    }

    /// Whether the magnetic gate accepted the last magnetometer sample's strength and dip.
    pub fn field_accepted(&self) -> bool {
        self.field_accepted
    }

    /// Decides which measurements this sample gives (state `q`, `bias` after the prediction,
    /// `tilt_variance` the per-axis variance of its tilt, rad², `bias_variance` the largest
    /// per-axis variance of its bias, (rad/s)²; `increment` the gyro rotation
    /// of this sample, [`increment`]; `k` the [`SampleConstants`] of `settings`).
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        &mut self,
        settings: &FusionSettings,
        k: &SampleConstants,
        q: Quat,
        bias: Vec3,
        tilt_variance: f32,
        bias_variance: f32,
        increment: Quat,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Plan {
        // The magnetometer reading is `mag_delay` older than the gyro's: the field it saw has
        // turned by −ω·delay in the body frame since (dm/dt = m × ω for a fixed field).
        let delay = self.delay.delay();
        let mag = match mag {
            Some(m) if delay > 0.0 => Some(m + m.cross(gyr - bias) * delay),
            other => other,
        };
        let rest = self
            .rest
            .update_unchecked(gyr, acc, bias, k.dt, k.rest_smoothing);
        // The low-pass averages in a frame carried by the bias-corrected gyro: with the bias
        // known to σ_b, its output lags the true gravity by up to σ_b·τ. It also leaves behind
        // a linear acceleration `Δv / τ`, Δv being what the settings' time τ₀ leaves with the
        // error the variance below counts for the filtered vector (accelerometer noise and the
        // sustained linear acceleration seen recently, `e`): Δv = e·τ₀. While the bias is
        // unknown (start-up without a rest) the filter time is the one at which the two
        // together are least, `τ = √(e·τ₀ / (g·σ_b))` (where the lag equals what is left
        // behind); once that is longer than τ₀ (σ_b·τ₀ within e/g: nearly always) the
        // settings' time and gain. `shortening` is the ratio τ / τ₀.
        let time = settings.acc_filter_time;
        let level = self
            .gravity
            .linear_acceleration_level()
            .min(settings.linear_acceleration_allowance);
        let error2 = k.acc_noise2 + level * level;
        let lag_scale2 = STANDARD_GRAVITY * STANDARD_GRAVITY * bias_variance * time * time;
        let (alpha, shortening) = if lag_scale2 <= error2 {
            (k.gravity.alpha, 1.0)
        } else {
            // τ/τ₀ = √(e / (g·σ_b·τ₀)) = (e² / lag_scale²)^¼.
            let ratio = crate::fpu::sqrt(crate::fpu::sqrt(error2 / lag_scale2));
            (k.gravity.gain(ratio * time), ratio)
        };
        let filtered = self.gravity.update_with(&k.gravity, alpha, increment, acc);
        let rest_var = rest.then_some(k.rest_var);
        self.field_accepted = false;
        let acc_deviation = libm::fabsf(length(acc) - STANDARD_GRAVITY);
        // A shock or a saturated reading: the gyro may be as wrong as the accelerometer.
        let shock = acc_deviation > settings.shock_threshold;
        let inflation = if shock {
            let angle = length(gyr - bias) * k.dt;
            angle * angle
        } else {
            0.0
        };
        self.shock_rotation += inflation;
        if !shock {
            if self.shock_rotation > SHOCK_ROTATION * SHOCK_ROTATION {
                // The burst of shocks came with fast (or saturated) rotation: the attitude, and
                // the low-pass integrated in the gyro-only frame, may be off by tens of degrees.
                self.lost = true;
            }
            self.shock_rotation = 0.0;
        }

        // Evidence of linear acceleration left after the filter: its |a| differs from g.
        let filtered_length = length(filtered);
        let deviation = libm::fabsf(filtered_length - STANDARD_GRAVITY);
        let acc_var = (deviation <= settings.acc_rejection && filtered_length > 0.0).then(|| {
            // The filtered vector's errors are correlated over the filter time.
            // (A shortened low-pass: its errors are correlated over the shorter time, and it
            // leaves the larger linear acceleration `Δv / τ` behind.)
            let inflation = (k.acc_inflation * shortening).max(1.0);
            // The allowance bounds the linear acceleration left after the low-pass; how much
            // is left shows in the acceleration that kept its direction recently.
            let allowance = self
                .gravity
                .linear_acceleration_level()
                .min(settings.linear_acceleration_allowance);
            let allowance = allowance / shortening;
            let sigma2 = (k.acc_noise2 + allowance * allowance + deviation * deviation) * inflation;
            sigma2 / (STANDARD_GRAVITY * STANDARD_GRAVITY)
        });

        let mut heading = 0.0;
        let mut heading_tilt = [0.0; 2];
        let mag_var = mag.and_then(|m| {
            // The dip is measured against "down": at rest the accelerometer gives it to its noise;
            // so it does, by assumption, while the gate learns the field right after start-up
            // (as the initialisation trusts the first accelerometer sample); in motion the
            // filter's own estimate does (not the raw accelerometer, which linear acceleration
            // bends), its uncertainty widening the dip tolerance.
            let (down, down_sigma) = if rest || self.gate.reference().is_none() {
                (-acc, settings.acc_noise / STANDARD_GRAVITY)
            } else {
                (
                    q.inverse() * settings.frame.down(),
                    crate::fpu::sqrt(tilt_variance),
                )
            };
            // `MagneticGate::update` without its finiteness and time-step checks, which every
            // argument here passes (checked sample, finite state, valid settings): only the two
            // zero-length rejections remain.
            let status = self.gate.update_valid(k.dt, m, down, down_sigma)?;
            self.field_accepted = !status.disturbed && status.weight > 0.0;
            if !self.field_accepted {
                return None;
            }
            let earth_field = q * m;
            let (residual, horizontal) =
                heading_residual_earth(earth_field, settings.frame, self.heading_reference)?;
            heading = residual;
            // About earth +z, as the heading residual (in NED that is down).
            let vertical_rate = rotated_z(q, gyr - bias);
            self.delay
                .learn(settings, k, residual, vertical_rate, delay);
            heading_tilt = heading_tilt_sensitivity_earth(earth_field).unwrap_or([0.0; 2]);
            // The allowance is an upper bound on the residual magnetic error; how much of it is
            // there now shows in the part of the error the gate sees (strength and dip against
            // its reference): an anomaly that turns the field also changes these. The level
            // rises at once (a new anomaly is trusted less from its first sample) and decays
            // over the disturbance time; while the gate is still learning, the full allowance.
            // At rest the strength error can change only by the magnetometer's noise (already
            // in its variance): its mean over the rest detector's filter time is the
            // disturbance. In motion each sample's error is (the calibration's residual changes
            // with the direction).
            let error = status.field_strength_error;
            self.mag_error_mean += (error - self.mag_error_mean) * k.rest_smoothing;
            let error = if rest { self.mag_error_mean } else { error };
            let error2 = 2.0 * error * error;
            let decay = k.mag_decay;
            self.mag_error_level = if error2 > self.mag_error_level {
                error2
            } else {
                self.mag_error_level + (error2 - self.mag_error_level) * decay
            };
            let bound = settings.mag_disturbance_allowance;
            let allowance = if status.learning {
                bound
            } else {
                crate::fpu::sqrt(self.mag_error_level).min(bound)
            };
            let noise2 = k.mag_noise2;
            let h2 = horizontal * horizontal;
            self.heading_spread = (noise2 + allowance * allowance) / h2;
            Some((noise2 + allowance * allowance * k.correlation) / (h2 * status.weight))
        });

        self.flags = Flags {
            rest,
            mag_disturbed: mag_var.is_none(),
            accelerating: acc_var.is_none(),
        };
        Plan {
            rest: rest_var,
            acc: acc_var,
            gravity: filtered,
            mag: mag_var,
            heading,
            field: mag.unwrap_or(Vec3::ZERO),
            heading_tilt,
            attitude_inflation: inflation,
        }
    }

    /// The innovation gate of the heading: whether a heading innovation `nu` (rad) is used, given
    /// the predicted heading variance `p_heading` (rad²). The gate compares `nu` with the spread
    /// one sample really has (heading variance + magnetometer noise + disturbance allowance, not
    /// the correlation-inflated weight). A heading that stays rejected for the gate's `relearn_time` is
    /// used again (the filter's heading σ has grown by then, so it converges to the magnetometer).
    pub fn accept_heading(&mut self, settings: &FusionSettings, nu: f32, p_heading: f32) -> bool {
        let gate = settings.heading_gate;
        if nu * nu <= gate * gate * (p_heading + self.heading_spread) {
            self.heading_rejected_time = 0.0;
            true
        } else if self.heading_rejected_time >= settings.mag_gate.relearn_time {
            // Rejected for long: trust the magnetometer again until its innovations are normal.
            true
        } else {
            self.heading_rejected_time += settings.dt();
            self.flags.mag_disturbed = true;
            false
        }
    }

    /// Starts afresh from the initialising sample, which is also the gate's first sample for
    /// learning the field's strength and dip.
    pub fn initialise(&mut self, settings: &FusionSettings, acc: Vec3, mag: Option<Vec3>) {
        *self = Self::new(settings);
        if let Some(m) = mag {
            let down_sigma = settings.acc_noise / STANDARD_GRAVITY;
            // A zero field or accelerometer is simply not learnt from.
            // (A checked sample and valid settings: `update`'s checks pass.)
            let _ = self.gate.update_valid(settings.dt(), m, -acc, down_sigma);
        }
        self.flags = Flags {
            rest: false,
            mag_disturbed: mag.is_none(),
            accelerating: false,
        };
    }
}

/// Applies an error-state correction `dx` to orientation and bias.
///
/// Out of line: called after every update of both kernels, one copy instead of one per update.
#[inline(never)]
pub(crate) fn apply_correction(q: Quat, bias: Vec3, dx: &Vector6<f32>) -> (Quat, Vec3) {
    let dtheta = Vec3::new(dx[0], dx[1], dx[2]);
    let db = Vec3::new(dx[3], dx[4], dx[5]);
    (normalize(exp(dtheta) * q), bias + db)
}

/// The public estimate from the state.
pub(crate) fn estimate(
    settings: &FusionSettings,
    q: Quat,
    bias: Vec3,
    cov: &Covariance,
    flags: Flags,
) -> Estimate {
    let sqrt = |v: f32| crate::fpu::sqrt(v.max(0.0));
    Estimate {
        quaternion: q,
        frame: settings.frame,
        heading_sigma: sqrt(cov[(2, 2)]),
        inclination_sigma: sqrt(cov[(0, 0)] + cov[(1, 1)]),
        gyro_bias: bias,
        rest: flags.rest,
        mag_disturbed: flags.mag_disturbed,
        accelerating: flags.accelerating,
    }
}
