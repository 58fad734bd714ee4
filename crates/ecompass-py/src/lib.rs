//! Python bindings of ecompass: a thin layer over `ecompass-core`. numpy in, numpy out, the loops
//! in Rust with the GIL released. Validation of every array happens in the `arrays` module.
use pyo3::prelude::*;

mod arrays;
mod calibration;
mod compass;
mod fusion;
mod geomagnetic;
mod orientation;
mod params;
mod sim;

/// The native extension module, imported by the `ecompass` Python package.
#[pymodule]
fn _ecompass(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "STANDARD_GRAVITY",
        ecompass_core::conventions::STANDARD_GRAVITY as f64,
    )?;
    m.add_function(wrap_pyfunction!(orientation::heading, m)?)?;
    m.add_function(wrap_pyfunction!(orientation::tilt_heading, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(fusion::estimate_mag_delay, m)?)?;
    m.add_class::<calibration::PyMagCalibration>()?;
    m.add_class::<calibration::PyMagCalibrator>()?;
    m.add_class::<compass::PyECompass>()?;
    m.add_class::<fusion::PyEkf>()?;
    m.add_class::<fusion::PyUkf>()?;
    m.add_class::<geomagnetic::PyMagneticField>()?;
    m.add_function(wrap_pyfunction!(geomagnetic::magnetic_field, m)?)?;
    Ok(())
}
