//! The streaming magnetometer calibrator for firmware: samples one at a time, fixed memory.
//!
//! **Memory budget: under 4 KiB** (`size_of::<MagCalibrator>()` is asserted ≤ 4096 bytes at
//! compile time for every target, the MCU's included, and by a test), of which 3240 bytes are
//! the sample store: [`STORE_CAPACITY`] = 540 samples of three `i16` at 1/16 µT (±2047 µT per
//! axis; the quantisation adds 0.018 µT RMS, far below any sensor's noise).
//!
//! **Uniform coverage.** Each sample is filed under the equal-area region (one of
//! [`REGION_COUNT`] = 54, about 30° across) of its direction from the current estimate of the
//! sphere's centre. The store is laid out by region: 10 slots each, so a region holds at most
//! 10 samples, and a new sample for a full region replaces that region's oldest. Lingering in
//! one orientation refreshes that region instead of piling up samples that would bias the fit.
//! The centre comes from a sphere fit, first after 50 samples (until then samples are kept
//! unfiled, in arrival order), then every 25 samples. A sample keeps the region it was filed
//! under: re-filing old samples around a new centre could empty a region, and the coverage shown
//! to a user would fall back. So a region, once hit, stays hit, and coverage never decreases
//! until [`reset`](MagCalibrator::reset).
//!
//! **Cost per sample: constant.** The sphere fit that places the centre needs only the sums of
//! the samples' first, second and third powers; they are kept as exact integer sums of the
//! stored counts (a replaced sample is subtracted exactly), so a re-centre is a 3×3 solve, not a
//! pass over the store, and `add` never scans the store.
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
use super::batch::{calibrate_set, check_range};
pub use super::feedback::{BodyAxis, Gaps, Quality};
use dense::Dense;

mod dense;
use super::moments::Moments;
use super::regions::{region_of, REGION_COUNT};
use super::store::{dequantise, quantise, Store, RESOLUTION, STORE_CAPACITY};
use super::{
    CalibrationError, CalibrationReport, CalibrationSettings, MagCalibration, MagModel, Validity,
};
use glam::Vec3;

/// Samples one region may hold (its slots in the store).
const REGION_SLOTS: usize = 10;
/// Largest storable component, µT.
const STORE_RANGE: f32 = 2047.0;
/// Accepted samples between re-estimates of the centre.
const RECENTRE_EVERY: u16 = 25;
/// Samples needed before the first centre estimate.
const MIN_FOR_CENTRE: usize = 50;
/// Marks a free slot while the unfiled samples are being filed (no quantised sample has it:
/// |count| ≤ 2047 · 16).
const EMPTY: i16 = i16::MIN;

const _: () = assert!(STORE_CAPACITY == REGION_COUNT * REGION_SLOTS);
// `regions_hit` counts four regions at a time on counts below 128.
const _: () = assert!(REGION_SLOTS < 128);

// The 4 KiB budget, checked for whatever target this is compiled for.
const _: () = assert!(core::mem::size_of::<MagCalibrator>() <= 4096);

/// The streaming calibrator (see the module docs). 4 KiB, no heap.
#[derive(Clone, Debug)]
pub struct MagCalibrator {
    settings: CalibrationSettings,
    /// Once centred: region `r` holds its samples in slots `10 r .. 10 r + counts[r]`, oldest
    /// first until the region is full. Before: slots `0 .. len` in arrival order.
    store: Store,
    /// Samples per region (0 before the first centre estimate).
    counts: [u8; REGION_COUNT],
    /// Per full region, the slot (0..10) its next sample replaces (the oldest).
    cursor: [u8; REGION_COUNT],
    len: u16,
    since_recentre: u16,
    /// Before the first centre estimate, the slot the next sample replaces once the store is
    /// full (only a store filled without any rotation gets there).
    unfiled_cursor: u16,
    centre: Vec3,
    centred: bool,
    moments: Moments,
}

