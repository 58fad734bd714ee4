//! Accelerometer calibration from static poses and gyroscope bias from rest, against the
//! simulator's truth.
use ecompass_core::calibration::{
    calibrate_accel, AccelSettings, GyroBiasEstimator, GyroBiasSettings, MagModel, RestDetector,
};
use ecompass_core::sim::device::{orientation_sequence, Draws};
use ecompass_core::sim::{AccErrors, GyroErrors, Motion, Pose, RateSegment, SimConfig};
use glam::{DMat3, DQuat, DVec3, Vec3};

/// Mean accelerometer reading of 1 s (100 samples) held in orientation `q`.
fn static_pose(acc: AccErrors, q: DQuat, seed: u64) -> Vec3 {
    let config = SimConfig {
        seed,
        sample_rate: 100.0,
        duration: 1.0,
        motion: orientation_sequence(vec![q]),
        acc,
        ..SimConfig::default()
    };
    let samples = config.simulate();
    samples.iter().map(|s| s.acc).sum::<Vec3>() / samples.len() as f32
}

fn max_abs(m: DMat3) -> f64 {
    m.to_cols_array()
        .iter()
        .fold(0.0f64, |a, &b| a.max(b.abs()))
}

#[test]
fn accelerometer_bias_scale_and_cross_axis_from_24_poses() {
    for device in 0..10u64 {
        let mut draws = Draws::new(8000 + device);
        let acc = draws.acc_errors();
        let poses: Vec<Vec3> = (0..24)
            .map(|k| static_pose(acc, draws.orientation(), 8000 + 100 * device + k))
            .collect();
        let cal = calibrate_accel(&poses, MagModel::Full, &AccelSettings::default()).unwrap();
        let bias_error = (cal.bias.as_dvec3() - acc.bias).length();
        let product = cal.correction.as_dmat3() * acc.scale;
        let matrix_error = max_abs(product - DMat3::IDENTITY);
        println!(
            "device {device}: bias error {bias_error:.4} m/s², |W·S − I|max {matrix_error:.5}, fit {:.3} %",
            cal.fit_error
        );
        assert!(
            bias_error < 0.01,
            "device {device}: bias error {bias_error}"
        );
        assert!(
            matrix_error < 0.002,
            "device {device}: W·S − I = {matrix_error}"
        );
        // The corrected poses all read 1 g.
        for p in &poses {
            assert!((cal.apply(*p).length() - 9.80665).abs() < 0.01);
        }
    }
}

#[test]
fn accelerometer_six_pose_axis_aligned() {
    let acc = AccErrors {
        bias: DVec3::new(0.3, -0.25, 0.4),
        scale: DMat3::from_diagonal(DVec3::new(1.03, 0.98, 1.01)),
        ..AccErrors::default()
    };
    let up_down = [
        Pose::deg(0.0, 0.0, 0.0),
        Pose::deg(180.0, 0.0, 0.0),
        Pose::deg(90.0, 0.0, 0.0),
        Pose::deg(-90.0, 0.0, 0.0),
        Pose::deg(0.0, 89.9, 0.0),
        Pose::deg(0.0, -89.9, 0.0),
    ];
    let poses: Vec<Vec3> = up_down
        .iter()
        .enumerate()
        .map(|(k, p)| static_pose(acc, p.to_ned(), 8500 + k as u64))
        .collect();
    let cal = calibrate_accel(&poses, MagModel::AxisAligned, &AccelSettings::default()).unwrap();
    assert!((cal.bias.as_dvec3() - acc.bias).length() < 0.01, "{cal:?}");
    let gains = DVec3::new(
        cal.correction.x_axis.x as f64,
        cal.correction.y_axis.y as f64,
        cal.correction.z_axis.z as f64,
    );
    let expected = DVec3::new(1.0 / 1.03, 1.0 / 0.98, 1.0 / 1.01);
    assert!(
        (gains - expected).abs().max_element() < 0.002,
        "{gains} vs {expected}"
    );
    // Six poses cannot support the full model.
    assert!(calibrate_accel(&poses, MagModel::Full, &AccelSettings::default()).is_err());
}

