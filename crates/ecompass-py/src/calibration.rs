//! `ecompass.calibrate`, `MagCalibration` and `MagCalibrator`: magnetometer hard/soft-iron
//! calibration of whole logs or streamed samples.
use crate::arrays::{finite_vec3_rows, frame, rows_out, vec3_rows};
use crate::params::positive;
use ecompass_core::calibration::{
    calibrate as core_calibrate, CalibrationSettings, MagCalibration as Core,
    MagCalibrator as CoreCalibrator, MagModel,
};
use ecompass_core::conventions::EarthField;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

fn model(name: &str) -> PyResult<MagModel> {
    Ok(match name.to_ascii_lowercase().as_str() {
        "auto" => MagModel::Auto,
        "hard_iron" => MagModel::HardIron,
        "axis_aligned" => MagModel::AxisAligned,
        "full" => MagModel::Full,
        "planar" => MagModel::Planar,
        _ => {
            return Err(PyValueError::new_err(format!(
                "model must be one of \"auto\", \"hard_iron\", \"axis_aligned\", \"full\", \"planar\"; got {name:?}"
            )))
        }
    })
}

fn model_name(model: MagModel) -> &'static str {
    match model {
        MagModel::Auto => "auto",
        MagModel::HardIron => "hard_iron",
        MagModel::AxisAligned => "axis_aligned",
        MagModel::Full => "full",
        MagModel::Planar => "planar",
    }
}

/// Settings from the keyword arguments shared by `calibrate` and `MagCalibrator`.
fn settings(
    min_field_strength: f64,
    max_field_strength: f64,
    known_field: Option<(f64, f64)>,
    frame_name: &str,
) -> PyResult<CalibrationSettings> {
    let min = positive("min_field_strength", min_field_strength)?;
    let max = positive("max_field_strength", max_field_strength)?;
    if min >= max {
        return Err(PyValueError::new_err(format!(
            "min_field_strength ({min}) must be below max_field_strength ({max})"
        )));
    }
    let known_field = match known_field {
        None => None,
        Some((intensity, inclination)) => {
            if !(inclination.is_finite() && inclination.abs() <= 90.0) {
                return Err(PyValueError::new_err(format!(
                    "known_field inclination must be within ±90°, got {inclination}"
                )));
            }
            Some(EarthField::from_degrees(
                positive("known_field intensity", intensity)?,
                inclination as f32,
                0.0,
            ))
        }
    };
    Ok(CalibrationSettings {
        min_field_strength: min,
        max_field_strength: max,
        known_field,
        frame: frame(frame_name)?,
        ..CalibrationSettings::default()
    })
}

/// A magnetometer calibration: `apply(m) = soft_iron @ (m - hard_iron)` maps raw readings (µT)
/// onto a sphere of radius `field_strength` centred at zero.
#[pyclass(name = "MagCalibration", module = "ecompass", frozen, eq)]
#[derive(PartialEq)]
pub struct PyMagCalibration {
    inner: Core,
}

#[pymethods]
impl PyMagCalibration {
    /// Hard-iron offset v, µT, shape (3,).
    #[getter]
    fn hard_iron<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.inner.hard_iron.to_array().map(f64::from).to_vec()).into_pyarray(py)
    }

    /// Symmetric soft-iron correction W, shape (3, 3), rows as written.
    #[getter]
    fn soft_iron<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let rows = self
            .inner
            .soft_iron
            .transpose()
            .to_cols_array()
            .map(f64::from);
        Array2::from_shape_vec((3, 3), rows.to_vec())
            .expect("3×3")
            .into_pyarray(py)
    }

    /// Field strength B, µT.
    #[getter]
    fn field_strength(&self) -> f64 {
        self.inner.field_strength as f64
    }

    /// RMS geometric fit error, percent of the field strength.
    #[getter]
    fn fit_error(&self) -> f64 {
        self.inner.fit_error as f64
    }

    /// The model fitted: "hard_iron", "axis_aligned", "full" or "planar".
    #[getter]
    fn model(&self) -> &'static str {
        model_name(self.inner.model)
    }

    /// Calibrated field, µT: `(N, 3)` → `(N, 3)`, `(3,)` → `(3,)`.
    fn apply(&self, py: Python<'_>, mag: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let (mag, single) = finite_vec3_rows(mag, "mag")?;
        let inner = self.inner;
        let out: Vec<[f64; 3]> = py.detach(|| {
            mag.iter()
                .map(|m| inner.apply(*m).to_array().map(f64::from))
                .collect()
        });
        rows_out(py, out, single)
    }

    /// The fixed-size flash/EEPROM record (version, model, parameters, CRC-32).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_bytes())
    }

    /// Parses a record written by `to_bytes` (or by the firmware); a truncated, corrupted or
    /// wrong-version record raises ValueError.
    #[staticmethod]
    fn from_bytes(data: &Bound<'_, PyAny>) -> PyResult<Self> {
        let bytes: Vec<u8> = data
            .extract()
            .map_err(|_| PyTypeError::new_err("from_bytes expects bytes (or bytearray)"))?;
        Core::from_bytes(&bytes)
            .map(|inner| Self { inner })
            .map_err(|e| PyValueError::new_err(format!("not a valid calibration record: {e}")))
    }

    fn __repr__(&self) -> String {
        let v = self.inner.hard_iron;
        format!(
            "MagCalibration(model={:?}, hard_iron=[{:.2}, {:.2}, {:.2}], field_strength={:.2}, fit_error={:.2}%)",
            self.model(),
            v.x,
            v.y,
            v.z,
            self.inner.field_strength,
            self.inner.fit_error
        )
    }
}

