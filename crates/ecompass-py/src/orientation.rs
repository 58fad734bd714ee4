//! Heading from quaternions and from raw accelerometer + magnetometer samples.
use crate::arrays::{finite_vec3_rows, quat_rows, same_length, scalars_out};
use ecompass_core::conventions::heading_deg;
use ecompass_core::tilt::{tilt_compensated_heading, SampleError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Compass heading of the body x axis, degrees in [0, 360), for quaternions `[w, x, y, z]`
/// rotating body vectors into the earth frame `frame` ("NED" or "ENU").
#[pyfunction]
#[pyo3(signature = (quat, frame="NED"))]
pub fn heading(py: Python<'_>, quat: &Bound<'_, PyAny>, frame: &str) -> PyResult<Py<PyAny>> {
    let frame = crate::arrays::frame(frame)?;
    let (quats, single) = quat_rows(quat, "quat")?;
    let out = py.detach(|| {
        quats
            .iter()
            .map(|q| heading_deg(*q, frame) as f64)
            .collect()
    });
    scalars_out(py, out, single)
}

/// Tilt-compensated magnetic heading, degrees in [0, 360), from specific force `acc` (m/s²)
/// and calibrated field `mag` (µT), both `(N, 3)` in the body frame of `frame`.
#[pyfunction]
#[pyo3(signature = (acc, mag, frame="NED"))]
pub fn tilt_heading(
    py: Python<'_>,
    acc: &Bound<'_, PyAny>,
    mag: &Bound<'_, PyAny>,
    frame: &str,
) -> PyResult<Py<PyAny>> {
    // The vector formulation is the same in both right-handed body frames; still validate.
    let _ = crate::arrays::frame(frame)?;
    let (acc, single_acc) = finite_vec3_rows(acc, "acc")?;
    let (mag, single_mag) = finite_vec3_rows(mag, "mag")?;
    same_length(acc.len(), mag.len(), "acc and mag")?;
    let result: Result<Vec<f64>, (usize, SampleError)> = py.detach(|| {
        acc.iter()
            .zip(&mag)
            .enumerate()
            .map(|(i, (a, m))| {
                tilt_compensated_heading(*a, *m)
                    .map(|h| wrap_360((h as f64).to_degrees()))
                    .map_err(|e| (i, e))
            })
            .collect()
    });
    let out = result.map_err(|(i, e)| {
        PyValueError::new_err(format!(
            "row {i}: no heading: {e} (acc={:?}, mag={:?})",
            acc[i].to_array(),
            mag[i].to_array()
        ))
    })?;
    scalars_out(py, out, single_acc && single_mag)
}

/// Wraps degrees into [0, 360) (rounding can make `rem_euclid` return exactly 360).
fn wrap_360(deg: f64) -> f64 {
    let wrapped = deg.rem_euclid(360.0);
    if wrapped >= 360.0 {
        0.0
    } else {
        // `+ 0.0` turns −0.0 into +0.0.
        wrapped + 0.0
    }
}
