//! Checked keyword parameters of the estimators: a bad value is a `ValueError` that names it,
//! never a silent clamp.
use pyo3::exceptions::PyValueError;
use pyo3::PyResult;

/// A parameter that must be finite and > 0.
pub fn positive(name: &str, value: f64) -> PyResult<f32> {
    let v = value as f32;
    if !(v.is_finite() && v > 0.0) {
        return Err(PyValueError::new_err(format!(
            "{name} must be positive and finite, got {value}"
        )));
    }
    Ok(v)
}

/// A parameter that must be finite.
pub fn finite(name: &str, value: f64) -> PyResult<f32> {
    let v = value as f32;
    if !v.is_finite() {
        return Err(PyValueError::new_err(format!(
            "{name} must be finite, got {value}"
        )));
    }
    Ok(v)
}
