//! Cheaper f32 versions of libm functions for the estimators' inner loops, each checked against
//! libm in a unit test. libm's `atan2f` and `asinf` are exact to ½ ulp but cost several times
//! more, on a Cortex-M4F especially; these stay within 2 ulp of π.
use core::f32::consts::FRAC_PI_2;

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
    if !(den > 0.0 && den < f32::INFINITY) {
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

/// `asin(s)` for `s` in [−1, 1] as `atan2(s, √(1 − s²))`, within 2 ulp of π of `libm::asinf`.
#[inline]
pub(crate) fn asin(s: f32) -> f32 {
    let s = s.clamp(-1.0, 1.0);
    atan2(s, libm::sqrtf((1.0 - s) * (1.0 + s)))
}

/// π/2 in three parts for [`sin_cos`]: 1.5703125 (8 bits, so that `k · P1` is exact), then
/// the rest.
const P1: f32 = 1.570_312_5;
const P2: f32 = 4.837_513e-4;
const P3: f32 = 7.549_79e-8;

/// `(sin x, cos x)` for the half heading, `x` in `[0, π]`: reduction to `|r| ≤ π/4` by
/// the nearest multiple of π/2 (in three parts, Cody–Waite, so that `r` is exact to ~10⁻¹⁰)
/// and the minimax polynomials of Cephes' `sinf`/`cosf` (degree 7 and 8), all in f32. Within
/// 6·10⁻⁸ (1 ulp of values in [½, 1)) of `libm::sincosf`, checked in a unit test; exact at 0. libm's
/// version evaluates its kernels in f64, which a Cortex-M4F emulates in software: about 1200
/// instructions per call there, a quarter of an `ECompass::update`. Other arguments go to
/// `libm::sincosf`.
#[inline]
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    use core::f32::consts::{FRAC_2_PI, PI};
    if !(0.0..=PI).contains(&x) {
        return libm::sincosf(x);
    }
    // k ∈ {0, 1, 2}: the nearest multiple of π/2.
    let k = (x * FRAC_2_PI + 0.5) as u32;
    let kf = k as f32;
    let r = ((x - kf * P1) - kf * P2) - kf * P3;
    let z = r * r;
    let sin = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let cos = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    match k {
        0 => (sin, cos),
        1 => (cos, -sin),
        _ => (-sin, -cos),
    }
}

/// [`sin_cos`] on four lanes (`glam::Vec4`: SSE2 on x86-64), the same operations lane for
/// lane, hence the same values; with the lanes in `[0, π]` as bits (bit i: lane i; the others
/// need `libm::sincosf`).
#[inline(always)]
pub(crate) fn sin_cos4(x: glam::Vec4) -> (glam::Vec4, glam::Vec4, u32) {
    use core::f32::consts::{FRAC_2_PI, PI};
    use glam::Vec4;
    let ok = (x.cmpge(Vec4::ZERO) & x.cmple(Vec4::splat(PI))).bitmask();
    // `as u32` of a number in [0.5, 2.5] is its floor.
    let kf = (x * FRAC_2_PI + Vec4::splat(0.5)).floor();
    let r = ((x - kf * P1) - kf * P2) - kf * P3;
    let z = r * r;
    let c = Vec4::splat;
    let sin = ((c(-1.951_529_6e-4) * z + c(8.332_161e-3)) * z - c(1.666_665_5e-1)) * z * r + r;
    let cos = ((c(2.443_315_7e-5) * z - c(1.388_731_6e-3)) * z + c(4.166_664_6e-2)) * z * z
        - c(0.5) * z
        + Vec4::ONE;
    let one = kf.cmpeq(Vec4::ONE);
    let two = kf.cmpgt(Vec4::ONE);
    let s = Vec4::select(two, -sin, Vec4::select(one, cos, sin));
    let co = Vec4::select(two, -cos, Vec4::select(one, -sin, cos));
    (s, co, ok)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    /// The fast `atan2` agrees with `libm::atan2f` to 2 ulp of π over all octants, and
    /// to 1 ulp (with the same sign) on the axes, the diagonals and at zero.
    #[test]
    fn fast_atan2_matches_libm() {
        let mut worst = 0.0f32;
        let mut state = 11u32;
        for k in 0..200_000 {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let angle = (state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 * PI - PI;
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

    #[test]
    fn fast_asin_matches_libm() {
        let mut worst = 0.0f32;
        for k in 0..=20_000 {
            let s = -1.0 + k as f32 / 10_000.0;
            worst = worst.max((asin(s) - libm::asinf(s)).abs());
        }
        assert!(worst <= 5e-7, "{worst}");
    }

    #[test]
    fn fast_sin_cos_matches_libm() {
        let (mut worst, mut worst_norm) = (0.0f32, 0.0f32);
        let n = 1_000_000;
        for k in 0..=n {
            let x = PI * k as f32 / n as f32;
            let (s, c) = sin_cos(x);
            let (es, ec) = libm::sincosf(x);
            worst = worst.max((s - es).abs()).max((c - ec).abs());
            worst_norm = worst_norm.max((s * s + c * c - 1.0).abs());
        }
        assert!(worst <= 6e-8, "{worst}");
        assert!(worst_norm <= 2.4e-7, "{worst_norm}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        // Outside [0, π] (never for the half heading) it is libm's.
        for x in [-1.0, 4.0, 100.0, f32::NAN] {
            let (s, c) = sin_cos(x);
            let (es, ec) = libm::sincosf(x);
            assert!(s.to_bits() == es.to_bits() && c.to_bits() == ec.to_bits());
        }
    }
}
