//! The refinement's model: its parameters, their slots per shape, and the geometric residual
//! of a sample with its exact Jacobian.
use crate::calibration::convert::{mat_from_na, mat_to_na, vec_from_na, vec_to_na};
use crate::calibration::quadric::{Ellipsoid, Shape};
use crate::calibration::samples::Spread;
use glam::{Mat3, Vec3};

/// (row, column) of the symmetric parameters w00, w11, w22, w01, w02, w12.
const SYMMETRIC_ENTRY: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Parameters: centre (3) and the six entries of the symmetric `W`
/// (order w00, w11, w22, w01, w02, w12).
#[derive(Clone, Copy, Debug)]
pub(super) struct Params {
    pub v: Vec3,
    pub w: [f32; 6],
}

impl Params {
    pub fn from_ellipsoid(e: &Ellipsoid) -> Self {
        let w = e.w;
        Self {
            v: vec_from_na(&e.centre),
            w: [
                w[(0, 0)],
                w[(1, 1)],
                w[(2, 2)],
                0.5 * (w[(0, 1)] + w[(1, 0)]),
                0.5 * (w[(0, 2)] + w[(2, 0)]),
                0.5 * (w[(1, 2)] + w[(2, 1)]),
            ],
        }
    }

    pub fn matrix(&self) -> Mat3 {
        let w = &self.w;
        Mat3::from_cols(
            Vec3::new(w[0], w[3], w[4]),
            Vec3::new(w[3], w[1], w[5]),
            Vec3::new(w[4], w[5], w[2]),
        )
    }

    pub fn ellipsoid(&self) -> Ellipsoid {
        Ellipsoid {
            centre: vec_to_na(self.v),
            w: mat_to_na(self.matrix()),
        }
    }

    /// Applies a step in the model's parameter slots (see [`project`]).
    pub fn step(&self, shape: Shape, delta: &[f32; 9]) -> Self {
        let mut p = *self;
        p.v += Vec3::new(delta[0], delta[1], delta[2]);
        match shape {
            Shape::Full => {
                for i in 0..6 {
                    p.w[i] += delta[3 + i];
                }
            }
            Shape::AxisAligned => {
                for i in 0..3 {
                    p.w[i] += delta[3 + i];
                }
            }
            Shape::HardIron => {
                for i in 0..3 {
                    p.w[i] += delta[3];
                }
            }
            Shape::Planar => {
                p.v.z = 0.0;
                p.w[0] += delta[3];
                p.w[1] += delta[4];
                p.w[3] += delta[6];
            }
        }
        p
    }
}

/// Which of the 9 slots a shape uses.
pub(super) fn used(shape: Shape, k: usize) -> bool {
    match shape {
        Shape::Full => true,
        Shape::AxisAligned => k < 6,
        Shape::HardIron => k < 4,
        Shape::Planar => matches!(k, 0 | 1 | 3 | 4 | 6),
    }
}

/// Maps a full Jacobian row (v, w00, w11, w22, w01, w02, w12) onto the shape's slots.
pub(super) fn project(shape: Shape, j: &mut [f32; 9]) {
    match shape {
        Shape::Full => {}
        Shape::AxisAligned => j[6..].fill(0.0),
        Shape::HardIron => {
            j[3] += j[4] + j[5];
            j[4..].fill(0.0);
        }
        Shape::Planar => {
            j[2] = 0.0;
            j[5] = 0.0;
            j[7] = 0.0;
            j[8] = 0.0;
        }
    }
}

/// Geometric-mean radius of the ellipsoid `|W d| = 1` (1/∛det W; 1/√det for the planar shape,
/// whose pinned `w22 = 1`), or `None` if the determinant is not positive.
pub(super) fn mean_radius(w: &Mat3, shape: Shape) -> Option<f32> {
    let det = w.determinant();
    if !(det > 0.0) || !det.is_finite() {
        return None;
    }
    Some(match shape {
        Shape::Planar => 1.0 / crate::fpu::sqrt(det),
        _ => 1.0 / crate::fastmath::cbrt(det),
    })
}

/// Residual of one normalised sample `x` (normalised units: times the data scale for µT), and,
/// if `jacobian` is given, its exact Jacobian row in the full parameter slots. `None` for a
/// sample at the centre.
///
/// The residual is the first-order geometric distance to the ellipsoid,
/// `(|W d| − 1) / |W n|` with `d = x − v` and `n = W d / |W d|` (`W n` is the gradient of
/// `|W d|`). The plain radial residual `|W d| − 1` would measure distance in the stretched
/// space of `W`: a fit could then hide noise by shrinking `W` along a direction the data does
/// not constrain (a needle-shaped ellipsoid on hemisphere data). For a sphere both agree. It is
/// an absolute distance: dividing by the fitted radius would reward ever larger ellipsoids.
/// The Jacobian is exact (an approximate one stalls far from the optimum).
pub(super) fn residual(w: &Mat3, v: Vec3, x: Vec3, jacobian: Option<&mut [f32; 9]>) -> Option<f32> {
    let d = x - v;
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
    // ∂a = ∂W n + W ∂n, ∂g = aᵀ∂a / g, and ∂r = ∂f / g − f ∂g / g². W is symmetric, so with
    // wa = W a (wa·n = g²) aᵀ∂a = aᵀ∂W n + (waᵀ∂u − g² ∂f) / |u|: a few products per parameter
    // of vectors formed once per sample.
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

/// Residual of one raw sample on a normalised ellipsoid (see [`residual`]), normalised units;
/// `None` if the ellipsoid is degenerate or the sample at its centre.
pub(crate) fn sample_residual(
    e: &Ellipsoid,
    shape: Shape,
    spread: &Spread,
    m: Vec3,
) -> Option<f32> {
    let w = mat_from_na(&e.w);
    mean_radius(&w, shape)?;
    residual(&w, vec_from_na(&e.centre), spread.normalise(m), None)
}

/// The slots `0..span` that hold every parameter `shape` uses (see [`project`]).
pub(super) fn span(shape: Shape) -> usize {
    match shape {
        Shape::HardIron => 4,
        Shape::AxisAligned => 6,
        Shape::Planar => 7,
        Shape::Full => 9,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_differences() {
        let p = Params {
            v: Vec3::new(0.1, -0.2, 0.05),
            w: [1.1, 0.9, 1.05, 0.08, -0.05, 0.03],
        };
        let x = Vec3::new(0.7, 0.5, -0.6);
        let mut j = [0.0f32; 9];
        let r0 = residual(&p.matrix(), p.v, x, Some(&mut j)).unwrap();
        let h = 1e-3f32;
        for k in 0..9 {
            let mut delta = [0.0f32; 9];
            delta[k] = h;
            let plus = p.step(Shape::Full, &delta);
            let minus = p.step(Shape::Full, &delta.map(|d| -d));
            let rp = residual(&plus.matrix(), plus.v, x, None).unwrap();
            let rm = residual(&minus.matrix(), minus.v, x, None).unwrap();
            let numeric = (rp - rm) / (2.0 * h);
            assert!(
                (numeric - j[k]).abs() < 2e-3,
                "slot {k}: {numeric} vs {} (r {r0})",
                j[k]
            );
        }
    }
}
