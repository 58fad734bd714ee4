//! `ecompass.ECompass`: the accelerometer + magnetometer Kalman filter over whole logs.
use crate::arrays::{flat_rows_out, frame, same_length, vec3_rows};
use crate::params::{finite, positive};
use ecompass_core::ecompass::{ECompass as Core, ECompassOutput, ECompassSettings};
use ecompass_core::gating::MagneticReference;
use ecompass_core::tilt::SampleError;
use numpy::ndarray::Array1;
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Runs the core's `update_batch` over rows (in chunks), handing each row's estimate to `emit`
/// (with `true` for a rejected row). With `skip_invalid` a rejected row repeats the last
/// estimate; otherwise the first rejected row stops the batch and the state is restored to what
/// it was before the batch.
fn run(
    compass: &mut Core,
    acc: &[glam::Vec3],
    mag: &[glam::Vec3],
    skip_invalid: bool,
    mut emit: impl FnMut(&ECompassOutput, bool),
) -> Result<(), (usize, String)> {
    /// Rows per call of the core's batch (its results buffer: ~50 KB).
    const CHUNK: usize = 1024;
    let before = compass.clone();
    let mut last = compass.output();
    let mut results = vec![Err(SampleError::FieldAlongGravity); CHUNK.min(acc.len())];
    for (c, (acc, mag)) in acc.chunks(CHUNK).zip(mag.chunks(CHUNK)).enumerate() {
        let results = &mut results[..acc.len()];
        compass.update_batch(acc, mag, results);
        for (j, result) in results.iter().enumerate() {
            match (result, skip_invalid, last) {
                (Ok(out), _, _) => {
                    last = Some(*out);
                    emit(out, false);
                }
                (Err(_), true, Some(held)) => emit(&held, true),
                (Err(err), true, None) => {
                    *compass = before;
                    return Err((
                        c * CHUNK + j,
                        format!("{err}, and there is no earlier estimate to hold"),
                    ));
                }
                (Err(err), false, _) => {
                    // Loses nothing: the whole batch is undone.
                    *compass = before;
                    return Err((c * CHUNK + j, describe(*err)));
                }
            }
        }
    }
    Ok(())
}

fn describe(err: SampleError) -> String {
    format!("{err} (pass skip_invalid=True to hold the estimate over such rows)")
}

/// Tilt-compensated eCompass with a Kalman filter on heading and turn rate, a tilt filter and
/// magnetic / acceleration disturbance gating. Inputs: calibrated `acc` (m/s², specific force)
/// and `mag` (µT) in the body frame of `frame`.
#[pyclass(name = "ECompass", module = "ecompass")]
pub struct PyECompass {
    inner: Core,
}

