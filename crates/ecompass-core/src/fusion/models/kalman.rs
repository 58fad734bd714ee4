//! Kalman arithmetic: the scalar measurement update (triangle and 4-lane column forms), the
//! covariance hygiene, the gain masks.
use super::*;

/// A scalar measurement update with a (possibly restricted) gain, in Joseph-equivalent form so
/// the covariance stays right for a gain that is not the optimal one.
///
/// `p` is the cross-covariance of the error state with the predicted measurement (`P·Hᵀ`), `s`
/// the innovation variance, `MASK` which error components this measurement may change (a
/// [`GainMask`]: [`TILT_MASK`], [`HEADING_MASK`] or [`FULL_MASK`]). The correction is
/// accumulated into `dx`.
///
/// Where glam has 4-lane SIMD, the covariance columns are updated as vectors
/// ([`scalar_update_columns`]), elsewhere (Cortex-M) on the upper triangle
/// ([`scalar_update_triangle`]); both give the same result to the bit. On the latter, one
/// out-of-line copy per mask (three in all), shared by every update of both filters instead of
/// one inlined copy per call site; the mask is a constant in each, so its tests still vanish.
#[cfg_attr(
    not(any(target_feature = "sse2", target_feature = "neon")),
    inline(never)
)]
pub(crate) fn scalar_update<const MASK: GainMask>(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    p: &Vector6<f32>,
    s: f32,
    innovation: f32,
) {
    let gain_mask = mask_components(MASK);
    if cfg!(any(target_feature = "sse2", target_feature = "neon")) {
        scalar_update_columns(cov, dx, p, s, innovation, gain_mask);
    } else {
        scalar_update_triangle(cov, dx, p, s, innovation, gain_mask);
    }
}

/// [`scalar_update`] on the upper triangle, mirrored (21 entries, scalar arithmetic).
#[inline(always)]
pub(crate) fn scalar_update_triangle(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    p: &Vector6<f32>,
    s: f32,
    innovation: f32,
    gain_mask: [bool; 6],
) {
    if s.is_nan() || s <= 0.0 {
        return;
    }
    // The optimal gain p/s, kept on the allowed components only (K = M·p/s, M the mask).
    let mut u = [0.0f32; 6];
    for i in 0..6 {
        u[i] = p[i] / s;
        if gain_mask[i] {
            dx[i] += u[i] * innovation;
        }
    }
    // P − K pᵀ − p Kᵀ + s K Kᵀ. With K optimal on the allowed components, entry (a, b) changes
    // by −p_a p_b / s if a or b is allowed (the s·K·Kᵀ term cancels one of the two others
    // exactly) and by 0 if neither is: the masked components keep their variance and mutual
    // covariance. On the upper triangle and mirrored (21 entries, exactly symmetric), on plain
    // arrays (column major, `c[col][row]`): no bounds checks, no iterator constructors.
    let c = &mut cov.data.0;
    for a in 0..6 {
        for b in a..6 {
            if gain_mask[a] || gain_mask[b] {
                let v = c[b][a] - p[a] * u[b];
                c[b][a] = v;
                c[a][b] = v;
            }
        }
    }
}

/// [`scalar_update_triangle`] on whole columns of 4-lane vectors: rows 0–3 and 2–5 of each
/// column (the overlap is computed twice, identically), each entry `c − p_a·u_b` exactly as
/// there; then the upper triangle is mirrored and the entries the mask keeps are put back.
#[inline(always)]
pub(crate) fn scalar_update_columns(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    p: &Vector6<f32>,
    s: f32,
    innovation: f32,
    gain_mask: [bool; 6],
) {
    if s.is_nan() || s <= 0.0 {
        return;
    }
    let c = &mut cov.data.0;
    let keep = |a: usize, b: usize| !(gain_mask[a] || gain_mask[b]);
    let mut kept = [[0.0f32; 6]; 6];
    for a in 0..6 {
        for b in 0..6 {
            if keep(a, b) {
                kept[b][a] = c[b][a];
            }
        }
    }
    let p_lo = Vec4::new(p[0], p[1], p[2], p[3]);
    let p_hi = Vec4::new(p[2], p[3], p[4], p[5]);
    let u_lo = p_lo / s;
    let u_hi = p_hi / s;
    let u = [u_lo.x, u_lo.y, u_lo.z, u_lo.w, u_hi.z, u_hi.w];
    for i in 0..6 {
        if gain_mask[i] {
            dx[i] += u[i] * innovation;
        }
    }
    for (b, column) in c.iter_mut().enumerate() {
        let ub = Vec4::splat(u[b]);
        let lo = Vec4::from_slice(&column[..4]) - p_lo * ub;
        let hi = Vec4::from_slice(&column[2..]) - p_hi * ub;
        hi.write_to_slice(&mut column[2..]);
        lo.write_to_slice(&mut column[..4]);
    }
    // Lower triangle from the upper: entry (row b, column a) = entry (row a, column b), a < b.
    for b in 1..6 {
        let (left, right) = c.split_at_mut(b);
        for (a, column_a) in left.iter_mut().enumerate() {
            column_a[b] = right[0][a];
        }
    }
    for a in 0..6 {
        for b in 0..6 {
            if keep(a, b) {
                c[b][a] = kept[b][a];
            }
        }
    }
}

