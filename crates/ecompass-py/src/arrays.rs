//! The numpy boundary: every array that enters or leaves the module passes through here, so
//! validation and its error messages are written once.
use ecompass_core::conventions::Frame;
use glam::{Quat, Vec3};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Converts any array-like to a float64 numpy array (no copy when it already is one).
fn as_float64<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(array) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(array.clone());
    }
    if obj.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of numbers, got None"
        )));
    }
    let numpy = obj.py().import("numpy")?;
    // Look at the dtype first: numpy would silently turn booleans into 0/1, drop the imaginary
    // part of complex numbers and parse numeric strings.
    let array = numpy.call_method1("asarray", (obj,)).map_err(|err| {
        PyTypeError::new_err(format!("{name}: expected an array of numbers: {err}"))
    })?;
    let dtype = array.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    let what = match kind.as_str() {
        "f" | "i" | "u" => None,
        "b" => Some("booleans"),
        "c" => Some("complex numbers"),
        "U" | "S" => Some("strings"),
        "O" => Some("Python objects (None, mixed types or ragged rows?)"),
        _ => Some("values of another kind"),
    };
    if let Some(what) = what {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of numbers (real), got {what} (dtype {})",
            dtype.str()?
        )));
    }
    let converted = numpy
        .call_method1("asarray", (array, "float64"))
        .map_err(|err| {
            PyTypeError::new_err(format!("{name}: expected an array of numbers: {err}"))
        })?;
    converted
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: could not be converted to float64")))
}

/// The float64 rows of an `(N, W)` array (or the one row of a `(W,)` array), read in place
/// when the buffer is contiguous (the usual case), gathered once otherwise.
pub struct Rows<'py, const W: usize> {
    /// Keeps the numpy buffer borrowed (read-only) while `flat` may point into it.
    array: numpy::PyReadonlyArrayDyn<'py, f64>,
    gathered: Option<Vec<f64>>,
    /// Whether the input was one `(W,)` row.
    pub single: bool,
}

impl<const W: usize> Rows<'_, W> {
    /// The rows (no copy for contiguous input).
    pub fn as_rows(&self) -> &[[f64; W]] {
        let flat: &[f64] = match &self.gathered {
            Some(gathered) => gathered,
            // In C order: checked when the rows were taken.
            None => self.array.as_slice().unwrap_or_default(),
        };
        flat.as_chunks::<W>().0
    }
}

/// The rows of `obj` (any array-like of real numbers) as float64, with the shape checked.
pub fn rows<'py, const W: usize>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Rows<'py, W>> {
    let array = as_float64(obj, name)?.readonly();
    let view = array.as_array();
    let shape = view.shape().to_vec();
    let single = match shape.as_slice() {
        [w] if *w == W => true,
        [_, w] if *w == W => false,
        _ => {
            return Err(PyValueError::new_err(format!(
                "{name} must have shape (N, {W}) or ({W},), got {shape:?}"
            )))
        }
    };
    // In place only where numpy's flat buffer is the rows in order (C order: both agree).
    let in_place = view.as_slice().is_some() && array.as_slice().is_ok();
    let gathered = (!in_place).then(|| view.iter().copied().collect::<Vec<f64>>());
    Ok(Rows {
        array,
        gathered,
        single,
    })
}

/// Each row of an `(N, W)` array (or the one row of a `(W,)` array: `single` = true) mapped by
/// `f`, in one pass over the numpy buffer.
fn map_rows<const W: usize, T>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    f: impl FnMut(&[f64; W]) -> T,
) -> PyResult<(Vec<T>, bool)> {
    let rows = rows::<W>(obj, name)?;
    Ok((rows.as_rows().iter().map(f).collect(), rows.single))
}

/// A row of 3 float64 as an f32 `Vec3` (values beyond the f32 range become infinite; the
/// estimators reject them with the row).
#[inline]
fn vec3(r: &[f64; 3]) -> Vec3 {
    Vec3::new(r[0] as f32, r[1] as f32, r[2] as f32)
}

