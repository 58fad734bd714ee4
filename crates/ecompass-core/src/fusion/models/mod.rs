//! The process and measurement models and the policies both filters share, written once.
//!
//! Error state `δx = [δθ, δb]` (6): `q_true = exp(δθ) ⊗ q`, `b_true = b + δb`, `δθ` in the earth
//! frame. Every measurement is written as a **residual** `r(x)` of the state, with `r(x̂) ≈ δx_j`
//! for the error components `j` it observes (a one-hot measurement matrix, so the EKF updates are
//! scalar and closed-form):
//!
//! | measurement | residual | observes |
//! |---|---|---|
//! | accelerometer (gravity direction) | [`tilt_residual`]: the rotation that carries `R(q)·â` onto "up" | `δθ_x, δθ_y` |
//! | magnetometer (heading only) | [`heading_residual`]: the rotation about the vertical that carries the horizontal field onto magnetic north | `δθ_z` |
//! | rest (zero rate) | `ω − b` | `δb` |
//!
//! The UKF evaluates the same residuals at its sigma points. The policies (crate-internal, shared
//! by both filters) decide per sample which measurements are used and with what variance:
//! accelerometer trust from the filtered `|a|`, magnetometer gating by strength, dip and heading
//! innovation, rest detection.
//!
//! ```
//! use ecompass_core::conventions::{specific_force_at_rest, EarthField, EulerAngles, Frame};
//! use ecompass_core::fusion::models::{heading_residual, initial_orientation, tilt_residual};
//!
//! let frame = Frame::Enu;
//! let truth = EulerAngles { roll: 0.3, pitch: -0.2, yaw: 2.0 }.to_quat(frame);
//! let acc = specific_force_at_rest(truth, frame);
//! let mag = truth.inverse() * EarthField::default().vector(frame);
//! let q = initial_orientation(acc, Some(mag), frame).unwrap();
//! assert!(q.angle_between(truth) < 1e-3);
//! // At the truth both residuals vanish.
//! let [rx, ry] = tilt_residual(truth, acc, frame).unwrap();
//! assert!(rx.abs() < 1e-5 && ry.abs() < 1e-5);
//! assert!(heading_residual(truth, mag, frame, 0.0).unwrap().0.abs() < 1e-5);
//! ```
use super::{Estimate, FusionError, FusionSettings};
use crate::conventions::{Frame, STANDARD_GRAVITY};
use crate::gating::MagneticGate;
use crate::rest::RestDetector;
use glam::{Mat3, Quat, Vec3, Vec4};
use nalgebra::{Matrix6, Vector6};

/// Covariance of the 6-state error `[δθ (rad), δb (rad/s)]`.
pub type Covariance = Matrix6<f32>;

mod constants;
mod delay;
mod gravity;
mod kalman;
mod measurements;
mod policy;
mod shell;
mod so3;

pub(crate) use constants::*;
pub(crate) use delay::DelayEstimator;
pub use delay::MagDelayLearning;
pub use gravity::*;
pub(crate) use kalman::*;
pub use measurements::*;
pub(crate) use policy::*;
pub(crate) use shell::*;
pub use so3::*;
