//! `sin` and `cos` of an f32 angle: libm's `sincosf` (FreeBSD's `s_sincosf.c` by way of musl
//! and the `libm` crate) without its large-argument reduction. The same double-precision
//! kernels and Cody–Waite reduction, so every result is `libm::sinf`/`libm::cosf`'s to the bit
//! for `|x| < 2²⁸·π/2 ≈ 4.2·10⁸` rad (checked in a unit test); beyond that, where neighbouring
//! f32 are 32 rad or more apart and an angle means nothing, the argument is first reduced
//! exactly modulo the f32 nearest 2π, so the result stays a bounded, deterministic pair instead
//! of running libm's Payne–Hanek reduction, whose 3.5 KB of code and tables every image using
//! trigonometry carried (Cortex-M4F).
//!
//! For the cold paths (settings, references, the calibration's region centres), where libm's
//! exact bits keep every result as it was. The UKF's sigma points, once per sample, use the
//! all-f32 [`crate::fastmath::sin_cos`] instead (~40 instructions against ~1,200 here in
//! software f64 on a Cortex-M4F, within 2 ulp).
use glam::Quat;

use crate::fastmath::fmod;

/// π/2 and its multiples, rounded to double precision (libm's).
const PIO2: [f64; 4] = [
    core::f64::consts::FRAC_PI_2,
    2.0 * core::f64::consts::FRAC_PI_2,
    3.0 * core::f64::consts::FRAC_PI_2,
    4.0 * core::f64::consts::FRAC_PI_2,
];
/// Medium-argument reduction (libm's `rem_pio2f`): `1.5 / ε`, 2/π, the first 25 bits of π/2
/// and the rest of it (libm's values, written in the shortest decimals that round to them).
const TOINT: f64 = 1.5 / f64::EPSILON;
const INV_PIO2: f64 = core::f64::consts::FRAC_2_PI;
const PIO2_1: f64 = 1.570_796_310_901_641_8;
const PIO2_1T: f64 = 1.589_325_477_352_819_6e-8;
/// `|x|` bits from which libm reduces by Payne–Hanek: `2²⁸·π/2`.
const LARGE: u32 = 0x4dc9_0fdb;
/// The sine and cosine polynomials on `[−π/4, π/4]` (libm's `k_sinf`, `k_cosf`).
const SIN: [f64; 4] = [
    -0.166_666_666_416_265_24,
    0.008_333_329_385_889_463,
    -0.000_198_393_348_360_966_32,
    2.718_311_493_989_822e-6,
];
const COS: [f64; 4] = [
    -0.499_999_997_251_031,
    0.041_666_623_323_739_06,
    -0.001_388_676_377_460_993,
    2.439_044_879_627_741e-5,
];

fn k_sin(x: f64) -> f32 {
    let z = x * x;
    let w = z * z;
    let r = SIN[2] + z * SIN[3];
    let s = z * x;
    ((x + s * (SIN[0] + z * SIN[1])) + s * w * r) as f32
}

fn k_cos(x: f64) -> f32 {
    let z = x * x;
    let w = z * z;
    let r = COS[2] + z * COS[3];
    (((1.0 + z * COS[0]) + w * COS[1]) + (w * z) * r) as f32
}

