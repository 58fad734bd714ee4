//! Shared helpers of the calibration acceptance tests: simulated devices and the heading-error
//! metric against the simulator's truth.
#![allow(dead_code)]
pub mod reference;

use ecompass_core::calibration::MagCalibration;
use ecompass_core::conventions::EarthField;
use ecompass_core::sim::device::{orientation_sequence, Draws};
use ecompass_core::sim::{euler_ned, field_vector_ned, AccErrors, MagErrors, SimConfig};
use glam::{DQuat, DVec3, Vec3};

/// Devices per acceptance case.
pub const DEVICES: usize = 24;

/// The site of every case: 50 µT, dip 66°, no declination.
pub fn field() -> EarthField {
    EarthField::from_degrees(50.0, 66.0, 0.0)
}

/// Magnetometer readings of `mag` in the given body → NED orientations (one sample each),
/// through the project's simulator.
pub fn readings(mag: MagErrors, orientations: Vec<DQuat>, seed: u64) -> Vec<Vec3> {
    let n = orientations.len();
    let config = SimConfig {
        seed,
        sample_rate: 1.0,
        duration: n as f64,
        field: field(),
        motion: orientation_sequence(orientations),
        mag,
        acc: AccErrors::IDEAL,
        ..SimConfig::default()
    };
    config.simulate().iter().map(|s| s.mag).collect()
}

/// RMS heading error (degrees) of `cal` on a device with errors `truth` over `poses`, using the
/// true gravity direction and the calibrated noise-free magnetometer, after removing the mean
/// signed error (the constant offset a symmetric correction cannot see).
pub fn heading_error(cal: &MagCalibration, truth: &MagErrors, poses: &[DQuat]) -> f64 {
    let field_ned = field_vector_ned(&field());
    let mut errors = Vec::with_capacity(poses.len());
    for &q in poses {
        let b = q.inverse() * field_ned;
        let raw = truth.soft_iron * b + truth.hard_iron;
        let mag = cal.apply(raw.as_vec3()).as_dvec3();
        let down = q.inverse() * DVec3::Z;
        let (_, _, true_heading) = euler_ned(q);
        let Some(h) = heading(down, mag) else {
            return f64::INFINITY;
        };
        let e = (h - true_heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        errors.push(e.to_degrees());
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt()
}

/// Tilt-compensated heading of the body x axis (rad) from the true down direction and a
/// field vector, both in the body frame (east = down × field, north = east × down). Kept here,
/// independent of the library's `tilt` module, so the metric does not depend on the code under
/// test.
pub fn heading(down: DVec3, field: DVec3) -> Option<f64> {
    let east = down.cross(field).try_normalize()?;
    let north = east.cross(down);
    Some(east.x.atan2(north.x))
}

/// Test poses: roll and pitch within ±`max_tilt_deg`, headings all around.
pub fn test_poses(seed: u64, count: usize, max_tilt_deg: f64) -> Vec<DQuat> {
    let mut d = Draws::new(seed);
    (0..count)
        .map(|_| d.tilted_orientation(max_tilt_deg.to_radians()))
        .collect()
}

/// Level test poses, evenly spaced headings.
pub fn level_poses(count: usize) -> Vec<DQuat> {
    (0..count)
        .map(|k| DQuat::from_rotation_z(k as f64 / count as f64 * std::f64::consts::TAU))
        .collect()
}

/// The `p`-th percentile (0..100, nearest rank) of `values`.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let rank = ((p / 100.0) * v.len() as f64).ceil().max(1.0) as usize;
    v[rank.min(v.len()) - 1]
}

/// Prints and returns (median, 90th percentile).
pub fn report(case: &str, errors: &[f64]) -> (f64, f64) {
    let median = percentile(errors, 50.0);
    let p90 = percentile(errors, 90.0);
    println!(
        "{case}: {} devices, heading error median {median:.4}°, p90 {p90:.4}°, max {:.4}°",
        errors.len(),
        percentile(errors, 100.0)
    );
    (median, p90)
}
