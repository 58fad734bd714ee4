//! The weak isotropic prior on the soft-iron correction: its residual rows and their share of
//! the normal equations.
use super::geometry::{project, span, Params};
use crate::calibration::quadric::Shape;

/// Weight of the soft-iron prior per sample (in squared normalised units).
///
/// A hemisphere of field directions (a device that is never turned upside down) leaves the
/// ellipsoid's extent towards the missing side weakly determined. A weak prior that the
/// correction is isotropic, `P · ‖W − (tr W / 3) I‖²_F` with `P = 1e-4 · n`, keeps the fit from
/// wandering along that direction: on a full sphere its pull is about 1e-4 of the data's (a
/// bias of ~1e-4 in `W`, ≈ 0.005° of heading), while along an undetermined direction it
/// decides.
pub(super) const PRIOR_PER_SAMPLE: f32 = 1e-4;

/// The prior's residuals (see [`PRIOR_PER_SAMPLE`]) and their Jacobian rows in the full
/// parameter slots; none for the planar shape, whose z entries are pinned.
pub(super) fn prior(p: &Params, shape: Shape) -> ([f32; 6], [[f32; 9]; 6]) {
    let mut r = [0.0f32; 6];
    let mut j = [[0.0f32; 9]; 6];
    if shape == Shape::Planar {
        return (r, j);
    }
    let mean = (p.w[0] + p.w[1] + p.w[2]) / 3.0;
    for i in 0..3 {
        r[i] = p.w[i] - mean;
        for k in 0..3 {
            j[i][3 + k] = if i == k { 2.0 / 3.0 } else { -1.0 / 3.0 };
        }
    }
    for i in 3..6 {
        // Off-diagonal entries appear twice in the Frobenius norm.
        r[i] = core::f32::consts::SQRT_2 * p.w[i];
        j[i][3 + i] = core::f32::consts::SQRT_2;
    }
    (r, j)
}

/// Adds the prior's rows (see [`prior`]) at `p`, with weight `weight` each, to the normal
/// equations over the slots `0..span(shape)`: out of line with a rolled loop (the same
/// arithmetic as [`super::accumulate_span`]; its six rows unrolled per shape were 24 call sites,
/// and unrolled per shape as well it was 2.4 KB more on a Cortex-M4F).
#[inline(never)]
pub(super) fn accumulate_prior(
    h: &mut [[f32; 9]; 9],
    g: &mut [f32; 9],
    p: &Params,
    shape: Shape,
    weight: f32,
) {
    let span = span(shape).min(9);
    let (pr, pj) = prior(p, shape);
    for (&r, j) in pr.iter().zip(pj.iter()) {
        let mut j = *j;
        project(shape, &mut j);
        for a in 0..span {
            let wa = weight * j[a];
            if wa == 0.0 {
                continue;
            }
            g[a] += wa * r;
            for b in a..span {
                h[a][b] += wa * j[b];
            }
        }
    }
}
