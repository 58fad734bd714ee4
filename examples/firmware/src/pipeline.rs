//! The pipeline over the embedded log, stage by stage. Every result goes to a [`Sink`]: the
//! firmware prints it, the host test collects it, and the two are compared.
//!
//! 1. `raw`: tilt-compensated heading from the *uncalibrated* magnetometer (what the board gives
//!    without calibration), on the run segment;
//! 2. `calibration`: the streaming [`MagCalibrator`] takes the calibration segment one sample at
//!    a time, then [`MagCalibrator::solve`] fits the hard and soft iron;
//! 3. `tilt`: tilt-compensated heading from the calibrated magnetometer (no filter);
//! 4. `ecompass`: the [`ECompass`] estimator (accelerometer + calibrated magnetometer);
//! 5. `ekf`, `ukf`: the gyro-aided [`Ekf`] and [`Ukf`] (9-D: gyroscope, accelerometer,
//!    calibrated magnetometer), with their gyro-bias estimates.
//!
//! Stages 3–5 run on the run segment with the calibration of stage 2. Each reports its heading
//! every [`CHECKPOINT_EVERY`] samples and its RMS and largest heading error against the
//! simulator's truth over the whole segment (all in f32, as on the target).
// The `skip-*` footprint knobs leave helpers unused.
#![cfg_attr(
    any(feature = "skip-ecompass", feature = "skip-ekf", feature = "skip-ukf"),
    allow(dead_code, unused_imports)
)]
use ecompass_core::calibration::{CalibrationSettings, MagCalibration, MagCalibrator, MagModel};
use ecompass_core::conventions::{angle_diff, heading, Frame};
use ecompass_core::ecompass::{ECompass, ECompassSettings};
use ecompass_core::fusion::{Ekf, FusionSettings, Ukf};
use ecompass_core::glam::Vec3;
use ecompass_core::tilt::tilt_compensated_heading;

use crate::log::{Log, Record};

/// Every how many samples a stage reports its output (besides its summary over all samples).
pub const CHECKPOINT_EVERY: usize = 50;

/// Where the pipeline's results go.
pub trait Sink {
    /// One result: `name` is `stage.quantity`, `index` the sample index within the segment (or
    /// `None` for a summary over the segment), `value` in the unit the name ends with.
    fn value(&mut self, name: &'static str, index: Option<u32>, value: f32);
}

/// Why the pipeline stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PipelineError {
    /// A stage rejected a sample that it must accept (the log is clean).
    Rejected {
        /// The stage.
        stage: &'static str,
        /// The sample index within the segment.
        index: u32,
    },
    /// The calibration could not be solved.
    Unsolvable,
}

impl PipelineError {
    /// Writes what `Display` shows, through `write_str` alone (no `core::fmt` machinery in the
    /// firmware: see [`crate::report`]).
    pub fn write_to<W: core::fmt::Write + ?Sized>(&self, w: &mut W) -> core::fmt::Result {
        match *self {
            PipelineError::Rejected { stage, index } => {
                w.write_str("stage ")?;
                w.write_str(stage)?;
                w.write_str(" rejected sample ")?;
                crate::report::write_u32(w, index)
            }
            PipelineError::Unsolvable => w.write_str("the magnetometer calibration did not solve"),
        }
    }
}

impl core::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        self.write_to(f)
    }
}

/// The settings every stage is built with: the defaults for the log's rate and frame.
pub fn calibration_settings(log: &Log<'_>) -> CalibrationSettings {
    CalibrationSettings {
        frame: log.header.frame,
        ..CalibrationSettings::default()
    }
}

/// See [`calibration_settings`].
pub fn ecompass_settings(log: &Log<'_>) -> ECompassSettings {
    ECompassSettings::new(log.header.sample_rate, log.header.frame)
}

/// See [`calibration_settings`].
pub fn fusion_settings(log: &Log<'_>) -> FusionSettings {
    FusionSettings::new(log.header.sample_rate, log.header.frame)
}

/// Heading error statistics of one stage against the simulator's truth.
#[derive(Clone, Copy, Debug, Default)]
struct ErrorStats {
    sum_sq: f32,
    max_abs: f32,
    count: u32,
}

impl ErrorStats {
    fn add(&mut self, error_deg: f32) {
        self.sum_sq += error_deg * error_deg;
        self.max_abs = self.max_abs.max(error_deg.abs());
        self.count += 1;
    }
}

/// One stage's heading outputs: checkpoints and error statistics.
struct HeadingReport<'a> {
    sink: &'a mut dyn Sink,
    stats: ErrorStats,
    heading: &'static str,
    rms: &'static str,
    max: &'static str,
}

impl<'a> HeadingReport<'a> {
    fn new(
        sink: &'a mut dyn Sink,
        heading: &'static str,
        rms: &'static str,
        max: &'static str,
    ) -> Self {
        HeadingReport {
            sink,
            stats: ErrorStats::default(),
            heading,
            rms,
            max,
        }
    }

