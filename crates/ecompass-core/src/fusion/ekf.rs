//! Multiplicative (error-state) extended Kalman filter: quaternion + gyro bias, 6-state error.
//!
//! Prediction integrates the bias-corrected gyro and propagates the covariance in closed form
//! (`F = [[I, −R·dt], [0, I]]` for the earth-frame attitude error). Every measurement of
//! [`models`] has a one-hot measurement matrix, so each update is a sequence of
//! scalar updates (no matrix inverse); the gain masks keep the magnetometer off roll and pitch and
//! the accelerometer off the heading.
//!
//! ```
//! use ecompass_core::conventions::Frame;
//! use ecompass_core::fusion::{Ekf, FusionSettings};
//! use glam::Vec3;
//!
//! let mut ekf = Ekf::new(FusionSettings::new(200.0, Frame::Enu));
//! // 6-D (no magnetometer), pitched up 10°: the first sample initialises roll and pitch, the
//! // heading starts at 0 and is flagged as unknown.
//! let pitch = 10f32.to_radians();
//! let acc = Vec3::new(pitch.sin(), 0.0, pitch.cos()) * 9.81; // +g on the axes that point up
//! let e = ekf.update(Vec3::ZERO, acc, None).unwrap();
//! assert!((e.euler.pitch - pitch).abs() < 1e-4 && e.euler.roll.abs() < 1e-4);
//! assert!(e.euler.yaw.abs() < 1e-4 || (e.euler.yaw - core::f32::consts::TAU).abs() < 1e-4);
//! assert!(e.mag_disturbed && e.heading_sigma > 0.5);
//! ```
use super::models::{
    self, apply_correction, condition, increment, initial_covariance, initial_orientation,
    process_noise, scalar_update, tilt_residual, Covariance, Policy, FULL_MASK, HEADING_MASK,
    TILT_MASK,
};
use super::{Estimate, FusionError, FusionSettings};
use glam::{Mat3, Quat, Vec3};
use nalgebra::{Matrix3, Vector6};

/// The error-state EKF. See the [module docs](self).
#[derive(Clone, Debug, PartialEq)]
pub struct Ekf {
    settings: FusionSettings,
    q: Quat,
    bias: Vec3,
    cov: Covariance,
    policy: Policy,
    initialised: bool,
    /// `settings.is_valid()`, checked once.
    valid: bool,
}

impl Ekf {
    /// A filter that initialises itself from its first sample.
    pub fn new(settings: FusionSettings) -> Self {
        Self {
            settings,
            q: Quat::IDENTITY,
            bias: Vec3::ZERO,
            cov: initial_covariance(&settings, true),
            policy: Policy::new(&settings),
            initialised: false,
            valid: settings.is_valid(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &FusionSettings {
        &self.settings
    }

    /// Forgets everything: the next sample initialises the filter again.
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// Whether the filter has been initialised.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Fuses one sample: gyroscope (rad/s), accelerometer (m/s², specific force) and, for 9-D,
    /// magnetometer (µT, calibrated), all in the body frame of the settings' frame.
    ///
    /// A non-finite component returns [`FusionError::NonFiniteInput`], an absurd one
    /// [`FusionError::OutOfRange`]; either leaves the state exactly as it was.
    pub fn update(
        &mut self,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Result<Estimate, FusionError> {
        if !self.valid {
            return Err(FusionError::InvalidSettings);
        }
        models::check_sample(gyr, acc, mag)?;
        if !self.initialised {
            let q = initial_orientation(acc, mag, self.settings.frame)
                .ok_or(FusionError::CannotInitialise)?;
            self.q = q;
            self.bias = Vec3::ZERO;
            self.cov = initial_covariance(&self.settings, mag.is_some());
            self.policy.initialise(&self.settings, acc, mag);
            self.initialised = true;
            return Ok(self.estimate());
        }
        let backup = self.clone();
        let increment = self.predict(gyr);
        self.correct(increment, gyr, acc, mag);
        if !models::state_finite(self.q, self.bias, &self.cov) {
            *self = backup;
            return Err(FusionError::NumericalFailure);
        }
        Ok(self.estimate())
    }

    fn predict(&mut self, gyr: Vec3) -> Quat {
        let s = &self.settings;
        let dt = s.dt();
        let omega = gyr - self.bias;
        // F = [[I, −G], [0, I]], G = R·dt; covariance blocks A (attitude), B (cross), C (bias).
        let g = models::to_na(Mat3::from_quat(self.q)) * dt;
        let a = self.cov.fixed_view::<3, 3>(0, 0).into_owned();
        let b = self.cov.fixed_view::<3, 3>(0, 3).into_owned();
        let c = self.cov.fixed_view::<3, 3>(3, 3).into_owned();
        let gc = g * c;
        let gbt = g * b.transpose();
        let (q_angle, q_bias) = process_noise(s, omega);
        let a_new = a - gbt - gbt.transpose() + gc * g.transpose() + Matrix3::identity() * q_angle;
        let b_new = b - gc;
        let c_new = c + Matrix3::identity() * q_bias;
        self.cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&a_new);
        self.cov.fixed_view_mut::<3, 3>(0, 3).copy_from(&b_new);
        self.cov
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&b_new.transpose());
        self.cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&c_new);
        let increment = increment(omega, dt);
        self.q = (self.q * increment).normalize();
        increment
    }

    fn correct(&mut self, increment: Quat, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) {
        let s = self.settings;
        let tilt_sigma = libm::sqrtf(0.5 * (self.cov[(0, 0)] + self.cov[(1, 1)]));
        let plan = self
            .policy
            .plan(&s, self.q, self.bias, tilt_sigma, increment, gyr, acc, mag);
        let mut dx = Vector6::zeros();
        let update =
            |cov: &mut Covariance, dx: &mut Vector6<f32>, j: usize, r: f32, var: f32, mask| {
                let p: Vector6<f32> = cov.column(j).into_owned();
                let sj = p[j] + var;
                scalar_update(cov, dx, &p, sj, r - dx[j], mask);
            };
        if let Some(var) = plan.rest {
            let r = gyr - self.bias;
            for (i, ri) in r.to_array().into_iter().enumerate() {
                update(&mut self.cov, &mut dx, 3 + i, ri, var, FULL_MASK);
            }
        }
        if let Some(var) = plan.acc {
            if let Some([rx, ry]) = tilt_residual(self.q, plan.gravity, s.frame) {
                update(&mut self.cov, &mut dx, 0, rx, var, TILT_MASK);
                update(&mut self.cov, &mut dx, 1, ry, var, TILT_MASK);
            }
        }
        if let Some(var) = plan.mag {
            let r = plan.heading;
            if self.policy.accept_heading(&s, r - dx[2], self.cov[(2, 2)]) {
                update(&mut self.cov, &mut dx, 2, r, var, HEADING_MASK);
            }
        }
        condition(&mut self.cov);
        let (q, bias) = apply_correction(self.q, self.bias, &dx);
        self.q = q;
        self.bias = bias;
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        models::estimate(
            &self.settings,
            self.q,
            self.bias,
            &self.cov,
            self.policy.flags,
        )
    }

    /// The current orientation (body → earth).
    pub fn quaternion(&self) -> Quat {
        self.q
    }

    /// The error covariance `[δθ (rad, earth frame), δb (rad/s)]`.
    pub fn covariance(&self) -> &Covariance {
        &self.cov
    }
}
