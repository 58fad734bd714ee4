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
//! assert!((e.euler().pitch - pitch).abs() < 1e-4 && e.euler().roll.abs() < 1e-4);
//! assert!(e.euler().yaw.abs() < 1e-4 || (e.euler().yaw - core::f32::consts::TAU).abs() < 1e-4);
//! assert!(e.mag_disturbed && e.heading_sigma > 0.5);
//! ```
use super::filter::{Filter, Kernel, Sealed};
use super::models::{
    self, apply_correction, condition, increment, process_noise_with, scalar_update, tilt_residual,
    Covariance, FilterState, GainMask, FULL_MASK, HEADING_MASK, TILT_MASK,
};
use crate::fastmath::normalize;
use glam::{Mat3A, Quat, Vec3, Vec3A, Vec4};
use nalgebra::Vector6;

/// The error-state EKF. See the [module docs](self) and [`Filter`] for its methods.
pub type Ekf = Filter<EkfKernel>;

/// The Ekf's prediction and correction (see [`Kernel`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EkfKernel;

impl Sealed for EkfKernel {}

impl Kernel for EkfKernel {
    fn predict(state: &mut FilterState, gyr: Vec3) -> Quat {
        let s = &state.settings;
        let dt = state.constants.dt;
        let omega = gyr - state.bias;
        // F = [[I, −G], [0, I]], G = R·dt; covariance blocks A (attitude), B (cross), C (bias):
        // A' = A − G Bᵀ − B Gᵀ + G C Gᵀ + Q_θ, B' = B − G C, C' = C + Q_b. On 3×3 blocks of
        // SIMD columns (`Mat3A`: every product sums k = 0, 1, 2 in order, as a scalar loop
        // would, so the result is the same to the bit). The covariance is stored column major,
        // `p[col][row]`; the lower-left block is Bᵀ.
        let g = Mat3A::from_quat(state.q) * dt;
        let p = &mut state.cov.data.0;
        let col = |c: &[f32; 6], row: usize| Vec3A::new(c[row], c[row + 1], c[row + 2]);
        let a = Mat3A::from_cols(col(&p[0], 0), col(&p[1], 0), col(&p[2], 0));
        let b = Mat3A::from_cols(col(&p[3], 0), col(&p[4], 0), col(&p[5], 0));
        let c = Mat3A::from_cols(col(&p[3], 3), col(&p[4], 3), col(&p[5], 3));
        let gc = g * c;
        let gbt = g * b.transpose();
        let (q_angle, q_bias) = process_noise_with(s, &state.constants, omega);
        let a_new = a - gbt - gbt.transpose() + gc * g.transpose() + Mat3A::from_diagonal(q_angle);
        let b_new = b - gc;
        let c_new = c + Mat3A::from_diagonal(Vec3::splat(q_bias));
        let b_new_t = b_new.transpose();
        for j in 0..3 {
            let (a_j, b_j, bt_j, c_j) = (a_new.col(j), b_new.col(j), b_new_t.col(j), c_new.col(j));
            p[j][..3].copy_from_slice(&a_j.to_array());
            p[j][3..].copy_from_slice(&bt_j.to_array());
            p[3 + j][..3].copy_from_slice(&b_j.to_array());
            p[3 + j][3..].copy_from_slice(&c_j.to_array());
        }
        let increment = increment(omega, dt);
        state.q = normalize(state.q * increment);
        increment
    }

    fn correct(state: &mut FilterState, increment: Quat, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) {
        let plan = state.plan(increment, gyr, acc, mag);
        let s = &state.settings;
        models::inflate_attitude(&mut state.cov, plan.attitude_inflation, f32::INFINITY);
        let mut dx = Vector6::zeros();
        if let Some(var) = plan.rest {
            let r = gyr - state.bias;
            for (i, ri) in r.to_array().into_iter().enumerate() {
                one_hot_update::<FULL_MASK>(&mut state.cov, &mut dx, 3 + i, ri, var);
            }
        }
        if let Some(var) = plan.acc {
            if let Some([rx, ry]) = tilt_residual(state.q, plan.gravity, s.frame) {
                one_hot_update::<TILT_MASK>(&mut state.cov, &mut dx, 0, rx, var);
                one_hot_update::<TILT_MASK>(&mut state.cov, &mut dx, 1, ry, var);
            }
        }
        if let Some(var) = plan.mag {
            // H = [h_x, h_y, 1, 0, 0, 0]: the heading residual also sees the tilt error (through
            // the dip). The gain on the tilt stays masked (the magnetometer must not tilt), but
            // the tilt's uncertainty and its correlation with the bias enter the update.
            let [hx, hy] = plan.heading_tilt;
            // P·Hᵀ = col 0 · h_x + col 1 · h_y + col 2, on 4-lane vectors (rows 0–3 and 2–5).
            let c = &state.cov.data.0;
            let half = |row: usize| {
                let col = |j: usize| Vec4::from_slice(&c[j][row..]);
                col(0) * hx + col(1) * hy + col(2)
            };
            let (lo, hi) = (half(0), half(2));
            let p = Vector6::new(lo.x, lo.y, lo.z, lo.w, hi.z, hi.w);
            let hph = hx * p[0] + hy * p[1] + p[2];
            let nu = plan.heading - (hx * dx[0] + hy * dx[1] + dx[2]);
            if state.policy.accept_heading(s, nu, hph) {
                scalar_update::<HEADING_MASK>(&mut state.cov, &mut dx, &p, hph + var, nu);
            }
        }
        condition(&mut state.cov);
        let (q, bias) = apply_correction(state.q, state.bias, &dx);
        state.q = q;
        state.bias = bias;
    }
}

/// The scalar update of residual `r` (variance `var`) of error component `j` (`H` one-hot at
/// `j`), with the corrections `dx` accumulated so far.
#[inline(always)]
fn one_hot_update<const MASK: GainMask>(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    j: usize,
    r: f32,
    var: f32,
) {
    let p = Vector6::from(cov.data.0[j]); // column j (symmetric: also row j)
    let sj = p[j] + var;
    scalar_update::<MASK>(cov, dx, &p, sj, r - dx[j]);
}
