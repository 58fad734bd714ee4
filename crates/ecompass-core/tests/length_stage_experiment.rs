//! Experiment (reverted): the length stage on the simulated cap (turntable wobble), heading
//! error against the truth beside the held-out |B| spread. `cargo test --release -p
//! ecompass-core --test length_stage_experiment -- --nocapture`.
mod support;
use ecompass_core::calibration::{calibrate_report, CalibrationSettings, MagModel, Validity};
use ecompass_core::sim::{AccErrors, MagErrors, Motion, SimConfig};
use ecompass_core::tilt::tilt_compensated_heading;
use glam::Vec3;
use support::*;

fn spread(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    100.0 * var.sqrt() / m
}

#[test]
fn scratch() {
    for wobble_deg in [25.0f64, 15.0] {
        for seed in [2026u64, 7] {
            let config = SimConfig {
                seed,
                sample_rate: 25.0,
                duration: 72.0,
                field: field(),
                motion: Motion::Turntable {
                    initial_heading: 0.0,
                    rate: 5f64.to_radians(),
                    roll: 0.0,
                    pitch: 0.0,
                    wobble: wobble_deg.to_radians(),
                },
                mag: MagErrors {
                    hard_iron: glam::DVec3::new(18.0, -25.0, 9.0),
                    soft_iron: glam::DMat3::from_cols(
                        glam::DVec3::new(1.12, 0.06, -0.03),
                        glam::DVec3::new(0.06, 0.91, 0.08),
                        glam::DVec3::new(-0.03, 0.08, 1.04),
                    ),
                    noise_sigma: 0.5,
                    ..MagErrors::default()
                },
                acc: AccErrors {
                    noise_sigma: 0.05,
                    ..AccErrors::default()
                },
                ..SimConfig::default()
            };
            let samples = config.simulate();
            let mags: Vec<Vec3> = samples.iter().map(|s| s.mag).collect();
            for tol in [0.0f32, 0.003, 0.01, 1.0] {
                let settings = CalibrationSettings {
                    known_field: Some(field()),
                    length_tolerance: tol,
                    ..CalibrationSettings::default()
                };
                let cal = calibrate_report(&mags, MagModel::Full, &settings, Validity::Warn)
                    .unwrap()
                    .calibration;
                let mut sum = 0.0;
                for s in &samples {
                    let h = tilt_compensated_heading(s.acc, cal.apply(s.mag)).unwrap() as f64;
                    let e = (h - s.truth.heading + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    sum += e * e;
                }
                let rms = (sum / samples.len() as f64).sqrt().to_degrees();
                // 5-fold held-out |B| spread
                let n = mags.len();
                let mut sq = 0.0;
                for k in 0..5 {
                    let (a, b) = (n * k / 5, n * (k + 1) / 5);
                    let train: Vec<Vec3> =
                        mags[..a].iter().chain(mags[b..].iter()).copied().collect();
                    let c = calibrate_report(&train, MagModel::Full, &settings, Validity::Warn)
                        .unwrap()
                        .calibration;
                    let l: Vec<f64> = mags[a..b]
                        .iter()
                        .map(|m| c.apply(*m).length() as f64)
                        .collect();
                    let s = spread(&l);
                    sq += s * s;
                }
                let held = (sq / 5.0).sqrt();
                let insample: Vec<f64> =
                    mags.iter().map(|m| cal.apply(*m).length() as f64).collect();
                println!(
                    "wobble ±{wobble_deg}° seed {seed} tol {tol}: heading rms {rms:.2}°, |B| spread in-sample {:.3} %, held-out {held:.3} %, hard iron {:?}, field {:.2}",
                    spread(&insample), cal.hard_iron, cal.field_strength
                );
            }
        }
    }
}
