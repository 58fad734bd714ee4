//! Random devices and orientations for statistical tests, deterministic from a seed.
//!
//! ```
//! use ecompass_core::sim::device::Draws;
//! let mut draws = Draws::new(7);
//! let mag = draws.mag_errors(0.3);
//! assert!(mag.hard_iron.abs().max_element() <= 60.0);
//! // The soft iron is symmetric.
//! assert!((mag.soft_iron - mag.soft_iron.transpose()).abs().to_cols_array().iter().all(|&e| e < 1e-12));
//! ```
use super::motion::{Motion, Trajectory};
use super::sensors::{AccErrors, MagErrors};
use glam::{DMat3, DQuat, DVec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::{PI, TAU};
use std::sync::Arc;
use std::vec::Vec;

/// A seeded source of random devices and orientations.
pub struct Draws {
    rng: ChaCha8Rng,
}

impl Draws {
    /// A source seeded with `seed` (the same seed gives the same draws).
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.rng.random::<f64>()
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// A vector of three independent standard normals.
    pub fn normal3(&mut self) -> DVec3 {
        DVec3::new(self.normal(), self.normal(), self.normal())
    }

    /// A uniformly distributed rotation (Shoemake's method).
    pub fn orientation(&mut self) -> DQuat {
        let (u1, u2, u3) = (
            self.uniform(0.0, 1.0),
            self.uniform(0.0, 1.0),
            self.uniform(0.0, 1.0),
        );
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        DQuat::from_xyzw(
            a * (TAU * u2).sin(),
            a * (TAU * u2).cos(),
            b * (TAU * u3).sin(),
            b * (TAU * u3).cos(),
        )
        .normalize()
    }

    /// Body → NED orientation with roll and pitch uniform in `±max_tilt` rad and heading
    /// uniform in `[0, 2π)`.
    pub fn tilted_orientation(&mut self, max_tilt: f64) -> DQuat {
        let roll = self.uniform(-max_tilt, max_tilt);
        let pitch = self.uniform(-max_tilt, max_tilt);
        let heading = self.uniform(0.0, TAU);
        DQuat::from_rotation_z(heading)
            * DQuat::from_rotation_y(pitch)
            * DQuat::from_rotation_x(roll)
    }

    /// A random rotation matrix.
    pub fn rotation(&mut self) -> DMat3 {
        DMat3::from_quat(self.orientation())
    }

    /// A symmetric matrix `R diag(e) Rᵀ` with eigenvalues uniform in `[lo, hi]` and random axes.
    pub fn symmetric(&mut self, lo: f64, hi: f64) -> DMat3 {
        let r = self.rotation();
        let e = DVec3::new(
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        );
        let m = r * DMat3::from_diagonal(e) * r.transpose();
        // Exactly symmetric.
        (m + m.transpose()) * 0.5
    }

    /// A random magnetometer board: hard iron uniform in ±60 µT per axis, symmetric soft iron
    /// with eigenvalues uniform in 0.75–1.35 and random axes, `noise_sigma` µT noise, and the
    /// default resolution and range.
    pub fn mag_errors(&mut self, noise_sigma: f64) -> MagErrors {
        let hard_iron = DVec3::new(
            self.uniform(-60.0, 60.0),
            self.uniform(-60.0, 60.0),
            self.uniform(-60.0, 60.0),
        );
        MagErrors {
            hard_iron,
            soft_iron: self.symmetric(0.75, 1.35),
            noise_sigma,
            ..MagErrors::default()
        }
    }

    /// A random accelerometer: bias uniform in ±0.5 m/s² per axis, symmetric scale and
    /// cross-axis matrix with eigenvalues uniform in 0.95–1.05 and random axes, the default
    /// noise, resolution and range.
    pub fn acc_errors(&mut self) -> AccErrors {
        let bias = DVec3::new(
            self.uniform(-0.5, 0.5),
            self.uniform(-0.5, 0.5),
            self.uniform(-0.5, 0.5),
        );
        AccErrors {
            bias,
            scale: self.symmetric(0.95, 1.05),
            ..AccErrors::default()
        }
    }

    /// A direction uniform on the unit sphere.
    pub fn direction(&mut self) -> DVec3 {
        let z = self.uniform(-1.0, 1.0);
        let a = self.uniform(-PI, PI);
        let r = (1.0 - z * z).sqrt();
        DVec3::new(r * a.cos(), r * a.sin(), z)
    }
}

/// A motion that visits the given body → NED orientations one per second: sample `k` of a run
/// at 1 Hz is taken in orientation `k` (then the last one is held).
pub fn orientation_sequence(orientations: Vec<DQuat>) -> Motion {
    Motion::Custom(Arc::new(Sequence(orientations)))
}

struct Sequence(Vec<DQuat>);

impl Trajectory for Sequence {
    fn orientation(&self, t: f64) -> DQuat {
        let k = t.max(0.0).round() as usize;
        self.0
            .get(k.min(self.0.len().saturating_sub(1)))
            .copied()
            .unwrap_or(DQuat::IDENTITY)
    }
}
