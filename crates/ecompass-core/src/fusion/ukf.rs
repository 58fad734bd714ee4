//! USQUE-style unscented Kalman filter: the sigma points live on the 6-D error `[δθ, δb]` around
//! the quaternion and bias estimate (so every sigma point is a unit quaternion), with the same
//! process and measurement models and policies as the [`Ekf`](super::Ekf).
//!
//! 13 sigma points (`±√(n·P)` columns and the centre, weights `1/2n`, centre weight 0) carry the
//! gyro integration and each measurement's residual; the updates use the same gain masks as the
//! EKF (the magnetometer never tilts, the accelerometer never turns the heading).
//!
//! ```
//! use ecompass_core::conventions::{specific_force_at_rest, EarthField, EulerAngles, Frame};
//! use ecompass_core::fusion::{FusionSettings, Ukf};
//! use glam::Vec3;
//!
//! let frame = Frame::Enu;
//! let mut ukf = Ukf::new(FusionSettings::new(100.0, frame));
//! let q = EulerAngles { roll: 0.2, pitch: 0.1, yaw: 4.0 }.to_quat(frame);
//! let acc = specific_force_at_rest(q, frame);
//! let mag = q.inverse() * EarthField::default().vector(frame);
//! for _ in 0..300 {
//!     ukf.update(Vec3::ZERO, acc, Some(mag)).unwrap();
//! }
//! assert!(ukf.quaternion().angle_between(q).to_degrees() < 0.5);
//! ```
use super::models::{
    self, apply_correction, condition, exp, heading_residual_to, increment, integrate, log,
    process_noise, symmetrize, tilt_residual, Covariance, FilterState, Policy, FULL_MASK,
    HEADING_MASK, TILT_MASK,
};
use super::{Estimate, FusionError, FusionSettings};
use crate::conventions::wrap_pi;
use glam::{Quat, Vec3};
use nalgebra::{SMatrix, SVector, Vector6};

const N: usize = 6;
const POINTS: usize = 2 * N;
const WEIGHT: f32 = 1.0 / POINTS as f32;

/// The USQUE-style UKF. See the [module docs](self).
#[derive(Clone, Debug, PartialEq)]
pub struct Ukf {
    state: FilterState,
}

/// The error offsets `±√(n·P)` columns of the sigma points.
fn sigma_offsets(cov: &Covariance) -> [Vector6<f32>; POINTS] {
    let scaled = *cov * N as f32;
    let l = match scaled.cholesky() {
        Some(c) => c.l(),
        // Round-off made P indefinite: fall back to the diagonal (the spread stays right).
        None => Covariance::from_diagonal(&scaled.diagonal().map(|v| libm::sqrtf(v.max(0.0)))),
    };
    core::array::from_fn(|i| {
        let col: Vector6<f32> = l.column(i % N).into_owned();
        if i < N {
            col
        } else {
            -col
        }
    })
}

fn split(d: &Vector6<f32>) -> (Vec3, Vec3) {
    (Vec3::new(d[0], d[1], d[2]), Vec3::new(d[3], d[4], d[5]))
}

