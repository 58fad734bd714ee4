//! The whole ecompass pipeline on a simulated device, end to end.
//!
//! `cargo run --release --example ecompass`
//!
//! A device with hard and soft iron on its board and noisy sensors turns a full circle on a
//! slightly wobbling table at a mid-latitude site. Each stage of the pipeline that exists is run
//! and its heading error against the simulator's truth is printed.
use ecompass::conventions::{angle_diff, EarthField};
use ecompass::glam::{DMat3, DVec3};
use ecompass::sim::{AccErrors, GyroErrors, MagErrors, Motion, SimConfig};
use ecompass::tilt::tilt_compensated_heading;

fn rms(values: &[f64]) -> f64 {
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

fn main() {
    let field = EarthField::from_degrees(50.0, 66.0, 3.5);
    let hard_iron = DVec3::new(28.0, -41.0, 12.5);
    let soft_iron = DMat3::from_cols(
        DVec3::new(1.12, 0.06, -0.03),
        DVec3::new(0.06, 0.91, 0.08),
        DVec3::new(-0.03, 0.08, 1.04),
    );
    let config = SimConfig {
        seed: 2026,
        sample_rate: 50.0,
        duration: 72.0,
        field,
        motion: Motion::Turntable {
            initial_heading: 0.0,
            rate: 5f64.to_radians(),
            roll: 0.0,
            pitch: 0.0,
            wobble: 8f64.to_radians(),
        },
        mag: MagErrors {
            hard_iron,
            soft_iron,
            noise_sigma: 0.5,
            ..MagErrors::default()
        },
        acc: AccErrors {
            noise_sigma: 0.05,
            ..AccErrors::default()
        },
        gyr: GyroErrors::default(),
        ..SimConfig::default()
    };
    let samples = config.simulate();

    println!(
        "ecompass {} — simulated device, {} samples at {} Hz",
        env!("CARGO_PKG_VERSION"),
        samples.len(),
        config.sample_rate
    );
    println!();
    println!(
        "Site:      |B| = {:.1} µT, dip = {:.1}°, declination = {:+.1}°",
        field.intensity,
        field.inclination.to_degrees(),
        field.declination.to_degrees()
    );
    println!(
        "Device:    hard iron = ({:+.1}, {:+.1}, {:+.1}) µT",
        hard_iron.x, hard_iron.y, hard_iron.z
    );
    println!(
        "           soft iron = [{:.2} {:+.2} {:+.2}; {:+.2} {:.2} {:+.2}; {:+.2} {:+.2} {:.2}]",
        soft_iron.x_axis.x,
        soft_iron.y_axis.x,
        soft_iron.z_axis.x,
        soft_iron.x_axis.y,
        soft_iron.y_axis.y,
        soft_iron.z_axis.y,
        soft_iron.x_axis.z,
        soft_iron.y_axis.z,
        soft_iron.z_axis.z
    );
    println!(
        "           noise σ: mag {} µT, acc {} m/s²",
        config.mag.noise_sigma, config.acc.noise_sigma
    );
    println!("Motion:    a full turn at 5°/s on a table wobbling ±8°");
    println!();
    println!("Stage 1 — uncalibrated tilt-compensated compass (raw sensors → heading)");
    println!(
        "  {:>6}  {:>9}  {:>9}  {:>9}  {:>9}  {:>8}",
        "t [s]", "roll [°]", "pitch [°]", "true [°]", "raw [°]", "err [°]"
    );
    let mut errors = Vec::with_capacity(samples.len());
    for (i, s) in samples.iter().enumerate() {
        let Ok(raw) = tilt_compensated_heading(s.acc, s.mag) else {
            continue;
        };
        // The compass measures magnetic heading; the declination turns it into true heading.
        let raw_true = raw as f64 + field.declination as f64;
        let err = angle_diff(raw_true as f32, s.truth.heading as f32).to_degrees() as f64;
        errors.push(err);
        if i % 300 == 0 {
            println!(
                "  {:>6.1}  {:>9.1}  {:>9.1}  {:>9.1}  {:>9.1}  {:>+8.1}",
                s.time,
                s.truth.roll.to_degrees(),
                s.truth.pitch.to_degrees(),
                s.truth.heading.to_degrees(),
                raw_true.to_degrees().rem_euclid(360.0),
                err
            );
        }
    }
    let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    println!("  heading error: RMS {:.1}°, max {:.1}°", rms(&errors), max);
    println!();
    println!(
        "Not yet in the pipeline: calibration, Kalman filter, gyro fusion (see README status)."
    );
}
