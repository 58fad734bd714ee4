//! `ecompass.ECompass`: the accelerometer + magnetometer Kalman filter over whole logs.
use crate::arrays::{flat_rows_out, frame, rows, same_length};
use crate::params::{finite, positive};
use ecompass_core::ecompass::{
    ECompass as Core, ECompassOutput, ECompassSettings, FilteredSample, MeasuredSample, Tuning,
    TuningError, TUNING_FIELDS,
};
use ecompass_core::gating::MagneticReference;
use ecompass_core::tilt::SampleError;
use numpy::ndarray::Array1;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Rows per chunk of the core's batch stages (the buffers: ~100 KB each).
const CHUNK: usize = 2048;
/// Rows the calling thread finishes and hands on at a time, in the pipeline (its results, ~12 KB,
/// stay in L1 between the two).
const PIECE: usize = 256;
/// Batches of at least this many rows run as a pipeline on two threads (smaller ones are done
/// before a second thread would have started).
const PIPELINE_ROWS: usize = 4 * CHUNK;

/// Runs the core's batch over rows (in chunks), handing each row's estimate to `emit` (with
/// `true` for a rejected row). With `skip_invalid` a rejected row repeats the last estimate;
/// otherwise the first rejected row stops the batch and the state is restored to what it was
/// before the batch.
///
/// A long batch (on a machine with two cores or more) runs the core's three stages as a
/// pipeline ([`pipeline`]): a second thread runs the filter, which must see the samples one
/// after another, while this one measures the rows and composes the outputs and the
/// quaternions. The results are `update_batch`'s, bit for bit: the same stages on the
/// same rows in the same order.
///
/// The rows are read from the numpy buffers in place with the GIL released, as numpy's own
/// functions do: another Python thread that writes into the arrays meanwhile gets rows read
/// before or after its writes.
fn run(
    compass: &mut Core,
    acc: &[[f64; 3]],
    mag: &[[f64; 3]],
    skip_invalid: bool,
    threads: Threads,
    mut emit: impl FnMut(&ECompassOutput, bool),
) -> Result<(), (usize, String)> {
    let before = compass.clone();
    let mut last = compass.output();
    // One chunk's results in turn (row `start` first): emits them, or says why the batch stops.
    // A rejected row repeats the last accepted one, found by index (copying every estimate
    // into `last` as it passes cost more than the filters' slowest step).
    let mut take = |start: usize, results: &[Result<ECompassOutput, SampleError>]| {
        let mut last_accepted = None;
        for (j, result) in results.iter().enumerate() {
            match result {
                Ok(out) => {
                    last_accepted = Some(j);
                    emit(out, false);
                }
                Err(err) => {
                    let held = last_accepted.and_then(|i| results[i].ok()).or(last);
                    match (skip_invalid, held) {
                        (true, Some(held)) => emit(&held, true),
                        (true, None) => {
                            return Err((
                                start + j,
                                format!("{err}, and there is no earlier estimate to hold"),
                            ))
                        }
                        (false, _) => return Err((start + j, describe(*err))),
                    }
                }
            }
        }
        if let Some(i) = last_accepted {
            last = results[i].ok();
        }
        Ok(())
    };
    let two = match threads {
        Threads::Automatic => acc.len() >= PIPELINE_ROWS && two_cores(),
        Threads::One => false,
        Threads::Two => true,
    };
    let outcome = if two {
        pipeline(compass, acc, mag, &mut take)
    } else {
        let mut results = vec![Err(SampleError::FieldAlongGravity); CHUNK.min(acc.len())];
        acc.chunks(CHUNK)
            .zip(mag.chunks(CHUNK))
            .enumerate()
            .try_for_each(|(c, (acc, mag))| {
                let results = &mut results[..acc.len()];
                // Straight from the numpy rows (f64, rounded as they are read).
                compass.update_batch(acc, mag, results);
                take(c * CHUNK, results)
            })
    };
    if outcome.is_err() {
        // Loses nothing: the whole batch is undone.
        *compass = before;
    }
    outcome
}

/// How many threads `update_batch` may use (its `threads` argument).
#[derive(Clone, Copy, Debug)]
enum Threads {
    /// Two for a long batch on a machine with two cores or more, else one.
    Automatic,
    One,
    Two,
}

impl Threads {
    fn parse(threads: Option<i64>) -> PyResult<Self> {
        match threads {
            None => Ok(Self::Automatic),
            Some(1) => Ok(Self::One),
            Some(2) => Ok(Self::Two),
            Some(n) => Err(PyValueError::new_err(format!(
                "threads must be 1 or 2 (or None: two for a long batch on a machine with two cores), got {n}"
            ))),
        }
    }
}

/// Whether a second thread can run at the same time (asked once).
fn two_cores() -> bool {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get())) >= 2
}

