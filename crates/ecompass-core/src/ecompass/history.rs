//! The last few samples with the attitude before each: when a motion is detected, the
//! detector has already lagged it for a few samples, and those are filtered again with the
//! moving model.
use super::attitude::Attitude;
use super::measurement::{Measurement, Variances};
use super::settings::MAX_ONSET_SAMPLES;
use glam::{Quat, Vec3};

/// One sample as the attitude filter took it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Entry {
    /// The attitude before the sample.
    pub before: Attitude,
    pub measurement: Measurement,
    pub variances: Variances,
    pub field_extra: f32,
}

/// A ring of the last [`MAX_ONSET_SAMPLES`] − 1 entries, and the next one being written (the
/// sample in progress, committed once it is accepted).
#[derive(Clone, Copy, Debug)]
pub(super) struct History {
    entries: [Entry; MAX_ONSET_SAMPLES],
    /// Where the next entry goes.
    next: usize,
    len: usize,
}

impl History {
    pub fn new() -> Self {
        let placeholder = Entry {
            before: Attitude::new(Quat::IDENTITY, 0.0, 0.0, 0.0),
            measurement: Measurement {
                acc: Vec3::Z,
                mag: Vec3::Y,
                acc_length: 0.0,
                mag_length: 0.0,
            },
            variances: Variances {
                gravity: 0.0,
                field: 0.0,
            },
            field_extra: 0.0,
        };
        Self {
            entries: [placeholder; MAX_ONSET_SAMPLES],
            next: 0,
            len: 0,
        }
    }

    /// The entry of the sample in progress (not part of the history until committed).
    #[inline]
    pub fn next_entry(&mut self) -> &mut Entry {
        &mut self.entries[self.next]
    }

    /// The entry of the sample in progress.
    #[inline]
    pub fn peek_next(&self) -> &Entry {
        &self.entries[self.next]
    }

    /// Makes the sample in progress the newest entry.
    #[inline]
    pub fn commit(&mut self) {
        self.next = (self.next + 1) % MAX_ONSET_SAMPLES;
        self.len = (self.len + 1).min(MAX_ONSET_SAMPLES - 1);
    }

    /// The last `n` committed entries, oldest first, or `None` if fewer are stored.
    /// The last committed entry, if any.
    #[inline]
    pub fn previous(&self) -> Option<&Entry> {
        (self.len > 0)
            .then(|| &self.entries[(self.next + MAX_ONSET_SAMPLES - 1) % MAX_ONSET_SAMPLES])
    }

    pub fn last(&self, n: usize) -> Option<impl Iterator<Item = &Entry>> {
        (n <= self.len).then(|| {
            let start = (self.next + MAX_ONSET_SAMPLES - n) % MAX_ONSET_SAMPLES;
            (0..n).map(move |i| &self.entries[(start + i) % MAX_ONSET_SAMPLES])
        })
    }
}

/// Equal histories hold the same committed entries (the entry in progress is scratch).
impl PartialEq for History {
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len
            && match (self.last(self.len), other.last(other.len)) {
                (Some(a), Some(b)) => a.eq(b),
                _ => false,
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_entries_come_oldest_first_across_the_wrap() {
        let mut h = History::new();
        let mut e = h.entries[0];
        assert!(h.last(1).is_none());
        for k in 0..(MAX_ONSET_SAMPLES + 3) {
            e.field_extra = k as f32;
            *h.next_entry() = e;
            h.commit();
        }
        let mut got = [0.0; 4];
        for (g, e) in got.iter_mut().zip(h.last(4).unwrap()) {
            *g = e.field_extra;
        }
        let n = MAX_ONSET_SAMPLES as f32 + 3.0;
        assert_eq!(got, [n - 4.0, n - 3.0, n - 2.0, n - 1.0]);
        assert_eq!(h.previous().map(|e| e.field_extra), Some(n - 1.0));
        assert!(History::new().previous().is_none());
        assert!(h.last(MAX_ONSET_SAMPLES).is_none());
        // The entry in progress is not part of the history.
        let before = h;
        h.next_entry().field_extra = -1.0;
        assert_eq!(h, before);
    }
}
