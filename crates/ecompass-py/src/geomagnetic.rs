//! `ecompass.magnetic_field`: the World Magnetic Model 2025 at a place and time.
use ecompass_core::geomagnetic::{magnetic_field as wmm, GeomagneticField};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The geomagnetic field at one place and time: angles in degrees, intensities in nT.
#[pyclass(name = "MagneticField", module = "ecompass", frozen)]
pub struct PyMagneticField {
    field: GeomagneticField,
}

#[pymethods]
impl PyMagneticField {
    /// Declination, degrees east of true north.
    #[getter]
    fn declination(&self) -> f64 {
        (self.field.declination as f64).to_degrees()
    }
    /// Inclination (dip), degrees, positive down.
    #[getter]
    fn inclination(&self) -> f64 {
        (self.field.inclination as f64).to_degrees()
    }
    /// Total intensity F, nT.
    #[getter]
    fn total_intensity(&self) -> f64 {
        self.field.total_intensity as f64 * 1000.0
    }
    /// Horizontal intensity H, nT.
    #[getter]
    fn horizontal_intensity(&self) -> f64 {
        self.field.horizontal_intensity as f64 * 1000.0
    }
    /// North component X, nT.
    #[getter]
    fn north(&self) -> f64 {
        self.field.north as f64 * 1000.0
    }
    /// East component Y, nT.
    #[getter]
    fn east(&self) -> f64 {
        self.field.east as f64 * 1000.0
    }
    /// Down component Z, nT.
    #[getter]
    fn down(&self) -> f64 {
        self.field.down as f64 * 1000.0
    }
    /// None, "caution" (H < 6000 nT) or "blackout" (H < 2000 nT).
    #[getter]
    fn warning(&self) -> Option<&'static str> {
        self.field.warning.map(|w| w.as_str())
    }

    fn __repr__(&self) -> String {
        format!(
            "MagneticField(declination={:.3}, inclination={:.3}, total_intensity={:.1}, warning={:?})",
            self.declination(),
            self.inclination(),
            self.total_intensity(),
            self.warning()
        )
    }
}

/// The WMM2025 field at geodetic latitude/longitude (degrees), height above the WGS 84
/// ellipsoid (km) and decimal year (e.g. 2026.5).
#[pyfunction]
#[pyo3(signature = (lat_deg, lon_deg, height_km=0.0, year=2026.0))]
pub fn magnetic_field(
    lat_deg: f64,
    lon_deg: f64,
    height_km: f64,
    year: f64,
) -> PyResult<PyMagneticField> {
    wmm(
        lat_deg as f32,
        lon_deg as f32,
        height_km as f32,
        year as f32,
    )
    .map(|field| PyMagneticField { field })
    .map_err(|e| {
        PyValueError::new_err(format!(
            "{e} (lat={lat_deg}, lon={lon_deg}, height_km={height_km}, year={year})"
        ))
    })
}