/// The pipelined form of the loop in [`run`]: while the estimator's filter
/// (`FilterStage::filter_batch`) takes chunk `k + 1` on a
/// second thread, this one measures chunk `k + 2` (`ECompassSettings::measure_batch`) and
/// finishes chunk `k` (`FinishStage::finish_batch`: the outputs and their quaternions), then
/// hands its rows to `take`.
fn pipeline(
    compass: &mut Core,
    acc: &[[f64; 3]],
    mag: &[[f64; 3]],
    take: &mut impl FnMut(usize, &[Result<ECompassOutput, SampleError>]) -> Result<(), (usize, String)>,
) -> Result<(), (usize, String)> {
    use std::sync::mpsc::sync_channel;
    let chunks = chunk_rows(acc.len());
    // The filter thread has less to do than this one (it runs one stage, this one two): it
    // measures every third chunk itself, which evens the load out.
    let measured_there = |k: usize| k % 3 == 2;
    let (mut filter, finish) = compass.stages();
    let settings = *filter.settings();
    std::thread::scope(|scope| {
        // Two chunks in flight each way: the filter thread always has the next one waiting.
        // The channels live in this closure, so that leaving it (also at a rejected row) drops
        // them before the scope joins the filter thread, which then ends.
        type Chunk = (usize, Vec<MeasuredSample>, Vec<FilteredSample>);
        let (to_filter, filter_input) = sync_channel::<Chunk>(2);
        let (to_finish, finish_input) = sync_channel::<Chunk>(2);
        let chunks = &chunks;
        scope.spawn(move || {
            // Buffers the other thread never touches: the filter reads and writes only these,
            // and one bulk copy each way moves the rows between the cores. Reading and writing
            // the shared buffers row by row (their cache lines owned by the other core) made
            // the filter ~50 % slower.
            let mut measured_here = vec![MeasuredSample::EMPTY; CHUNK];
            let mut filtered_here = vec![FilteredSample::EMPTY; CHUNK];
            for (k, mut measured, mut filtered) in filter_input {
                let rows = chunks[k].clone();
                let n = rows.len();
                if measured_there(k) {
                    settings.measure_batch(&acc[rows.clone()], &mag[rows], &mut measured_here[..n]);
                    measured.clear();
                    measured.extend_from_slice(&measured_here[..n]);
                } else {
                    measured_here[..n].copy_from_slice(&measured);
                }
                filter.filter_batch(&measured_here[..n], &mut filtered_here[..n]);
                filtered.copy_from_slice(&filtered_here[..n]);
                if to_finish.send((k, measured, filtered)).is_err() {
                    break; // the batch stopped at a rejected row
                }
            }
        });
        // This thread's own copies of the chunks in flight (for the outputs), for the
        // same reason.
        let mut measured_here = [(); 3].map(|_| vec![MeasuredSample::EMPTY; CHUNK]);
        let mut filtered_here = vec![FilteredSample::EMPTY; CHUNK];
        let measure = |k: usize,
                       here: &mut [MeasuredSample],
                       mut measured: Vec<MeasuredSample>,
                       mut filtered: Vec<FilteredSample>| {
            let rows = chunks[k].clone();
            filtered.resize(rows.len(), FilteredSample::EMPTY);
            if !measured_there(k) {
                let here = &mut here[..rows.len()];
                // Straight from the numpy rows (f64, rounded as they are read).
                settings.measure_batch(&acc[rows.clone()], &mag[rows], here);
                measured.clear();
                measured.extend_from_slice(here);
            }
            // The filter thread only stops when this one does.
            let _ = to_filter.send((k, measured, filtered));
        };
        for (k, here) in measured_here
            .iter_mut()
            .enumerate()
            .take(chunks.len().min(2))
        {
            measure(
                k,
                here,
                Vec::with_capacity(CHUNK),
                Vec::with_capacity(CHUNK),
            );
        }
        let mut results = vec![Err(SampleError::FieldAlongGravity); PIECE];
        for (k, rows) in chunks.iter().enumerate() {
            let Ok((_, measured, filtered)) = finish_input.recv() else {
                break; // unreachable: the filter thread sends every chunk it was given
            };
            let n = rows.len();
            filtered_here[..n].copy_from_slice(&filtered);
            if measured_there(k) {
                measured_here[k % 3][..n].copy_from_slice(&measured);
            }
            if k + 2 < chunks.len() {
                measure(k + 2, &mut measured_here[(k + 2) % 3], measured, filtered);
            }
            // In pieces that stay in L1 between the core writing them and `take` reading them.
            for (p, (measured, filtered)) in measured_here[k % 3][..n]
                .chunks(PIECE)
                .zip(filtered_here[..n].chunks(PIECE))
                .enumerate()
            {
                let results = &mut results[..measured.len()];
                finish.finish_batch(measured, filtered, results);
                take(rows.start + p * PIECE, results)?;
            }
        }
        Ok(())
    })
}

/// The pipeline's chunks of `n` rows: [`CHUNK`] rows each, but short ones first and last, so
/// that the filter thread starts soon and this one has little left when it ends.
fn chunk_rows(n: usize) -> Vec<std::ops::Range<usize>> {
    const SHORT: usize = CHUNK / 4;
    let mut chunks = Vec::with_capacity(n / CHUNK + 4);
    let mut start = 0;
    for size in [SHORT, 2 * SHORT]
        .into_iter()
        .chain(std::iter::repeat(CHUNK))
    {
        if start >= n {
            break;
        }
        let end = (start + size).min(n);
        chunks.push(start..end);
        start = end;
    }
    if let Some(last) = chunks.pop() {
        if last.len() > SHORT {
            chunks.push(last.start..last.end - SHORT);
            chunks.push(last.end - SHORT..last.end);
        } else {
            chunks.push(last);
        }
    }
    chunks
}

