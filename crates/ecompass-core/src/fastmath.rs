//! Cheaper f32 versions of libm functions for the estimators' inner loops, each checked against
//! libm in a unit test. libm's `atan2f` and `asinf` are exact to ½ ulp but cost several times
//! more, on a Cortex-M4F especially; these stay within 2 ulp of π.
use core::f32::consts::FRAC_PI_2;
use glam::{Quat, Vec3};

/// tan(π/8): [`atan2`] reduces its argument below this.
pub(crate) const TAN_PI_8: f32 = 0.414_213_57;
/// The odd polynomial of [`atan2`] on the reduced range, coefficients of `u, u³, …, u¹¹`.
pub(crate) const ATAN_POLY: [f32; 6] = [
    1.0,
    -0.333_333_05,
    0.199_981_32,
    -0.142_394_6,
    0.105_730_65,
    -0.060_405_85,
];

/// `x > 0 && x < ∞` (NaN: false), as one unsigned comparison of the bits (positive finite
/// numbers, subnormals included, are the bit patterns 1 to `0x7f7f_ffff`). Written as two
/// float comparisons, LLVM builds the test from integer range checks of the sign and exponent:
/// about 18 instructions on a Cortex-M4F instead of 4.
#[inline(always)]
pub(crate) fn is_positive_finite(x: f32) -> bool {
    x.to_bits().wrapping_sub(1) < 0x7f7f_ffff
}

/// `atan2(y, x)` for the estimators' inner loops: octant reduction to |u| ≤ tan(π/8) and an
/// odd degree-11 polynomial (least-squares fit with Lawson iterations; error 3·10⁻⁸ rad on
/// the reduced range, ≤ 5·10⁻⁷ rad (2 ulp of π) overall, checked against `libm::atan2f` in
/// a unit test) — about a third of `libm::atan2f`'s instructions. Zero, infinite and NaN
/// arguments go to `libm::atan2f`, so its conventions hold exactly there.
#[inline]
pub(crate) fn atan2(y: f32, x: f32) -> f32 {
    use core::f32::consts::{FRAC_PI_4, PI};
    const C: [f32; 6] = ATAN_POLY;
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if !is_positive_finite(den) {
        return libm::atan2f(y, x);
    }
    let t = num / den;
    let (u, base) = if t > TAN_PI_8 {
        ((t - 1.0) / (t + 1.0), FRAC_PI_4)
    } else {
        (t, 0.0)
    };
    let z = u * u;
    let poly = C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5]))));
    let mut a = base + u * poly;
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    a.copysign(y)
}

/// [`atan2`] wrapped into `[0, 2π)`: `conventions::wrap_2pi(atan2(y, x))` to the bit, in one
/// comparison and one addition (the result of [`atan2`] is within [−π, π], so the general
/// wrap's other cases never apply).
#[inline]
pub(crate) fn atan2_2pi(y: f32, x: f32) -> f32 {
    use core::f32::consts::TAU;
    let a = atan2(y, x);
    let wrapped = if a < 0.0 { a + TAU } else { a + 0.0 };
    // A tiny negative angle rounds to exactly 2π.
    if wrapped >= TAU {
        0.0
    } else {
        wrapped
    }
}

/// `asin(s)` for `s` in [−1, 1] as `atan2(s, √(1 − s²))`, within 2 ulp of π of `libm::asinf`.
#[inline]
pub(crate) fn asin(s: f32) -> f32 {
    let s = s.clamp(-1.0, 1.0);
    atan2(s, crate::fpu::sqrt((1.0 - s) * (1.0 + s)))
}

/// `1/√x` for positive normal `x`: the bit-level first guess and two Newton steps (relative
/// error below 5·10⁻⁶, checked in a unit test) — a tenth of libm's software `sqrtf` and a
/// division on a Cortex-M4F. For the estimators' normalised innovations, which feed
/// thresholds, not states.
#[inline]
pub(crate) fn inv_sqrt(x: f32) -> f32 {
    let y = f32::from_bits(0x5f37_5a86 - (x.to_bits() >> 1));
    let y = y * (1.5 - 0.5 * x * y * y);
    y * (1.5 - 0.5 * x * y * y)
}

