//! The streaming magnetometer calibrator for firmware: samples one at a time, fixed memory.
//!
//! **Memory budget: under 4 KiB** (`size_of::<MagCalibrator>()` is 4020 bytes; the budget is
//! asserted at compile time for every target, the MCU's included, and by a test), of which
//! 3780 bytes are the sample store: [`STORE_CAPACITY`] = 540 samples of three `i16` at
//! 1/16 µT (±2047 µT per axis; the quantisation adds 0.018 µT RMS, far below any sensor's noise)
//! plus one region tag each.
//!
//! **Uniform coverage.** Each sample is filed under the equal-area region (one of
//! [`REGION_COUNT`] = 54, about 30° across) of its direction from the current estimate of the
//! sphere's centre. A region holds at most 10 samples; a new sample for a full region replaces
//! that region's oldest, so lingering in one orientation refreshes that region instead of
//! piling up samples that would bias the fit. When the store is full, a sample for a region
//! with room replaces one from the most crowded region. The centre comes from a sphere fit of
//! the store, first after 50 samples (until then samples are kept unfiled), then every 25
//! samples. A sample keeps the region it was filed under: re-filing old samples around a new
//! centre could empty a region, and the coverage shown to a user would fall back. So a region,
//! once hit, stays hit, and coverage never decreases until [`reset`](MagCalibrator::reset).
//!
//! **Feedback.** [`coverage`](MagCalibrator::coverage) is the fraction of regions that hold a
//! sample (0 until a first sphere fit succeeds); [`gaps`](MagCalibrator::gaps) says which body
//! axes have never pointed along the field, with a hint a UI can show ("tilt nose down");
//! [`quality`](MagCalibrator::quality) gives the fit error and the residual RMS of a solution.
//! [`solve`](MagCalibrator::solve) runs the batch fit on the store on demand.
//!
//! ```
//! use ecompass_core::calibration::{CalibrationSettings, MagCalibrator, MagModel};
//! use glam::Vec3;
//!
//! let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
//! assert!(calibrator.add(Vec3::new(f32::NAN, 0.0, 0.0)).is_err()); // rejected, nothing stored
//! assert_eq!(calibrator.len(), 0);
//! let golden = core::f32::consts::PI * (3.0 - 5f32.sqrt());
//! for k in 0..400 {
//!     let z = 1.0 - (k as f32 + 0.5) / 200.0;
//!     let r = (1.0 - z * z).sqrt();
//!     let b = 45.0 * Vec3::new(r * (golden * k as f32).cos(), r * (golden * k as f32).sin(), z);
//!     calibrator.add(b + Vec3::new(10.0, -20.0, 5.0)).unwrap();
//! }
//! assert!(calibrator.coverage() > 0.95);
//! assert!(calibrator.gaps().is_empty());
//! let cal = calibrator.solve(MagModel::Auto).unwrap();
//! assert!((cal.hard_iron - Vec3::new(10.0, -20.0, 5.0)).length() < 0.05);
//! ```
use super::batch::{calibrate_set, check_range, to_physical};
use super::quadric::{algebraic_fit, scatter, Shape};
use super::regions::{region_of, REGION_COUNT};
use super::samples::{spread, SampleSet};
use super::{CalibrationError, CalibrationSettings, MagCalibration, MagModel};
use crate::conventions::Frame;
use glam::Vec3;

/// Samples the store holds.
pub const STORE_CAPACITY: usize = 540;
/// Samples one region may hold.
const REGION_SLOTS: u16 = 10;
/// Store resolution, µT per count.
const RESOLUTION: f32 = 1.0 / 16.0;
/// Largest storable component, µT.
const STORE_RANGE: f32 = 2047.0;
/// Accepted samples between re-estimates of the centre.
const RECENTRE_EVERY: u16 = 25;
/// Samples needed before the first centre estimate.
const MIN_FOR_CENTRE: usize = 50;
/// Region tag of a sample stored before the first centre estimate.
const UNFILED: u8 = u8::MAX;

/// A body axis, for [`Gaps`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BodyAxis {
    /// +x (forward).
    PlusX,
    /// −x.
    MinusX,
    /// +y (right in NED/FRD, left in ENU/FLU).
    PlusY,
    /// −y.
    MinusY,
    /// +z (down in NED/FRD, up in ENU/FLU).
    PlusZ,
    /// −z.
    MinusZ,
}

