//! How the samples' directions dilute the residual noise into the hard-iron offset.
use super::convert::vec_from_na;
use super::eigen::eigen3;
use super::quadric::Ellipsoid;
use super::samples::{SampleSet, Spread};
use glam::Vec3;
use nalgebra::{Matrix3, Matrix4, Vector4};

/// How the samples' directions dilute noise into the hard-iron offset: `√λmax` of the centre
/// block of `(JᵀJ)⁻¹`, with `J` the Jacobian of the sphere's geometric residual `|x − v| − ρ`
/// in `(v, ρ)` at the sphere `sphere`, and the direction of `λmax`. Times the residual σ it is
/// the offset's standard error. Infinite when `JᵀJ` is singular (samples in one plane).
#[inline(never)] // smaller out of line (Cortex-M4F)
pub(super) fn offset_dilution(
    set: &dyn SampleSet,
    spread: &Spread,
    sphere: &Ellipsoid,
) -> (f32, Vec3) {
    let undetermined = (f32::INFINITY, spread.axes[2]);
    let centre = vec_from_na(&sphere.centre);
    let mut normal = Matrix4::<f32>::zeros();
    for i in 0..set.count() {
        let d = spread.normalise(set.sample(i)) - centre;
        let Some(u) = crate::fastmath::try_normalize(d) else {
            continue;
        };
        let j = Vector4::new(u.x, u.y, u.z, 1.0);
        normal += j * j.transpose();
    }
    let Some(inverse) = normal.try_inverse() else {
        return undetermined;
    };
    let block: Matrix3<f32> = inverse.fixed_view::<3, 3>(0, 0).into();
    let Some(eigen) = eigen3(&block) else {
        return undetermined;
    };
    let k = eigen.eigenvalues.imax();
    let lambda = eigen.eigenvalues[k];
    if !(lambda > 0.0) {
        return undetermined;
    }
    let axis = eigen.eigenvectors.column(k);
    (
        crate::fpu::sqrt(lambda),
        Vec3::new(axis[0], axis[1], axis[2]),
    )
}
