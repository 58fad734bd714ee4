//! The one place where the public glam types meet nalgebra's, inside the calibration.
use glam::{Mat3, Vec3};
use nalgebra::{Matrix3, Vector3};

/// glam → nalgebra vector.
pub(crate) fn vec_to_na(v: Vec3) -> Vector3<f32> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra → glam vector.
pub(crate) fn vec_from_na(v: &Vector3<f32>) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// glam → nalgebra matrix (both column-major).
pub(crate) fn mat_to_na(m: Mat3) -> Matrix3<f32> {
    Matrix3::from_column_slice(&m.to_cols_array())
}

/// nalgebra → glam matrix.
pub(crate) fn mat_from_na(m: &Matrix3<f32>) -> Mat3 {
    let mut cols = [0.0f32; 9];
    cols.copy_from_slice(m.as_slice());
    Mat3::from_cols_array(&cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_keep_rows_and_columns() {
        let m = Mat3::from_cols(
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(4.0, 5.0, 6.0),
            Vec3::new(7.0, 8.0, 9.0),
        );
        let n = mat_to_na(m);
        // glam's y_axis is column 1: n[(row 0, col 1)] = 4.
        assert_eq!(n[(0, 1)], 4.0);
        assert_eq!(mat_from_na(&n), m);
        let v = Vec3::new(1.0, -2.0, 3.5);
        assert_eq!(vec_from_na(&vec_to_na(v)), v);
        assert_eq!(vec_from_na(&(n * vec_to_na(v))), m * v);
    }
}
