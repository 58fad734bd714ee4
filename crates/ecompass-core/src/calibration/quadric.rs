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
use super::convert::vec_from_na;
use super::eigen::{eigen3, rotate_to_diagonal};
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
pub(crate) fn scatter(set: &dyn SampleSet, spread: &Spread) -> SMatrix<f32, 10, 10> {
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

/// One column of `T`: up to two `(row, coefficient)` terms (a lone term has a zero partner).
type Column = [(usize, f32); 2];

/// Column `k` of `T` for `shape`, or `None` if the parameter is not used.
fn basis(shape: Shape, k: usize) -> Option<Column> {
    let single = |row: usize| Some([(row, 1.0), (row, 0.0)]);
    match (shape, k) {
        // α: a = 1 + α, c = 1 − α − β (3-D); a = 1 + α, b = 1 − α (planar)
        (Shape::Full | Shape::AxisAligned, 0) => Some([(0, 1.0), (2, -1.0)]),
        (Shape::Planar, 0) => Some([(0, 1.0), (1, -1.0)]),
        // β: b = 1 + β
        (Shape::Full | Shape::AxisAligned, 1) => Some([(1, 1.0), (2, -1.0)]),
        // f, g (z cross terms): full only
        (Shape::Full, 2 | 3) => single(k + 1),
        // h (xy): full and planar
        (Shape::Full | Shape::Planar, 4) => single(5),
        // p, q, d: every shape; r: all but planar
        (_, 5 | 6 | 8) => single(k + 1),
        (Shape::HardIron | Shape::AxisAligned | Shape::Full, 7) => single(8),
        _ => None,
    }
}

/// Smallest eigenvalue ratio the normal matrix may have (f32 keeps about 7 digits).
const MIN_CONDITION: f32 = 1e-6;
/// Steps of iterative refinement of the normal equations' solution, each with its residual in
/// f64: the condition number is below 10⁶ (see [`MIN_CONDITION`]), so two steps reach f32
/// accuracy whatever the rounding of the decomposition.
const REFINEMENT_STEPS: usize = 2;

type Square9 = [[f32; 9]; 9];

/// Adds `N⁻¹ b` to `x` (the leading `n` entries), from the eigen-decomposition of `N`
/// (eigenvalues `values`, the eigenvectors the columns of `v`): `Σ_k v_k (v_k · b) / λ_k`.
#[allow(clippy::needless_range_loop)] // column k of v is read across its rows
#[inline(never)] // one copy for the solve and its refinement steps
fn add_solution(v: &Square9, values: &[f32; 9], b: &[f32; 9], x: &mut [f32; 9], n: usize) {
    let n = n.min(9);
    for k in 0..n {
        let mut c = 0.0f32;
        for i in 0..n {
            c += v[i][k] * b[i];
        }
        let c = c / values[k];
        for i in 0..n {
            x[i] += c * v[i][k];
        }
    }
}

/// `b − N u` (the leading `n` entries), the products and the difference in f64 (rounded to
/// f32 at the end).
#[inline(never)]
fn residual(normal: &Square9, b: &[f32; 9], u: &[f32; 9], n: usize) -> [f32; 9] {
    let n = n.min(9);
    let mut r = [0.0f32; 9];
    for k in 0..n {
        let nu = (0..n).fold(0.0f64, |acc, l| {
            acc + f64::from(normal[k][l]) * f64::from(u[l])
        });
        r[k] = (f64::from(b[k]) - nu) as f32;
    }
    r
}

/// The normal equations `TᵀMT u = −TᵀM c₀` (`c₀ = (1, 1, 1, 0, …)`) over the `n` used
/// columns of `T` (`columns[..n]`).
#[inline(never)]
fn normal_equations(
    m: &SMatrix<f32, 10, 10>,
    columns: &[Column; 9],
    n: usize,
) -> (Square9, [f32; 9]) {
    let n = n.min(9);
    let mut normal = [[0.0f32; 9]; 9];
    let mut rhs = [0.0f32; 9];
    for k in 0..n {
        let t = &columns[k];
        let mc0 = |r: usize| m[(r, 0)] + m[(r, 1)] + m[(r, 2)];
        rhs[k] = -(t[0].1 * mc0(t[0].0) + t[1].1 * mc0(t[1].0));
        for l in k..n {
            // tᵀ (M s) for columns t, s of T.
            let s = &columns[l];
            let ms = |r: usize| s[0].1 * m[(r, s[0].0)] + s[1].1 * m[(r, s[1].0)];
            normal[k][l] = t[0].1 * ms(t[0].0) + t[1].1 * ms(t[1].0);
            normal[l][k] = normal[k][l];
        }
    }
    (normal, rhs)
}

/// The algebraic fit of `shape` from the scatter matrix `m` of normalised samples.
///
/// The normal equations over the shape's parameters are solved by the calibration's Jacobi
/// eigen-decomposition (its eigenvalues give the condition test), then refined with residuals
/// in f64, so that the start of the geometric fit does not depend on the decomposition's
/// rounding on barely three-dimensional data, where the system is ill-conditioned.
pub(crate) fn algebraic_fit(
    m: &SMatrix<f32, 10, 10>,
    shape: Shape,
) -> Result<Ellipsoid, CalibrationError> {
    // The used columns of `T`, in slot order.
    let mut columns = [[(0usize, 0.0f32); 2]; 9];
    let mut n = 0;
    for t in (0..9).filter_map(|k| basis(shape, k)) {
        columns[n] = t;
        n += 1;
    }
    let (normal, rhs) = normal_equations(m, &columns, n);
    let mut diagonal = normal;
    let mut v = [[0.0f32; 9]; 9];
    rotate_to_diagonal(&mut diagonal, &mut v, n).ok_or(CalibrationError::Singular)?;
    let values: [f32; 9] = core::array::from_fn(|k| diagonal[k][k]);
    // An unused parameter counts as an eigenvalue 1 (its row of the full 9×9 system).
    let start = if n < 9 {
        (1.0, 1.0)
    } else {
        (f32::INFINITY, 0.0f32)
    };
    let (lo, hi) = values[..n]
        .iter()
        .fold(start, |(lo, hi), &e| (lo.min(e), hi.max(libm::fabsf(e))));
    if !(lo > MIN_CONDITION * hi) {
        return Err(CalibrationError::Singular);
    }
    let mut u = [0.0f32; 9];
    add_solution(&v, &values, &rhs, &mut u, n);
    for _ in 0..REFINEMENT_STEPS {
        let r = residual(&normal, &rhs, &u, n);
        add_solution(&v, &values, &r, &mut u, n);
    }
    let mut coef = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0f32];
    for (column, u) in columns.iter().zip(u).take(n) {
        for &(row, c) in column {
            coef[row] += c * u;
        }
    }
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

/// Converts a normalised ellipsoid into the physical calibration with `det(W) = 1`.
pub(crate) fn to_physical(
    e: &Ellipsoid,
    spread: &Spread,
) -> Result<(Vec3, nalgebra::Matrix3<f32>, f32), CalibrationError> {
    let eigen = eigen3(&e.w).ok_or(CalibrationError::Singular)?;
    if !(eigen.eigenvalues.min() > 0.0) {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    let det = eigen.eigenvalues.product();
    let cube_root = crate::fastmath::cbrt(det);
    let hard_iron = spread.centroid + vec_from_na(&e.centre) * spread.scale;
    let w = e.w / cube_root;
    let field_strength = spread.scale / cube_root;
    Ok((hard_iron, w, field_strength))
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
        let sp = spread(&samples.as_slice()).unwrap();
        let m = scatter(&samples.as_slice(), &sp);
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
