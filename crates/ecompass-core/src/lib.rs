//! # ecompass-core
//!
//! The `#![no_std]`, heap-free core of ecompass, a tilt-compensated electronic compass for cheap
//! MEMS sensors. The pipeline, one module per stage:
//!
//! | module | stage |
//! |---|---|
//! | [`conventions`] | units, NED/ENU frames, quaternion direction, heading, the Earth's field |
//! | [`calibration`] | magnetometer hard/soft iron (batch, streaming, planar), accelerometer, gyro bias, flash records |
//! | [`tilt`] | roll, pitch and tilt-compensated heading from accelerometer + magnetometer |
//! | [`gating`] | magnetic-disturbance and acceleration detection, shared by the estimators |
//! | [`ecompass`] | the eCompass estimator: adaptive Kalman-filtered heading and tilt, σ, flags |
//! | [`fusion`] | gyro-aided orientation: error-state EKF and USQUE UKF with gyro-bias estimation, rest detection, disturbance rejection |
//! | `geomagnetic` (feature `wmm`) | World Magnetic Model: declination, inclination, intensity, true heading |
//! | `sim` (feature `sim`, std) | deterministic sensor simulator with known truth |
//!
//! **Input policy.** No function panics on input or returns NaN from finite input. A sample that
//! cannot be used (NaN/±∞, zero length, beyond any physical range, field along gravity) is an
//! `Err` for that sample and leaves an estimator's or calibrator's state exactly as it was; an
//! unsolvable calibration is a [`calibration::CalibrationError`] that says why; a truncated,
//! corrupted or wrong-version record is a [`calibration::RecordError`]. The estimators run at
//! the fixed rate of their settings, so a rejected sample is lost time. The README has the
//! table per entry point.
//!
//! Public geometric types are [`glam`]'s (`Vec3`, `Quat`, f32); the linear algebra inside uses
//! [`nalgebra`]. Both are re-exported so that users need not pin their versions.
//!
//! ```
//! use ecompass_core::conventions::{specific_force_at_rest, EarthField, EulerAngles, Frame};
//! use ecompass_core::tilt::tilt_compensated_heading;
//!
//! // A device pitched up 20° and rolled 10°, heading 120°, at a mid-latitude site:
//! let attitude = EulerAngles { roll: 0.17, pitch: 0.35, yaw: 120f32.to_radians() };
//! let q = attitude.to_quat(Frame::Ned);
//! let acc = specific_force_at_rest(q, Frame::Ned);
//! let mag = q.inverse() * EarthField::default().vector(Frame::Ned);
//! let heading = tilt_compensated_heading(acc, mag).unwrap();
//! assert!((heading.to_degrees() - 120.0).abs() < 1e-3);
//! ```
#![no_std]
// Every module but `fpu` forbids unsafe code; `fpu` holds the one audited FPU instruction.
#![deny(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

#[forbid(unsafe_code)]
pub mod calibration;
#[forbid(unsafe_code)]
pub mod conventions;
#[forbid(unsafe_code)]
pub mod ecompass;
#[forbid(unsafe_code)]
mod fastmath;
mod fpu;
#[forbid(unsafe_code)]
pub mod fusion;
#[forbid(unsafe_code)]
pub mod gating;
#[cfg(feature = "wmm")]
#[forbid(unsafe_code)]
pub mod geomagnetic;
#[forbid(unsafe_code)]
pub mod rest;
#[cfg(feature = "sim")]
#[forbid(unsafe_code)]
pub mod sim;
mod sincos;
#[cfg(test)]
mod test_rng;
#[forbid(unsafe_code)]
pub mod tilt;

pub use glam;
pub use nalgebra;
