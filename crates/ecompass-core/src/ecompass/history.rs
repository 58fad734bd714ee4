//! The last few samples with the attitude after each: when a motion is detected, the
//! detector has already lagged it for a few samples, and those are filtered again with the
//! moving model. The filter's current attitude is the newest entry's, so that a sample's
//! result is written once, into its own entry, and never copied.
use super::attitude::{Attitude, Sample};
use super::measurement::{Measurement, Variances};
use super::settings::MAX_ONSET_SAMPLES;
#[cfg(test)]
use glam::Quat;
use glam::Vec3;

/// One sample as the attitude filter took it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Entry {
    /// The attitude after the sample.
    pub after: Attitude,
    pub sample: Sample,
}

/// Slots of the ring: [`MAX_ONSET_SAMPLES`] − 1 samples, the slot whose attitude is the one
/// before the oldest of them, and the sample in progress.
const SLOTS: usize = MAX_ONSET_SAMPLES + 1;

/// A ring of the last [`MAX_ONSET_SAMPLES`] − 1 entries, and the next one being written (the
/// sample in progress, committed once it is accepted).
#[derive(Clone, Copy, Debug)]
pub(super) struct History {
    entries: [Entry; SLOTS],
    /// Where the next entry goes; the slot before it holds the current attitude.
    next: usize,
    /// Committed samples (at most `SLOTS − 2`).
    len: usize,
}

/// The placeholder of a slot before the first sample: never read (the first sample restarts
/// the history, and only committed entries are read), and all zero, so that a new history is
/// one `memset` (any other value is unrolled into 1.3 KB of stores).
const UNUSED: Entry = Entry {
    after: Attitude::ZERO,
    sample: Sample {
        measurement: Measurement {
            acc: Vec3::ZERO,
            mag: Vec3::ZERO,
            acc_length: 0.0,
            mag_length: 0.0,
        },
        variances: Variances {
            gravity: 0.0,
            field: 0.0,
        },
        field_extra: 0.0,
    },
};

impl History {
    /// A history before the first sample.
    pub fn empty() -> Self {
        Self {
            entries: [UNUSED; SLOTS],
            next: 1,
            len: 0,
        }
    }

    /// A history whose current attitude is `start` and which holds no sample yet.
    #[cfg(test)]
    pub fn new(start: Attitude) -> Self {
        let mut history = Self::empty();
        history.restart(start);
        history
    }

    /// Forgets every sample and makes `start` the current attitude, in place (a new history
    /// would be a temporary of its whole size on the stack).
    pub fn restart(&mut self, start: Attitude) {
        self.entries[0].after = start;
        self.next = 1;
        self.len = 0;
    }

    /// Back to [`History::empty`], in place.
    pub fn clear(&mut self) {
        self.restart(Attitude::ZERO);
    }

    #[inline]
    fn slot_before(&self, i: usize) -> usize {
        (i + SLOTS - 1) % SLOTS
    }

    /// The attitude after the last committed sample (or the start).
    pub fn current(&self) -> &Attitude {
        &self.entries[self.slot_before(self.next)].after
    }

    /// The current attitude and the entry of the sample in progress (not part of the history
    /// until committed), to step the one into the other. (`None` cannot happen: the two are
    /// always different slots.)
    #[inline]
    pub fn current_and_next(&mut self) -> Option<(&Attitude, &mut Entry)> {
        let (before, rest) = self.entries.split_at_mut(self.next % SLOTS);
        let (next, after) = rest.split_first_mut()?;
        let current = before.last().or(after.last())?;
        Some((&current.after, next))
    }

    /// The entry of the sample in progress.
    #[inline]
    pub fn next_entry(&mut self) -> &mut Entry {
        &mut self.entries[self.next]
    }

    /// The entry of the sample in progress.
    #[inline]
    pub fn peek_next(&self) -> &Entry {
        &self.entries[self.next]
    }

    /// Makes the sample in progress the newest entry (and its attitude the current one).
    #[inline]
    pub fn commit(&mut self) {
        self.next = (self.next + 1) % SLOTS;
        self.len = (self.len + 1).min(SLOTS - 2);
    }

    /// The last committed entry, if any.
    #[inline]
    pub fn previous(&self) -> Option<&Entry> {
        (self.len > 0).then(|| &self.entries[self.slot_before(self.next)])
    }

    /// The attitude before the last `n` committed entries and those entries, oldest first, or
    /// `None` if fewer are stored.
    pub fn last(&self, n: usize) -> Option<(&Attitude, impl Iterator<Item = &Entry>)> {
        (n <= self.len).then(|| {
            let start = (self.next + SLOTS - n) % SLOTS;
            let before = &self.entries[self.slot_before(start)].after;
            (
                before,
                (0..n).map(move |i| &self.entries[(start + i) % SLOTS]),
            )
        })
    }
}

/// Equal histories hold the same current attitude and committed entries (the entry in progress
/// is scratch).
impl PartialEq for History {
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len
            && match (self.last(self.len), other.last(other.len)) {
                (Some((a0, a)), Some((b0, b))) => a0 == b0 && a.eq(b),
                _ => false,
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_entries_come_oldest_first_across_the_wrap() {
        let start = Attitude::new(Quat::IDENTITY, 1.0, 0.0, 0.0);
        let mut h = History::new(start);
        assert!(h.last(1).is_none());
        assert_eq!(h.current(), &start);
        assert!(h.previous().is_none());
        let mut e = h.entries[0];
        for k in 0..(MAX_ONSET_SAMPLES + 3) {
            e.sample.field_extra = k as f32;
            e.after = Attitude::new(Quat::IDENTITY, k as f32, 0.0, 0.0);
            let (current, next) = h.current_and_next().unwrap();
            let want = if k == 0 { 1.0 } else { k as f32 - 1.0 };
            assert_eq!(current.heading_variance(), want);
            *next = e;
            h.commit();
        }
        let n = MAX_ONSET_SAMPLES as f32 + 3.0;
        let (before, entries) = h.last(4).unwrap();
        assert_eq!(before.heading_variance(), n - 5.0);
        let mut got = [0.0; 4];
        for (g, e) in got.iter_mut().zip(entries) {
            *g = e.sample.field_extra;
        }
        assert_eq!(got, [n - 4.0, n - 3.0, n - 2.0, n - 1.0]);
        assert_eq!(h.previous().map(|e| e.sample.field_extra), Some(n - 1.0));
        assert_eq!(h.current().heading_variance(), n - 1.0);
        // All the samples it keeps, with the attitude before the oldest.
        let keep = MAX_ONSET_SAMPLES - 1;
        let (before, _) = h.last(keep).unwrap();
        assert_eq!(before.heading_variance(), n - 1.0 - keep as f32);
        assert!(h.last(keep + 1).is_none());
        // The entry in progress is not part of the history.
        let unchanged = h;
        h.next_entry().sample.field_extra = -1.0;
        assert_eq!(h, unchanged);
    }
}
