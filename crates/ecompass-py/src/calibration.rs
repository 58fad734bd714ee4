//! `ecompass.calibrate`, `MagCalibration` and `MagCalibrator`: magnetometer hard/soft-iron
//! calibration of whole logs or streamed samples.
use crate::arrays::{finite_vec3_rows, frame, rows_out, vec3_rows};
use crate::params::positive;
use ecompass_core::calibration::{
    calibrate_report, CalibrationError, CalibrationReport, CalibrationSettings,
    MagCalibration as Core, MagCalibrator as CoreCalibrator, MagModel, SettingError, Validity,
    THRESHOLDS,
};
use ecompass_core::conventions::EarthField;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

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

/// The core's `CalibrationSettings` from the keyword arguments: every threshold by its name
/// (see `THRESHOLDS`); an unknown name is a `TypeError` (as for any unknown keyword), a bad
/// value a `ValueError`.
fn settings(
    caller: &str,
    thresholds: Option<&Bound<'_, PyDict>>,
    known_field: Option<(f64, f64)>,
    frame_name: &str,
) -> PyResult<CalibrationSettings> {
    let mut settings = CalibrationSettings::default();
    for (key, value) in thresholds.into_iter().flat_map(|k| k.iter()) {
        let name: String = key.extract()?;
        let number: f64 = value
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{name} must be a number, got {value}")))?;
        settings.set(&name, number).map_err(|e| match e {
            SettingError::UnknownField => PyTypeError::new_err(format!(
                "{caller}() got an unexpected keyword argument '{name}'"
            )),
            e => PyValueError::new_err(format!("{name} {e}, got {number}")),
        })?;
    }
    settings
        .check()
        .map_err(|e| PyValueError::new_err(format!("the field range {e}")))?;
    settings.known_field = match known_field {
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
    settings.frame = frame(frame_name)?;
    Ok(settings)
}

/// The `ValueError` of a refused fit; a failed validity check says how to get the fit anyway.
fn refused(e: CalibrationError) -> PyErr {
    let hint = if e.is_validity_check() {
        " (strict=False returns the fit with this as a warning; the limit is a keyword)"
    } else {
        ""
    };
    PyValueError::new_err(format!("calibration failed: {e}{hint}"))
}

fn validity(strict: bool) -> Validity {
    if strict {
        Validity::Refuse
    } else {
        Validity::Warn
    }
}

/// A magnetometer calibration: `apply(m) = soft_iron @ (m - hard_iron)` maps raw readings (µT)
/// onto a sphere of radius `field_strength` centred at zero. Equality compares the calibration
/// parameters (what `to_bytes` keeps), not the fit's report.
#[pyclass(name = "MagCalibration", module = "ecompass", frozen, eq)]
pub struct PyMagCalibration {
    inner: Core,
    /// The fit's report; `None` for a calibration read with `from_bytes`.
    report: Option<CalibrationReport>,
}

impl PartialEq for PyMagCalibration {
    fn eq(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

impl PyMagCalibration {
    fn from_report(report: CalibrationReport) -> Self {
        Self {
            inner: report.calibration,
            report: Some(report),
        }
    }
}

#[pymethods]
impl PyMagCalibration {
    /// The validity checks this fit failed (only with `strict=False`), each saying what it
    /// means and what to do; empty for a fit that passed them all (or read with `from_bytes`).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.report
            .map(|r| r.warnings.iter().map(|w| w.to_string()).collect())
            .unwrap_or_default()
    }

    /// Fraction of the equal-area regions of field directions the fitted samples covered (for
    /// the planar model: of the turn circle's 30° sectors), or None after `from_bytes`.
    #[getter]
    fn coverage(&self) -> Option<f64> {
        self.report.map(|r| r.coverage as f64)
    }

    /// Smallest over largest principal standard deviation of the fitted samples, or None.
    #[getter]
    fn thickness(&self) -> Option<f64> {
        self.report.map(|r| r.thickness as f64)
    }

    /// Standard error of the hard-iron offset along its worst-determined direction, % of the
    /// field strength (inf for the planar model), or None.
    #[getter]
    fn offset_uncertainty(&self) -> Option<f64> {
        self.report.map(|r| r.offset_uncertainty as f64)
    }

    /// Planar model: the turn axis found in the data, a unit vector in the sensor frame, shape
    /// (3,); None for the 3-D models.
    #[getter]
    fn turn_axis<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        let axis = self.report?.turn_axis?;
        Some(Array1::from(axis.to_array().map(f64::from).to_vec()).into_pyarray(py))
    }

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
            .map(|inner| Self {
                inner,
                report: None,
            })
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
/// "full" or "planar" (turns about one axis, found in the data). `known_field=(intensity µT,
/// inclination deg)` resolves the axial offset of a planar fit. The thresholds are those of the
/// core's `CalibrationSettings` (defaults in `MagCalibrator().settings`). Raises ValueError
/// saying why a fit is refused; `strict=False` returns it instead with its failed checks in
/// `warnings`.
#[pyfunction]
#[pyo3(signature = (mag, model="auto", *, known_field=None, frame="NED", strict=true, **thresholds))]
pub fn calibrate(
    py: Python<'_>,
    mag: &Bound<'_, PyAny>,
    model: &str,
    known_field: Option<(f64, f64)>,
    frame: &str,
    strict: bool,
    thresholds: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyMagCalibration> {
    let model = self::model(model)?;
    let settings = settings("calibrate", thresholds, known_field, frame)?;
    // Non-finite rows are reported by the core with their index.
    let (samples, _) = vec3_rows(mag, "mag")?;
    py.detach(|| calibrate_report(&samples, model, &settings, validity(strict)))
        .map(PyMagCalibration::from_report)
        .map_err(refused)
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
    #[pyo3(signature = (*, known_field=None, frame="NED", **thresholds))]
    fn new(
        known_field: Option<(f64, f64)>,
        frame: &str,
        thresholds: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        Ok(Self {
            inner: CoreCalibrator::new(settings("MagCalibrator", thresholds, known_field, frame)?),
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

    /// Solves on the stored samples (see `calibrate` for `model` and `strict`); raises
    /// ValueError saying why when the data cannot support it.
    #[pyo3(signature = (model="auto", *, strict=true))]
    fn solve(&self, py: Python<'_>, model: &str, strict: bool) -> PyResult<PyMagCalibration> {
        let model = self::model(model)?;
        let inner = &self.inner;
        py.detach(|| inner.solve_report(model, validity(strict)))
            .map(PyMagCalibration::from_report)
            .map_err(refused)
    }

    /// The thresholds in force, by keyword name (every one `calibrate` and the constructor
    /// accept).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.settings();
        let out = PyDict::new(py);
        for t in &THRESHOLDS {
            out.set_item(t.name, f64::from(t.value(s)))?;
        }
        Ok(out)
    }

    /// Residual |B| RMS (µT) of `calibration` on the stored samples.
    fn residual_rms(&self, calibration: &PyMagCalibration) -> f64 {
        self.inner.quality(&calibration.inner).residual_rms as f64
    }
}
