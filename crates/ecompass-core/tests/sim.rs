//! The simulator's truth is what every later accuracy test trusts, so it is pinned down here
//! against first principles (not against its own output).
use ecompass_core::conventions::{angle_diff, EarthField, Frame};
use ecompass_core::sim::*;
use ecompass_core::tilt::tilt_compensated_heading;
use glam::{DMat3, DQuat, DVec3};

fn angle_between(a: DQuat, b: DQuat) -> f64 {
    let d = a.dot(b).abs().min(1.0);
    2.0 * d.acos()
}

fn exp_map(v: DVec3) -> DQuat {
    let angle = v.length();
    if angle < 1e-12 {
        DQuat::from_xyzw(v.x / 2.0, v.y / 2.0, v.z / 2.0, 1.0).normalize()
    } else {
        DQuat::from_axis_angle(v / angle, angle)
    }
}

fn motions() -> Vec<(&'static str, Motion)> {
    vec![
        ("tumble", Motion::tumble()),
        ("walk", Motion::hand_held_walk(37.0)),
        (
            "turntable",
            Motion::Turntable {
                initial_heading: 1.0,
                rate: 0.8,
                roll: 0.05,
                pitch: -0.04,
                wobble: 0.05,
            },
        ),
        (
            "vehicle",
            Motion::Vehicle {
                initial_heading: 0.3,
                speed: 12.0,
                turns: vec![
                    Turn {
                        start: 5.0,
                        duration: 6.0,
                        angle: 1.5,
                    },
                    Turn {
                        start: 20.0,
                        duration: 4.0,
                        angle: -3.0,
                    },
                    Turn {
                        start: 40.0,
                        duration: 10.0,
                        angle: 6.5,
                    },
                ],
            },
        ),
        (
            "rates",
            Motion::Rates {
                initial: Pose::deg(10.0, -20.0, 200.0),
                segments: vec![
                    RateSegment {
                        duration: 7.33,
                        rate: DVec3::new(0.5, -1.0, 0.2),
                    },
                    RateSegment {
                        duration: 11.1,
                        rate: DVec3::new(-2.0, 0.3, 1.0),
                    },
                    RateSegment {
                        duration: 30.0,
                        rate: DVec3::new(0.1, 0.1, -0.7),
                    },
                ],
            },
        ),
        (
            "poses",
            Motion::Poses {
                poses: vec![
                    Pose::deg(0.0, 0.0, 0.0),
                    Pose::deg(90.0, 0.0, 10.0),
                    Pose::deg(0.0, -80.0, 250.0),
                ],
                hold: 5.0,
                transition: 2.0,
            },
        ),
    ]
}

#[test]
fn configured_intensity_inclination_and_declination_are_reproduced() {
    let sites = [
        (50.0, 66.0, 0.0),
        (32.0, -45.0, 14.0),
        (60.0, 85.0, -20.0),
        (25.0, 5.0, 3.0),
    ];
    for frame in [Frame::Ned, Frame::Enu] {
        for (intensity, dip, declination) in sites {
            let config = SimConfig {
                frame,
                duration: 30.0,
                field: EarthField::from_degrees(intensity, dip, declination),
                motion: Motion::tumble(),
                ..SimConfig::default()
            };
            for s in config.simulate() {
                let mag = s.mag.as_dvec3();
                let acc = s.acc.as_dvec3();
                assert!(
                    (mag.length() - intensity as f64).abs() < 1e-4,
                    "|B| = {}",
                    mag.length()
                );
                let down = -acc.normalize();
                let measured_dip = mag.normalize().dot(down).asin().to_degrees();
                assert!(
                    (measured_dip - dip as f64).abs() < 1e-3,
                    "dip {measured_dip} vs {dip}"
                );
                // Heading from the raw vectors is the magnetic heading; adding the declination
                // gives the true heading of the orientation.
                let h = tilt_compensated_heading(s.acc, s.mag).unwrap() as f64;
                assert!(angle_diff(h as f32, s.truth.magnetic_heading as f32).abs() < 1e-3);
                let true_h = h + (declination as f64).to_radians();
                assert!(angle_diff(true_h as f32, s.truth.heading as f32).abs() < 1e-3);
            }
        }
    }
}

