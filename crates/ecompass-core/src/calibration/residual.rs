//! The residuals of a sample from an ellipsoid `|W (x − v)| = 1`, with their exact Jacobians:
//! the distance to the surface, which the robust refinement minimises, and the corrected
//! field's length, which its final stage lowers (see [`refine`](super::refine)).
use super::quadric::Shape;
use glam::{Mat3, Vec3};

/// (row, column) of the symmetric parameters w00, w11, w22, w01, w02, w12.
const SYMMETRIC_ENTRY: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Which residual of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Residual {
    /// The first-order geometric distance to the ellipsoid, `(|W d| − 1) / |W n|` with
    /// `d = x − v` and `n = W d / |W d|` (`W n` is the gradient of `|W d|`). An absolute
    /// distance, so noise counts alike in every direction: a fit cannot hide it by shrinking
    /// `W` along a direction the data hardly constrain (a needle-shaped ellipsoid on hemisphere
    /// data), and a larger ellipsoid is not rewarded.
    Distance,
    /// The corrected field's length minus its mean, `ρ (|W d| − 1)` (`ρ` the mean radius):
    /// with `W' = ρ W` (unit determinant) it is `|W' d| − ρ`, the deviation that the spread of
    /// `|B|` after the calibration measures. It weights a sample's misfit by the correction's
    /// gain along the sample's direction, so minimised alone it does hide noise (on hand-held
    /// simulated data it runs away to 250–450 µT ellipsoids); the refinement lowers it only
    /// within a tolerance on the distance's loss.
    Length,
}

/// Geometric-mean radius of the ellipsoid `|W d| = 1` (1/∛det W; 1/√det for the planar shape,
/// whose pinned `w22 = 1`), or `None` if the determinant is not positive.
pub(crate) fn mean_radius(w: &Mat3, shape: Shape) -> Option<f32> {
    let det = w.determinant();
    if !(det > 0.0) || !det.is_finite() {
        return None;
    }
    Some(match shape {
        Shape::Planar => 1.0 / crate::fpu::sqrt(det),
        _ => 1.0 / libm::cbrtf(det),
    })
}

/// The ellipsoid with what every sample's residual needs, formed once per parameter set.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Surface {
    w: Mat3,
    v: Vec3,
    kind: Residual,
    /// Mean radius, normalised units (see [`mean_radius`]).
    rho: f32,
    /// `∂ ln ρ / ∂w` for w00, w11, w22, w01, w02, w12 (the length residual only).
    log_rho_slope: [f32; 6],
}

impl Surface {
    /// `None` if `W`'s determinant is not positive.
    pub(crate) fn new(w: Mat3, v: Vec3, shape: Shape, kind: Residual) -> Option<Self> {
        let rho = mean_radius(&w, shape)?;
        let mut log_rho_slope = [0.0f32; 6];
        if kind == Residual::Length {
            // ρ = det(W)^(−κ), κ = 1/3 (1/2 for the planar shape), so ∂ ln ρ = −κ tr(W⁻¹ ∂W)
            // with ∂W = e_r e_cᵀ + e_c e_rᵀ (once on the diagonal).
            let kappa = if shape == Shape::Planar {
                0.5
            } else {
                1.0 / 3.0
            };
            let inverse = w.inverse();
            for (s, &(r, c)) in log_rho_slope.iter_mut().zip(SYMMETRIC_ENTRY.iter()) {
                let twice = if r == c { 1.0 } else { 2.0 };
                *s = -kappa * twice * inverse.col(c)[r];
            }
        }
        Some(Self {
            w,
            v,
            kind,
            rho,
            log_rho_slope,
        })
    }

    /// Residual of one normalised sample `x` (normalised units: times the data scale for µT),
    /// and, if `jacobian` is given, its exact Jacobian row in the full parameter slots (an
    /// approximate one stalls far from the optimum). `None` for a sample at the centre.
    pub(crate) fn residual(&self, x: Vec3, jacobian: Option<&mut [f32; 9]>) -> Option<f32> {
        match self.kind {
            Residual::Distance => self.distance(x, jacobian),
            Residual::Length => self.length(x, jacobian),
        }
    }

    fn distance(&self, x: Vec3, jacobian: Option<&mut [f32; 9]>) -> Option<f32> {
        let w = &self.w;
        let d = x - self.v;
        let u = *w * d;
        let len = crate::fastmath::length(u);
        if !(len > 1e-12) {
            return None;
        }
        let n = u / len;
        let a = *w * n;
        let g = crate::fastmath::length(a);
        if !(g > 1e-12) {
            return None;
        }
        let f = len - 1.0;
        let Some(j) = jacobian else {
            return Some(f / g);
        };
        // For each parameter θ: with ∂u = ∂W d − W ∂v, ∂f = nᵀ∂u, ∂n = (∂u − n ∂f) / |u|,
        // ∂a = ∂W n + W ∂n, ∂g = aᵀ∂a / g, and ∂r = ∂f / g − f ∂g / g². W is symmetric, so
        // with wa = W a (wa·n = g²) aᵀ∂a = aᵀ∂W n + (waᵀ∂u − g² ∂f) / |u|: a few products per
        // parameter of vectors formed once per sample.
        let wa = *w * a;
        let (g2, inv_len, inv_g) = (g * g, 1.0 / len, 1.0 / g);
        let curvature = f * inv_g * inv_g * inv_g; // f / g³
        let slope = |df: f32, a_da: f32| df * inv_g - curvature * a_da;
        // Centre: ∂u = −W e_k, so ∂f = −a_k and waᵀ∂u = −(W wa)_k.
        let b = *w * wa;
        for k in 0..3 {
            j[k] = slope(-a[k], (g2 * a[k] - b[k]) * inv_len);
        }
        // Entry (r, c) of W: ∂W = e_r e_cᵀ + e_c e_rᵀ (once on the diagonal).
        for (jk, &(r, c)) in j[3..].iter_mut().zip(SYMMETRIC_ENTRY.iter()) {
            let (df, a_dwn, wa_du) = if r == c {
                (n[r] * d[r], a[r] * n[r], wa[r] * d[r])
            } else {
                (
                    n[r] * d[c] + n[c] * d[r],
                    a[r] * n[c] + a[c] * n[r],
                    wa[r] * d[c] + wa[c] * d[r],
                )
            };
            *jk = slope(df, a_dwn + (wa_du - g2 * df) * inv_len);
        }
        Some(f / g)
    }

    fn length(&self, x: Vec3, jacobian: Option<&mut [f32; 9]>) -> Option<f32> {
        let d = x - self.v;
        let u = self.w * d;
        let len = crate::fastmath::length(u);
        if !(len > 1e-12) {
            return None;
        }
        let f = len - 1.0;
        let Some(j) = jacobian else {
            return Some(self.rho * f);
        };
        // ∂r = ρ (∂f + f ∂ln ρ), ∂f = nᵀ∂u with n = u / |u| and ∂u = ∂W d − W ∂v.
        let n = u / len;
        let a = self.w * n;
        for k in 0..3 {
            j[k] = -self.rho * a[k];
        }
        for ((jk, &(r, c)), slope) in j[3..]
            .iter_mut()
            .zip(SYMMETRIC_ENTRY.iter())
            .zip(self.log_rho_slope)
        {
            let df = if r == c {
                n[r] * d[r]
            } else {
                n[r] * d[c] + n[c] * d[r]
            };
            *jk = self.rho * (df + f * slope);
        }
        Some(self.rho * f)
    }
}
