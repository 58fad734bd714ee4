//! Whole devices as real recordings show them, for tests that must not share the simulator's
//! ideal assumptions.
//!
//! ```
//! use ecompass_core::conventions::Frame;
//! use ecompass_core::sim::presets::realistic;
//! use ecompass_core::sim::Motion;
//!
//! let cfg = realistic(Frame::Ned, Motion::turntable(10.0), 36.0, 1);
//! let samples = cfg.simulate();
//! // The residual calibration leaves |B| varying with orientation by several per cent.
//! let strengths: Vec<f32> = samples.iter().map(|s| s.mag.length()).collect();
//! let (lo, hi) = strengths.iter().fold((f32::MAX, 0f32), |(lo, hi), &b| (lo.min(b), hi.max(b)));
//! assert!(hi / lo > 1.05);
//! ```
use super::motion::Motion;
use super::sensors::{AccErrors, MagErrors};
use super::SimConfig;
use crate::conventions::{EarthField, Frame};
use glam::{DMat3, DVec3};

/// A calibrated consumer IMU as the BROAD recordings show one after a good calibration: noise
/// 0.7 µT and 0.045 m/s² (their rest spreads), a field of 49 µT at 69° dip (their site), and
/// what the calibration leaves behind:
///
/// * a residual soft iron that makes |B| vary with orientation by ±6 % (what a real
///   calibration leaves in BROAD, and the dip with it),
/// * a residual hard iron of ~1.5 µT,
/// * the magnetometer rotated 2° against the accelerometer (their chips and their
///   calibrations are separate),
/// * an accelerometer bias of ~0.06 m/s² and scale errors of 0.5 %,
/// * a magnetometer slower than the accelerometer (75 Hz, an HMC5883L's fastest output rate,
///   read at 100 Hz): a quarter of its samples repeat the last reading (BROAD's: 29 %).
///
/// With a `motion` that accelerates (e.g. [`Motion::hand_held_walk`]) the dip measured against
/// the accelerometer swings as on a real device. 100 Hz; the errors are given in FRD body axes
/// and turned into the body frame of `frame`.
pub fn realistic(frame: Frame, motion: Motion, duration: f64, seed: u64) -> SimConfig {
    // A symmetric residual with principal gains 1.06, 0.94 and 1.00 about axes turned away
    // from the body axes, then the 2° misalignment.
    let axes = DMat3::from_euler(glam::EulerRot::ZYX, 0.5, 0.3, -0.4);
    let gains = DMat3::from_diagonal(DVec3::new(1.06, 0.94, 1.0));
    let residual = axes * gains * axes.transpose();
    let misalignment = DMat3::from_axis_angle(DVec3::new(0.6, -0.8, 0.0), 2f64.to_radians());
    let soft_iron = misalignment * residual;
    let hard_iron = DVec3::new(1.1, -0.8, 0.6);
    let acc_bias = DVec3::new(0.05, -0.03, 0.02);
    let acc_scale = DMat3::from_diagonal(DVec3::new(1.005, 0.996, 1.003));
    // FRD → the body frame of `frame` (FLU flips y and z).
    let (soft_iron, hard_iron, acc_bias, acc_scale) = match frame {
        Frame::Ned => (soft_iron, hard_iron, acc_bias, acc_scale),
        Frame::Enu => {
            let flu = DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
            (
                flu * soft_iron * flu,
                flu * hard_iron,
                flu * acc_bias,
                flu * acc_scale * flu,
            )
        }
    };
    SimConfig {
        seed,
        sample_rate: 100.0,
        duration,
        frame,
        field: EarthField::from_degrees(49.0, 69.0, 0.0),
        motion,
        mag: MagErrors {
            hard_iron,
            soft_iron,
            noise_sigma: 0.7,
            output_rate: 75.0,
            ..MagErrors::IDEAL
        },
        acc: AccErrors {
            bias: acc_bias,
            scale: acc_scale,
            noise_sigma: 0.045,
            ..AccErrors::IDEAL
        },
        ..SimConfig::default()
    }
}
