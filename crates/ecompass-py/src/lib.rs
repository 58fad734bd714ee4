//! Python bindings of ecompass: a thin layer over `ecompass-core`.
//!
//! **Status:** skeleton. The numpy batch API is tracked in its own issue; this module only
//! exposes the version and the conventions so that the build is exercised end to end.
use pyo3::prelude::*;

/// The native extension module, imported by the `ecompass` Python package.
#[pymodule]
fn _ecompass(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "STANDARD_GRAVITY",
        ecompass_core::conventions::STANDARD_GRAVITY,
    )?;
    Ok(())
}