/// Adds `variance` (rad²) to each attitude error component, each up to `cap` (rad²) or what
/// it already is.
#[inline(always)]
pub(crate) fn inflate_attitude(cov: &mut Covariance, variance: f32, cap: f32) {
    if variance > 0.0 {
        inflate_attitude_by(cov, variance, cap);
    }
}

/// [`inflate_attitude`] of a positive `variance` (a shock: rare), out of line: one copy for
/// both kernels.
#[inline(never)]
fn inflate_attitude_by(cov: &mut Covariance, variance: f32, cap: f32) {
    for i in 0..3 {
        cov[(i, i)] = (cov[(i, i)] + variance).min(cov[(i, i)].max(cap));
    }
}

/// Which error components a measurement may change: bit `i` for component `i` of
/// `[δθ, δb]` (a bit set, so that it can be a const generic parameter).
pub(crate) type GainMask = u8;

/// Gain masks: the accelerometer must not turn the heading (all but `δθ_z`), the magnetometer
/// must not tilt (all but `δθ_x`, `δθ_y`).
pub(crate) const TILT_MASK: GainMask = 0b11_1011;
/// See [`TILT_MASK`].
pub(crate) const HEADING_MASK: GainMask = 0b11_1100;
/// The rest measurement may correct everything.
pub(crate) const FULL_MASK: GainMask = 0b11_1111;

/// The mask as one flag per error component.
pub(crate) const fn mask_components(mask: GainMask) -> [bool; 6] {
    let mut flags = [false; 6];
    let mut i = 0;
    while i < 6 {
        flags[i] = mask & (1 << i) != 0;
        i += 1;
    }
    flags
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator of values in [−1, 1).
    fn values(seed: u32) -> impl FnMut() -> f32 {
        let mut rng = crate::test_rng::Lcg::new(seed);
        move || rng.symmetric()
    }

    #[test]
    fn the_masks_are_the_components_each_measurement_may_change() {
        assert_eq!(
            mask_components(TILT_MASK),
            [true, true, false, true, true, true]
        );
        assert_eq!(
            mask_components(HEADING_MASK),
            [false, false, true, true, true, true]
        );
        assert_eq!(mask_components(FULL_MASK), [true; 6]);
    }

    #[test]
    fn the_column_and_triangle_scalar_updates_agree_to_the_bit() {
        for seed in 0..50 {
            let mut next = values(seed);
            // A covariance-like matrix (positive diagonal), slightly asymmetric as one is after
            // the f32 prediction, with the cross-covariance of one of its columns.
            let mut cov = Covariance::from_fn(|_, _| 1e-3 * next());
            for i in 0..6 {
                cov[(i, i)] = 1e-2 + 1e-3 * next().abs();
            }
            let j = seed as usize % 6;
            let p = Vector6::from(cov.data.0[j]);
            let s = p[j] + 1e-3 * (1.5 + next());
            let innovation = 0.1 * next();
            for mask in [TILT_MASK, HEADING_MASK, FULL_MASK].map(mask_components) {
                let dx0 = Vector6::from_fn(|_, _| 1e-3 * next());
                let (mut c1, mut dx1) = (cov, dx0);
                let (mut c2, mut dx2) = (cov, dx0);
                scalar_update_triangle(&mut c1, &mut dx1, &p, s, innovation, mask);
                scalar_update_columns(&mut c2, &mut dx2, &p, s, innovation, mask);
                let bits = |m: &Covariance| m.map(f32::to_bits);
                assert_eq!(bits(&c1), bits(&c2), "seed {seed}, mask {mask:?}");
                assert_eq!(dx1.map(f32::to_bits), dx2.map(f32::to_bits));
                assert_ne!(bits(&c1), bits(&cov), "the update changed something");
            }
        }
    }
}
