//! The streaming calibrator: fixed budget, coverage feedback, and results close to the batch fit.
mod support;

use ecompass_core::calibration::{
    calibrate, BodyAxis, CalibrationSettings, MagCalibrator, MagModel, STORE_CAPACITY,
};
use ecompass_core::conventions::Frame;
use ecompass_core::sim::device::Draws;
use ecompass_core::sim::{Motion, SimConfig};
use glam::{DQuat, Vec3};
use support::*;

/// A 60 s calibration tumble at 10 Hz of a random device.
fn tumble(seed: u64) -> (ecompass_core::sim::MagErrors, Vec<Vec3>) {
    let mut draws = Draws::new(seed);
    let mag = draws.mag_errors(0.3);
    let config = SimConfig {
        seed,
        sample_rate: 10.0,
        duration: 60.0,
        field: field(),
        motion: Motion::tumble(),
        mag,
        ..SimConfig::default()
    };
    (mag, config.simulate().iter().map(|s| s.mag).collect())
}

#[test]
fn fits_in_4_kib() {
    let size = core::mem::size_of::<MagCalibrator>();
    println!("MagCalibrator: {size} bytes, store of {STORE_CAPACITY} samples");
    assert!(size <= 4096, "{size} bytes");
}

#[test]
fn streaming_reaches_the_batch_result() {
    let poses = test_poses(99, 200, 30.0);
    let mut batch = Vec::new();
    let mut streaming = Vec::new();
    let mut stored = Vec::new();
    for device in 0..DEVICES as u64 {
        let (mag, samples) = tumble(7000 + device);
        let settings = CalibrationSettings::default();
        let batch_cal = calibrate(&samples, MagModel::Auto, &settings).unwrap();
        let mut calibrator = MagCalibrator::new(settings);
        for &m in &samples {
            calibrator.add(m).unwrap();
        }
        let stream_cal = calibrator.solve(MagModel::Auto).unwrap();
        stored.push(calibrator.len());
        batch.push(heading_error(&batch_cal, &mag, &poses));
        streaming.push(heading_error(&stream_cal, &mag, &poses));
        let quality = calibrator.quality(&stream_cal);
        assert!(quality.residual_rms < 1.0, "{quality:?}");
        assert!(quality.fit_error < 2.0, "{quality:?}");
    }
    let (batch_median, _) = report("tumble 600 samples, batch", &batch);
    let (stream_median, _) = report("tumble 600 samples, streaming (4 KiB store)", &streaming);
    println!(
        "streaming kept {}..{} of 600 samples; streaming/batch median = {:.3}",
        stored.iter().min().unwrap(),
        stored.iter().max().unwrap(),
        stream_median / batch_median
    );
    assert!(
        stream_median <= 1.1 * batch_median,
        "streaming {stream_median}° vs batch {batch_median}°"
    );
}

#[test]
fn coverage_rises_monotonically_during_a_tumble() {
    for device in 0..4 {
        let (_, samples) = tumble(7100 + device);
        let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
        assert_eq!(calibrator.coverage(), 0.0);
        assert_eq!(calibrator.gaps().iter().count(), 6);
        let mut last = 0.0f32;
        let mut trace = Vec::new();
        for (k, &m) in samples.iter().enumerate() {
            calibrator.add(m).unwrap();
            let c = calibrator.coverage();
            assert!(
                c >= last,
                "device {device}, sample {k}: coverage fell from {last} to {c}"
            );
            last = c;
            if k % 100 == 99 {
                trace.push(format!("{:.2}", c));
            }
        }
        println!("device {device}: coverage every 10 s: {}", trace.join(" "));
        assert!(last > 0.9, "final coverage {last}");
        assert!(calibrator.gaps().is_empty());
        assert_eq!(
            calibrator.missing_regions().count_ones(),
            ((1.0 - last) * 54.0).round() as u32
        );
    }
}

#[test]
fn gaps_tell_a_user_what_is_missing() {
    // Hand-held, never upside down: the body's −z (up in NED) never points along the field.
    let mut draws = Draws::new(7200);
    let mag = draws.mag_errors(0.3);
    let q: Vec<DQuat> = (0..300)
        .map(|_| draws.tilted_orientation(50f64.to_radians()))
        .collect();
    let samples = readings(mag, q, 7200);
    let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
    for m in samples {
        calibrator.add(m).unwrap();
    }
    let gaps = calibrator.gaps();
    assert!(gaps.contains(BodyAxis::MinusZ), "{gaps:?}");
    assert!(!gaps.contains(BodyAxis::PlusZ), "{gaps:?}");
    let hints: Vec<&str> = gaps.iter().map(|a| a.hint(Frame::Ned)).collect();
    println!(
        "hand-held session: coverage {:.2}, hints {hints:?}",
        calibrator.coverage()
    );
    assert!(hints.contains(&"turn upside down"));
    assert!(calibrator.coverage() < 0.8);
}

#[test]
fn rejected_samples_change_nothing() {
    let (_, samples) = tumble(7300);
    let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
    for &m in &samples[..300] {
        calibrator.add(m).unwrap();
    }
    let before = calibrator.solve(MagModel::Full).unwrap();
    let len = calibrator.len();
    let coverage = calibrator.coverage();
    for bad in [
        Vec3::new(f32::NAN, 1.0, 1.0),
        Vec3::new(1.0, f32::INFINITY, 1.0),
        Vec3::new(1.0, 1.0, 5000.0),
    ] {
        assert!(calibrator.add(bad).is_err());
    }
    assert_eq!(calibrator.len(), len);
    assert_eq!(calibrator.coverage(), coverage);
    assert_eq!(calibrator.solve(MagModel::Full).unwrap(), before);
}
