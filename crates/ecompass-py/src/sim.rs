//! `ecompass.simulate`: the core simulator's samples and truth as numpy arrays.
use crate::arrays::rows_out;
use ecompass_core::conventions::EarthField;
use ecompass_core::glam::{DMat3, DQuat, DVec3};
use ecompass_core::sim::{
    AccErrors, AnomalyFrame, Disturbance, Envelope, GyroErrors, MagErrors, Motion, Pose, SimConfig,
};
use numpy::ndarray::Array1;
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn vec3_arg(value: Option<[f64; 3]>) -> DVec3 {
    value.map(DVec3::from_array).unwrap_or(DVec3::ZERO)
}

fn motion(name: &str, heading_deg: f64, rate_deg_s: f64, wobble_deg: f64) -> PyResult<Motion> {
    Ok(match name {
        "static" => Motion::Static(Pose::deg(0.0, 0.0, heading_deg)),
        "tumble" => Motion::tumble(),
        "turntable" => Motion::Turntable {
            initial_heading: heading_deg.to_radians(),
            rate: rate_deg_s.to_radians(),
            roll: 0.0,
            pitch: 0.0,
            wobble: wobble_deg.to_radians(),
        },
        "walk" => Motion::hand_held_walk(heading_deg),
        "vehicle" => Motion::Vehicle {
            initial_heading: heading_deg.to_radians(),
            speed: 15.0,
            turns: (0..20)
                .map(|k| ecompass_core::sim::Turn {
                    start: 5.0 + 15.0 * k as f64,
                    duration: 6.0,
                    angle: if k % 2 == 0 { 1.5 } else { -1.0 },
                })
                .collect(),
        },
        other => {
            return Err(PyValueError::new_err(format!(
                "motion must be one of \"static\", \"tumble\", \"turntable\", \"walk\", \"vehicle\"; got {other:?}"
            )))
        }
    })
}