/// Fits a calibration to magnetometer samples `mag` (N, 3), µT. `model`: "auto" (the simplest
/// model the data supports that is not significantly worse), "hard_iron", "axis_aligned",
/// "full" or "planar" (level rotations only). `known_field=(intensity µT, inclination deg)`
/// resolves the vertical offset of a planar fit. Raises ValueError saying why a fit is refused.
#[pyfunction]
#[pyo3(signature = (mag, model="auto", *, min_field_strength=15.0, max_field_strength=100.0, known_field=None, frame="NED"))]
pub fn calibrate(
    py: Python<'_>,
    mag: &Bound<'_, PyAny>,
    model: &str,
    min_field_strength: f64,
    max_field_strength: f64,
    known_field: Option<(f64, f64)>,
    frame: &str,
) -> PyResult<PyMagCalibration> {
    let model = self::model(model)?;
    let settings = settings(min_field_strength, max_field_strength, known_field, frame)?;
    // Non-finite rows are reported by the core with their index.
    let (samples, _) = vec3_rows(mag, "mag")?;
    py.detach(|| core_calibrate(&samples, model, &settings))
        .map(|inner| PyMagCalibration { inner })
        .map_err(|e| PyValueError::new_err(format!("calibration failed: {e}")))
}

/// The streaming calibrator of the firmware (fixed 4 KiB store with uniform coverage of the
/// sphere of directions): add samples as they come, watch `coverage` and `gaps`, then `solve`.
#[pyclass(name = "MagCalibrator", module = "ecompass")]
pub struct PyMagCalibrator {
    inner: CoreCalibrator,
}

#[pymethods]
impl PyMagCalibrator {
    #[new]
    #[pyo3(signature = (*, min_field_strength=15.0, max_field_strength=100.0, known_field=None, frame="NED"))]
    fn new(
        min_field_strength: f64,
        max_field_strength: f64,
        known_field: Option<(f64, f64)>,
        frame: &str,
    ) -> PyResult<Self> {
        Ok(Self {
            inner: CoreCalibrator::new(settings(
                min_field_strength,
                max_field_strength,
                known_field,
                frame,
            )?),
        })
    }

    /// Adds samples `(N, 3)` or one `(3,)`, µT. If any row is rejected (not finite, or beyond
    /// the store's ±2047 µT), ValueError names it and none of the rows is added.
    fn add(&mut self, py: Python<'_>, mag: &Bound<'_, PyAny>) -> PyResult<()> {
        let (rows, _) = vec3_rows(mag, "mag")?;
        let mut next = self.inner.clone();
        py.detach(|| {
            for (i, m) in rows.iter().enumerate() {
                next.add(*m).map_err(|e| (i, e))?;
            }
            Ok(())
        })
        .map_err(|(i, e)| PyValueError::new_err(format!("mag row {i} rejected: {e}")))?;
        self.inner = next;
        Ok(())
    }

    /// Fraction of the equal-area regions of the sphere of field directions covered, 0..1.
    #[getter]
    fn coverage(&self) -> f64 {
        self.inner.coverage() as f64
    }

    /// What a user should still do, e.g. ["tilt nose down", ...]; empty when every body axis
    /// has been pointed along the field.
    #[getter]
    fn gaps(&self) -> Vec<&'static str> {
        let frame = self.inner.settings().frame;
        self.inner
            .gaps()
            .iter()
            .map(|axis| axis.hint(frame))
            .collect()
    }

    /// Number of samples held in the store.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Solves on the stored samples (see `calibrate` for `model`); raises ValueError saying why
    /// when the data cannot support it.
    #[pyo3(signature = (model="auto"))]
    fn solve(&self, py: Python<'_>, model: &str) -> PyResult<PyMagCalibration> {
        let model = self::model(model)?;
        let inner = &self.inner;
        py.detach(|| inner.solve(model))
            .map(|inner| PyMagCalibration { inner })
            .map_err(|e| PyValueError::new_err(format!("calibration failed: {e}")))
    }

    /// Residual |B| RMS (µT) of `calibration` on the stored samples.
    fn residual_rms(&self, calibration: &PyMagCalibration) -> f64 {
        self.inner.quality(&calibration.inner).residual_rms as f64
    }
}