#[test]
fn gyro_bias_from_rest_within_its_noise() {
    for device in 0..10u64 {
        let mut draws = Draws::new(9000 + device);
        let bias = DVec3::new(
            draws.uniform(-0.05, 0.05),
            draws.uniform(-0.05, 0.05),
            draws.uniform(-0.05, 0.05),
        );
        let gyr = GyroErrors {
            bias,
            bias_random_walk: 0.0,
            ..GyroErrors::default()
        };
        let config = SimConfig {
            seed: 9000 + device,
            sample_rate: 100.0,
            duration: 20.0,
            gyr,
            acc: AccErrors::default(),
            ..SimConfig::default()
        };
        let mut estimator = GyroBiasEstimator::new(GyroBiasSettings::default());
        let mut rest = 0usize;
        for s in config.simulate() {
            if estimator.update(s.gyr, s.acc, 0.01).unwrap() {
                rest += 1;
            }
        }
        let cal = estimator.calibration().unwrap();
        // Expected standard error of the mean per axis: σ/√n (quantisation is dithered).
        let sigma_mean = gyr.noise_sigma / (rest as f64).sqrt();
        let error = (cal.bias.as_dvec3() - bias).abs().max_element();
        println!(
            "device {device}: {rest} rest samples, bias error {error:.2e} rad/s, σ/√n {sigma_mean:.2e}, reported {:.2e}",
            cal.std_error
        );
        assert!(rest > 1800, "rest detected for only {rest} samples");
        assert!(
            error < 4.0 * sigma_mean,
            "device {device}: {error} vs {sigma_mean}"
        );
        assert!((cal.std_error as f64 / sigma_mean - 1.0).abs() < 0.3);
    }
}

#[test]
fn rest_detector_ignores_motion() {
    let bias = DVec3::new(0.02, -0.01, 0.015);
    let config = SimConfig {
        seed: 9100,
        sample_rate: 100.0,
        duration: 16.0,
        motion: Motion::Rates {
            initial: Pose::deg(10.0, -5.0, 30.0),
            segments: vec![
                RateSegment {
                    duration: 4.0,
                    rate: DVec3::ZERO,
                },
                // A slow turn (0.3 rad/s ≈ 17°/s) and a faster one.
                RateSegment {
                    duration: 3.0,
                    rate: DVec3::new(0.0, 0.0, 0.3),
                },
                RateSegment {
                    duration: 2.0,
                    rate: DVec3::new(1.0, -0.5, 0.2),
                },
            ],
        },
        gyr: GyroErrors {
            bias,
            bias_random_walk: 0.0,
            ..GyroErrors::default()
        },
        acc: AccErrors::default(),
        ..SimConfig::default()
    };
    let mut estimator = GyroBiasEstimator::new(GyroBiasSettings::default());
    for s in config.simulate() {
        let rest = estimator.update(s.gyr, s.acc, 0.01).unwrap();
        // The first moving sample is at t = 4.01 (the rate of sample k carries k − 1 to k).
        if (4.005..9.0).contains(&s.time) {
            assert!(!rest, "rest declared while turning at t = {}", s.time);
        }
    }
    assert!(estimator.is_rest(), "not at rest at the end");
    let cal = estimator.calibration().unwrap();
    assert!(
        (cal.bias.as_dvec3() - bias).abs().max_element() < 1e-3,
        "{cal:?}"
    );
}

#[test]
fn rest_detector_rejects_bad_input_unchanged() {
    let mut detector = RestDetector::new(GyroBiasSettings::default());
    for _ in 0..200 {
        detector
            .update(Vec3::ZERO, Vec3::new(0.0, 0.0, -9.81), 0.01)
            .unwrap();
    }
    assert!(detector.is_rest());
    let before = detector;
    assert!(detector.update(Vec3::NAN, Vec3::ZERO, 0.01).is_err());
    assert!(detector.update(Vec3::ZERO, Vec3::ZERO, 0.0).is_err());
    assert_eq!(detector, before);
}