impl BodyAxis {
    /// All six, in bit order of [`Gaps`].
    pub const ALL: [BodyAxis; 6] = [
        BodyAxis::PlusX,
        BodyAxis::MinusX,
        BodyAxis::PlusY,
        BodyAxis::MinusY,
        BodyAxis::PlusZ,
        BodyAxis::MinusZ,
    ];

    /// The axis as a unit vector in the body (sensor) frame.
    pub fn vector(self) -> Vec3 {
        match self {
            BodyAxis::PlusX => Vec3::X,
            BodyAxis::MinusX => Vec3::NEG_X,
            BodyAxis::PlusY => Vec3::Y,
            BodyAxis::MinusY => Vec3::NEG_Y,
            BodyAxis::PlusZ => Vec3::Z,
            BodyAxis::MinusZ => Vec3::NEG_Z,
        }
    }

    /// What the user should do so that this axis points along the field, for a field that
    /// points downwards (positive inclination: the northern hemisphere; in the southern one,
    /// read "up" for "down"). Facing magnetic north makes it exact.
    pub fn hint(self, frame: Frame) -> &'static str {
        match (self, frame) {
            (BodyAxis::PlusX, _) => "tilt nose down",
            (BodyAxis::MinusX, _) => "tilt nose up",
            (BodyAxis::PlusY, Frame::Ned) | (BodyAxis::MinusY, Frame::Enu) => {
                "roll right side down"
            }
            (BodyAxis::MinusY, Frame::Ned) | (BodyAxis::PlusY, Frame::Enu) => "roll left side down",
            (BodyAxis::PlusZ, Frame::Ned) | (BodyAxis::MinusZ, Frame::Enu) => "hold level",
            (BodyAxis::MinusZ, Frame::Ned) | (BodyAxis::PlusZ, Frame::Enu) => "turn upside down",
        }
    }
}

/// The body axes that have not yet pointed within 45° of the field (a bit set over
/// [`BodyAxis::ALL`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Gaps(pub u8);

impl Gaps {
    /// Whether `axis` is missing.
    pub fn contains(self, axis: BodyAxis) -> bool {
        let bit = BodyAxis::ALL.iter().position(|&a| a == axis).unwrap_or(0);
        self.0 & (1 << bit) != 0
    }

    /// Whether nothing is missing.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The missing axes.
    pub fn iter(self) -> impl Iterator<Item = BodyAxis> {
        BodyAxis::ALL
            .into_iter()
            .enumerate()
            .filter(move |(i, _)| self.0 & (1 << i) != 0)
            .map(|(_, a)| a)
    }
}

/// Quality of a solution on the stored samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quality {
    /// Coverage of the sphere of directions, 0..1 (see [`MagCalibrator::coverage`]).
    pub coverage: f32,
    /// The solution's fit error, % of the field strength (see [`MagCalibration::fit_error`]).
    pub fit_error: f32,
    /// RMS of `|apply(m)| − field_strength` over the stored samples, µT (outliers included).
    pub residual_rms: f32,
}

// The 4 KiB budget, checked for whatever target this is compiled for.
const _: () = assert!(core::mem::size_of::<MagCalibrator>() <= 4096);

/// The streaming calibrator (see the module docs). 4 KiB, no heap.
#[derive(Clone, Debug)]
pub struct MagCalibrator {
    settings: CalibrationSettings,
    store: [[i16; 3]; STORE_CAPACITY],
    region: [u8; STORE_CAPACITY],
    counts: [u16; REGION_COUNT],
    cursor: [u8; REGION_COUNT],
    len: u16,
    since_recentre: u16,
    unfiled_cursor: u16,
    centre: Vec3,
    centred: bool,
}

impl SampleSet for MagCalibrator {
    fn count(&self) -> usize {
        self.len as usize
    }
    fn sample(&self, i: usize) -> Vec3 {
        let s = self.store[i];
        Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32) * RESOLUTION
    }
}

