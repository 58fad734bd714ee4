//! Fault injection on the simulated bus, for every chip: NACK, bus error in the middle of a burst
//! read, wrong identity, data never ready, saturated axis. Each must give its typed error, and
//! the driver must work again afterwards (the next fresh sample comes back right).
use std::cell::RefCell;
use std::rc::Rc;

use ecompass_core::sim::{Motion, Sample, SimConfig};
use ecompass_drivers::sim::*;
use ecompass_drivers::Error;
use ecompass_drivers::{
    hmc5883l, icm20948, lis2mdl, lis3mdl, lsm303agr, lsm6dsox, mmc5983ma, mpu6050, qmc5883l,
};
use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use glam::Vec3;

type R<T> = Result<T, Error<ErrorKind>>;

struct Case {
    name: &'static str,
    bus: SimBus,
    /// Address whose chip carries the chip faults.
    address: u8,
    /// The identity value the datasheet gives (what `WrongDevice.expected` must say).
    identity: u8,
    init: Box<dyn FnMut() -> R<()>>,
    read: Box<dyn FnMut() -> R<Vec<Vec3>>>,
    truth: fn(&Sample) -> Vec<Vec3>,
    /// Tolerance per value: half an LSB (plus rounding).
    tol: Vec<f32>,
}

fn samples() -> Vec<Sample> {
    SimConfig {
        seed: 61,
        sample_rate: 20.0,
        duration: 2.0,
        motion: Motion::tumble(),
        ..SimConfig::default()
    }
    .simulate()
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

/// Feeds fresh samples until a read succeeds (at most 3: a fault may cost the sample it hit and
/// the chip's recovery one more); that read must match its own sample.
fn recovers(c: &mut Case, s: &mut impl Iterator<Item = Sample>) {
    for _ in 0..3 {
        let sample = s.next().unwrap();
        c.bus.feed(&sample);
        match (c.read)() {
            Ok(values) => {
                for ((v, t), tol) in values.iter().zip((c.truth)(&sample)).zip(&c.tol) {
                    assert!(
                        (*v - t).abs().max_element() <= tol * 1.002 + 1e-5,
                        "{}: {v} vs {t}",
                        c.name
                    );
                }
                return;
            }
            Err(Error::NotReady) => continue,
            Err(e) => panic!("{}: still failing after the fault: {e:?}", c.name),
        }
    }
    panic!("{}: did not recover", c.name);
}

#[test]
fn every_fault_gives_its_error_and_every_chip_recovers() {
    for mut c in cases() {
        let mut s = samples().into_iter();
        (c.init)().unwrap();
        recovers(&mut c, &mut s);

        // NACK.
        c.bus.feed(&s.next().unwrap());
        c.bus.inject(BusFault::Nack);
        assert_eq!(
            (c.read)(),
            Err(Error::Bus(ErrorKind::NoAcknowledge(
                NoAcknowledgeSource::Address
            ))),
            "{}",
            c.name
        );
        recovers(&mut c, &mut s);

        // Bus error in the middle of a burst read.
        c.bus.feed(&s.next().unwrap());
        c.bus.inject(BusFault::ErrorMidBurst);
        assert_eq!((c.read)(), Err(Error::Bus(ErrorKind::Bus)), "{}", c.name);
        recovers(&mut c, &mut s);

        // Wrong identity: init refuses, and says what it found.
        c.bus
            .set_chip_fault(c.address, ChipFault::WrongIdentity(0x5A));
        assert_eq!(
            (c.init)(),
            Err(Error::WrongDevice {
                found: 0x5A,
                expected: c.identity
            }),
            "{}",
            c.name
        );
        c.bus.clear_chip_faults(c.address);
        (c.init)().unwrap();
        recovers(&mut c, &mut s);

        // Data never ready.
        c.bus.set_chip_fault(c.address, ChipFault::NeverReady);
        for _ in 0..3 {
            c.bus.feed(&s.next().unwrap());
            assert_eq!((c.read)(), Err(Error::NotReady), "{}", c.name);
        }
        c.bus.clear_chip_faults(c.address);
        recovers(&mut c, &mut s);

        // A saturated axis, on each axis in turn.
        for axis in 0..3 {
            c.bus.set_chip_fault(c.address, ChipFault::Saturate(axis));
            c.bus.feed(&s.next().unwrap());
            assert_eq!((c.read)(), Err(Error::Overflow), "{} axis {axis}", c.name);
            c.bus.clear_chip_faults(c.address);
            recovers(&mut c, &mut s);
        }
        println!("{}: all five faults typed and recovered", c.name);
    }
}

#[test]
fn mmc5983ma_set_reset_reports_never_ready_and_recovers() {
    let bus = SimBus::new();
    bus.attach(SimMmc5983ma::new());
    let mut d = mmc5983ma::Mmc5983ma::new(bus.clone());
    d.init().unwrap();
    let s = samples();
    bus.feed(&s[0]);
    bus.set_chip_fault(0x30, ChipFault::NeverReady);
    assert_eq!(d.magnetic_field_offset_cancelled(), Err(Error::NotReady));
    bus.clear_chip_faults(0x30);
    bus.feed(&s[1]);
    let b = d.magnetic_field_offset_cancelled().unwrap();
    assert!((b - s[1].mag).abs().max_element() <= 50.0 / 16384.0 + 1e-5);
    // And continuous mode was restored after both calls.
    bus.feed(&s[2]);
    let b = d.magnetic_field().unwrap();
    assert!((b - s[2].mag).abs().max_element() <= 100.0 / 16384.0 + 1e-5);
}