impl MagCalibrator {
    /// An empty calibrator.
    pub fn new(settings: CalibrationSettings) -> Self {
        Self {
            settings,
            store: Store::new(),
            counts: [0; REGION_COUNT],
            cursor: [0; REGION_COUNT],
            len: 0,
            since_recentre: 0,
            unfiled_cursor: 0,
            centre: Vec3::ZERO,
            centred: false,
            moments: Moments::default(),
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
        // In place: `*self = Self::new(..)` would build a second calibrator on the stack. The
        // exhaustive pattern makes a new field a compile error here until it is reset too.
        let Self {
            settings: _,
            store,
            counts,
            cursor,
            len,
            since_recentre,
            unfiled_cursor,
            centre,
            centred,
            moments,
        } = self;
        store.clear();
        counts.fill(0);
        cursor.fill(0);
        (*len, *since_recentre, *unfiled_cursor) = (0, 0, 0);
        (*centre, *centred) = (Vec3::ZERO, false);
        *moments = Moments::default();
    }

    /// Stored sample `i` (µT, as quantised; in store order, `0..len()`), `None` past the end.
    pub fn get(&self, i: usize) -> Option<Vec3> {
        self.occupied().nth(i).map(|slot| self.store.sample(slot))
    }

    /// The slots that hold a sample, in store order.
    fn occupied(&self) -> impl Iterator<Item = usize> + '_ {
        // Unfiled: one run, slots 0..len; filed: each region's run of slots.
        let runs = if self.centred { REGION_COUNT } else { 1 };
        (0..runs).flat_map(move |r| {
            if self.centred {
                let first = r * REGION_SLOTS;
                first..first + self.counts[r] as usize
            } else {
                0..self.len()
            }
        })
    }

