//! Symmetric eigen-decompositions that cannot hang: a non-finite matrix (e.g. from samples of
//! 1e30 µT whose squares overflow f32) is refused and the iterations are capped.
//!
//! [`eigen`] is cyclic Jacobi (the 3×3 of the sphere fits and the 9×9 of the algebraic fit);
//! [`eigen3`] gives its result in nalgebra's types.

/// Sweep cap: cyclic Jacobi converges quadratically, in 5–8 sweeps for these sizes.
const MAX_SWEEPS: usize = 50;
/// An off-diagonal entry below this fraction of both its diagonal entries no longer changes
/// them in f32 (a hundredth of an ulp): it is dropped instead of rotated away.
const NEGLIGIBLE: f32 = f32::EPSILON / 100.0;
/// Beyond this `θ² + 1` overflows f32 or equals `θ²`.
const HUGE_THETA: f32 = 1e18;

/// Eigenvalues and unit eigenvectors of a symmetric `N`×`N` matrix (not sorted).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Eigen<const N: usize> {
    /// `values[k]` belongs to `vectors[k]`.
    pub values: [f32; N],
    /// The eigenvectors, one per entry.
    pub vectors: [[f32; N]; N],
}

impl<const N: usize> Eigen<N> {
    /// Smallest eigenvalue.
    pub fn min(&self) -> f32 {
        self.values.iter().copied().fold(f32::INFINITY, f32::min)
    }

    /// Largest eigenvalue.
    pub fn max(&self) -> f32 {
        self.values
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, f32::max)
    }
}

/// Eigen-decomposition of the symmetric `m` (its upper triangle is read) by cyclic Jacobi
/// rotations, `None` if not finite or not converged.
#[allow(clippy::needless_range_loop)] // a symmetric fill reads a[j][i] and writes a[i][j]
pub(crate) fn eigen<const N: usize>(m: &[[f32; N]; N]) -> Option<Eigen<N>> {
    let mut a = *m;
    for i in 0..N {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
    let mut v = [[0.0f32; N]; N];
    rotate_to_diagonal(&mut a, &mut v, N)?;
    // Row `i` of `v` is component `i` of every eigenvector.
    Some(Eigen {
        values: core::array::from_fn(|k| a[k][k]),
        vectors: core::array::from_fn(|k| core::array::from_fn(|i| v[i][k])),
    })
}

/// Diagonalises the symmetric leading `n`×`n` block of `a` in place (`a` ends as `vᵀ a v`, its
/// diagonal the eigenvalues) and writes the rotations' product into `v`; `None` if not finite
/// or not converged. One copy per buffer size `M`: the 3×3 decompositions (`n` = 3, unrolled)
/// and the algebraic fit's 9×9 buffer, where `n` is the shape's number of parameters, known
/// only at run time (unrolled for 9 it was 4 KB on a Cortex-M4F).
// Indices, not iterators: a rotation reads and writes rows and columns p, q of both matrices.
#[allow(clippy::needless_range_loop)]
#[inline(never)]
pub(crate) fn rotate_to_diagonal<const M: usize>(
    a: &mut [[f32; M]; M],
    v: &mut [[f32; M]; M],
    n: usize,
) -> Option<()> {
    let n = n.min(M);
    for i in 0..n {
        for j in 0..n {
            if !a[i][j].is_finite() {
                return None;
            }
            v[i][j] = if i == j { 1.0 } else { 0.0 };
        }
    }
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p][q];
                let (app, aqq) = (a[p][p], a[q][q]);
                let small = libm::fabsf(apq);
                if small <= NEGLIGIBLE * libm::fabsf(app) && small <= NEGLIGIBLE * libm::fabsf(aqq)
                    || apq == 0.0
                {
                    a[p][q] = 0.0;
                    a[q][p] = 0.0;
                    continue;
                }
                rotated = true;
                // The rotation that zeroes a[p][q]: t = tan φ, the smaller root.
                let theta = (aqq - app) / (2.0 * apq);
                // θ² would overflow: t ≈ 1/(2θ).
                let t = if libm::fabsf(theta) > HUGE_THETA {
                    0.5 / theta
                } else {
                    let root = crate::fpu::sqrt(theta * theta + 1.0);
                    1.0f32.copysign(theta) / (libm::fabsf(theta) + root)
                };
                let c = 1.0 / crate::fpu::sqrt(t * t + 1.0);
                let s = t * c;
                a[p][p] = app - t * apq;
                a[q][q] = aqq + t * apq;
                a[p][q] = 0.0;
                a[q][p] = 0.0;
                for r in 0..n {
                    if r != p && r != q {
                        let (arp, arq) = (a[r][p], a[r][q]);
                        a[r][p] = c * arp - s * arq;
                        a[p][r] = a[r][p];
                        a[r][q] = s * arp + c * arq;
                        a[q][r] = a[r][q];
                    }
                    let (vrp, vrq) = (v[r][p], v[r][q]);
                    v[r][p] = c * vrp - s * vrq;
                    v[r][q] = s * vrp + c * vrq;
                }
            }
        }
        if !rotated {
            return (0..n).all(|k| a[k][k].is_finite()).then_some(());
        }
    }
    None
}

use nalgebra::{Const, Matrix3, SMatrix, SVector, SymmetricEigen};

