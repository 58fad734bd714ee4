//! Algebraic least-squares fit of the general quadric (DESIGN.md §1, corrected).
//!
//! The quadric `a x² + b y² + c z² + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0` has the
//! matrix `A = [[a, h, g], [h, b, f], [g, f, c]]`. With the trace constraint `a + b + c = 3`
//! (which excludes the trivial zero solution and is exact for a sphere), the remaining 9
//! coefficients are linear least squares on the design row
//! `[x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]`. One 10×10 scatter matrix `M = Σ rowᵀ·row` serves
//! all models: each model is an affine map `coefficients = c₀ + T·u` (`T` 10×9, unused columns
//! zero), and `u` solves `(TᵀMT) u = −TᵀM c₀`.
//!
//! From the coefficients: centre `v = −A⁻¹ [p, q, r]`, `k = vᵀAv − d`, and the quadric is
//! `(x − v)ᵀ (A/k) (x − v) = 1`, so `W = (A/k)^½` (symmetric square root by eigen-decomposition)
//! maps it onto the unit sphere. It is an ellipsoid only if all three eigenvalues of `A` are
//! positive and `k > 0`; the determinant alone would accept a two-sheet hyperboloid.
use super::eigen::{eigen3, eigen9};
use super::samples::{SampleSet, Spread};
use super::CalibrationError;
use glam::Vec3;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// The shapes of correction the fits know (the public models map onto them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Shape {
    /// Sphere: offset and one scale (4 parameters).
    HardIron,
    /// Ellipsoid with axes along the sensor axes (offset + 3 scales).
    AxisAligned,
    /// General ellipsoid (offset + symmetric 3×3).
    Full,
    /// Ellipse in the x–y plane (z ignored).
    Planar,
}

impl Shape {
    /// Free parameters of the geometric fit (offset and correction, the radius fixed at 1).
    pub fn parameters(self) -> usize {
        match self {
            Shape::HardIron => 4,
            Shape::AxisAligned => 6,
            Shape::Full => 9,
            Shape::Planar => 5,
        }
    }
}

/// An ellipsoid `|w (x − centre)| = 1` in normalised coordinates; `w` symmetric positive
/// definite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ellipsoid {
    pub centre: Vector3<f32>,
    pub w: Matrix3<f32>,
}

/// The quadric's terms at a normalised sample `x`: `[x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]`.
#[inline]
fn quadric_row(x: Vec3) -> SVector<f32, 10> {
    SVector::<f32, 10>::from([
        x.x * x.x,
        x.y * x.y,
        x.z * x.z,
        2.0 * x.y * x.z,
        2.0 * x.x * x.z,
        2.0 * x.x * x.y,
        2.0 * x.x,
        2.0 * x.y,
        2.0 * x.z,
        1.0,
    ])
}

/// The 10×10 scatter matrix of the normalised samples, divided by their number.
pub(crate) fn scatter<S: SampleSet + ?Sized>(set: &S, spread: &Spread) -> SMatrix<f32, 10, 10> {
    let mut m = SMatrix::<f32, 10, 10>::zeros();
    let n = set.count();
    for i in 0..n {
        let row = quadric_row(spread.normalise(set.sample(i)));
        m.syger(1.0, &row, &row, 1.0);
    }
    // `syger` writes the lower triangle only; the fit multiplies by the whole matrix.
    m.fill_upper_triangle_with_lower_triangle();
    m / n.max(1) as f32
}

/// Column `k` of `T` for `shape`, or `None` if the parameter is not used.
fn basis(shape: Shape, k: usize) -> Option<SVector<f32, 10>> {
    let mut t = SVector::<f32, 10>::zeros();
    let used = match (shape, k) {
        // α: a = 1 + α, c = 1 − α − β (3-D); a = 1 + α, b = 1 − α (planar)
        (Shape::Full | Shape::AxisAligned, 0) => {
            t[0] = 1.0;
            t[2] = -1.0;
            true
        }
        (Shape::Planar, 0) => {
            t[0] = 1.0;
            t[1] = -1.0;
            true
        }
        // β: b = 1 + β
        (Shape::Full | Shape::AxisAligned, 1) => {
            t[1] = 1.0;
            t[2] = -1.0;
            true
        }
        // f, g (z cross terms): full only
        (Shape::Full, 2 | 3) => {
            t[k + 1] = 1.0;
            true
        }
        // h (xy): full and planar
        (Shape::Full | Shape::Planar, 4) => {
            t[5] = 1.0;
            true
        }
        // p, q, d: every shape; r: all but planar
        (_, 5 | 6 | 8) => {
            t[k + 1] = 1.0;
            true
        }
        (Shape::HardIron | Shape::AxisAligned | Shape::Full, 7) => {
            t[8] = 1.0;
            true
        }
        _ => false,
    };
    used.then_some(t)
}