    /// Calls `f` with every stored sample (µT) in store order, what [`occupied`](Self::occupied)
    /// yields, by plain loops (the iterator chain inlined into a firmware's `quality` call was
    /// 0.6 KB on a Cortex-M4F).
    fn for_each_sample(&self, mut f: impl FnMut(Vec3)) {
        if self.centred {
            for (region, &count) in self.counts.iter().enumerate() {
                let first = region * REGION_SLOTS;
                for slot in first..first + count as usize {
                    f(self.store.sample(slot));
                }
            }
        } else {
            for slot in 0..self.len() {
                f(self.store.sample(slot));
            }
        }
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
        let q = [quantise(mag.x), quantise(mag.y), quantise(mag.z)];
        if self.centred {
            self.place(q, region_of(dequantise(q) - self.centre));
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

    /// Writes `q` into `slot`, keeping the moments exact (`replaces`: the slot held a sample).
    fn put(&mut self, slot: usize, q: [i16; 3], replaces: bool) {
        if replaces {
            self.moments.replace(self.store.get(slot), q);
        } else {
            self.len += 1;
            self.moments.add(q);
        }
        self.store.set(slot, q);
    }

    /// Stores a sample before the first centre estimate (round robin once the store is full,
    /// which only a store filled without any rotation reaches).
    fn place_unfiled(&mut self, q: [i16; 3]) {
        if self.len() < STORE_CAPACITY {
            self.put(self.len(), q, false);
        } else {
            self.unfiled_cursor = (self.unfiled_cursor + 1) % STORE_CAPACITY as u16;
            self.put(self.unfiled_cursor as usize, q, true);
        }
    }

    /// Files `q` under region `r`: into a free slot, or over the region's oldest sample.
    fn place(&mut self, q: [i16; 3], r: usize) {
        let count = self.counts[r] as usize;
        if count < REGION_SLOTS {
            self.counts[r] += 1;
            self.put(r * REGION_SLOTS + count, q, false);
        } else {
            let k = self.cursor[r] as usize;
            self.cursor[r] = ((k + 1) % REGION_SLOTS) as u8;
            self.put(r * REGION_SLOTS + k, q, true);
        }
    }

    /// Re-estimates the centre by a sphere fit of the store (from the exact moments); the first
    /// time, files the samples stored so far.
    #[inline(never)] // every 25 samples: out of the per-sample path
    fn recentre(&mut self) {
        let Some((centre, radius, thickness)) = self.moments.sphere(self.len()) else {
            return;
        };
        if thickness < self.settings.min_recentre_thickness {
            return;
        }
        let s = &self.settings;
        if check_range(
            radius * RESOLUTION,
            s.min_field_strength,
            s.max_field_strength,
        )
        .is_err()
        {
            return;
        }
        self.centre = centre * RESOLUTION;
        if !self.centred {
            self.file_unfiled();
        }
    }

    /// Moves the samples stored in arrival order into their regions' slots, in place (each
    /// sample is moved once); samples beyond a region's slots are dropped.
    fn file_unfiled(&mut self) {
        let len = self.len();
        self.store.fill_from(len, [EMPTY; 3]);
        let mut filed = [0u8; REGION_COUNT];
        // A slot is final once it is below its region's fill mark.
        let is_final = |filed: &[u8; REGION_COUNT], slot: usize| {
            slot % REGION_SLOTS < filed[slot / REGION_SLOTS] as usize
        };
        for slot in 0..STORE_CAPACITY {
            // Follow the chain: the sample here goes to its region's next slot, whose content
            // (empty or an unfiled sample) comes here.
            while !is_final(&filed, slot) && self.store.get(slot)[0] != EMPTY {
                let q = self.store.get(slot);
                let r = region_of(dequantise(q) - self.centre);
                let count = filed[r] as usize;
                if count == REGION_SLOTS {
                    self.moments.remove(q);
                    self.len -= 1;
                    self.store.set(slot, [EMPTY; 3]);
                    break;
                }
                filed[r] += 1;
                let target = r * REGION_SLOTS + count;
                self.store.swap(slot, target);
            }
        }
        self.counts = filed;
        self.centred = true;
    }

    /// Fraction of the 54 equal-area regions of field directions that hold a sample, 0..1;
    /// 0 until a first sphere fit has located the centre.
    pub fn coverage(&self) -> f32 {
        if !self.centred {
            return 0.0;
        }
        self.regions_hit() as f32 / REGION_COUNT as f32
    }

    /// Number of regions that hold a sample, four counts at a time: a count is at most
    /// [`REGION_SLOTS`] < 128, so `c + 0x7f` sets bit 7 of its byte exactly when `c > 0`, with no
    /// carry into the next byte; those bits are summed per byte (at most 14 per byte) and the
    /// four byte sums added at the end (the byte-wise count, unrolled 54 times, was 0.5 KB on a
    /// Cortex-M4F).
    fn regions_hit(&self) -> u32 {
        let (words, rest) = self.counts.as_chunks::<4>();
        let mut lanes = 0u32;
        for w in words {
            lanes += ((u32::from_le_bytes(*w) + 0x7f7f_7f7f) & 0x8080_8080) >> 7;
        }
        let whole = lanes.wrapping_mul(0x0101_0101) >> 24;
        whole + rest.iter().map(|&c| u32::from(c > 0)).sum::<u32>()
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
        self.for_each_sample(|m| {
            let u = (m - self.centre).normalize_or_zero();
            for (bit, axis) in BodyAxis::ALL.iter().enumerate() {
                if u.dot(axis.vector()) >= core::f32::consts::FRAC_1_SQRT_2 {
                    seen |= 1 << bit;
                }
            }
        });
        Gaps(!seen & 0b11_1111)
    }

    /// Solves for `model` on the stored samples (the batch fit, see [`super::calibrate`]).
    pub fn solve(&self, model: MagModel) -> Result<MagCalibration, CalibrationError> {
        self.solve_report(model, Validity::Refuse)
            .map(|report| report.calibration)
    }

    /// [`solve`](Self::solve) with the fit's quality (see [`super::calibrate_report`]).
    pub fn solve_report(
        &self,
        model: MagModel,
        validity: Validity,
    ) -> Result<CalibrationReport, CalibrationError> {
        calibrate_set(
            &Dense::new(self),
            model,
            &self.settings,
            validity == Validity::Refuse,
        )
    }

    /// Coverage, fit error and residual RMS of `calibration` on the stored samples.
    pub fn quality(&self, calibration: &MagCalibration) -> Quality {
        let n = self.len();
        // From −0.0, as `Iterator::sum` adds (the same bits).
        let mut sum = -0.0f32;
        self.for_each_sample(|m| {
            let r = crate::fastmath::length(calibration.apply(m)) - calibration.field_strength;
            sum += r * r;
        });
        Quality {
            coverage: self.coverage(),
            fit_error: calibration.fit_error,
            residual_rms: if n > 0 {
                crate::fpu::sqrt(sum / n as f32)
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

    /// The word-wise count is the byte-wise one, for every count a region can hold.
    #[test]
    fn regions_hit_counts_the_nonempty_regions() {
        let mut c = MagCalibrator::new(CalibrationSettings::default());
        let mut rng = crate::test_rng::Lcg::new(3);
        for round in 0..200 {
            for count in c.counts.iter_mut() {
                let state = rng.next_u32();
                // Mostly empty in early rounds, mostly full later; every value 0..=10 occurs.
                *count = if (state >> 24) % 200 < round {
                    ((state >> 8) % (REGION_SLOTS as u32 + 1)) as u8
                } else {
                    0
                };
            }
            let expected = c.counts.iter().filter(|&&n| n > 0).count() as u32;
            assert_eq!(c.regions_hit(), expected, "{:?}", c.counts);
        }
        c.counts = [REGION_SLOTS as u8; REGION_COUNT];
        assert_eq!(c.regions_hit(), REGION_COUNT as u32);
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
        assert_eq!(c.moments, before.moments);
    }

    #[test]
    fn lingering_does_not_pile_up() {
        let mut c = MagCalibrator::new(CalibrationSettings::default());
        let golden = core::f32::consts::PI * (3.0 - crate::fpu::sqrt(5.0));
        for k in 0..300 {
            let z = 1.0 - (k as f32 + 0.5) / 150.0;
            let r = crate::fpu::sqrt(1.0 - z * z);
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
        assert_eq!(c.counts[r] as usize, REGION_SLOTS);
        assert!(c.len() <= before + REGION_SLOTS);
    }

    /// Points on a sphere of radius 45 µT about `centre`, with a deterministic wobble.
    fn sphere_points(n: usize, centre: Vec3, wobble: f32) -> impl Iterator<Item = Vec3> {
        let golden = core::f32::consts::PI * (3.0 - crate::fpu::sqrt(5.0));
        (0..n).map(move |k| {
            let z = 1.0 - (k as f32 + 0.5) * 2.0 / n as f32;
            let r = crate::fpu::sqrt(1.0 - z * z);
            let a = golden * k as f32;
            let radius = 45.0 + wobble * libm::sinf(7.0 * a);
            centre + Vec3::new(r * libm::cosf(a), r * libm::sinf(a), z) * radius
        })
    }

    #[test]
    fn moments_give_the_least_squares_sphere() {
        // Against the batch quadric fit of the same (quantised) samples with the sphere model.
        let centre = Vec3::new(31.0, -12.5, 60.0);
        let mut c = MagCalibrator::new(CalibrationSettings::default());
        for m in sphere_points(400, centre, 1.5) {
            c.add(m).unwrap();
        }
        let (fitted, radius, thickness) = c.moments.sphere(c.len()).unwrap();
        let batch = c.solve(MagModel::HardIron).unwrap();
        let fitted = fitted * RESOLUTION;
        assert!(
            (fitted - batch.hard_iron).length() < 0.05,
            "{fitted} vs {}",
            batch.hard_iron
        );
        assert!((fitted - centre).length() < 0.3, "{fitted}");
        assert!((radius * RESOLUTION - 45.0).abs() < 0.3, "{radius}");
        assert!(thickness > 0.9, "{thickness}");
        // The running sums equal sums taken afresh over what is stored.
        let mut fresh = Moments::default();
        for slot in c.occupied() {
            fresh.add(c.store.get(slot));
        }
        assert_eq!(fresh, c.moments);
        assert_eq!(c.occupied().count(), c.len());
        // The dense view reads the same samples in order, and out of order.
        let dense = Dense::new(&c);
        let mut slots = [0usize; STORE_CAPACITY];
        for (entry, slot) in slots.iter_mut().zip(c.occupied()) {
            *entry = slot;
        }
        for (i, &slot) in slots[..c.len()].iter().enumerate() {
            assert_eq!(dense.slot(i), slot);
        }
        for i in (0..c.len()).rev().step_by(7) {
            assert_eq!(dense.slot(i), slots[i]);
        }
    }

    #[test]
    fn filing_puts_every_sample_in_its_region_and_caps_regions() {
        // 200 samples before any centre (no recentre: they all arrive first), half of them in
        // one direction, then filed at once.
        let mut c = MagCalibrator::new(CalibrationSettings::default());
        let centre = Vec3::new(-20.0, 5.0, 10.0);
        for (k, m) in sphere_points(100, centre, 0.0).enumerate() {
            c.place_unfiled([0, 1, 2].map(|i| quantise(m[i])));
            let lingering = centre + Vec3::new(45.0, 0.0, 0.0) + Vec3::splat(0.1 * k as f32);
            c.place_unfiled([0, 1, 2].map(|i| quantise(lingering[i])));
        }
        assert_eq!(c.len(), 200);
        c.recentre();
        assert!(c.centred);
        assert!(c.len() < 200 && c.len() >= 100, "{}", c.len());
        for r in 0..REGION_COUNT {
            assert!(c.counts[r] as usize <= REGION_SLOTS);
            for slot in r * REGION_SLOTS..r * REGION_SLOTS + c.counts[r] as usize {
                assert_eq!(region_of(c.store.sample(slot) - c.centre), r);
            }
        }
        let mut fresh = Moments::default();
        for slot in c.occupied() {
            fresh.add(c.store.get(slot));
        }
        assert_eq!(fresh, c.moments);
    }
}