/// `(sin x, cos x)`; NaN for infinite or NaN `x`. One copy, out of line.
///
/// libm's branches for `|x| ≲ 9π/4` subtract the nearest multiple `n·π/2` in double precision
/// and pick a kernel and a sign by the quadrant; here every branch only chooses `n` and one
/// kernel pair follows (`k_cos(π/2 − x)` is `k_cos(x − π/2)` and `k_sin(π/2 − x)` is
/// `−k_sin(x − π/2)` exactly: the polynomials are even and odd), so the results are the same.
#[inline(never)]
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    let ix = x.to_bits() & 0x7fff_ffff;
    let x64 = x as f64;
    if ix < 0x3980_0000 {
        // |x| < 2⁻¹²: sin x = x and cos x = 1 in f32.
        return (x, 1.0);
    }
    let negative = x < 0.0;
    // n = the multiple of π/2 nearest x (libm's branch bounds), y = x − n·π/2.
    let (n, y) = if ix <= 0x3f49_0fda {
        (0, x64)
    } else if ix <= 0x40e2_31d5 {
        let k = if ix <= 0x4016_cbe3 {
            1
        } else if ix <= 0x407b_53d1 {
            2
        } else if ix <= 0x40af_eddf {
            3
        } else {
            4
        };
        // A sign flip, not a multiplication by ±1: f64 arithmetic is software here.
        let multiple = PIO2[k as usize - 1];
        if negative {
            (-k, x64 + multiple)
        } else {
            (k, x64 - multiple)
        }
    } else if ix >= 0x7f80_0000 {
        return (f32::NAN, f32::NAN);
    } else if ix >= LARGE {
        // Exact remainder below 2π, then the medium-size path.
        return sin_cos(fmod(x, core::f32::consts::TAU));
    } else {
        // Cody–Waite: n = rint(x·2/π) (round to nearest through TOINT).
        let f_n = (x64 * INV_PIO2 + TOINT) - TOINT;
        (f_n as i32, x64 - f_n * PIO2_1 - f_n * PIO2_1T)
    };
    let (s, c) = (k_sin(y), k_cos(y));
    match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `sin x` (see [`sin_cos`]).
#[inline]
pub(crate) fn sin(x: f32) -> f32 {
    sin_cos(x).0
}

/// `cos x` (see [`sin_cos`]).
#[inline]
pub(crate) fn cos(x: f32) -> f32 {
    sin_cos(x).1
}

/// glam's `Quat::from_rotation_z` (the same bits) through [`sin_cos`].
#[inline]
pub(crate) fn quat_from_rotation_z(angle: f32) -> Quat {
    let (s, c) = sin_cos(angle * 0.5);
    Quat::from_xyzw(0.0, 0.0, s, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// libm's `sinf`/`cosf` to the bit below 2²⁸·π/2 (every 331st positive f32 there and its
    /// negative, and the branch boundaries); bounded beyond; NaN for infinities and NaN.
    #[test]
    fn sin_cos_is_libms_below_the_large_arguments() {
        let same = |x: f32| {
            let (s, c) = sin_cos(x);
            assert_eq!(s.to_bits(), libm::sinf(x).to_bits(), "sin {x:e}");
            assert_eq!(c.to_bits(), libm::cosf(x).to_bits(), "cos {x:e}");
        };
        for bits in (0..LARGE).step_by(331) {
            same(f32::from_bits(bits));
            same(-f32::from_bits(bits));
        }
        for edge in [
            0x3980_0000u32,
            0x3f49_0fda,
            0x4016_cbe3,
            0x407b_53d1,
            0x40af_eddf,
            0x40e2_31d5,
        ] {
            for bits in edge - 2..=edge + 2 {
                same(f32::from_bits(bits));
                same(-f32::from_bits(bits));
            }
        }
        for x in [
            0.0f32,
            -0.0,
            f32::from_bits(LARGE - 1),
            -f32::from_bits(LARGE - 1),
        ] {
            same(x);
        }
        for bits in (LARGE..0x7f80_0000).step_by(9_973) {
            for x in [f32::from_bits(bits), -f32::from_bits(bits)] {
                let (s, c) = sin_cos(x);
                assert!(s.abs() <= 1.0 && c.abs() <= 1.0, "{x:e}: {s} {c}");
                assert!((s * s + c * c - 1.0).abs() < 1e-6, "{x:e}: {s} {c}");
            }
        }
        for x in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan());
        }
    }

    /// The quaternion constructors are glam's to the bit.
    #[test]
    fn quaternions_are_glams() {
        let mut rng = crate::test_rng::Lcg::new(3);
        let mut next = || rng.symmetric() * 10.0;
        for _ in 0..20_000 {
            let angle = next();
            let same =
                |a: Quat, b: Quat| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits);
            assert!(same(
                quat_from_rotation_z(angle),
                Quat::from_rotation_z(angle)
            ));
            assert_eq!(sin(angle).to_bits(), libm::sinf(angle).to_bits());
            assert_eq!(cos(angle).to_bits(), libm::cosf(angle).to_bits());
        }
    }
}