/// Smallest eigenvalue ratio the normal matrix may have (f32 keeps about 7 digits).
const MIN_CONDITION: f32 = 1e-6;

/// The algebraic fit of `shape` from the scatter matrix `m` of normalised samples.
pub(crate) fn algebraic_fit(
    m: &SMatrix<f32, 10, 10>,
    shape: Shape,
) -> Result<Ellipsoid, CalibrationError> {
    let mut c0 = SVector::<f32, 10>::zeros();
    c0[0] = 1.0;
    c0[1] = 1.0;
    c0[2] = 1.0;
    let mut t = SMatrix::<f32, 10, 9>::zeros();
    let mut used = [false; 9];
    for (k, u) in used.iter_mut().enumerate() {
        if let Some(col) = basis(shape, k) {
            t.set_column(k, &col);
            *u = true;
        }
    }
    let mt = m * t;
    let mut normal: SMatrix<f32, 9, 9> = t.transpose() * mt;
    let rhs: SVector<f32, 9> = -(t.transpose() * (m * c0));
    for (k, &u) in used.iter().enumerate() {
        if !u {
            normal[(k, k)] = 1.0;
        }
    }
    let eigen = eigen9(&normal).ok_or(CalibrationError::Singular)?;
    let (lo, hi) = eigen
        .eigenvalues
        .iter()
        .fold((f32::INFINITY, 0.0f32), |(lo, hi), &e| {
            (lo.min(e), hi.max(e.abs()))
        });
    if !(lo > MIN_CONDITION * hi) {
        return Err(CalibrationError::Singular);
    }
    let u = eigen.eigenvectors.transpose() * rhs;
    let u = eigen.eigenvectors * u.component_div(&eigen.eigenvalues);
    let coef = c0 + t * u;
    if !coef.iter().all(|c| c.is_finite()) {
        return Err(CalibrationError::Singular);
    }
    let (a, b, c, f, g, h) = (coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]);
    let linear = Vector3::new(coef[6], coef[7], coef[8]);
    let d = coef[9];
    let a0 = Matrix3::new(a, h, g, h, b, f, g, f, c);
    ellipsoid_from_quadric(&a0, &linear, d)
}

/// Centre and unit-sphere map of the quadric `xᵀA x + 2 linearᵀx + d = 0`.
pub(crate) fn ellipsoid_from_quadric(
    a: &Matrix3<f32>,
    linear: &Vector3<f32>,
    d: f32,
) -> Result<Ellipsoid, CalibrationError> {
    let eigen = eigen3(a).ok_or(CalibrationError::NotAnEllipsoid)?;
    let max = eigen.eigenvalues.max();
    if !(eigen.eigenvalues.min() > MIN_CONDITION * max) {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    let q = eigen.eigenvectors;
    let inv = q * Matrix3::from_diagonal(&eigen.eigenvalues.map(|e| 1.0 / e)) * q.transpose();
    let centre = -(inv * linear);
    let k = (centre.transpose() * a * centre)[0] - d;
    if !(k > 0.0) || !k.is_finite() {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    let w = q
        * Matrix3::from_diagonal(&eigen.eigenvalues.map(|e| crate::fpu::sqrt(e / k)))
        * q.transpose();
    Ok(Ellipsoid { centre, w })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::samples::spread;

    /// The scatter matrix is the whole `Σ r rᵀ / n`, both triangles (the fit multiplies by it).
    #[test]
    fn the_scatter_matrix_is_the_full_symmetric_sum() {
        let samples: [Vec3; 200] = core::array::from_fn(|k| {
            let (a, b) = (k as f32 * 0.37, k as f32 * 0.91);
            Vec3::new(
                12.0 + 40.0 * a.cos() * b.cos(),
                -7.0 + 35.0 * a.sin() * b.cos(),
                30.0 + 45.0 * b.sin(),
            )
        });
        let sp = spread(samples.as_slice()).unwrap();
        let m = scatter(samples.as_slice(), &sp);
        let mut full = SMatrix::<f32, 10, 10>::zeros();
        for s in &samples {
            let r = quadric_row(sp.normalise(*s));
            full += r * r.transpose();
        }
        full /= samples.len() as f32;
        assert_eq!(m, m.transpose());
        for (got, want) in m.iter().zip(full.iter()) {
            assert!(
                (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
                "{got} vs {want}"
            );
        }
    }
}
