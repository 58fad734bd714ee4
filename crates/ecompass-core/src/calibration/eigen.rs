//! Symmetric eigen-decompositions that cannot hang.
//!
//! nalgebra's `SymmetricEigen::new` iterates until convergence with no limit; a NaN or an
//! infinity in the matrix (e.g. from samples of 1e30 µT whose squares overflow f32) would never
//! converge. These wrappers refuse non-finite matrices and cap the iterations.
use nalgebra::{Matrix3, SMatrix, SymmetricEigen};

/// Iteration cap: the QR sweeps converge in a few dozen for these sizes.
const MAX_ITERATIONS: usize = 500;

/// Eigen-decomposition of a symmetric 3×3 matrix, `None` if not finite or not converged.
pub(crate) fn eigen3(m: &Matrix3<f32>) -> Option<SymmetricEigen<f32, nalgebra::U3>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    SymmetricEigen::try_new(*m, f32::EPSILON, MAX_ITERATIONS)
}

/// Eigen-decomposition of a symmetric 9×9 matrix, `None` if not finite or not converged.
pub(crate) fn eigen9(m: &SMatrix<f32, 9, 9>) -> Option<SymmetricEigen<f32, nalgebra::Const<9>>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    SymmetricEigen::try_new(*m, f32::EPSILON, MAX_ITERATIONS)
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
        let mut n = SMatrix::<f32, 9, 9>::identity();
        n[(0, 0)] = f32::INFINITY;
        assert!(eigen9(&n).is_none());
    }
}