#[pymethods]
impl PyECompass {
    /// `sample_rate` in Hz; noises as 1σ per axis; `expected_angular_rate` in rad/s;
    /// `declination` in degrees (east positive) makes headings and quaternions true-north;
    /// `reference_field_strength` (µT) with `reference_dip` (degrees) give the undisturbed field
    /// (e.g. from `magnetic_field`) instead of learning it at start-up.
    #[new]
    #[pyo3(signature = (
        sample_rate, frame="NED", *, magnetometer_noise=0.5, accelerometer_noise=0.05,
        expected_angular_rate=std::f64::consts::FRAC_PI_2, turn_onset_time=0.25, declination=0.0,
        reference_field_strength=None, reference_dip=None,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        sample_rate: f64,
        frame: &str,
        magnetometer_noise: f64,
        accelerometer_noise: f64,
        expected_angular_rate: f64,
        turn_onset_time: f64,
        declination: f64,
        reference_field_strength: Option<f64>,
        reference_dip: Option<f64>,
    ) -> PyResult<Self> {
        let magnetic_reference = match (reference_field_strength, reference_dip) {
            (None, None) => None,
            (Some(strength), Some(dip)) => {
                if !(dip.is_finite() && dip.abs() <= 90.0) {
                    return Err(PyValueError::new_err(format!(
                        "reference_dip must be within ±90°, got {dip}"
                    )));
                }
                Some(MagneticReference {
                    field_strength: positive("reference_field_strength", strength)?,
                    dip: (dip as f32).to_radians(),
                })
            }
            _ => {
                return Err(PyValueError::new_err(
                    "give both reference_field_strength and reference_dip, or neither",
                ))
            }
        };
        let settings = ECompassSettings {
            magnetometer_noise: positive("magnetometer_noise", magnetometer_noise)?,
            accelerometer_noise: positive("accelerometer_noise", accelerometer_noise)?,
            expected_angular_rate: positive("expected_angular_rate", expected_angular_rate)?,
            turn_onset_time: positive("turn_onset_time", turn_onset_time)?,
            declination: finite("declination", declination)?.to_radians(),
            magnetic_reference,
            ..ECompassSettings::new(positive("sample_rate", sample_rate)?, frame_of(frame)?)
        };
        Ok(Self {
            inner: Core::new(settings),
        })
    }

    /// Processes `(N, 3)` (or `(3,)`) `acc` and `mag`; returns `(N, 4)` quaternions `[w, x, y, z]`
    /// (or a dict of per-row arrays with `details=True`: `quat`, `heading`, `heading_sigma`,
    /// `roll`, `pitch` in degrees, `magnetic_disturbance`, `accelerating`, `rejected`). The state
    /// carries over between calls, so a log can be fed in chunks.
    #[pyo3(signature = (acc, mag, *, skip_invalid=false, details=false))]
    fn update_batch(
        &mut self,
        py: Python<'_>,
        acc: &Bound<'_, PyAny>,
        mag: &Bound<'_, PyAny>,
        skip_invalid: bool,
        details: bool,
    ) -> PyResult<Py<PyAny>> {
        let (acc, single_acc) = vec3_rows(acc, "acc")?;
        let (mag, single_mag) = vec3_rows(mag, "mag")?;
        same_length(acc.len(), mag.len(), "acc and mag")?;
        let compass = &mut self.inner;
        let single = single_acc && single_mag;
        let row_error =
            |(i, msg): (usize, String)| PyValueError::new_err(format!("row {i}: {msg}"));
        if !details {
            // Only the quaternions: written straight into the buffer numpy will own.
            let mut quats = Vec::with_capacity(4 * acc.len());
            py.detach(|| {
                run(compass, &acc, &mag, skip_invalid, |o, _| {
                    quats.extend(o.quaternion_wxyz().map(f64::from))
                })
            })
            .map_err(row_error)?;
            return flat_rows_out::<4>(py, quats, single);
        }
        let mut outputs = Vec::with_capacity(acc.len());
        let mut rejected = Vec::with_capacity(acc.len());
        py.detach(|| {
            run(compass, &acc, &mag, skip_invalid, |o, r| {
                outputs.push(*o);
                rejected.push(r);
            })
        })
        .map_err(row_error)?;
        let quats: Vec<f64> = outputs
            .iter()
            .flat_map(|o| o.quaternion_wxyz().map(f64::from))
            .collect();
        let out = PyDict::new(py);
        let col = |f: &dyn Fn(&ECompassOutput) -> f64| {
            Array1::from(outputs.iter().map(f).collect::<Vec<_>>())
        };
        out.set_item("quat", flat_rows_out::<4>(py, quats, false)?)?;
        out.set_item(
            "heading",
            col(&|o| (o.heading as f64).to_degrees()).into_pyarray(py),
        )?;
        out.set_item(
            "heading_sigma",
            col(&|o| (o.heading_sigma as f64).to_degrees()).into_pyarray(py),
        )?;
        out.set_item(
            "roll",
            col(&|o| (o.roll() as f64).to_degrees()).into_pyarray(py),
        )?;
        out.set_item(
            "pitch",
            col(&|o| (o.pitch() as f64).to_degrees()).into_pyarray(py),
        )?;
        let flags = |f: &dyn Fn(&ECompassOutput) -> bool| {
            Array1::from(outputs.iter().map(f).collect::<Vec<_>>())
        };
        out.set_item(
            "magnetic_disturbance",
            flags(&|o| o.magnetic_disturbance).into_pyarray(py),
        )?;
        out.set_item("accelerating", flags(&|o| o.accelerating).into_pyarray(py))?;
        out.set_item("rejected", Array1::from(rejected).into_pyarray(py))?;
        Ok(out.into_any().unbind())
    }

    /// The last quaternion `[w, x, y, z]`, or None before the first valid sample.
    #[getter]
    fn quat(&self) -> Option<[f64; 4]> {
        self.inner
            .output()
            .map(|o| o.quaternion_wxyz().map(f64::from))
    }

    /// The last heading, degrees in [0, 360), or None.
    #[getter]
    fn heading(&self) -> Option<f64> {
        self.inner.output().map(|o| (o.heading as f64).to_degrees())
    }

    /// The last heading σ, degrees, or None.
    #[getter]
    fn heading_sigma(&self) -> Option<f64> {
        self.inner
            .output()
            .map(|o| (o.heading_sigma as f64).to_degrees())
    }

    /// Whether the magnetometer was held as disturbed at the last sample.
    #[getter]
    fn magnetic_disturbance(&self) -> bool {
        self.inner.output().is_some_and(|o| o.magnetic_disturbance)
    }

    /// Whether the accelerometer read more than gravity at the last sample.
    #[getter]
    fn accelerating(&self) -> bool {
        self.inner.output().is_some_and(|o| o.accelerating)
    }

    /// Forgets the estimate (keeps the settings).
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        let s = self.inner.settings();
        format!(
            "ECompass(sample_rate={}, frame={:?})",
            s.sample_rate, s.frame
        )
    }
}

fn frame_of(name: &str) -> PyResult<ecompass_core::conventions::Frame> {
    frame(name)
}