/// `(sin x, cos x)` in f32 arithmetic: `x` reduced by the nearest multiple of π/2 (π/2 in
/// three parts, Cody and Waite) to `|r| ≤ π/4`, then the minimax polynomials of Cephes' `sinf`
/// and `cosf` on that range; within 2 ulp of 1 of `libm::sinf`/`cosf` for `|x| ≤ 10⁴` (checked
/// in a unit test). libm's versions reduce and evaluate in f64, which a Cortex-M4F does in
/// software: about 1,200 instructions each there, against some 40 here. Beyond 10⁴ (and for
/// NaN or infinity) [`crate::sincos::sin_cos`]: libm's bits up to 4.2·10⁸ rad, without libm's
/// Payne–Hanek reduction (3.9 KB of flash) beyond.
#[inline]
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    // π/2 = P1 + P2 + P3, P1 and P2 with few significant bits: k·P1 and k·P2 are exact.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    if x.is_nan() || x.abs() > 1e4 {
        return crate::sincos::sin_cos(x);
    }
    let t = x * core::f32::consts::FRAC_2_PI;
    // Round to nearest by truncation of t ± ½ (one conversion instruction on the FPU).
    let k = (t + 0.5f32.copysign(t)) as i32;
    let kf = k as f32;
    let r = ((x - kf * P1) - kf * P2) - kf * P3;
    let z = r * r;
    let sin = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let cos = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    match k & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

/// `|v|`, the same bits as glam's `Vec3::length` (the same sum, a correctly rounded square
/// root) through [`crate::fpu::sqrt`]: glam's own calls libm's software `sqrtf`.
#[inline(always)]
pub(crate) fn length(v: Vec3) -> f32 {
    crate::fpu::sqrt(v.length_squared())
}

/// `v / |v|`, or `None` for a zero (or non-finite) length: glam's `Vec3::try_normalize`, the
/// same bits, through [`crate::fpu::sqrt`].
#[inline(always)]
pub(crate) fn try_normalize(v: Vec3) -> Option<Vec3> {
    let rcp = 1.0 / length(v);
    (rcp.is_finite() && rcp > 0.0).then(|| v * rcp)
}

/// `q / |q|`: glam's `Quat::normalize`, the same bits. Where glam has SIMD code it is used as
/// it is (it divides by a hardware square root); elsewhere glam's scalar code, `q · (1/|q|)`,
/// through [`crate::fpu::sqrt`].
#[inline(always)]
pub(crate) fn normalize(q: Quat) -> Quat {
    if cfg!(any(target_feature = "sse2", target_feature = "neon")) {
        q.normalize()
    } else {
        q * (1.0 / crate::fpu::sqrt(q.length_squared()))
    }
}

/// `∛x` for `x > 0` in f32 arithmetic, within 2 ulp of `libm::cbrtf` (checked in a unit
/// test; 0 for 0, NaN below zero or for NaN, `x` for infinity): a first guess from the exponent bits, then
/// three Newton steps `y ← (2y + x/y²)/3`. `libm::cbrtf` works in f64, whose division alone
/// is 0.9 KB of software on a Cortex-M4F; the calibration only scales by it.
pub(crate) fn cbrt(x: f32) -> f32 {
    if x == 0.0 || x == f32::INFINITY {
        return x;
    }
    if x.is_nan() || x < 0.0 {
        return f32::NAN;
    }
    // Subnormals: scale by 2²⁴ (its cube root 2⁸) so that the exponent guess holds.
    let (x, unscale) = if x < f32::MIN_POSITIVE {
        (x * 16_777_216.0, 1.0 / 256.0)
    } else {
        (x, 1.0)
    };
    // Dividing the biased exponent by three (musl's constant): within 4 % of the root.
    let mut y = f32::from_bits(x.to_bits() / 3 + 709_958_130);
    for _ in 0..3 {
        y = (2.0 * y + x / (y * y)) * (1.0 / 3.0);
    }
    y * unscale
}

