//! The pipeline over the embedded log, stage by stage. Every result goes to a [`Sink`]: the
//! firmware prints it, the host test collects it, and the two are compared.
//!
//! Stages (those that exist in `ecompass-core` today):
//!
//! 1. `raw`: tilt-compensated heading from the uncalibrated magnetometer (what a board gives with no
//!    calibration), on the run segment;
use ecompass_core::conventions::angle_diff;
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
    /// A stage produced a non-finite output.
    NonFinite {
        /// The stage.
        stage: &'static str,
        /// The sample index within the segment.
        index: u32,
    },
}

impl core::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PipelineError::Rejected { stage, index } => {
                write!(f, "stage {stage} rejected sample {index}")
            }
            PipelineError::NonFinite { stage, index } => {
                write!(
                    f,
                    "stage {stage} gave a non-finite output at sample {index}"
                )
            }
        }
    }
}

/// Heading error statistics of one stage against the simulator's truth, in f32 as on the target.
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

    fn report(&self, sink: &mut dyn Sink, rms: &'static str, max: &'static str) {
        let rms_value = if self.count == 0 {
            0.0
        } else {
            libm::sqrtf(self.sum_sq / self.count as f32)
        };
        sink.value(rms, None, rms_value);
        sink.value(max, None, self.max_abs);
    }
}

/// Records one heading output (rad) of a stage against the truth in `record`.
fn heading_output(
    sink: &mut dyn Sink,
    stats: &mut ErrorStats,
    name: &'static str,
    index: usize,
    heading: f32,
    record: &Record,
) {
    let error_deg = angle_diff(heading, record.heading).to_degrees();
    stats.add(error_deg);
    if index.is_multiple_of(CHECKPOINT_EVERY) {
        sink.value(name, Some(index as u32), heading.to_degrees());
    }
}

/// Runs every stage over `log`, reporting to `sink`.
pub fn run(log: &Log<'_>, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    raw_heading(log, sink)
}

/// Stage `raw`: tilt compensation on the uncalibrated magnetometer.
fn raw_heading(log: &Log<'_>, sink: &mut dyn Sink) -> Result<(), PipelineError> {
    let mut stats = ErrorStats::default();
    for (i, r) in log.run().enumerate() {
        let heading = tilt_compensated_heading(r.acc, r.mag).ok_or(PipelineError::Rejected {
            stage: "raw",
            index: i as u32,
        })?;
        heading_output(sink, &mut stats, "raw.heading_deg", i, heading, &r);
    }
    stats.report(sink, "raw.rms_error_deg", "raw.max_error_deg");
    Ok(())
}