impl Ukf {
    /// A filter that initialises itself from its first sample.
    pub fn new(settings: FusionSettings) -> Self {
        Self {
            state: FilterState::new(settings),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &FusionSettings {
        &self.state.settings
    }

    /// Forgets everything: the next sample initialises the filter again.
    pub fn reset(&mut self) {
        *self = Self::new(self.state.settings);
    }

    /// Whether the filter has been initialised.
    pub fn is_initialised(&self) -> bool {
        self.state.initialised
    }

    /// Fuses one sample; see [`Ekf::update`](super::Ekf::update) for units and errors.
    pub fn update(
        &mut self,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Result<Estimate, FusionError> {
        if let Some(estimate) = self.state.begin(gyr, acc, mag)? {
            return Ok(estimate);
        }
        let backup = self.state.backup();
        let increment = self.predict(gyr);
        self.correct(increment, gyr, acc, mag);
        self.state.finish(backup)
    }

    fn predict(&mut self, gyr: Vec3) -> Quat {
        let dt = self.state.settings.dt();
        let increment = increment(gyr - self.state.bias, dt);
        let centre = (self.state.q * increment).normalize();
        let centre_inv = centre.conjugate();
        let offsets = sigma_offsets(&self.state.cov);
        let mut propagated = [Vector6::zeros(); POINTS];
        let mut mean = Vector6::zeros();
        for (d, out) in offsets.iter().zip(propagated.iter_mut()) {
            let (dtheta, db) = split(d);
            let qi = integrate(exp(dtheta) * self.state.q, gyr - self.state.bias - db, dt);
            let e = log(qi * centre_inv);
            *out = Vector6::new(e.x, e.y, e.z, db.x, db.y, db.z);
            mean += *out * WEIGHT;
        }
        let mut cov = Covariance::zeros();
        for d in &propagated {
            let c = d - mean;
            cov += c * c.transpose() * WEIGHT;
        }
        let (q_angle, q_bias) = process_noise(&self.state.settings, gyr - self.state.bias);
        for i in 0..3 {
            cov[(i, i)] += q_angle;
            cov[(3 + i, 3 + i)] += q_bias;
        }
        symmetrize(&mut cov);
        condition(&mut cov);
        self.state.cov = cov;
        let (q, bias) = apply_correction(centre, self.state.bias, &mean);
        self.state.q = q;
        self.state.bias = bias;
        increment
    }

    /// One unscented update of an `M`-dimensional residual `r(q, b)` (with `r(x̂) ≈ δx` on the
    /// observed components) of per-component variance `var`. Returns `false` (no change) if the
    /// residual is undefined at a sigma point or the innovation gate `accept` says no.
    fn unscented_update<const M: usize>(
        &mut self,
        var: f32,
        mask: [bool; 6],
        residual: impl Fn(Quat, Vec3) -> Option<SVector<f32, M>>,
        wrap: bool,
        accept: impl FnOnce(&mut Policy, &SVector<f32, M>, &SMatrix<f32, M, M>) -> bool,
    ) -> bool {
        let Some(r0) = residual(self.state.q, self.state.bias) else {
            return false;
        };
        let offsets = sigma_offsets(&self.state.cov);
        let mut h = [SVector::<f32, M>::zeros(); POINTS];
        let mut mean = SVector::<f32, M>::zeros();
        for (d, hi) in offsets.iter().zip(h.iter_mut()) {
            let (dtheta, db) = split(d);
            let Some(mut ri) = residual(exp(dtheta) * self.state.q, self.state.bias + db) else {
                return false;
            };
            if wrap {
                // Angles: keep every sigma point on the centre's branch.
                ri = ri.zip_map(&r0, |a, b| b + wrap_pi(a - b));
            }
            *hi = -ri;
            mean += *hi * WEIGHT;
        }
        let mut pzz = SMatrix::<f32, M, M>::identity() * var;
        let mut pxz = SMatrix::<f32, 6, M>::zeros();
        for (d, hi) in offsets.iter().zip(h.iter()) {
            let c = hi - mean;
            pzz += c * c.transpose() * WEIGHT;
            pxz += d * c.transpose() * WEIGHT;
        }
        let nu = -mean;
        if !accept(&mut self.state.policy, &nu, &pzz) {
            return false;
        }
        let Some(pzz_inv) = pzz.try_inverse() else {
            return false;
        };
        let mut k = pxz * pzz_inv;
        for (i, allowed) in mask.iter().enumerate() {
            if !allowed {
                k.row_mut(i).fill(0.0);
            }
        }
        let kp = k * pxz.transpose();
        self.state.cov += -kp - kp.transpose() + k * pzz * k.transpose();
        symmetrize(&mut self.state.cov);
        condition(&mut self.state.cov);
        let dx = k * nu;
        let (q, bias) = apply_correction(self.state.q, self.state.bias, &dx);
        self.state.q = q;
        self.state.bias = bias;
        true
    }

    fn correct(&mut self, increment: Quat, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) {
        let s = self.state.settings;
        let plan = self.state.plan(increment, gyr, acc, mag);
        // At most 1 rad² per axis: beyond it the sigma points wrap around.
        models::inflate_attitude(&mut self.state.cov, plan.attitude_inflation, 1.0);
        if let Some(var) = plan.rest {
            self.unscented_update::<3>(
                var,
                FULL_MASK,
                |_, b| {
                    let r = gyr - b;
                    Some(SVector::<f32, 3>::new(r.x, r.y, r.z))
                },
                false,
                |_, _, _| true,
            );
        }
        if let Some(var) = plan.acc {
            self.unscented_update::<2>(
                var,
                TILT_MASK,
                |q, _| tilt_residual(q, plan.gravity, s.frame).map(SVector::<f32, 2>::from),
                false,
                |_, _, _| true,
            );
        }
        if let Some(var) = plan.mag {
            let m = plan.field;
            let reference = self.state.policy.heading_reference;
            self.unscented_update::<1>(
                var,
                HEADING_MASK,
                |q, _| {
                    heading_residual_to(q, m, s.frame, reference)
                        .map(|(r, _)| SVector::<f32, 1>::new(r))
                },
                true,
                |policy, nu, pzz| policy.accept_heading(&s, nu[0], pzz[(0, 0)] - var),
            );
        }
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        self.state.estimate()
    }

    /// The current orientation (body → earth).
    pub fn quaternion(&self) -> Quat {
        self.state.q
    }

    /// The error covariance `[δθ (rad, earth frame), δb (rad/s)]`.
    pub fn covariance(&self) -> &Covariance {
        &self.state.cov
    }
}