/// Rows of 3-vectors as f32 `Vec3` (values beyond the f32 range become infinite; the estimators
/// reject them with the row).
pub fn vec3_rows(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<Vec3>, bool)> {
    map_rows::<3, _>(obj, name, vec3)
}

/// Like [`vec3_rows`] but every value must be finite in f32.
pub fn finite_vec3_rows(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<Vec3>, bool)> {
    let (rows, single) = vec3_rows(obj, name)?;
    if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: row {i} is not finite (NaN, inf, or beyond the f32 range): {:?}",
            rows[i].to_array()
        )));
    }
    Ok((rows, single))
}

/// Quaternions from `[w, x, y, z]` rows, as given (the core's angle formulas are scale-invariant);
/// rows that are zero or not finite are rejected.
pub fn quat_rows(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<Quat>, bool)> {
    let (rows, single) = map_rows::<4, _>(obj, name, |r| *r)?;
    let mut out = Vec::with_capacity(rows.len());
    for (i, [w, x, y, z]) in rows.into_iter().enumerate() {
        let q = Quat::from_xyzw(x as f32, y as f32, z as f32, w as f32);
        let norm = q.length();
        if !(norm.is_finite() && norm > 1e-6) {
            return Err(PyValueError::new_err(format!(
                "{name}: row {i} is not a usable quaternion [w, x, y, z] = {:?}",
                [w, x, y, z]
            )));
        }
        out.push(q);
    }
    Ok((out, single))
}

/// Checks that two inputs have the same number of rows.
pub fn same_length(a: usize, b: usize, names: &str) -> PyResult<()> {
    if a != b {
        return Err(PyValueError::new_err(format!(
            "{names} must have the same number of rows, got {a} and {b}"
        )));
    }
    Ok(())
}

/// Parses `"NED"` / `"ENU"` (case-insensitive).
pub fn frame(name: &str) -> PyResult<Frame> {
    match name.to_ascii_uppercase().as_str() {
        "NED" => Ok(Frame::Ned),
        "ENU" => Ok(Frame::Enu),
        _ => Err(PyValueError::new_err(format!(
            "frame must be \"NED\" or \"ENU\", got {name:?}"
        ))),
    }
}

/// `(N,)` float64 output, or a Python float when the input was a single sample.
pub fn scalars_out(py: Python<'_>, values: Vec<f64>, single: bool) -> PyResult<Py<PyAny>> {
    if single {
        return Ok(values[0].into_pyobject(py)?.into_any().unbind());
    }
    let array: Bound<'_, PyArray1<f64>> = Array1::from(values).into_pyarray(py);
    Ok(array.into_any().unbind())
}

/// `(N, W)` float64 output, or `(W,)` when the input was a single sample.
pub fn rows_out<const W: usize>(
    py: Python<'_>,
    rows: Vec<[f64; W]>,
    single: bool,
) -> PyResult<Py<PyAny>> {
    flat_rows_out::<W>(py, rows.into_flattened(), single)
}

/// Like [`rows_out`] for rows already laid out one after another (`flat.len()` = N·W): the buffer
/// becomes the numpy array's without a copy.
pub fn flat_rows_out<const W: usize>(
    py: Python<'_>,
    mut flat: Vec<f64>,
    single: bool,
) -> PyResult<Py<PyAny>> {
    if single {
        flat.truncate(W);
        let array: Bound<'_, PyArray1<f64>> = Array1::from(flat).into_pyarray(py);
        return Ok(array.into_any().unbind());
    }
    let n = flat.len() / W;
    let array: Bound<'_, PyArray2<f64>> = Array2::from_shape_vec((n, W), flat)
        .map_err(|e| PyValueError::new_err(e.to_string()))?
        .into_pyarray(py);
    Ok(array.into_any().unbind())
}