/// `x mod m` with the sign of `x`, exact: `libm::fmodf`'s result to the bit (the remainder is
/// exactly representable, so there is one right answer; NaN for a zero, infinite-`x` or NaN
/// argument, as there). Shift-and-subtract on the 24-bit significands in `u32` with
/// `leading_zeros` to renormalise: libm's version divides in `u64`, which links a software
/// 64-bit divide (1.3 KB of flash on a Cortex-M4F with fmodf itself). For the angle wraps the
/// quotient is small and the loop runs a few times at most.
#[inline]
pub(crate) fn fmod(x: f32, m: f32) -> f32 {
    // The wraps' usual case inline, in two comparisons: |x| < |m| ≤ ∞ makes x finite and m
    // neither zero nor NaN. The rest out of line, so that it does not weigh on the callers'
    // register allocation (inlined whole it cost the UKF's update 40 instructions).
    let (ax, am) = (x.to_bits() & 0x7fff_ffff, m.to_bits() & 0x7fff_ffff);
    if ax < am && am <= 0x7f80_0000 {
        return x;
    }
    fmod_reduce(x, m)
}

/// [`fmod`] beyond its fast case.
#[inline(never)]
fn fmod_reduce(x: f32, m: f32) -> f32 {
    const SIGN: u32 = 0x8000_0000;
    const IMPLICIT: u32 = 1 << 23;
    let (ux, um) = (x.to_bits(), m.to_bits());
    let (ax, am) = (ux & !SIGN, um & !SIGN);
    if ax < am && am <= 0x7f80_0000 {
        return x;
    }
    if am == 0 || am > 0x7f80_0000 || ax >= 0x7f80_0000 {
        return f32::NAN;
    }
    if ax == am {
        return f32::from_bits(ux & SIGN);
    }
    // Significand with the implicit bit, and exponent, of a finite non-zero magnitude;
    // subnormals are normalised so that bit 23 is set.
    let split = |a: u32| -> (u32, i32) {
        let e = (a >> 23) as i32;
        if e == 0 {
            let shift = a.leading_zeros() as i32 - 8;
            (a << shift, 1 - shift)
        } else {
            ((a & (IMPLICIT - 1)) | IMPLICIT, e)
        }
    };
    let (mut mx, mut ex) = split(ax);
    let (my, ey) = split(am);
    // Long division one bit at a time, keeping the remainder below `my`.
    while ex > ey {
        if mx >= my {
            mx -= my;
        }
        mx <<= 1;
        ex -= 1;
    }
    if mx >= my {
        mx -= my;
    }
    if mx == 0 {
        return f32::from_bits(ux & SIGN);
    }
    let shift = mx.leading_zeros() as i32 - 8;
    mx <<= shift;
    ex -= shift;
    let magnitude = if ex > 0 {
        (mx & (IMPLICIT - 1)) | ((ex as u32) << 23)
    } else {
        mx >> (1 - ex)
    };
    f32::from_bits(magnitude | (ux & SIGN))
}

/// `a.max(b)` as libm's `fmaxf` gives it for every input (the number of a NaN and a number;
/// `a` when they compare equal, signed zeros included), as a compare and a select: a
/// Cortex-M4F has no `vmaxnm`, so `f32::max` is a call to `fmaxf` there.
#[inline(always)]
pub(crate) fn max(a: f32, b: f32) -> f32 {
    if a < b || a.is_nan() {
        b
    } else {
        a
    }
}

/// [`max`] for an `a` that is never NaN (a state the estimators keep finite): one comparison,
/// the same result for every such `a` and any `b` (the NaN test of [`max`] is then never true).
#[inline(always)]
pub(crate) fn max_of_number(a: f32, b: f32) -> f32 {
    if a < b {
        b
    } else {
        a
    }
}