#[test]
fn integrating_the_gyroscope_reproduces_the_orientation() {
    for frame in [Frame::Ned, Frame::Enu] {
        for (name, motion) in motions() {
            let config = SimConfig {
                frame,
                duration: 60.0,
                sample_rate: 100.0,
                motion,
                ..SimConfig::default()
            };
            let samples = config.simulate();
            assert_eq!(samples.len(), 6000);
            let dt = 1.0 / config.sample_rate;
            let mut q = samples[0].truth.orientation;
            let mut worst = 0.0f64;
            for s in &samples[1..] {
                q = (q * exp_map(s.gyr.as_dvec3() * dt)).normalize();
                worst = worst.max(angle_between(q, s.truth.orientation));
            }
            let end = angle_between(q, samples.last().unwrap().truth.orientation).to_degrees();
            println!(
                "{name:>9} {frame:?}: after 60 s {end:.2e}°, worst {:.2e}°",
                worst.to_degrees()
            );
            assert!(end <= 0.01, "{name} {frame:?}: {end}° after 60 s");
            assert!(
                worst.to_degrees() <= 0.01,
                "{name} {frame:?}: worst {}°",
                worst.to_degrees()
            );
        }
    }
}

#[test]
fn gyroscope_is_the_rate_of_the_orientation_not_a_constant() {
    // A sign or frame error in the gyro would integrate to the wrong attitude; a zero gyro on a
    // moving device would too. Check the tumble actually turns (so the test above means something).
    let config = SimConfig {
        duration: 5.0,
        motion: Motion::tumble(),
        ..SimConfig::default()
    };
    let samples = config.simulate();
    let turned = angle_between(samples[0].truth.orientation, samples[400].truth.orientation);
    assert!(turned.to_degrees() > 60.0);
    let mean_rate: f64 = samples
        .iter()
        .map(|s| s.gyr.as_dvec3().length())
        .sum::<f64>()
        / 500.0;
    assert!(mean_rate > 0.5, "tumble rate {mean_rate} rad/s");
}

fn std_and_mean(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (var.sqrt(), mean)
}

#[test]
fn noise_statistics_match_the_configured_sigma() {
    let (sigma_mag, sigma_acc, sigma_gyr) = (0.5, 0.05, 0.01);
    let config = SimConfig {
        seed: 42,
        duration: 200.0,
        motion: Motion::Static(Pose::deg(12.0, -7.0, 33.0)),
        mag: MagErrors {
            noise_sigma: sigma_mag,
            ..MagErrors::IDEAL
        },
        acc: AccErrors {
            noise_sigma: sigma_acc,
            ..AccErrors::IDEAL
        },
        gyr: GyroErrors {
            noise_sigma: sigma_gyr,
            ..GyroErrors::IDEAL
        },
        ..SimConfig::default()
    };
    let samples = config.simulate();
    let n = samples.len() as f64;
    for axis in 0..3 {
        let pick = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(f).collect::<Vec<_>>();
        let mag = pick(&|s| (s.mag.as_dvec3() - s.truth.field_body)[axis]);
        let acc = pick(&|s| (s.acc.as_dvec3() - s.truth.specific_force)[axis]);
        let gyr = pick(&|s| (s.gyr.as_dvec3() - s.truth.angular_rate)[axis]);
        for (name, values, sigma) in [
            ("mag", mag, sigma_mag),
            ("acc", acc, sigma_acc),
            ("gyr", gyr, sigma_gyr),
        ] {
            let (std, mean) = std_and_mean(&values);
            println!(
                "{name}[{axis}]: std/σ = {:.4}, mean = {mean:+.2e}",
                std / sigma
            );
            // 20 000 samples: the std estimate is good to ~0.5 %, the mean to σ/141.
            assert!(
                (std / sigma - 1.0).abs() < 0.03,
                "{name}[{axis}] std {std} vs {sigma}"
            );
            assert!(
                mean.abs() < 4.0 * sigma / n.sqrt(),
                "{name}[{axis}] mean {mean}"
            );
        }
    }
    // Axes are independent.
    let xy: f64 = samples
        .iter()
        .map(|s| {
            let e = s.mag.as_dvec3() - s.truth.field_body;
            e.x * e.y
        })
        .sum::<f64>()
        / n;
    assert!(
        (xy / (sigma_mag * sigma_mag)).abs() < 0.05,
        "mag x–y correlation {xy}"
    );
}

