//! Soak test of every driver on the simulated bus with random injected faults: NACK, a bus
//! error in the middle of a burst read, data never ready (stuck data-ready), and reads with no
//! new sample. Every fault must surface as its typed error, no successful read may return
//! stale or half-updated data (each value is compared with the simulator's truth of the sample
//! it must come from), and the stream must resume. Prints reads, faults injected, faults
//! surfaced and corrupt samples (which must be 0).
//!
//! The chip cases are shared with `tests/faults.rs` (`tests/common/mod.rs`).
use ecompass_core::sim::{Motion, Sample, SimConfig};
use ecompass_drivers::sim::*;
use ecompass_drivers::Error;
use embedded_hal::i2c::ErrorKind;
use glam::Vec3;

mod common;
use common::{cases, Case};

/// A small deterministic PRNG (xorshift64*), so the soak needs no dependency and is repeatable.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[derive(Default, Debug)]
struct Counts {
    reads: usize,
    ok: usize,
    not_ready_clean: usize,
    injected: usize,
    surfaced: usize,
    stale_probes: usize,
    /// HMC5883L only: a read with no new measurement returned the previous sample again.
    duplicates: usize,
    corrupt: usize,
}

/// Reads per chip.
const READS_PER_CHIP: usize = 10_000;

fn matches(c: &Case, values: &[Vec3], truth: &Sample) -> bool {
    values.len() == c.tol.len()
        && values
            .iter()
            .zip((c.truth)(truth))
            .zip(&c.tol)
            .all(|((v, t), tol)| (*v - t).abs().max_element() <= tol * 1.002 + 1e-5)
}

#[test]
fn soak_with_random_faults_every_fault_typed_no_corrupt_sample_stream_resumes() {
    let data = SimConfig {
        seed: 97,
        sample_rate: 20.0,
        duration: 60.0,
        motion: Motion::tumble(),
        ..SimConfig::default()
    }
    .simulate();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut total = Counts::default();
    for mut c in cases() {
        let mut n = Counts::default();
        let mut feed_at = 0usize;
        (c.init)().unwrap();
        // The sample fed last and not yet read successfully: what the next Ok must return.
        let mut pending: Option<Sample> = None;
        // The sample the last successful read returned.
        let mut last_read: Option<Sample> = None;
        let mut feed = |c: &Case, pending: &mut Option<Sample>| {
            let s = data[feed_at % data.len()];
            feed_at += 1;
            c.bus.feed(&s);
            *pending = Some(s);
        };
        let mut after_error = false;
        while n.reads < READS_PER_CHIP {
            let roll = rng.below(100);
            // After an error always start from a fresh sample.
            let fault = if after_error { 100 } else { roll };
            after_error = false;
            n.reads += 1;
            match fault {
                0..=9 => {
                    feed(&c, &mut pending);
                    c.bus.inject(BusFault::Nack);
                    n.injected += 1;
                    match (c.read)() {
                        Err(Error::Bus(ErrorKind::NoAcknowledge(_))) => n.surfaced += 1,
                        Ok(_) => n.corrupt += 1,
                        Err(e) => panic!("{}: NACK surfaced as {e:?}", c.name),
                    }
                    after_error = true;
                }
                10..=19 => {
                    feed(&c, &mut pending);
                    c.bus.inject(BusFault::ErrorMidBurst);
                    n.injected += 1;
                    match (c.read)() {
                        Err(Error::Bus(ErrorKind::Bus)) => n.surfaced += 1,
                        Ok(_) => n.corrupt += 1,
                        Err(e) => panic!("{}: mid-burst error surfaced as {e:?}", c.name),
                    }
                    // A later transaction must not inherit an unused fault.
                    c.bus.inject(BusFault::Nack);
                    let _ = (c.read)();
                    n.reads += 1;
                    after_error = true;
                }
                20..=27 => {
                    c.bus.set_chip_fault(c.address, ChipFault::NeverReady);
                    feed(&c, &mut pending);
                    n.injected += 1;
                    match (c.read)() {
                        Err(Error::NotReady) => n.surfaced += 1,
                        Ok(_) => n.corrupt += 1,
                        Err(e) => panic!("{}: stuck data-ready surfaced as {e:?}", c.name),
                    }
                    c.bus.clear_chip_faults(c.address);
                    pending = None;
                    after_error = true;
                }
                28..=35 if pending.is_none() => {
                    // No new sample since the last successful read: must be NotReady, never
                    // the previous sample again.
                    n.stale_probes += 1;
                    match (c.read)() {
                        Err(Error::NotReady) => {}
                        // The HMC5883L's RDY stays set until the next measurement starts
                        // writing (datasheet, status register; the simulator models it), so
                        // the chip offers no way to tell a sample already read: the driver
                        // returns it again. Counted apart, and it must be that sample whole.
                        Ok(v)
                            if c.name == "HMC5883L"
                                && last_read.as_ref().is_some_and(|t| matches(&c, &v, t)) =>
                        {
                            n.duplicates += 1
                        }
                        Ok(_) => n.corrupt += 1,
                        Err(e) => panic!("{}: no-new-sample read gave {e:?}", c.name),
                    }
                }
                _ => {
                    feed(&c, &mut pending);
                    match (c.read)() {
                        Ok(values) => {
                            n.ok += 1;
                            match pending.take() {
                                Some(t) if matches(&c, &values, &t) => last_read = Some(t),
                                _ => {
                                    n.corrupt += 1;
                                    eprintln!("{}: corrupt/stale read {values:?}", c.name);
                                }
                            }
                        }
                        Err(Error::NotReady) => n.not_ready_clean += 1,
                        Err(e) => panic!("{}: clean read failed: {e:?}", c.name),
                    }
                }
            }
        }
        // The stream resumes: the last reads after all of this are right.
        let mut good = 0;
        for _ in 0..5 {
            feed(&c, &mut pending);
            if let Ok(v) = (c.read)() {
                assert!(matches(&c, &v, pending.as_ref().unwrap()), "{}", c.name);
                good += 1;
            }
        }
        assert!(
            good >= 3,
            "{}: stream did not resume ({good}/5 good)",
            c.name
        );
        println!(
            "{:10} reads {:5}  ok {:5}  faults injected {:4} surfaced {:4}  stale probes {:4} (duplicates {:3})  not-ready (clean) {:3}  corrupt {}",
            c.name, n.reads, n.ok, n.injected, n.surfaced, n.stale_probes, n.duplicates, n.not_ready_clean, n.corrupt
        );
        assert_eq!(
            n.surfaced, n.injected,
            "{}: a fault did not surface",
            c.name
        );
        assert_eq!(n.corrupt, 0, "{}: corrupt samples", c.name);
        assert!(n.ok > READS_PER_CHIP / 3, "{}: too few good reads", c.name);
        total.reads += n.reads;
        total.ok += n.ok;
        total.injected += n.injected;
        total.surfaced += n.surfaced;
        total.stale_probes += n.stale_probes;
        total.not_ready_clean += n.not_ready_clean;
        total.duplicates += n.duplicates;
        total.corrupt += n.corrupt;
    }
    println!(
        "TOTAL reads {}, good samples {}, faults injected {}, faults surfaced {}, stale probes {} (HMC5883L duplicates {}), corrupt samples {}",
        total.reads, total.ok, total.injected, total.surfaced, total.stale_probes, total.duplicates, total.corrupt
    );
    assert_eq!(total.corrupt, 0);
}