    /// Records heading output `h` (rad) for sample `index` with truth `record`.
    fn add(&mut self, index: usize, h: f32, record: &Record) {
        self.stats.add(angle_diff(h, record.heading).to_degrees());
        if index.is_multiple_of(CHECKPOINT_EVERY) {
            self.sink
                .value(self.heading, Some(index as u32), h.to_degrees());
        }
    }

    fn finish(self) {
        let rms = if self.stats.count == 0 {
            0.0
        } else {
            libm::sqrtf(self.stats.sum_sq / self.stats.count as f32)
        };
        self.sink.value(self.rms, None, rms);
        self.sink.value(self.max, None, self.stats.max_abs);
    }
}

fn rejected(stage: &'static str, index: usize) -> PipelineError {
    PipelineError::Rejected {
        stage,
        index: index as u32,
    }
}

/// Runs every stage over `log`, reporting to `sink`.
///
/// Each stage is a function of its own, kept out of line so that only one stage's state is on
/// the stack at a time, as in a firmware that calibrates first and then runs one estimator.
pub fn run(log: &Log<'_>, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    raw(log, sink)?;
    let calibration = calibrate(log, sink)?;
    tilt(log, &calibration, sink)?;
    #[cfg(not(feature = "skip-ecompass"))]
    ecompass(log, &calibration, sink)?;
    #[cfg(not(feature = "skip-ekf"))]
    ekf(log, &calibration, sink)?;
    #[cfg(not(feature = "skip-ukf"))]
    ukf(log, &calibration, sink)?;
    Ok(())
}

/// Stage `raw`: tilt compensation on the uncalibrated magnetometer.
#[inline(never)] // one frame per stage: their states never share the stack
fn raw(log: &Log<'_>, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    let mut report = HeadingReport::new(
        sink,
        "raw.heading_deg",
        "raw.rms_error_deg",
        "raw.max_error_deg",
    );
    for (i, r) in log.run().enumerate() {
        let h = tilt_compensated_heading(r.acc, r.mag).map_err(|_| rejected("raw", i))?;
        report.add(i, h, &r);
    }
    report.finish();
    Ok(())
}

/// Stage `calibration`: streaming collection, then the fit.
#[inline(never)] // one frame per stage: their states never share the stack
fn calibrate(log: &Log<'_>, sink: &mut dyn Sink) -> Result<MagCalibration, PipelineError> {
    let mut calibrator = MagCalibrator::new(calibration_settings(log));
    for (i, r) in log.calibration().enumerate() {
        calibrator
            .add(r.mag)
            .map_err(|_| rejected("calibration", i))?;
    }
    let cal = calibrator
        .solve(MagModel::Auto)
        .map_err(|_| PipelineError::Unsolvable)?;
    let quality = calibrator.quality(&cal);
    sink.value("calibration.stored_samples", None, calibrator.len() as f32);
    sink.value("calibration.coverage", None, quality.coverage);
    sink.value("calibration.model", None, model_code(cal.model));
    let v = cal.hard_iron;
    sink.value("calibration.hard_iron_x_uT", None, v.x);
    sink.value("calibration.hard_iron_y_uT", None, v.y);
    sink.value("calibration.hard_iron_z_uT", None, v.z);
    sink.value(
        "calibration.hard_iron_error_uT",
        None,
        (v - log.header.hard_iron).length(),
    );
    let w = cal.soft_iron.to_cols_array();
    const SOFT: [&str; 9] = [
        "calibration.soft_iron_00",
        "calibration.soft_iron_10",
        "calibration.soft_iron_20",
        "calibration.soft_iron_01",
        "calibration.soft_iron_11",
        "calibration.soft_iron_21",
        "calibration.soft_iron_02",
        "calibration.soft_iron_12",
        "calibration.soft_iron_22",
    ];
    for (name, value) in SOFT.iter().zip(w) {
        sink.value(name, None, value);
    }
    sink.value("calibration.field_strength_uT", None, cal.field_strength);
    sink.value("calibration.fit_error_percent", None, cal.fit_error);
    sink.value("calibration.residual_rms_uT", None, quality.residual_rms);
    Ok(cal)
}

/// The fitted model as a number: 1 hard iron, 2 axis-aligned, 3 full, 4 planar.
fn model_code(model: MagModel) -> f32 {
    match model {
        MagModel::Auto => 0.0,
        MagModel::HardIron => 1.0,
        MagModel::AxisAligned => 2.0,
        MagModel::Full => 3.0,
        MagModel::Planar => 4.0,
    }
}

/// Stage `tilt`: tilt compensation on the calibrated magnetometer, no filter.
#[inline(never)] // one frame per stage: their states never share the stack
fn tilt(log: &Log<'_>, cal: &MagCalibration, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    let mut report = HeadingReport::new(
        sink,
        "tilt.heading_deg",
        "tilt.rms_error_deg",
        "tilt.max_error_deg",
    );
    for (i, r) in log.run().enumerate() {
        let h =
            tilt_compensated_heading(r.acc, cal.apply(r.mag)).map_err(|_| rejected("tilt", i))?;
        report.add(i, h, &r);
    }
    report.finish();
    Ok(())
}