#[test]
fn gyro_bias_random_walk_has_the_configured_density() {
    let walk = 2e-3; // rad/s/√s
    let config = SimConfig {
        seed: 7,
        duration: 300.0,
        gyr: GyroErrors {
            bias: DVec3::new(0.01, -0.02, 0.03),
            bias_random_walk: walk,
            ..GyroErrors::IDEAL
        },
        ..SimConfig::default()
    };
    let samples = config.simulate();
    assert_eq!(samples[0].truth.gyro_bias, DVec3::new(0.01, -0.02, 0.03));
    let dt = 0.01f64;
    let steps: Vec<f64> = samples
        .windows(2)
        .map(|w| (w[1].truth.gyro_bias - w[0].truth.gyro_bias).y)
        .collect();
    let (std, _) = std_and_mean(&steps);
    assert!(
        (std / (walk * dt.sqrt()) - 1.0).abs() < 0.03,
        "bias step std {std}"
    );
    // At rest the reading is the bias itself.
    for s in &samples {
        assert!((s.gyr.as_dvec3() - s.truth.gyro_bias).length() < 1e-6);
    }
}

fn a_distorted_device() -> (DMat3, DVec3) {
    // Non-symmetric: scale, cross-coupling and a 4° rotation of the magnetometer.
    let rotation =
        DMat3::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 4f64.to_radians());
    let distortion = DMat3::from_cols(
        DVec3::new(1.18, 0.07, -0.04),
        DVec3::new(0.07, 0.86, 0.11),
        DVec3::new(-0.04, 0.11, 1.05),
    );
    (rotation * distortion, DVec3::new(35.0, -52.0, 18.5))
}

#[test]
fn hard_and_soft_iron_transform_the_true_field_exactly_as_documented() {
    let (soft_iron, hard_iron) = a_distorted_device();
    for frame in [Frame::Ned, Frame::Enu] {
        let config = SimConfig {
            frame,
            duration: 20.0,
            motion: Motion::tumble(),
            mag: MagErrors {
                hard_iron,
                soft_iron,
                ..MagErrors::IDEAL
            },
            ..SimConfig::default()
        };
        let inverse = soft_iron.inverse();
        for s in config.simulate() {
            let expected = soft_iron * s.truth.field_body + hard_iron;
            assert!((s.mag.as_dvec3() - expected).length() < 1e-4 * expected.length());
            // And the documented inverse recovers the field and its strength.
            let corrected = inverse * (s.mag.as_dvec3() - hard_iron);
            assert!((corrected.length() - 50.0).abs() < 1e-3);
            // The field in the body frame is the earth field rotated by the true orientation.
            let rotated = s.truth.orientation.inverse() * s.truth.field_earth;
            assert!((rotated - s.truth.field_body).length() < 1e-9);
        }
    }
}