/// [`eigen`] in nalgebra's types, for the fits written with them. The lower triangle of `m` is
/// read, as nalgebra's `SymmetricEigen` reads it: the scatter matrix is built with `syger`,
/// which fills only that triangle, and the algebraic fit's normal matrix inherits it. The
/// columns of `eigenvectors` are the unit eigenvectors (not sorted). One algorithm for every
/// size where the results allow it: an image links one small routine, not nalgebra's QR
/// decomposition as well (4 KB for the 3×3 on a Cortex-M4F).
#[inline(never)] // one copy per size, not one per caller
fn jacobi<const N: usize>(m: &SMatrix<f32, N, N>) -> Option<SymmetricEigen<f32, Const<N>>> {
    // Every entry is checked, not only the triangle read, as nalgebra's wrapper did.
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let lower = |i: usize, j: usize| m[(i.max(j), i.min(j))];
    let e = eigen::<N>(&core::array::from_fn(|i| {
        core::array::from_fn(|j| lower(i, j))
    }))?;
    Some(SymmetricEigen {
        eigenvectors: SMatrix::from_fn(|i, k| e.vectors[k][i]),
        eigenvalues: SVector::from(e.values),
    })
}

/// Eigen-decomposition of a symmetric 3×3 matrix (its lower triangle is read), `None` if not
/// finite or not converged.
pub(crate) fn eigen3(m: &Matrix3<f32>) -> Option<SymmetricEigen<f32, nalgebra::U3>> {
    jacobi(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_non_finite_matrices() {
        let mut m = Matrix3::<f32>::identity();
        assert!(eigen3(&m).is_some());
        m[(1, 2)] = f32::NAN;
        assert!(eigen3(&m).is_none());
        let mut n = [[0.0f32; 9]; 9];
        n[0][0] = f32::INFINITY;
        assert!(eigen(&n).is_none());
        let mut a = [[1.0f32, 0.5, 0.0], [0.5, 2.0, 0.0], [0.0, 0.0, 3.0]];
        assert!(eigen(&a).is_some());
        a[2][1] = f32::NAN;
        a[1][2] = f32::NAN;
        assert!(eigen(&a).is_none());
    }

    /// `A v = λ v` for every pair, orthonormal vectors, and the eigenvalues of nalgebra's
    /// decomposition, on pseudo-random symmetric matrices of both sizes.
    #[test]
    fn jacobi_decomposes_symmetric_matrices() {
        #[allow(clippy::needless_range_loop)] // a symmetric fill reads a[i][j] and writes a[j][i]
        fn check<const N: usize>(seed: u32, reference: fn(&[[f32; N]; N]) -> [f32; N]) {
            // Uniform in [−0.5, 0.5): half of `symmetric`, exactly.
            let mut rng = crate::test_rng::Lcg::new(seed);
            let mut next = || rng.symmetric() * 0.5;
            let mut a = [[0.0f32; N]; N];
            for i in 0..N {
                for j in i..N {
                    a[i][j] = next() + if i == j { 2.0 * i as f32 } else { 0.0 };
                    a[j][i] = a[i][j];
                }
            }
            let e = eigen(&a).unwrap();
            let scale = e.values.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            for k in 0..N {
                let v = e.vectors[k];
                for i in 0..N {
                    let av: f32 = (0..N).map(|j| a[i][j] * v[j]).sum();
                    assert!(
                        (av - e.values[k] * v[i]).abs() < 1e-5 * scale,
                        "N {N} k {k}"
                    );
                }
                for (l, w) in e.vectors.iter().enumerate() {
                    let dot: f32 = v.iter().zip(w).map(|(a, b)| a * b).sum();
                    let expected = if l == k { 1.0 } else { 0.0 };
                    assert!((dot - expected).abs() < 1e-5, "N {N} k {k} l {l}: {dot}");
                }
            }
            let mut ours = e.values;
            let mut theirs = reference(&a);
            ours.sort_by(f32::total_cmp);
            theirs.sort_by(f32::total_cmp);
            for (o, t) in ours.iter().zip(theirs) {
                assert!((o - t).abs() < 1e-5 * scale, "N {N}: {o} vs {t}");
            }
        }
        for seed in 0..20 {
            check::<3>(seed, |a| {
                let e = SymmetricEigen::new(Matrix3::from_fn(|i, j| a[i][j]));
                core::array::from_fn(|k| e.eigenvalues[k])
            });
            check::<9>(seed, |a| {
                let e = SymmetricEigen::new(SMatrix::<f32, 9, 9>::from_fn(|i, j| a[i][j]));
                core::array::from_fn(|k| e.eigenvalues[k])
            });
        }
    }

    /// The nalgebra-typed wrappers: `M = V Λ Vᵀ` with `V`'s columns the eigenvectors.
    #[test]
    fn wrappers_put_eigenvectors_in_columns() {
        let m = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.25, 0.5, -0.25, 2.0);
        let e = eigen3(&m).unwrap();
        let back =
            e.eigenvectors * Matrix3::from_diagonal(&e.eigenvalues) * e.eigenvectors.transpose();
        assert!((back - m).abs().max() < 1e-5, "{back}");
        for k in 0..3 {
            let v = e.eigenvectors.column(k);
            assert!((m * v - v * e.eigenvalues[k]).abs().max() < 1e-5);
        }
    }
}