/// Stage `ecompass`: the eCompass estimator.
#[cfg(not(feature = "skip-ecompass"))]
#[inline(never)] // one frame per stage: their states never share the stack
fn ecompass(log: &Log<'_>, cal: &MagCalibration, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    let mut compass = ECompass::new(ecompass_settings(log));
    let mut sigma = 0.0;
    let mut report = HeadingReport::new(
        sink,
        "ecompass.heading_deg",
        "ecompass.rms_error_deg",
        "ecompass.max_error_deg",
    );
    for (i, r) in log.run().enumerate() {
        let out = compass
            .update(r.acc, cal.apply(r.mag))
            .map_err(|_| rejected("ecompass", i))?;
        report.add(i, out.heading, &r);
        sigma = out.heading_sigma;
    }
    report.finish();
    sink.value("ecompass.final_heading_sigma_deg", None, sigma.to_degrees());
    Ok(())
}

/// What the EKF and the UKF have in common for the pipeline.
trait Filter {
    fn update(&mut self, r: &Record, mag: Vec3) -> Option<(ecompass_core::glam::Quat, Vec3, f32)>;
}

impl Filter for Ekf {
    fn update(&mut self, r: &Record, mag: Vec3) -> Option<(ecompass_core::glam::Quat, Vec3, f32)> {
        let e = Ekf::update(self, r.gyr, r.acc, Some(mag)).ok()?;
        Some((e.quaternion, e.gyro_bias, e.heading_sigma))
    }
}

impl Filter for Ukf {
    fn update(&mut self, r: &Record, mag: Vec3) -> Option<(ecompass_core::glam::Quat, Vec3, f32)> {
        let e = Ukf::update(self, r.gyr, r.acc, Some(mag)).ok()?;
        Some((e.quaternion, e.gyro_bias, e.heading_sigma))
    }
}

/// Names of one fusion stage's results.
struct FusionNames {
    stage: &'static str,
    heading: &'static str,
    rms: &'static str,
    max: &'static str,
    sigma: &'static str,
    bias: [&'static str; 3],
    bias_error: &'static str,
}

#[inline(never)] // one frame per stage: their states never share the stack
fn fusion(
    log: &Log<'_>,
    cal: &MagCalibration,
    filter: &mut dyn Filter,
    names: &FusionNames,
    sink: &mut dyn Sink,
) -> Result<(), PipelineError> {
    let frame: Frame = log.header.frame;
    let (mut bias, mut sigma) = (Vec3::ZERO, 0.0);
    let mut report = HeadingReport::new(sink, names.heading, names.rms, names.max);
    for (i, r) in log.run().enumerate() {
        let (q, b, s) = filter
            .update(&r, cal.apply(r.mag))
            .ok_or(rejected(names.stage, i))?;
        report.add(i, heading(q, frame), &r);
        (bias, sigma) = (b, s);
    }
    report.finish();
    sink.value(names.sigma, None, sigma.to_degrees());
    for (name, value) in names.bias.iter().zip(bias.to_array()) {
        sink.value(name, None, value.to_degrees());
    }
    sink.value(
        names.bias_error,
        None,
        (bias - log.header.gyro_bias).length().to_degrees(),
    );
    Ok(())
}

/// Stage `ekf`: the error-state EKF.
#[cfg(not(feature = "skip-ekf"))]
fn ekf(log: &Log<'_>, cal: &MagCalibration, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    let names = FusionNames {
        stage: "ekf",
        heading: "ekf.heading_deg",
        rms: "ekf.rms_error_deg",
        max: "ekf.max_error_deg",
        sigma: "ekf.final_heading_sigma_deg",
        bias: [
            "ekf.gyro_bias_x_dps",
            "ekf.gyro_bias_y_dps",
            "ekf.gyro_bias_z_dps",
        ],
        bias_error: "ekf.gyro_bias_error_dps",
    };
    fusion(log, cal, &mut Ekf::new(fusion_settings(log)), &names, sink)
}

/// Stage `ukf`: the USQUE UKF.
#[cfg(not(feature = "skip-ukf"))]
fn ukf(log: &Log<'_>, cal: &MagCalibration, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    let names = FusionNames {
        stage: "ukf",
        heading: "ukf.heading_deg",
        rms: "ukf.rms_error_deg",
        max: "ukf.max_error_deg",
        sigma: "ukf.final_heading_sigma_deg",
        bias: [
            "ukf.gyro_bias_x_dps",
            "ukf.gyro_bias_y_dps",
            "ukf.gyro_bias_z_dps",
        ],
        bias_error: "ukf.gyro_bias_error_dps",
    };
    fusion(log, cal, &mut Ukf::new(fusion_settings(log)), &names, sink)
}
