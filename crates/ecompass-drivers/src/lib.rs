//! # ecompass-drivers
//!
//! embedded-hal 1.0 I2C drivers for the MEMS chips e-compasses are built from, reporting SI
//! units (µT, m/s², rad/s) in the body frame of [`ecompass-core`](https://docs.rs/ecompass-core).
//!
//! **Status:** skeleton. The chip drivers are tracked in their own issue; nothing is exported yet.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