impl MagCalibrator {
    /// An empty calibrator.
    pub fn new(settings: CalibrationSettings) -> Self {
        Self {
            settings,
            store: [[0; 3]; STORE_CAPACITY],
            region: [0; STORE_CAPACITY],
            counts: [0; REGION_COUNT],
            cursor: [0; REGION_COUNT],
            len: 0,
            since_recentre: 0,
            unfiled_cursor: 0,
            centre: Vec3::ZERO,
            centred: false,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &CalibrationSettings {
        &self.settings
    }

    /// Number of stored samples (at most [`STORE_CAPACITY`]).
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether no sample is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets all samples.
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// Stored sample `i` (µT, as quantised), `None` past the end.
    pub fn get(&self, i: usize) -> Option<Vec3> {
        (i < self.len()).then(|| self.sample(i))
    }

    /// Adds one magnetometer sample, µT. A non-finite sample or one beyond ±2047 µT per axis
    /// is rejected and leaves the calibrator unchanged.
    pub fn add(&mut self, mag: Vec3) -> Result<(), CalibrationError> {
        if !mag.is_finite() {
            return Err(CalibrationError::NonFiniteInput { index: 0 });
        }
        let magnitude = mag.abs().max_element();
        if magnitude > STORE_RANGE {
            return Err(CalibrationError::SampleOutOfRange {
                magnitude,
                max: STORE_RANGE,
            });
        }
        let q = [
            libm::roundf(mag.x / RESOLUTION) as i16,
            libm::roundf(mag.y / RESOLUTION) as i16,
            libm::roundf(mag.z / RESOLUTION) as i16,
        ];
        if self.centred {
            let stored = Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32) * RESOLUTION;
            self.place(q, region_of(stored - self.centre));
        } else {
            self.place_unfiled(q);
        }
        self.since_recentre += 1;
        if self.since_recentre >= RECENTRE_EVERY && self.len() >= MIN_FOR_CENTRE {
            self.since_recentre = 0;
            self.recentre();
        }
        Ok(())
    }

    /// Stores a sample before the first centre estimate (round robin once the store is full,
    /// which only a store filled without any rotation reaches).
    fn place_unfiled(&mut self, q: [i16; 3]) {
        let i = if self.len() < STORE_CAPACITY {
            self.len += 1;
            self.len() - 1
        } else {
            self.unfiled_cursor = (self.unfiled_cursor + 1) % STORE_CAPACITY as u16;
            self.unfiled_cursor as usize
        };
        self.store[i] = q;
        self.region[i] = UNFILED;
    }

    fn place(&mut self, q: [i16; 3], r: usize) {
        if self.counts[r] >= REGION_SLOTS {
            self.replace_in(r, q, r);
        } else if self.len() < STORE_CAPACITY {
            let i = self.len();
            self.store[i] = q;
            self.region[i] = r as u8;
            self.counts[r] += 1;
            self.len += 1;
        } else {
            let crowded = (0..REGION_COUNT)
                .max_by_key(|&k| self.counts[k])
                .unwrap_or(0);
            self.replace_in(crowded, q, r);
        }
    }

    /// Overwrites the next sample (round robin, i.e. the oldest) of region `old` with `q`, now
    /// in region `new`.
    fn replace_in(&mut self, old: usize, q: [i16; 3], new: usize) {
        let count = self.counts[old].max(1) as usize;
        let nth = self.cursor[old] as usize % count;
        let Some(i) = (0..self.len())
            .filter(|&i| self.region[i] as usize == old)
            .nth(nth)
        else {
            return;
        };
        self.store[i] = q;
        self.region[i] = new as u8;
        self.cursor[old] = ((nth + 1) % count) as u8;
        self.counts[old] -= 1;
        self.counts[new] += 1;
    }

    /// Re-estimates the centre by a sphere fit of the store; the first time, files the samples
    /// stored so far.
    fn recentre(&mut self) {
        let Ok(sp) = spread(self) else { return };
        if sp.thickness() < self.settings.min_thickness {
            return;
        }
        let m = scatter(self, &sp);
        let Ok(sphere) = algebraic_fit(&m, Shape::HardIron) else {
            return;
        };
        let Ok((centre, _, field)) = to_physical(&sphere, &sp) else {
            return;
        };
        let s = &self.settings;
        if check_range(field, s.min_field_strength, s.max_field_strength).is_err() {
            return;
        }
        self.centre = centre;
        if !self.centred {
            self.centred = true;
            for i in 0..self.len() {
                let r = region_of(self.sample(i) - centre);
                self.region[i] = r as u8;
                self.counts[r] += 1;
            }
        }
    }

    /// Fraction of the 54 equal-area regions of field directions that hold a sample, 0..1;
    /// 0 until a first sphere fit has located the centre.
    pub fn coverage(&self) -> f32 {
        if !self.centred {
            return 0.0;
        }
        self.counts.iter().filter(|&&c| c > 0).count() as f32 / REGION_COUNT as f32
    }

    /// The regions (bit `i` = region `i`, see [`region_centre`](super::region_centre)) that
    /// hold no sample yet, e.g. to draw the missing patches on a sphere; all of them until a
    /// first sphere fit has located the centre.
    pub fn missing_regions(&self) -> u64 {
        let all = (1u64 << REGION_COUNT) - 1;
        if !self.centred {
            return all;
        }
        let hit = (0..REGION_COUNT)
            .filter(|&k| self.counts[k] > 0)
            .fold(0u64, |m, k| m | 1 << k);
        all & !hit
    }

    /// The body axes that have never pointed within 45° of the field; all of them until a
    /// first sphere fit has located the centre.
    pub fn gaps(&self) -> Gaps {
        if !self.centred {
            return Gaps(0b11_1111);
        }
        let mut seen = 0u8;
        for i in 0..self.len() {
            let u = (self.sample(i) - self.centre).normalize_or_zero();
            for (bit, axis) in BodyAxis::ALL.iter().enumerate() {
                if u.dot(axis.vector()) >= core::f32::consts::FRAC_1_SQRT_2 {
                    seen |= 1 << bit;
                }
            }
        }
        Gaps(!seen & 0b11_1111)
    }

    /// Solves for `model` on the stored samples (the batch fit, see [`super::calibrate`]).
    pub fn solve(&self, model: MagModel) -> Result<MagCalibration, CalibrationError> {
        calibrate_set(self, model, &self.settings)
    }

    /// Coverage, fit error and residual RMS of `calibration` on the stored samples.
    pub fn quality(&self, calibration: &MagCalibration) -> Quality {
        let n = self.len();
        let mut sum = 0.0f32;
        for i in 0..n {
            let r = calibration.apply(self.sample(i)).length() - calibration.field_strength;
            sum += r * r;
        }
        Quality {
            coverage: self.coverage(),
            fit_error: calibration.fit_error,
            residual_rms: if n > 0 {
                libm::sqrtf(sum / n as f32)
            } else {
                0.0
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_the_memory_budget() {
        let size = core::mem::size_of::<MagCalibrator>();
        assert!(size <= 4096, "MagCalibrator is {size} bytes");
    }

    #[test]
    fn rejected_samples_leave_the_state_unchanged() {
        let mut c = MagCalibrator::new(CalibrationSettings::default());
        for k in 0..30 {
            c.add(Vec3::new(k as f32, 40.0 - k as f32, 10.0)).unwrap();
        }
        let before = c.clone();
        assert!(c.add(Vec3::new(f32::INFINITY, 0.0, 0.0)).is_err());
        assert!(c.add(Vec3::new(0.0, 3000.0, 0.0)).is_err());
        assert_eq!(c.store, before.store);
        assert_eq!(c.len, before.len);
        assert_eq!(c.counts, before.counts);
    }

    #[test]
    fn lingering_does_not_pile_up() {
        let mut c = MagCalibrator::new(CalibrationSettings::default());
        let golden = core::f32::consts::PI * (3.0 - libm::sqrtf(5.0));
        for k in 0..300 {
            let z = 1.0 - (k as f32 + 0.5) / 150.0;
            let r = libm::sqrtf(1.0 - z * z);
            let a = golden * k as f32;
            c.add(Vec3::new(r * libm::cosf(a), r * libm::sinf(a), z) * 45.0)
                .unwrap();
        }
        assert!(c.centred);
        let before = c.len();
        for k in 0..1000 {
            let jitter = (k % 7) as f32 * 0.1;
            c.add(Vec3::new(30.0 + jitter, 0.0, 30.0)).unwrap();
        }
        let r = region_of(Vec3::new(30.0, 0.0, 30.0) - c.centre);
        assert_eq!(c.counts[r], REGION_SLOTS);
        assert!(c.len() <= before + REGION_SLOTS as usize);
    }
}
