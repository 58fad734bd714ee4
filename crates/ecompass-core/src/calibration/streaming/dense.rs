//! The streaming store as the dense sample set the batch fits read.
use super::{MagCalibrator, REGION_SLOTS, STORE_CAPACITY};
use crate::calibration::samples::SampleSet;
use glam::Vec3;

/// The stored samples indexed densely `0..len` (for the batch fits, which index samples so),
/// through a table of their slots built once per solve: 1 KiB of stack for the solve, against
/// a walk or a step over the regions' counts for every sample read (a fifth of the solve's
/// instructions on a Cortex-M4F).
pub(super) struct Dense<'a> {
    calibrator: &'a MagCalibrator,
    /// The slot of every stored sample, in store order.
    slots: [u16; STORE_CAPACITY],
}

impl<'a> Dense<'a> {
    /// The dense view of `calibrator`'s store.
    pub fn new(calibrator: &'a MagCalibrator) -> Self {
        // What `occupied` yields, by plain loops (its iterator chain was 0.7 KB on a Cortex-M4F).
        let mut slots = [0u16; STORE_CAPACITY];
        let c = calibrator;
        if c.centred {
            let mut entries = slots.iter_mut();
            for (region, &count) in c.counts.iter().enumerate() {
                let first = (region * REGION_SLOTS) as u16;
                // The range first: `zip` stops on it without taking another entry.
                for (slot, entry) in (first..first + u16::from(count)).zip(entries.by_ref()) {
                    *entry = slot;
                }
            }
        } else {
            for (entry, slot) in slots.iter_mut().zip(0..c.len() as u16) {
                *entry = slot;
            }
        }
        Self { calibrator, slots }
    }

    /// The slot of sample `i < len` (0 past the end).
    pub fn slot(&self, i: usize) -> usize {
        self.slots.get(i).map_or(0, |&slot| slot as usize)
    }
}

impl SampleSet for Dense<'_> {
    fn count(&self) -> usize {
        self.calibrator.len()
    }
    extern "C" fn sample(&self, i: usize) -> Vec3 {
        self.calibrator.store.sample(self.slot(i))
    }
}
