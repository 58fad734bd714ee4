//! # ecompass
//!
//! A tilt-compensated electronic compass for cheap MEMS magnetometers and accelerometers.
//!
//! This is the facade crate: it re-exports [`ecompass_core`] (the `#![no_std]` computation
//! core) and, behind the `drivers` feature, the I2C chip drivers as `ecompass::drivers`.
//!
//! | feature   | what it adds                                             |
//! |-----------|----------------------------------------------------------|
//! | `sim`     | the deterministic sensor simulator, `ecompass::sim` (std) |
//! | `drivers` | embedded-hal 1.0 I2C drivers, `ecompass::drivers`        |
//!
//! Conventions (units, frames, quaternion direction, heading) are in [`conventions`].
//!
//! ```
//! use ecompass::conventions::{Frame, heading_deg};
//! use ecompass::glam::Quat;
//!
//! // A device lying level and facing east has a heading of 90°.
//! let facing_east = Quat::from_rotation_z(core::f32::consts::FRAC_PI_2);
//! assert!((heading_deg(facing_east, Frame::Ned) - 90.0).abs() < 1e-4);
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub use ecompass_core::*;

/// embedded-hal I2C drivers for MEMS chips (feature `drivers`).
#[cfg(feature = "drivers")]
pub use ecompass_drivers as drivers;