/// `a.min(b)` as libm's `fminf` gives it (`b` when they compare equal); see [`max`].
#[inline(always)]
pub(crate) fn min(a: f32, b: f32) -> f32 {
    if a < b || b.is_nan() {
        a
    } else {
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    /// `max` and `min` are libm's `fmaxf` and `fminf` to the bit, NaN and zeros included;
    /// `max_of_number` is `max` for every `a` but NaN.
    #[test]
    fn max_and_min_are_libm_bit_for_bit() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-40,
            -1e-40,
            3.5,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            f32::MIN_POSITIVE,
        ];
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        for a in values {
            for b in values {
                assert!(same(max(a, b), libm::fmaxf(a, b)), "max({a}, {b})");
                assert!(same(min(a, b), libm::fminf(a, b)), "min({a}, {b})");
                if !a.is_nan() {
                    assert!(
                        same(max_of_number(a, b), max(a, b)),
                        "max_of_number({a}, {b})"
                    );
                }
            }
        }
    }

    /// `atan2_2pi` is `wrap_2pi(atan2(..))` to the bit: all octants, the axes, signed zeros,
    /// tiny negative angles that round to 2π.
    #[test]
    fn atan2_2pi_is_the_wrapped_atan2() {
        use crate::conventions::wrap_2pi;
        let mut rng = crate::test_rng::Lcg::new(13);
        let mut next = || rng.symmetric() * 50.0;
        let specials = [
            0.0, -0.0, 1.0, -1.0, 1e-30, -1e-30, 1e-45, -1e-45, 3e38, -3e38,
        ];
        for y in specials {
            for x in specials {
                assert_eq!(atan2_2pi(y, x).to_bits(), wrap_2pi(atan2(y, x)).to_bits());
            }
        }
        for _ in 0..100_000 {
            let (y, x) = (next(), next());
            assert_eq!(atan2_2pi(y, x).to_bits(), wrap_2pi(atan2(y, x)).to_bits());
        }
    }

    /// `is_positive_finite` is the two comparisons it replaces, for every class of f32.
    #[test]
    fn positive_finite_is_the_two_comparisons() {
        let mut rng = crate::test_rng::Lcg::new(3);
        let specials = [
            0.0,
            -0.0,
            f32::from_bits(1),
            -f32::from_bits(1),
            f32::MIN_POSITIVE,
            f32::MAX,
            -f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            f32::from_bits(0x7f80_0001),
            f32::from_bits(0xffff_ffff),
        ];
        let random = (0..100_000).map(|_| f32::from_bits(rng.next_u32()));
        for x in specials.into_iter().chain(random) {
            assert_eq!(is_positive_finite(x), x > 0.0 && x < f32::INFINITY, "{x:e}");
        }
    }

    /// The fast `atan2` agrees with `libm::atan2f` to 2 ulp of π over all octants, and
    /// to 1 ulp (with the same sign) on the axes, the diagonals and at zero.
    #[test]
    fn fast_atan2_matches_libm() {
        let mut worst = 0.0f32;
        let mut rng = crate::test_rng::Lcg::new(11);
        for k in 0..200_000 {
            let angle = (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32 * 2.0 * PI - PI;
            let radius = 1e-3 + (k % 97) as f32 * 3.1;
            let (y, x) = (radius * libm::sinf(angle), radius * libm::cosf(angle));
            worst = worst.max((atan2(y, x) - libm::atan2f(y, x)).abs());
        }
        assert!(worst <= 5e-7, "{worst}");
        for (y, x) in [
            (0.0, 1.0),
            (-0.0, 1.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 0.0),
            (-0.0, -0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
        ] {
            let (fast, exact) = (atan2(y, x), libm::atan2f(y, x));
            assert!(
                (fast - exact).abs() <= 1.2e-7
                    && fast.is_sign_negative() == exact.is_sign_negative(),
                "{y} {x}: {fast} vs {exact}"
            );
        }
    }

    /// The f32 `sin_cos` agrees with libm's `sinf`/`cosf` within 2·10⁻⁷ (2 ulp of 1) up to
    /// 10⁴ rad, exactly at 0, and is libm's beyond.
    #[test]
    fn fast_sin_cos_matches_libm() {
        let mut worst = 0.0f32;
        let mut rng = crate::test_rng::Lcg::new(7);
        for k in 0..200_000 {
            let unit = rng.symmetric();
            let x = unit * if k % 2 == 0 { 4.0 } else { 1e4 };
            let (s, c) = sin_cos(x);
            worst = worst
                .max((s - libm::sinf(x)).abs())
                .max((c - libm::cosf(x)).abs());
        }
        assert!(worst <= 2e-7, "{worst}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(3e4), (libm::sinf(3e4), libm::cosf(3e4)));
        assert!(sin_cos(f32::NAN).0.is_nan());
    }

    #[test]
    fn fast_asin_matches_libm() {
        let mut worst = 0.0f32;
        for k in 0..=20_000 {
            let s = -1.0 + k as f32 / 10_000.0;
            worst = worst.max((asin(s) - libm::asinf(s)).abs());
        }
        assert!(worst <= 5e-7, "{worst}");
    }

    /// The lengths and normalisations are glam's to the bit.
    #[test]
    fn lengths_and_normalisations_are_glams() {
        let mut rng = crate::test_rng::Lcg::new(5);
        let mut next = || rng.symmetric() * 40.0;
        for _ in 0..10_000 {
            let v = Vec3::new(next(), next(), next());
            assert_eq!(length(v).to_bits(), v.length().to_bits());
            assert_eq!(try_normalize(v), v.try_normalize());
            let q = Quat::from_xyzw(next(), next(), next(), next());
            assert_eq!(normalize(q), q.normalize());
        }
        assert_eq!(try_normalize(Vec3::ZERO), None);
    }

    /// `fmod` is `libm::fmodf` to the bit: angles against 2π and 360 (the wraps), random
    /// pairs of every magnitude, subnormals, signed zeros, infinities and NaN.
    #[test]
    fn fmod_is_libms() {
        let same = |x: f32, m: f32| {
            let (ours, theirs) = (fmod(x, m), libm::fmodf(x, m));
            assert!(
                ours.to_bits() == theirs.to_bits() || (ours.is_nan() && theirs.is_nan()),
                "fmod({x:e}, {m:e}): {ours:e} vs {theirs:e}"
            );
        };
        let mut rng = crate::test_rng::Lcg::new(17);
        let mut next = || rng.next_u32();
        for _ in 0..200_000 {
            let angle = (next() >> 8) as f32 / (1u32 << 24) as f32 * 40.0 - 20.0;
            same(angle, core::f32::consts::TAU);
            same(angle * 57.3, 360.0);
            same(f32::from_bits(next()), f32::from_bits(next()));
            same(f32::from_bits(next()), f32::from_bits(next() >> 9));
            same(f32::from_bits(next() >> 9), f32::from_bits(next() >> 9));
        }
        let specials = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f32::MIN_POSITIVE,
            f32::from_bits(1),
            f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            core::f32::consts::TAU,
        ];
        for x in specials {
            for m in specials {
                same(x, m);
            }
        }
    }

    #[test]
    fn fast_inv_sqrt_is_within_5e_6() {
        let mut worst = 0.0f32;
        let mut x = 1e-30f32;
        while x < 1e30 {
            let exact = 1.0 / crate::fpu::sqrt(x);
            worst = worst.max(((inv_sqrt(x) - exact) / exact).abs());
            x *= 1.0137;
        }
        assert!(worst <= 5e-6, "{worst}");
    }

    /// Against libm over 12 binades and a subnormal, and the edge cases.
    #[test]
    fn cbrt_is_within_two_ulp_of_libm() {
        let mut x = 1e-6f32;
        while x < 1e6 {
            for v in [x, f32::from_bits(x.to_bits() + 1), 3.7 * x] {
                let (ours, theirs) = (cbrt(v), libm::cbrtf(v));
                let ulps = (ours.to_bits() as i64 - theirs.to_bits() as i64).abs();
                assert!(ulps <= 2, "{v:e}: {ours:e} vs {theirs:e}");
            }
            x *= 1.013;
        }
        let tiny = 1e-40f32;
        assert!((cbrt(tiny) / libm::cbrtf(tiny) - 1.0).abs() < 1e-6);
        assert_eq!(cbrt(8.0), 2.0);
        assert_eq!(cbrt(f32::INFINITY), f32::INFINITY);
        assert_eq!(cbrt(0.0), 0.0);
        assert!(cbrt(-1.0).is_nan() && cbrt(f32::NAN).is_nan());
    }
}