#[test]
fn accelerometer_errors_transform_the_specific_force_exactly() {
    let scale = DMat3::from_cols(
        DVec3::new(1.02, 0.01, 0.0),
        DVec3::new(-0.005, 0.98, 0.008),
        DVec3::new(0.0, 0.003, 1.01),
    );
    let bias = DVec3::new(0.2, -0.1, 0.15);
    let config = SimConfig {
        duration: 10.0,
        motion: Motion::hand_held_walk(80.0),
        acc: AccErrors {
            bias,
            scale,
            ..AccErrors::IDEAL
        },
        ..SimConfig::default()
    };
    for s in config.simulate() {
        let expected = scale * s.truth.specific_force + bias;
        assert!((s.acc.as_dvec3() - expected).length() < 1e-5 * expected.length());
        // Specific force = rotate(linear − gravity) into the body.
        let gravity = DVec3::new(0.0, 0.0, 9.80665);
        assert_eq!(
            STANDARD_GRAVITY as f32,
            ecompass_core::conventions::STANDARD_GRAVITY
        );
        let f = s.truth.orientation.inverse() * (s.truth.linear_acceleration - gravity);
        assert!(
            (f - s.truth.specific_force).length() < 1e-9,
            "{f} vs {}",
            s.truth.specific_force
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_samples() {
    let config = SimConfig {
        seed: 1234,
        duration: 5.0,
        motion: Motion::hand_held_walk(10.0),
        mag: MagErrors::default(),
        acc: AccErrors::default(),
        gyr: GyroErrors {
            bias: DVec3::splat(0.01),
            ..GyroErrors::default()
        },
        ..SimConfig::default()
    };
    let a = config.simulate();
    let b = config.simulate();
    assert_eq!(a, b);
    let other = SimConfig {
        seed: 1235,
        ..config.clone()
    }
    .simulate();
    assert_ne!(a[10].mag, other[10].mag);
    assert_eq!(a[10].truth.orientation, other[10].truth.orientation);
}

#[test]
fn quantisation_and_saturation() {
    let config = SimConfig {
        duration: 10.0,
        motion: Motion::tumble(),
        mag: MagErrors {
            hard_iron: DVec3::new(40.0, 0.0, 0.0),
            resolution: 0.15,
            full_scale: 60.0,
            noise_sigma: 0.2,
            ..MagErrors::IDEAL
        },
        ..SimConfig::default()
    };
    let mut clipped = 0;
    for s in config.simulate() {
        for v in s.mag.to_array() {
            let lsb = v as f64 / 0.15;
            assert!(
                (lsb - lsb.round()).abs() < 1e-3 || v.abs() == 60.0,
                "{v} is not on the 0.15 µT grid"
            );
            assert!(v.abs() <= 60.0);
            if v == 60.0 {
                clipped += 1;
            }
        }
    }
    // 40 µT of offset plus up to 50 µT of field: the x axis must clip part of the time.
    assert!(clipped > 50, "only {clipped} saturated readings");
}

#[test]
fn magnets_bursts_and_vibration_act_within_their_envelopes() {
    let magnet = DVec3::new(0.0, 20.0, 0.0);
    let burst = DVec3::new(1.0, 0.0, 0.0);
    let config = SimConfig {
        duration: 20.0,
        motion: Motion::Static(Pose::deg(5.0, 5.0, 45.0)),
        disturbances: vec![
            Disturbance::Magnet {
                envelope: Envelope {
                    start: 2.0,
                    duration: 3.0,
                    ramp: 0.5,
                },
                field: magnet,
                frame: AnomalyFrame::Earth,
            },
            Disturbance::Magnet {
                envelope: Envelope {
                    start: 8.0,
                    duration: 2.0,
                    ramp: 0.0,
                },
                field: DVec3::new(0.0, 0.0, 30.0),
                frame: AnomalyFrame::Body,
            },
            Disturbance::AccelerationBurst {
                envelope: Envelope {
                    start: 12.0,
                    duration: 1.0,
                    ramp: 0.1,
                },
                acceleration: burst,
            },
            Disturbance::Vibration {
                envelope: Envelope {
                    start: 15.0,
                    duration: 2.0,
                    ramp: 0.0,
                },
                amplitude: DVec3::new(3.0, 3.0, 3.0),
                frequency: 40.0,
            },
        ],
        ..SimConfig::default()
    };
    let q0 = Pose::deg(5.0, 5.0, 45.0).to_ned();
    for s in config.simulate() {
        let t = s.time;
        // Nothing moves the device.
        assert!(angle_between(s.truth.orientation, q0) < 1e-12);
        let anomaly = s.mag.as_dvec3() - s.truth.field_body;
        assert!((anomaly - s.truth.anomaly).length() < 1e-4);
        if (2.5..=4.5).contains(&t) {
            assert!((anomaly - q0.inverse() * magnet).length() < 1e-4, "t={t}");
        }
        if (8.0..=10.0).contains(&t) {
            assert!((anomaly - DVec3::new(0.0, 0.0, 30.0)).length() < 1e-4);
        }
        // The ramped envelope is zero at its ends; the step one is on at both.
        let magnet_on = (t > 2.0 && t < 5.0) || (8.0..=10.0).contains(&t);
        let quiet_mag = !magnet_on;
        assert_eq!(s.truth.mag_disturbed, !quiet_mag, "t={t}");
        if quiet_mag {
            assert!(anomaly.length() < 1e-4);
        }
        if (12.1..=12.9).contains(&t) {
            assert!((s.truth.linear_acceleration - burst).length() < 1e-9);
        }
        let shaken = (t > 12.0 && t < 13.0) || (15.0..=17.0).contains(&t);
        let quiet_acc = !shaken;
        if quiet_acc {
            assert!((s.acc.as_dvec3().length() - 9.80665).abs() < 1e-5, "t={t}");
        } else {
            assert!(s.truth.accelerating || s.truth.linear_acceleration.length() < 1e-9);
        }
    }
}

#[test]
fn the_tumble_covers_the_sphere_of_field_and_gravity_directions() {
    let config = SimConfig {
        duration: 60.0,
        motion: Motion::tumble(),
        ..SimConfig::default()
    };
    let samples = config.simulate();
    let field: Vec<DVec3> = samples
        .iter()
        .map(|s| s.truth.field_body.normalize())
        .collect();
    let gravity: Vec<DVec3> = samples
        .iter()
        .map(|s| s.truth.specific_force.normalize())
        .collect();
    // Every one of 200 evenly spread directions (≈ 14° apart) has a sample within 25°.
    let n = 200;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    for (name, directions) in [("field", &field), ("gravity", &gravity)] {
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let probe = DVec3::new(
                r * (golden * i as f64).cos(),
                r * (golden * i as f64).sin(),
                z,
            );
            let best = directions.iter().map(|d| d.dot(probe)).fold(-1.0, f64::max);
            let gap = best.acos().to_degrees();
            assert!(
                gap < 25.0,
                "{name}: direction {probe} is {gap}° from any sample"
            );
        }
    }
}

#[test]
fn a_vehicle_feels_the_centripetal_acceleration_of_its_turns() {
    let config = SimConfig {
        duration: 30.0,
        motion: Motion::Vehicle {
            initial_heading: 0.0,
            speed: 15.0,
            turns: vec![Turn {
                start: 5.0,
                duration: 10.0,
                angle: std::f64::consts::FRAC_PI_2,
            }],
        },
        ..SimConfig::default()
    };
    let samples = config.simulate();
    let end = samples.last().unwrap();
    assert!((end.truth.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    for s in &samples {
        // Level: lateral specific force (body y) = speed × yaw rate; centre of a right turn is right.
        let lateral = s.acc.y as f64;
        assert!(
            (lateral - 15.0 * s.gyr.z as f64).abs() < 0.01,
            "t={} {lateral} vs {}",
            s.time,
            15.0 * s.gyr.z
        );
    }
    let peak = samples.iter().map(|s| s.acc.y).fold(0.0, f32::max);
    assert!(peak > 4.0, "peak lateral {peak} m/s²");
}

#[test]
fn poses_are_held_still_between_transitions() {
    let poses = vec![Pose::deg(0.0, 0.0, 0.0), Pose::deg(30.0, 20.0, 100.0)];
    let config = SimConfig {
        duration: 12.0,
        motion: Motion::Poses {
            poses: poses.clone(),
            hold: 4.0,
            transition: 1.0,
        },
        ..SimConfig::default()
    };
    for s in config.simulate() {
        if s.time > 0.05 && s.time < 4.0 {
            assert!(s.gyr.length() < 1e-6);
        }
        if s.time > 5.05 {
            assert!(angle_between(s.truth.orientation, poses[1].to_ned()) < 1e-9);
            assert!(s.gyr.length() < 1e-6);
            let (roll, pitch, heading) = euler_ned(s.truth.orientation);
            assert!((roll.to_degrees() - 30.0).abs() < 1e-6);
            assert!((pitch.to_degrees() - 20.0).abs() < 1e-6);
            assert!((heading.to_degrees() - 100.0).abs() < 1e-6);
        }
    }
}

/// A magnetometer with an output rate below the sample rate holds its reading: a new value at
/// each of its output periods, the last one repeated in between, and the new value is the field
/// at that sample (not a stale one).
#[test]
fn a_slower_magnetometer_repeats_its_last_reading() {
    let (sample_rate, output_rate) = (100.0, 75.0);
    let config = SimConfig {
        seed: 3,
        sample_rate,
        duration: 20.0,
        motion: Motion::turntable(30.0),
        mag: MagErrors {
            noise_sigma: 0.5,
            output_rate,
            ..MagErrors::IDEAL
        },
        ..SimConfig::default()
    };
    let samples = config.simulate();
    let mut repeats = 0;
    for (k, pair) in samples.windows(2).enumerate() {
        let (before, now) = (&pair[0], &pair[1]);
        let new_period = (now.time * output_rate).floor() != (before.time * output_rate).floor();
        if new_period {
            // A fresh reading: the field at this sample, within the noise.
            let truth = now.truth.field_body.as_vec3();
            assert!((now.mag - truth).length() < 5.0 * 0.5, "sample {k}");
            assert_ne!(now.mag, before.mag);
        } else {
            assert_eq!(now.mag, before.mag, "sample {k}");
            repeats += 1;
        }
    }
    let fraction = repeats as f64 / (samples.len() - 1) as f64;
    println!("repeated readings: {:.1} %", 100.0 * fraction);
    assert!((fraction - (1.0 - output_rate / sample_rate)).abs() < 0.01);
}
