//! Simulated field → chip registers → driver → calibration → tilt-compensated heading, compared
//! with the simulator's true magnetic heading.
//!
//! The board has hard and soft iron. The calibration is what a user does: a one-minute tumble
//! read through the same chip and driver, streamed into the 4 KiB `MagCalibrator`, solved, then
//! applied to a turntable run. The chips' own quantisation, axis order, byte order and mounting
//! are all in the path.
use ecompass_core::calibration::{CalibrationSettings, MagCalibration, MagCalibrator, MagModel};
use ecompass_core::conventions::angle_diff;
use ecompass_core::sim::{AccErrors, GyroErrors, MagErrors, Motion, Sample, SimConfig};
use ecompass_core::tilt::tilt_compensated_heading;
use ecompass_drivers::glam::{DMat3, DVec3, Vec3};
use ecompass_drivers::sim::{SimBus, SimIcm20948, SimLsm303agr};
use ecompass_drivers::{icm20948, lsm303agr, AxisRemap, SignedAxis};

const HARD_IRON: DVec3 = DVec3::new(18.0, -25.0, 9.0);

/// Symmetric soft iron of the board (a symmetric correction can undo it exactly).
fn soft_iron() -> DMat3 {
    DMat3::from_cols_array(&[1.08, 0.04, -0.02, 0.04, 0.94, 0.05, -0.02, 0.05, 1.01])
}

/// The calibration tumble (60 s at 10 Hz) or the test run (a full turn at 10°/s on a table
/// wobbling ±10°), of the same board.
fn device(mag_noise: f64, acc_noise: f64, tumble: bool) -> Vec<Sample> {
    SimConfig {
        seed: if tumble { 65 } else { 66 },
        sample_rate: if tumble { 10.0 } else { 20.0 },
        duration: if tumble { 60.0 } else { 36.0 },
        motion: if tumble {
            Motion::tumble()
        } else {
            Motion::wobbling_turntable(10.0, 10.0)
        },
        mag: MagErrors {
            hard_iron: HARD_IRON,
            soft_iron: soft_iron(),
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

/// The user's calibration: the tumble read through the chip and streamed into the calibrator.
fn calibrate_through(
    bus: &SimBus,
    mag_noise: f64,
    mut read: impl FnMut() -> (Vec3, Vec3),
) -> MagCalibration {
    let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
    for s in device(mag_noise, 0.0, true) {
        bus.feed(&s);
        calibrator.add(read().1).unwrap();
    }
    let cal = calibrator.solve(MagModel::Auto).unwrap();
    println!(
        "  calibration through the chip: {:?}, hard iron {:.2} µT (true {:.2}), fit error {:.2} %",
        cal.model, cal.hard_iron, HARD_IRON, cal.fit_error
    );
    cal
}

/// Heading errors (degrees) over the run, reading each sample through `read`.
fn heading_errors(
    samples: &[Sample],
    bus: &SimBus,
    cal: &MagCalibration,
    mut read: impl FnMut() -> (Vec3, Vec3),
) -> Vec<f32> {
    samples
        .iter()
        .map(|s| {
            bus.feed(s);
            let (acc, mag) = read();
            let h = tilt_compensated_heading(acc, cal.apply(mag)).expect("heading");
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
    let samples = device(0.0, 0.0, false);
    let bus = SimBus::new();
    // Chip flat on the board, top up: its frame is forward-left-up; the body frame is FRD.
    bus.attach(SimLsm303agr::new().with_mounting(AxisRemap::FLU_TO_FRD));
    let mut d = lsm303agr::Lsm303agr::new(bus.clone()).with_axes(AxisRemap::FLU_TO_FRD);
    d.init(&mut bus.delay()).unwrap();
    let mut read = || (d.acceleration().unwrap(), d.magnetic_field().unwrap());
    let cal = calibrate_through(&bus, 0.0, &mut read);
    assert!((cal.hard_iron - HARD_IRON.as_vec3()).length() < 0.3);
    let errors = heading_errors(&samples, &bus, &cal, read);
    let (rms, max) = stats(&errors);
    println!("LSM303AGR, quantisation only: heading error RMS {rms:.3}°, max {max:.3}°");
    // Bound from the chip's resolution (the calibration from quantised data adds little): ≤ 0.075 µT per axis (0.13 µT in all) against a
    // horizontal field of 50·cos 66° = 20.3 µT is 0.37°; the accelerometer's 0.98 mg LSB tilts
    // the horizontal plane by ≤ 0.05°, worth ≤ 0.12° of heading at a 66° dip.
    assert!(max < 0.5, "max {max}°");
}

#[test]
fn icm20948_heading_with_noise_and_a_rotated_mounting() {
    let samples = device(0.3, 0.02, false);
    let bus = SimBus::new();
    // Chip turned 90° and upside down on the board: body x = chip y, y = chip x, z = chip −z.
    let mounting =
        AxisRemap::new(SignedAxis::PlusY, SignedAxis::PlusX, SignedAxis::MinusZ).unwrap();
    bus.attach(SimIcm20948::new(0x69).with_mounting(mounting));
    let mut d =
        icm20948::Icm20948::new(bus.clone(), icm20948::Address::Ad0High).with_axes(mounting);
    d.init(&mut bus.delay()).unwrap();
    let mut read = || (d.acceleration().unwrap(), d.magnetic_field().unwrap());
    let cal = calibrate_through(&bus, 0.3, &mut read);
    let errors = heading_errors(&samples, &bus, &cal, read);
    let (rms, max) = stats(&errors);
    println!("ICM-20948, 0.3 µT noise: heading error RMS {rms:.2}°, max {max:.2}°");
    // Noise σ 0.3 µT per axis against 20.3 µT horizontal: σ_heading ≈ 0.3/20.3 rad = 0.85°.
    assert!(rms < 1.2, "rms {rms}°");
    assert!(max < 5.0, "max {max}°");
}