fn describe(err: SampleError) -> String {
    format!("{err} (pass skip_invalid=True to hold the estimate over such rows)")
}

/// The core's `Tuning` from keyword arguments: every field by its name, in its SI unit; an
/// unknown name is a `TypeError` (as for any unknown keyword), a bad value a `ValueError`.
fn tuning_of(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Tuning> {
    let mut t = Tuning::default();
    for (key, value) in kwargs.into_iter().flat_map(|k| k.iter()) {
        let name: String = key.extract()?;
        let number: f64 = value.extract()?;
        t.set(&name, number).map_err(|e| match e {
            TuningError::UnknownField => PyTypeError::new_err(format!(
                "ECompass() got an unexpected keyword argument '{name}'"
            )),
            e => PyValueError::new_err(format!("{name} {e}, got {number}")),
        })?;
    }
    Ok(t)
}

/// Tilt-compensated eCompass: a Kalman filter of the orientation and its rate from the
/// accelerometer and magnetometer alone, with learned magnetic-disturbance tolerances.
/// Inputs: calibrated `acc` (m/s², specific force) and `mag` (µT) in the body frame of `frame`.
#[pyclass(name = "ECompass", module = "ecompass")]
pub struct PyECompass {
    inner: Core,
}

#[pymethods]
impl PyECompass {
    /// `sample_rate` in Hz; noises as 1σ per axis (µT, m/s²); `declination` in degrees (east
    /// positive) makes headings and quaternions true-north; `reference_field_strength` (µT)
    /// with `reference_dip` (degrees) give the undisturbed field (e.g. from `magnetic_field`)
    /// instead of learning it at start-up. Every field of the core's `Tuning` is a further
    /// keyword, in its SI unit (see the stubs for the list and the defaults).
    #[new]
    #[pyo3(signature = (
        sample_rate, frame="NED", *, mag_noise=0.5, acc_noise=0.05,
        declination=0.0, reference_field_strength=None, reference_dip=None, **tuning,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        sample_rate: f64,
        frame: &str,
        mag_noise: f64,
        acc_noise: f64,
        declination: f64,
        reference_field_strength: Option<f64>,
        reference_dip: Option<f64>,
        tuning: Option<&Bound<'_, PyDict>>,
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
            mag_noise: positive("mag_noise", mag_noise)?,
            acc_noise: positive("acc_noise", acc_noise)?,
            tuning: tuning_of(tuning)?,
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
    /// carries over between calls, so a log can be fed in chunks. `threads`: from 8 192 rows
    /// on, and with two CPU cores, the work runs on two threads by default (`None`); 1 keeps it
    /// on the calling thread (e.g. in a pool of worker processes), 2 always uses two. The
    /// results are the same, bit for bit.
    #[pyo3(signature = (acc, mag, *, skip_invalid=false, details=false, threads=None))]
    fn update_batch(
        &mut self,
        py: Python<'_>,
        acc: &Bound<'_, PyAny>,
        mag: &Bound<'_, PyAny>,
        skip_invalid: bool,
        details: bool,
        threads: Option<i64>,
    ) -> PyResult<Py<PyAny>> {
        let threads = Threads::parse(threads)?;
        // Read in place; each chunk is converted to f32 as the batch reaches it.
        let (acc, mag) = (rows::<3>(acc, "acc")?, rows::<3>(mag, "mag")?);
        let single = acc.single && mag.single;
        let (acc, mag) = (acc.as_rows(), mag.as_rows());
        same_length(acc.len(), mag.len(), "acc and mag")?;
        let compass = &mut self.inner;
        let row_error =
            |(i, msg): (usize, String)| PyValueError::new_err(format!("row {i}: {msg}"));
        if !details {
            // Only the quaternions: written straight into the buffer numpy will own.
            let mut quats = Vec::with_capacity(4 * acc.len());
            py.detach(|| {
                run(compass, acc, mag, skip_invalid, threads, |o, _| {
                    quats.extend(o.quaternion_wxyz().map(f64::from))
                })
            })
            .map_err(row_error)?;
            return flat_rows_out::<4>(py, quats, single);
        }
        let mut outputs = Vec::with_capacity(acc.len());
        let mut rejected = Vec::with_capacity(acc.len());
        py.detach(|| {
            run(compass, acc, mag, skip_invalid, threads, |o, r| {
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

    /// The tuning in use: every field of the core's `Tuning` by name (the keywords of the
    /// constructor), in SI units.
    #[getter]
    fn tuning<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.settings().tuning;
        let out = PyDict::new(py);
        for f in &TUNING_FIELDS {
            out.set_item(f.name, f64::from(f.value(&t)))?;
        }
        out.set_item("onset_samples", t.onset_samples)?;
        Ok(out)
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