/// Simulates accelerometer, gyroscope and magnetometer samples with known truth.
///
/// Returns a dict of numpy arrays: `t` (N,), `acc`, `gyr`, `mag` (N, 3) sensor readings in the body
/// frame (m/s², rad/s, µT), and the truth: `quat` (N, 4) `[w, x, y, z]`, `heading`,
/// `magnetic_heading`, `roll`, `pitch` (N,) degrees, `field_body` (N, 3) µT (undistorted),
/// `gyro_bias` (N, 3) rad/s, `mag_disturbed` (N,) bool. `wobble` (degrees) sways a `"turntable"`
/// in roll and pitch (at 0.13 and 0.21 Hz).
#[pyfunction]
#[pyo3(signature = (
    motion="tumble", duration=60.0, sample_rate=100.0, seed=0, frame="NED",
    intensity=50.0, inclination=66.0, declination=0.0,
    hard_iron=None, soft_iron=None, mag_noise=0.0, acc_noise=0.0, gyr_noise=0.0,
    gyr_bias=None, heading=0.0, rate=30.0, magnet=None, wobble=0.0,
))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    motion: &str,
    duration: f64,
    sample_rate: f64,
    seed: i128,
    frame: &str,
    intensity: f32,
    inclination: f32,
    declination: f32,
    hard_iron: Option<[f64; 3]>,
    soft_iron: Option<[[f64; 3]; 3]>,
    mag_noise: f64,
    acc_noise: f64,
    gyr_noise: f64,
    gyr_bias: Option<[f64; 3]>,
    heading: f64,
    rate: f64,
    magnet: Option<(f64, f64, [f64; 3])>,
    wobble: f64,
) -> PyResult<Bound<'py, PyDict>> {
    // i128, checked here: as u64, pyo3 would raise OverflowError for a negative seed.
    let seed = u64::try_from(seed).map_err(|_| {
        PyValueError::new_err(format!("seed must be an integer in [0, 2**64), got {seed}"))
    })?;

    let frame = crate::arrays::frame(frame)?;
    for (name, value) in [("duration", duration), ("sample_rate", sample_rate)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(PyValueError::new_err(format!(
                "{name} must be positive and finite, got {value}"
            )));
        }
    }
    if duration * sample_rate > 50_000_000.0 {
        return Err(PyValueError::new_err(
            "duration × sample_rate exceeds 50 million samples",
        ));
    }
    if !wobble.is_finite() {
        return Err(PyValueError::new_err(format!(
            "wobble must be finite, got {wobble}"
        )));
    }
    for (name, value) in [
        ("mag_noise", mag_noise),
        ("acc_noise", acc_noise),
        ("gyr_noise", gyr_noise),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "{name} must be ≥ 0 and finite, got {value}"
            )));
        }
    }
    if !(intensity.is_finite()
        && intensity > 0.0
        && inclination.abs() <= 90.0
        && declination.is_finite())
    {
        return Err(PyValueError::new_err(
            "intensity must be > 0 µT, inclination within ±90°, declination finite",
        ));
    }
    let soft_iron = match soft_iron {
        // Rows as a person writes a matrix.
        Some(rows) => DMat3::from_cols_array_2d(&rows).transpose(),
        None => DMat3::IDENTITY,
    };
    let disturbances = magnet
        .map(|(start, length, field)| {
            vec![Disturbance::Magnet {
                envelope: Envelope {
                    start,
                    duration: length,
                    ramp: 0.2f64.min(length / 4.0),
                },
                field: DVec3::from_array(field),
                frame: AnomalyFrame::Earth,
            }]
        })
        .unwrap_or_default();
    let config = SimConfig {
        seed,
        sample_rate,
        duration,
        frame,
        field: EarthField::from_degrees(intensity, inclination, declination),
        motion: self::motion(motion, heading, rate, wobble)?,
        mag: MagErrors {
            hard_iron: vec3_arg(hard_iron),
            soft_iron,
            noise_sigma: mag_noise,
            ..MagErrors::IDEAL
        },
        acc: AccErrors {
            noise_sigma: acc_noise,
            ..AccErrors::IDEAL
        },
        gyr: GyroErrors {
            bias: vec3_arg(gyr_bias),
            noise_sigma: gyr_noise,
            ..GyroErrors::IDEAL
        },
        disturbances,
    };
    let samples = py.detach(|| config.simulate());

    let out = PyDict::new(py);
    let column = |f: &dyn Fn(&ecompass_core::sim::Sample) -> f64| -> Vec<f64> {
        samples.iter().map(f).collect()
    };
    let v3 = |f: &dyn Fn(&ecompass_core::sim::Sample) -> [f64; 3]| -> Vec<[f64; 3]> {
        samples.iter().map(f).collect()
    };
    out.set_item("t", Array1::from(column(&|s| s.time)).into_pyarray(py))?;
    out.set_item(
        "acc",
        rows_out(py, v3(&|s| s.acc.as_dvec3().to_array()), false)?,
    )?;
    out.set_item(
        "gyr",
        rows_out(py, v3(&|s| s.gyr.as_dvec3().to_array()), false)?,
    )?;
    out.set_item(
        "mag",
        rows_out(py, v3(&|s| s.mag.as_dvec3().to_array()), false)?,
    )?;
    let quats: Vec<[f64; 4]> = samples
        .iter()
        .map(|s| dquat_row(s.truth.orientation))
        .collect();
    out.set_item("quat", rows_out(py, quats, false)?)?;
    out.set_item(
        "heading",
        Array1::from(column(&|s| s.truth.heading.to_degrees())).into_pyarray(py),
    )?;
    out.set_item(
        "magnetic_heading",
        Array1::from(column(&|s| s.truth.magnetic_heading.to_degrees())).into_pyarray(py),
    )?;
    out.set_item(
        "roll",
        Array1::from(column(&|s| s.truth.roll.to_degrees())).into_pyarray(py),
    )?;
    out.set_item(
        "pitch",
        Array1::from(column(&|s| s.truth.pitch.to_degrees())).into_pyarray(py),
    )?;
    out.set_item(
        "field_body",
        rows_out(py, v3(&|s| s.truth.field_body.to_array()), false)?,
    )?;
    out.set_item(
        "gyro_bias",
        rows_out(py, v3(&|s| s.truth.gyro_bias.to_array()), false)?,
    )?;
    let disturbed: Vec<bool> = samples.iter().map(|s| s.truth.mag_disturbed).collect();
    out.set_item("mag_disturbed", Array1::from(disturbed).into_pyarray(py))?;
    Ok(out)
}

fn dquat_row(q: DQuat) -> [f64; 4] {
    [q.w, q.x, q.y, q.z]
}
