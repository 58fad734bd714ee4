//! SO(3) helpers: `exp` and `log` of rotations, the gyro step, cheap small-angle arctangents.
use super::*;
use crate::fastmath::{length, normalize};

/// `exp` of a rotation vector (rad) as a unit quaternion.
pub fn exp(v: Vec3) -> Quat {
    let angle2 = v.length_squared();
    if angle2 < 0.04 {
        // |v| < 0.2 rad (every gyro step and correction): Taylor series of cos(|v|/2) and
        // sin(|v|/2)/|v|, exact to f32 precision there and far cheaper than sin/cos.
        let h2 = 0.25 * angle2;
        let c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 / 720.0));
        let s = 0.5 * (1.0 - h2 * (1.0 / 6.0 - h2 * (1.0 / 120.0 - h2 / 5040.0)));
        return normalize(Quat::from_xyzw(s * v.x, s * v.y, s * v.z, c));
    }
    let angle = crate::fpu::sqrt(angle2);
    crate::sincos::quat_from_axis_angle(v / angle, angle)
}

/// `log` of a unit quaternion as a rotation vector (rad, angle in `[0, π]`). Uses `atan2`, not
/// `acos(w)`, which loses all precision for small angles in f32.
pub fn log(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = Vec3::new(q.x, q.y, q.z);
    let s = length(v);
    if s < 1e-12 {
        return 2.0 * v;
    }
    v * (2.0 * angle_per_sine(s, q.w))
}

/// `atan2(s, c) / s` for `s ≥ 0`: the angle of a rotation per unit of its (scaled) sine. For the
/// small angles of every correction and gyro step (`s < c/8`) a series of `atan(t)/t`, exact to
/// f32 rounding there (the first omitted term is `t¹⁰/11 < 1e-10`) and far cheaper than `atan2`.
pub(crate) fn angle_per_sine(s: f32, c: f32) -> f32 {
    if c > 0.0 && s < 0.125 * c {
        let t = s / c;
        let t2 = t * t;
        (1.0 - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 / 9.0)))) / c
    } else {
        libm::atan2f(s, c) / s
    }
}

/// `atan2(y, x)`, with the series of [`angle_per_sine`] for small angles (`|y| < x/8`).
pub(crate) fn small_atan2(y: f32, x: f32) -> f32 {
    if x > 0.0 && libm::fabsf(y) < 0.125 * x {
        let t = y / x;
        let t2 = t * t;
        t * (1.0 - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 / 9.0))))
    } else {
        libm::atan2f(y, x)
    }
}

/// Gyro integration over one sample: `q ⊗ exp(ω·dt)`, ω the bias-corrected body rate.
pub fn integrate(q: Quat, omega: Vec3, dt: f32) -> Quat {
    normalize(q * exp(omega * dt))
}

/// The body rotation over one sample, `exp(ω·dt)`, to be applied as `q ⊗ increment`.
pub fn increment(omega: Vec3, dt: f32) -> Quat {
    exp(omega * dt)
}
