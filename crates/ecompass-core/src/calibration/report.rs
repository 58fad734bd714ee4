//! A fit with its quality: what [`calibrate_report`](super::calibrate_report) returns.
use super::{CalibrationError, MagCalibration};
use glam::Vec3;

/// How many failed validity checks a report keeps: every check a 3-D fit can fail at once
/// (thickness, offset uncertainty, coverage, field range, fit error).
pub const MAX_WARNINGS: usize = 5;

/// The validity checks a returned fit failed, in the order they were checked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Warnings {
    items: [Option<CalibrationError>; MAX_WARNINGS],
}

impl Warnings {
    /// Records a failed check (beyond [`MAX_WARNINGS`] the rest are dropped).
    pub(crate) fn push(&mut self, warning: CalibrationError) {
        if let Some(slot) = self.items.iter_mut().find(|w| w.is_none()) {
            *slot = Some(warning);
        }
    }

    /// The failed checks; each one's `Display` says what it means and what to do.
    pub fn iter(&self) -> impl Iterator<Item = &CalibrationError> {
        self.items.iter().flatten()
    }

    /// `true` when the fit passed every check.
    pub fn is_empty(&self) -> bool {
        self.items[0].is_none()
    }

    /// The first failed check, if any.
    pub fn first(&self) -> Option<CalibrationError> {
        self.items[0]
    }
}

/// A calibration with the measures its validity was judged by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationReport {
    /// The fit.
    pub calibration: MagCalibration,
    /// The validity checks it failed (empty for a fit that [`calibrate`](super::calibrate)
    /// would return too).
    pub warnings: Warnings,
    /// Fraction of the 54 equal-area regions of field directions holding a sample, 0..1.
    pub coverage: f32,
    /// Smallest over largest principal standard deviation of the raw samples, 0..1.
    pub thickness: f32,
    /// Standard error of the hard-iron offset along its worst-determined direction, % of the
    /// field strength (see [`CalibrationSettings::max_offset_uncertainty`](super::CalibrationSettings::max_offset_uncertainty)).
    pub offset_uncertainty: f32,
    /// Planar model: the turn axis found in the data, a unit vector in the sensor frame (the
    /// direction of the samples' smallest spread). `None` for the 3-D models.
    pub turn_axis: Option<Vec3>,
}

/// The validity checks of one fit, run strictly (the first failure is the fit's error) or
/// leniently (failures are recorded and the fit goes on).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Checks {
    pub strict: bool,
    pub warnings: Warnings,
}

impl Checks {
    pub fn new(strict: bool) -> Self {
        Self {
            strict,
            warnings: Warnings::default(),
        }
    }

    /// Passes `result` on when strict; otherwise records its failure and passes.
    pub fn check(&mut self, result: Result<(), CalibrationError>) -> Result<(), CalibrationError> {
        match result {
            Err(e) if !self.strict => {
                self.warnings.push(e);
                Ok(())
            }
            other => other,
        }
    }
}
