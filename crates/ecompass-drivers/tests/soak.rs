//! Soak test of every driver on the simulated bus with random injected faults: NACK, a bus
//! error in the middle of a burst read, data never ready (stuck data-ready), and reads with no
//! new sample. Every fault must surface as its typed error, no successful read may return
//! stale or half-updated data (each value is compared with the simulator's truth of the sample
//! it must come from), and the stream must resume. Prints reads, faults injected, faults
//! surfaced and corrupt samples (which must be 0).
//!
//! The chip cases are those of `tests/faults.rs` (copied: integration tests cannot share a
//! module without compiling the other file's tests twice).
use std::cell::RefCell;
use std::rc::Rc;

use ecompass_core::sim::{Motion, Sample, SimConfig};
use ecompass_drivers::sim::*;
use ecompass_drivers::Error;
use ecompass_drivers::{
    hmc5883l, icm20948, lis2mdl, lis3mdl, lsm303agr, lsm6dsox, mmc5983ma, mpu6050, qmc5883l,
};
use embedded_hal::i2c::ErrorKind;
use glam::Vec3;

type R<T> = Result<T, Error<ErrorKind>>;

struct Case {
    name: &'static str,
    bus: SimBus,
    /// Address whose chip carries the chip faults.
    address: u8,
    /// The identity value the datasheet gives (what `WrongDevice.expected` must say).
    #[allow(dead_code)] // the soak injects no identity faults
    identity: u8,
    init: Box<dyn FnMut() -> R<()>>,
    read: Box<dyn FnMut() -> R<Vec<Vec3>>>,
    truth: fn(&Sample) -> Vec<Vec3>,
    /// Tolerance per value: half an LSB (plus rounding).
    tol: Vec<f32>,
}

fn shared<T>(t: T) -> Rc<RefCell<T>> {
    Rc::new(RefCell::new(t))
}

fn cases() -> Vec<Case> {
    let mag = |s: &Sample| vec![s.mag];
    let imu = |s: &Sample| vec![s.acc, s.gyr];
    let g = 9.80665f32;
    let mut v = Vec::new();
    {
        let bus = SimBus::new();
        bus.attach(SimLis2mdl::new());
        let d = shared(lis2mdl::Lis2mdl::new(bus.clone()));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "LIS2MDL",
            bus,
            address: 0x1E,
            identity: 0x40,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || Ok(vec![b.borrow_mut().magnetic_field()?])),
            truth: mag,
            tol: vec![0.075],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimLsm303agr::new());
        let d = shared(lsm303agr::Lsm303agr::new(bus.clone()));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "LSM303AGR",
            bus,
            address: 0x19,
            identity: 0x33,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || {
                let mut d = b.borrow_mut();
                Ok(vec![d.acceleration()?, d.magnetic_field()?])
            }),
            truth: |s| vec![s.acc, s.mag],
            tol: vec![0.49e-3 * g, 0.075],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimLis3mdl::new(0x1E));
        let d = shared(lis3mdl::Lis3mdl::new(
            bus.clone(),
            lis3mdl::Address::Sa1High,
        ));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "LIS3MDL",
            bus,
            address: 0x1E,
            identity: 0x3D,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || Ok(vec![b.borrow_mut().magnetic_field()?])),
            truth: mag,
            tol: vec![50.0 / 6842.0],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimQmc5883l::new());
        let d = shared(qmc5883l::Qmc5883l::new(bus.clone()));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "QMC5883L",
            bus,
            address: 0x0D,
            identity: 0xFF,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || Ok(vec![b.borrow_mut().magnetic_field()?])),
            truth: mag,
            tol: vec![50.0 / 3000.0],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimHmc5883l::new());
        let d = shared(hmc5883l::Hmc5883l::new(bus.clone()));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "HMC5883L",
            bus,
            address: 0x1E,
            identity: b'H',
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || Ok(vec![b.borrow_mut().magnetic_field()?])),
            truth: mag,
            tol: vec![50.0 / 1090.0],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimMmc5983ma::new());
        let d = shared(mmc5983ma::Mmc5983ma::new(bus.clone()));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "MMC5983MA",
            bus,
            address: 0x30,
            identity: 0x30,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || Ok(vec![b.borrow_mut().magnetic_field()?])),
            truth: mag,
            tol: vec![50.0 / 16384.0],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimMpu6050::new(0x68));
        let d = shared(mpu6050::Mpu6050::new(bus.clone(), mpu6050::Address::Ad0Low));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "MPU-6050",
            bus,
            address: 0x68,
            identity: 0x68,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || {
                let mut d = b.borrow_mut();
                Ok(vec![d.acceleration()?, d.angular_rate()?])
            }),
            truth: imu,
            tol: vec![0.5 * g / 8192.0, (0.5f32 / 65.5).to_radians()],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimLsm6dsox::new(0x6A));
        let d = shared(lsm6dsox::Lsm6dsox::new(
            bus.clone(),
            lsm6dsox::Address::Sa0Low,
        ));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "LSM6DSOX",
            bus,
            address: 0x6A,
            identity: 0x6C,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || {
                let mut d = b.borrow_mut();
                Ok(vec![d.acceleration()?, d.angular_rate()?])
            }),
            truth: imu,
            tol: vec![0.061e-3 * g, 8.75e-3f32.to_radians()],
        });
    }
    {
        let bus = SimBus::new();
        bus.attach(SimIcm20948::new(0x69));
        let d = shared(icm20948::Icm20948::new(
            bus.clone(),
            icm20948::Address::Ad0High,
        ));
        let (a, b) = (d.clone(), d);
        v.push(Case {
            name: "ICM-20948",
            bus,
            address: 0x69,
            identity: 0xEA,
            init: Box::new(move || a.borrow_mut().init()),
            read: Box::new(move || {
                let mut d = b.borrow_mut();
                Ok(vec![
                    d.acceleration()?,
                    d.angular_rate()?,
                    d.magnetic_field()?,
                ])
            }),
            truth: |s| vec![s.acc, s.gyr, s.mag],
            tol: vec![0.5 * g / 8192.0, (0.5f32 / 65.5).to_radians(), 0.075],
        });
    }
    v
}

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
