//! Simulated field → chip registers → driver → hard-iron correction → tilt-compensated heading,
//! compared with the simulator's true magnetic heading.
//!
//! The calibration stage is the simulator's known hard iron for now (the calibration module
//! lands separately); the chips' own quantisation, axis order, byte order and mounting are all
//! in the path.
use ecompass_core::conventions::angle_diff;
use ecompass_core::sim::{AccErrors, GyroErrors, MagErrors, Motion, Sample, SimConfig};
use ecompass_core::tilt::tilt_compensated_heading;
use ecompass_drivers::glam::{DVec3, Vec3};
use ecompass_drivers::sim::{SimBus, SimIcm20948, SimLsm303agr};
use ecompass_drivers::{icm20948, lsm303agr, AxisRemap, SignedAxis};

const HARD_IRON: DVec3 = DVec3::new(18.0, -25.0, 9.0);

fn device(mag_noise: f64, acc_noise: f64) -> Vec<Sample> {
    SimConfig {
        seed: 66,
        sample_rate: 20.0,
        duration: 36.0,
        // A full turn at 10°/s on a table wobbling ±10°.
        motion: Motion::Turntable {
            initial_heading: 0.0,
            rate: 10f64.to_radians(),
            roll: 0.0,
            pitch: 0.0,
            wobble: 10f64.to_radians(),
        },
        mag: MagErrors {
            hard_iron: HARD_IRON,
            noise_sigma: mag_noise,
            ..MagErrors::IDEAL
        },
        acc: AccErrors {
            noise_sigma: acc_noise,
            ..AccErrors::IDEAL
        },
        gyr: GyroErrors::IDEAL,
        ..SimConfig::default()
    }
    .simulate()
}

/// Heading errors (degrees) over the run, reading each sample through `read`.
fn heading_errors(
    samples: &[Sample],
    bus: &SimBus,
    mut read: impl FnMut() -> (Vec3, Vec3),
) -> Vec<f32> {
    samples
        .iter()
        .map(|s| {
            bus.feed(s);
            let (acc, mag) = read();
            // TODO(calibration): replace the simulator's known hard iron by the calibration.
            let mag = mag - HARD_IRON.as_vec3();
            let h = tilt_compensated_heading(acc, mag).expect("heading");
            angle_diff(h, s.truth.magnetic_heading as f32)
                .to_degrees()
                .abs()
        })
        .collect()
}

fn stats(e: &[f32]) -> (f32, f32) {
    let rms = (e.iter().map(|v| v * v).sum::<f32>() / e.len() as f32).sqrt();
    (rms, e.iter().fold(0.0, |m, v| m.max(*v)))
}

#[test]
fn lsm303agr_heading_through_the_chip_matches_truth() {
    let samples = device(0.0, 0.0);
    let bus = SimBus::new();
    // Chip flat on the board, top up: its frame is forward-left-up; the body frame is FRD.
    bus.attach(SimLsm303agr::new().with_mounting(AxisRemap::FLU_TO_FRD));
    let mut d = lsm303agr::Lsm303agr::new(bus.clone()).with_axes(AxisRemap::FLU_TO_FRD);
    d.init().unwrap();
    let errors = heading_errors(&samples, &bus, || {
        (d.acceleration().unwrap(), d.magnetic_field().unwrap())
    });
    let (rms, max) = stats(&errors);
    println!("LSM303AGR, quantisation only: heading error RMS {rms:.3}°, max {max:.3}°");
    // Bound from the chip's resolution: ≤ 0.075 µT per axis (0.13 µT in all) against a
    // horizontal field of 50·cos 66° = 20.3 µT is 0.37°; the accelerometer's 0.98 mg LSB tilts
    // the horizontal plane by ≤ 0.05°, worth ≤ 0.12° of heading at a 66° dip.
    assert!(max < 0.5, "max {max}°");
}

#[test]
fn icm20948_heading_with_noise_and_a_rotated_mounting() {
    let samples = device(0.3, 0.02);
    let bus = SimBus::new();
    // Chip turned 90° and upside down on the board: body x = chip y, y = chip x, z = chip −z.
    let mounting =
        AxisRemap::new(SignedAxis::PlusY, SignedAxis::PlusX, SignedAxis::MinusZ).unwrap();
    bus.attach(SimIcm20948::new(0x69).with_mounting(mounting));
    let mut d =
        icm20948::Icm20948::new(bus.clone(), icm20948::Address::Ad0High).with_axes(mounting);
    d.init().unwrap();
    let errors = heading_errors(&samples, &bus, || {
        (d.acceleration().unwrap(), d.magnetic_field().unwrap())
    });
    let (rms, max) = stats(&errors);
    println!("ICM-20948, 0.3 µT noise: heading error RMS {rms:.2}°, max {max:.2}°");
    // Noise σ 0.3 µT per axis against 20.3 µT horizontal: σ_heading ≈ 0.3/20.3 rad = 0.85°.
    assert!(rms < 1.2, "rms {rms}°");
    assert!(max < 5.0, "max {max}°");
}
