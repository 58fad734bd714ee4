//! Writes `data/log.bin`, the simulated sensor log that the firmware embeds (format: `src/log.rs`).
//!
//! `cargo run --example gen_log --target x86_64-unknown-linux-gnu` (host only: the simulator uses
//! std). The simulator is deterministic, so the same source gives the same bytes; the log is
//! checked in so that the firmware build needs no host simulator.
use ecompass_core::conventions::{EarthField, Frame};
use ecompass_core::glam::{DMat3, DVec3};
use ecompass_core::sim::{AccErrors, GyroErrors, MagErrors, Motion, SimConfig};
use ecompass_firmware::log::{Header, Record};

/// 50 Hz, 20 s per segment: 2 × 1000 samples, 80 KB.
const SAMPLE_RATE: f64 = 50.0;
const SEGMENT_SECONDS: f64 = 20.0;
const SEED: u64 = 8;

fn main() -> std::io::Result<()> {
    // A mid-latitude site and a board with strong hard iron and a few % of soft iron.
    let field = EarthField::from_degrees(50.0, 66.0, 3.5);
    let device = SimConfig {
        seed: SEED,
        sample_rate: SAMPLE_RATE,
        duration: SEGMENT_SECONDS,
        frame: Frame::Ned,
        field,
        mag: MagErrors {
            hard_iron: DVec3::new(28.0, -41.0, 12.5),
            soft_iron: DMat3::from_cols(
                DVec3::new(1.12, 0.06, -0.03),
                DVec3::new(0.06, 0.91, 0.08),
                DVec3::new(-0.03, 0.08, 1.04),
            ),
            noise_sigma: 0.4,
            ..MagErrors::default()
        },
        acc: AccErrors {
            noise_sigma: 0.03,
            ..AccErrors::default()
        },
        gyr: GyroErrors {
            bias: DVec3::new(0.012, -0.008, 0.005),
            ..GyroErrors::default()
        },
        ..SimConfig::default()
    };
    // Segment 1: tumbled through all orientations, for the magnetometer calibration.
    let calibration = SimConfig {
        motion: Motion::tumble(),
        ..device.clone()
    }
    .simulate();
    // Segment 2: a full turn in 20 s on a tilted, wobbling table (roll 10°, pitch −15°).
    let run = SimConfig {
        seed: SEED + 1,
        motion: Motion::Turntable {
            initial_heading: 30f64.to_radians(),
            rate: 18f64.to_radians(),
            roll: 10f64.to_radians(),
            pitch: -15f64.to_radians(),
            wobble: 8f64.to_radians(),
        },
        ..device.clone()
    }
    .simulate();

    let header = Header {
        calibration_samples: calibration.len() as u32,
        run_samples: run.len() as u32,
        sample_rate: SAMPLE_RATE as f32,
        field,
        frame: device.frame,
        seed: SEED as u32,
        hard_iron: device.mag.hard_iron.as_vec3(),
        gyro_bias: device.gyr.bias.as_vec3(),
    };
    let mut bytes = header.to_bytes().to_vec();
    for s in calibration.iter().chain(&run) {
        let record = Record {
            acc: s.acc,
            gyr: s.gyr,
            mag: s.mag,
            heading: s.truth.magnetic_heading as f32,
        };
        bytes.extend_from_slice(&record.to_bytes());
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/log.bin");
    std::fs::write(path, &bytes)?;
    println!(
        "wrote {path}: {} + {} samples at {SAMPLE_RATE} Hz, {} bytes",
        calibration.len(),
        run.len(),
        bytes.len()
    );
    Ok(())
}
