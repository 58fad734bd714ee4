//! Acceptance tests of the fusion EKF and UKF against the simulator's truth.
use ecompass_core::conventions::Frame;
use ecompass_core::fusion::models::MagDelayLearning;
use ecompass_core::fusion::{Ekf, Estimate, Fusion, FusionError, FusionSettings, Ukf};
use ecompass_core::sim::{
    AccErrors, AnomalyFrame, Disturbance, Envelope, GyroErrors, MagErrors, Motion, Pose,
    RateSegment, Sample, SimConfig,
};
use glam::{DVec3, Quat, Vec3};

/// Both filters behind one interface (the library's [`Fusion`] plus what the tests need).
trait Filter: Fusion + Clone + PartialEq + core::fmt::Debug {
    fn make(settings: FusionSettings) -> Self;
    fn step(&mut self, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) -> Result<Estimate, FusionError> {
        Fusion::update(self, gyr, acc, mag)
    }
}
impl Filter for Ekf {
    fn make(settings: FusionSettings) -> Self {
        Ekf::new(settings)
    }
}
impl Filter for Ukf {
    fn make(settings: FusionSettings) -> Self {
        Ukf::new(settings)
    }
}

/// Settings that describe the simulated sensors (the filter is told the truth about its sensors,
/// not about the motion).
fn settings_for(config: &SimConfig) -> FusionSettings {
    let rate = config.sample_rate as f32;
    let mut s = FusionSettings::new(rate, config.frame);
    s.gyro_noise_density = (config.gyr.noise_sigma as f32 / rate.sqrt()).max(1e-5);
    s.gyro_bias_random_walk = (config.gyr.bias_random_walk as f32).max(1e-6);
    s.acc_noise = config.acc.noise_sigma as f32;
    s.mag_noise = config.mag.noise_sigma as f32;
    s
}

/// Heading and inclination error (rad) of `q` against the truth: `q_err = q ⊗ q_true⁻¹`.
fn errors(q: Quat, truth: Quat) -> (f32, f32) {
    let mut e = q * truth.inverse();
    if e.w < 0.0 {
        e = -e;
    }
    let heading = 2.0 * (e.z / e.w).abs().atan();
    let incl = 2.0 * (e.w * e.w + e.z * e.z).sqrt().min(1.0).acos();
    (heading, incl)
}

fn run<F: Filter>(config: &SimConfig, settings: FusionSettings) -> Vec<(Sample, Estimate)> {
    let mut f = F::make(settings);
    config
        .simulate()
        .into_iter()
        .map(|s| {
            let e = f.step(s.gyr, s.acc, Some(s.mag)).expect("finite sample");
            (s, e)
        })
        .collect()
}

fn rest_and_poses(frame: Frame) -> SimConfig {
    SimConfig {
        seed: 7,
        sample_rate: 100.0,
        duration: 30.0,
        frame,
        motion: Motion::Poses {
            poses: vec![
                Pose::deg(0.0, 0.0, 10.0),
                Pose::deg(25.0, -15.0, 100.0),
                Pose::deg(-20.0, 30.0, 220.0),
                Pose::deg(10.0, 5.0, 300.0),
                Pose::deg(0.0, -20.0, 40.0),
            ],
            hold: 4.0,
            transition: 2.0,
        },
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::IDEAL
        },
        acc: AccErrors::default(),
        gyr: GyroErrors {
            bias: DVec3::splat(1f64.to_radians()),
            ..GyroErrors::default()
        },
        ..SimConfig::default()
    }
}

fn bias_learnt<F: Filter>(frame: Frame) {
    let config = rest_and_poses(frame);
    let out = run::<F>(&config, settings_for(&config));
    let (sample, estimate) = out.last().unwrap();
    assert!(estimate.rest, "the run ends at rest");
    let error = (estimate.gyro_bias.as_dvec3() - sample.truth.gyro_bias).abs();
    let worst = error.max_element().to_degrees();
    println!(
        "{frame:?}: bias error after 30 s = {:.4} °/s (worst axis)",
        worst
    );
    assert!(worst < 0.05, "bias error {worst} °/s");
}

#[test]
fn ekf_learns_a_1_deg_s_gyro_bias_within_0_05_deg_s_in_30_s() {
    bias_learnt::<Ekf>(Frame::Ned);
    bias_learnt::<Ekf>(Frame::Enu);
}

#[test]
fn ukf_learns_a_1_deg_s_gyro_bias_within_0_05_deg_s_in_30_s() {
    bias_learnt::<Ukf>(Frame::Ned);
    bias_learnt::<Ukf>(Frame::Enu);
}

fn magnet_during_motion<F: Filter>(frame: Frame) {
    let config = SimConfig {
        seed: 11,
        sample_rate: 100.0,
        duration: 60.0,
        frame,
        motion: Motion::Turntable {
            initial_heading: 0.3,
            rate: 15f64.to_radians(),
            roll: 0.0,
            pitch: 0.0,
            wobble: 8f64.to_radians(),
        },
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::IDEAL
        },
        acc: AccErrors::default(),
        gyr: GyroErrors::default(),
        disturbances: vec![Disturbance::Magnet {
            envelope: Envelope {
                start: 30.0,
                duration: 10.0,
                ramp: 0.5,
            },
            field: DVec3::new(20.0, 0.0, 0.0),
            frame: AnomalyFrame::Earth,
        }],
        ..SimConfig::default()
    };
    let out = run::<F>(&config, settings_for(&config));
    let worst = out
        .iter()
        .filter(|(s, _)| s.time >= 20.0)
        .map(|(s, e)| errors(e.quaternion, s.orientation()).0.to_degrees())
        .fold(0.0f32, f32::max);
    let disturbed = out.iter().filter(|(s, _)| s.truth.mag_disturbed).count();
    let flagged = out
        .iter()
        .filter(|(s, e)| s.truth.mag_disturbed && e.mag_disturbed)
        .count();
    println!("{frame:?}: worst heading error 20–60 s = {worst:.3}°, disturbance flagged on {flagged}/{disturbed} samples");
    assert!(disturbed > 900);
    assert!(worst < 2.0, "heading error {worst}°");
}

#[test]
fn ekf_heading_stays_within_2_deg_through_a_20_ut_10_s_magnet_during_motion() {
    magnet_during_motion::<Ekf>(Frame::Ned);
    magnet_during_motion::<Ekf>(Frame::Enu);
}

#[test]
fn ukf_heading_stays_within_2_deg_through_a_20_ut_10_s_magnet_during_motion() {
    magnet_during_motion::<Ukf>(Frame::Ned);
    magnet_during_motion::<Ukf>(Frame::Enu);
}

/// Six bursts of 1 m/s² (horizontal, alternating x and y) of `duration` s every 6 s, on a
/// turning, wobbling turntable; returns the worst tilt error after 2 s, degrees.
fn acceleration_bursts<F: Filter>(frame: Frame, duration: f64) -> f32 {
    let bursts = (0..6)
        .map(|i| Disturbance::AccelerationBurst {
            envelope: Envelope {
                start: 5.0 + 6.0 * i as f64,
                duration,
                ramp: 0.2,
            },
            acceleration: if i % 2 == 0 {
                DVec3::new(1.0, 0.0, 0.0)
            } else {
                DVec3::new(0.0, -1.0, 0.0)
            },
        })
        .collect();
    let config = SimConfig {
        seed: 5,
        sample_rate: 100.0,
        duration: 42.0,
        frame,
        motion: Motion::Turntable {
            initial_heading: 1.0,
            rate: 10f64.to_radians(),
            roll: 5f64.to_radians(),
            pitch: -10f64.to_radians(),
            wobble: 5f64.to_radians(),
        },
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::IDEAL
        },
        acc: AccErrors::default(),
        gyr: GyroErrors::default(),
        disturbances: bursts,
        ..SimConfig::default()
    };
    let out = run::<F>(&config, settings_for(&config));
    let accelerating = out.iter().filter(|(s, _)| s.truth.accelerating).count();
    let worst = out
        .iter()
        .filter(|(s, _)| s.time >= 2.0)
        .map(|(s, e)| errors(e.quaternion, s.orientation()).1.to_degrees())
        .fold(0.0f32, f32::max);
    println!("{frame:?}: worst tilt error with 1 m/s² bursts of {duration} s = {worst:.3}°");
    assert!(accelerating as f64 > 0.9 * 6.0 * duration * config.sample_rate);
    worst
}

#[test]
fn ekf_1_m_s2_acceleration_bursts_tilt_less_than_1_deg() {
    for frame in [Frame::Ned, Frame::Enu] {
        let worst = acceleration_bursts::<Ekf>(frame, 1.0);
        assert!(worst < 1.0, "{frame:?}: tilt error {worst}°");
    }
}

#[test]
fn ukf_1_m_s2_acceleration_bursts_tilt_less_than_1_deg() {
    for frame in [Frame::Ned, Frame::Enu] {
        let worst = acceleration_bursts::<Ukf>(frame, 1.0);
        assert!(worst < 1.0, "{frame:?}: tilt error {worst}°");
    }
}

// Long pushes: a horizontal 1 m/s² held for 3 s (a 3 m/s velocity change) barely changes |a|
// and reads, to the accelerometer, as a 5.8° tilt that the 3 s low-pass does not average out.
// Not met before the accelerometer allowance followed the sustained linear acceleration
// (EKF 2.45° / 2.88°, UKF 2.36° / 2.23°, NED / ENU; VQF 2.1.2 on the same ENU samples: 3.71°);
// now met, with little margin (see the bias note).
#[test]
fn ekf_1_m_s2_pushes_of_3_s_tilt_less_than_1_deg() {
    let worst = [Frame::Ned, Frame::Enu].map(|frame| acceleration_bursts::<Ekf>(frame, 3.0));
    assert!(
        worst.iter().all(|w| *w < 1.0),
        "tilt error (NED, ENU) {worst:?}°"
    );
}

#[test]
fn ukf_1_m_s2_pushes_of_3_s_tilt_less_than_1_deg() {
    let worst = [Frame::Ned, Frame::Enu].map(|frame| acceleration_bursts::<Ukf>(frame, 3.0));
    assert!(
        worst.iter().all(|w| *w < 1.0),
        "tilt error (NED, ENU) {worst:?}°"
    );
}

fn sigma_honest<F: Filter>(motion: Motion, frame: Frame) {
    let config = SimConfig {
        seed: 3,
        sample_rate: 100.0,
        duration: 60.0,
        frame,
        motion,
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::IDEAL
        },
        acc: AccErrors::default(),
        gyr: GyroErrors {
            bias: DVec3::new(0.4, -0.3, 0.5) * 1f64.to_radians(),
            ..GyroErrors::default()
        },
        ..SimConfig::default()
    };
    let out = run::<F>(&config, settings_for(&config));
    let n = out.len() as f32;
    let (mut h_ok, mut i_ok) = (0usize, 0usize);
    let (mut h_ratio, mut i_ratio) = (0.0f32, 0.0f32);
    for (s, e) in &out {
        let (h, i) = errors(e.quaternion, s.orientation());
        h_ok += (h <= 2.0 * e.heading_sigma) as usize;
        i_ok += (i <= 2.0 * e.inclination_sigma) as usize;
        h_ratio += (h / e.heading_sigma).powi(2);
        i_ratio += (i / e.inclination_sigma).powi(2);
    }
    // How conservative σ is: RMS of error/σ (1 for a perfectly calibrated σ).
    println!(
        "{frame:?}: RMS error/σ: heading {:.2}, inclination {:.2}",
        (h_ratio / n).sqrt(),
        (i_ratio / n).sqrt()
    );
    let (h_frac, i_frac) = (h_ok as f32 / n, i_ok as f32 / n);
    println!(
        "{frame:?}: within 2σ: heading {:.1} %, inclination {:.1} %",
        100.0 * h_frac,
        100.0 * i_frac
    );
    assert!(
        h_frac >= 0.9 && i_frac >= 0.9,
        "heading {h_frac}, inclination {i_frac}"
    );
}

#[test]
fn ekf_sigma_is_honest() {
    sigma_honest::<Ekf>(Motion::tumble(), Frame::Ned);
    sigma_honest::<Ekf>(Motion::hand_held_walk(70.0), Frame::Enu);
}

#[test]
fn ukf_sigma_is_honest() {
    sigma_honest::<Ukf>(Motion::tumble(), Frame::Ned);
    sigma_honest::<Ukf>(Motion::hand_held_walk(70.0), Frame::Enu);
}

fn non_finite_leaves_state_unchanged<F: Filter>() {
    let config = SimConfig {
        duration: 3.0,
        motion: Motion::tumble(),
        ..rest_and_poses(Frame::Ned)
    };
    let mut f = F::make(settings_for(&config));
    // Before initialisation, too.
    let fresh = f.clone();
    assert_eq!(
        f.step(Vec3::NAN, Vec3::Z, None),
        Err(FusionError::NonFiniteInput)
    );
    assert_eq!(f, fresh);
    for s in config.simulate() {
        f.step(s.gyr, s.acc, Some(s.mag)).unwrap();
    }
    let before = f.clone();
    let good = (
        Vec3::new(0.1, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -9.8),
        Vec3::new(20.0, 0.0, 40.0),
    );
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for axis in 0..3 {
            let mut v = Vec3::ZERO;
            v[axis] = bad;
            for (gyr, acc, mag) in [
                (good.0 + v, good.1, good.2),
                (good.0, good.1 + v, good.2),
                (good.0, good.1, good.2 + v),
            ] {
                assert_eq!(
                    f.step(gyr, acc, Some(mag)),
                    Err(FusionError::NonFiniteInput)
                );
                assert_eq!(f, before, "state changed by a non-finite sample");
            }
        }
    }
    assert!(f.step(good.0, good.1, Some(good.2)).is_ok());
    assert_ne!(f, before);
}

#[test]
fn ekf_non_finite_input_leaves_the_state_unchanged() {
    non_finite_leaves_state_unchanged::<Ekf>();
}

#[test]
fn ukf_non_finite_input_leaves_the_state_unchanged() {
    non_finite_leaves_state_unchanged::<Ukf>();
}

fn finite(e: &Estimate) -> bool {
    e.quaternion.is_finite()
        && e.gyro_bias.is_finite()
        && e.heading_sigma.is_finite()
        && e.inclination_sigma.is_finite()
        && e.euler().roll.is_finite()
        && e.euler().pitch.is_finite()
        && e.euler().yaw.is_finite()
}

fn never_nan<F: Filter>() {
    let mut f = F::make(FusionSettings::new(100.0, Frame::Ned));
    assert_eq!(
        f.step(Vec3::ZERO, Vec3::ZERO, None),
        Err(FusionError::CannotInitialise)
    );
    let nasty = [
        0.0, 1e-30, -1e-38, 1e-7, 1.0, -9.81, 50.0, 1e4, 9e4, -1e15, 3e38,
    ];
    let mut outputs = 0;
    for (i, a) in nasty.iter().enumerate() {
        for (j, b) in nasty.iter().enumerate() {
            let gyr = Vec3::new(*a, *b, -*a);
            let acc = Vec3::new(*b, 0.0, *a);
            let mag = (i + j) % 3 != 0;
            let mag = mag.then_some(Vec3::new(*a, *b, *b));
            for _ in 0..3 {
                let before = f.clone();
                match f.step(gyr, acc, mag) {
                    Ok(e) => {
                        assert!(
                            finite(&e),
                            "non-finite output {e:?} for {gyr} {acc} {mag:?}"
                        );
                        outputs += 1;
                    }
                    Err(_) => assert_eq!(f, before, "a rejected sample changed the state"),
                }
            }
        }
    }
    assert!(outputs > 150, "{outputs} samples accepted");
    // Sane samples after the garbage are accepted and stay finite.
    let acc = Vec3::new(0.0, 0.0, -9.81);
    for _ in 0..500 {
        let e = f
            .step(Vec3::ZERO, acc, Some(Vec3::new(20.0, 0.0, 45.0)))
            .unwrap();
        assert!(finite(&e));
    }
}

#[test]
fn ekf_never_emits_nan() {
    never_nan::<Ekf>();
}

#[test]
fn ukf_never_emits_nan() {
    never_nan::<Ukf>();
}

fn six_d_mode<F: Filter>() {
    // Poses with rests (the bias is learnt at rest), no magnetometer.
    let config = rest_and_poses(Frame::Enu);
    let mut f = F::make(settings_for(&config));
    let mut worst_tilt = 0.0f32;
    let mut last = None;
    for s in config.simulate() {
        let e = f.step(s.gyr, s.acc, None).unwrap();
        if s.time > 2.0 {
            worst_tilt = worst_tilt.max(errors(e.quaternion, s.orientation()).1.to_degrees());
        }
        last = Some(e);
    }
    let e = last.unwrap();
    assert!(e.mag_disturbed, "no magnetometer is flagged");
    assert!(
        e.heading_sigma > 0.5,
        "the heading is unknown without a magnetometer: σ {}",
        e.heading_sigma
    );
    assert!(worst_tilt < 3.0, "tilt error {worst_tilt}°");
}

#[test]
fn ekf_6d_mode_keeps_the_tilt_and_admits_an_unknown_heading() {
    six_d_mode::<Ekf>();
}

#[test]
fn ukf_6d_mode_keeps_the_tilt_and_admits_an_unknown_heading() {
    six_d_mode::<Ukf>();
}

#[test]
fn the_magnetometer_never_tilts_the_estimate() {
    // A resting, level device; then the field turns by 90° about the vertical and tilts by 30°.
    // The heading follows (slowly); roll and pitch must not move at all.
    for frame in [Frame::Ned, Frame::Enu] {
        let mut settings = FusionSettings::new(100.0, frame);
        settings.mag_gate.relearn_time = 1.0; // accept the new field quickly
        let mut ekf = Ekf::new(settings);
        let acc = frame.up() * 9.80665;
        let field = ecompass_core::conventions::EarthField::default().vector(frame);
        for _ in 0..500 {
            ekf.update(Vec3::ZERO, acc, Some(field)).unwrap();
        }
        let tilt_before = ekf.estimate().euler();
        let turned = Quat::from_rotation_z(1.2) * Quat::from_rotation_x(0.5);
        for _ in 0..3000 {
            ekf.update(Vec3::ZERO, acc, Some(turned * field)).unwrap();
        }
        let e = ekf.estimate();
        assert!(
            (e.euler().yaw - tilt_before.yaw).abs() > 0.3,
            "the heading follows the field"
        );
        assert!(
            (e.euler().roll - tilt_before.roll).abs() < 1e-3,
            "roll moved: {:?}",
            e.euler()
        );
        assert!(
            (e.euler().pitch - tilt_before.pitch).abs() < 1e-3,
            "pitch moved: {:?}",
            e.euler()
        );
    }
}

fn batch_matches_per_sample<F: Filter>() {
    let config = rest_and_poses(Frame::Enu);
    let samples = config.simulate();
    let gyr: Vec<Vec3> = samples.iter().map(|s| s.gyr).collect();
    let mut acc: Vec<Vec3> = samples.iter().map(|s| s.acc).collect();
    let mag: Vec<Vec3> = samples.iter().map(|s| s.mag).collect();
    acc[100] = Vec3::NAN; // one bad sample: rejected, the previous orientation repeated
    let mut out = vec![Quat::IDENTITY; samples.len()];
    let mut batch = F::make(settings_for(&config));
    let mut single = batch.clone();
    assert_eq!(
        batch.update_batch(&gyr, &acc[..10], Some(&mag), &mut out),
        Err(FusionError::LengthMismatch)
    );
    assert_eq!(batch, single, "a length mismatch changes nothing");
    assert_eq!(batch.update_batch(&gyr, &acc, Some(&mag), &mut out), Ok(1));
    for i in 0..samples.len() {
        let q = match single.step(gyr[i], acc[i], Some(mag[i])) {
            Ok(e) => e.quaternion,
            Err(_) => single.quaternion(),
        };
        assert_eq!(out[i], q, "sample {i}");
    }
    assert_eq!(out[100], out[99]);
}

#[test]
fn ekf_batch_equals_sample_by_sample() {
    batch_matches_per_sample::<Ekf>();
}

#[test]
fn ukf_batch_equals_sample_by_sample() {
    batch_matches_per_sample::<Ukf>();
}

#[test]
fn invalid_settings_are_a_typed_error_not_nan() {
    let mut bad = FusionSettings::new(0.0, Frame::Ned);
    assert!(!bad.is_valid());
    let acc = Vec3::new(0.0, 0.0, -9.81);
    let mut ekf = Ekf::new(bad);
    assert_eq!(
        ekf.update(Vec3::ZERO, acc, None),
        Err(FusionError::InvalidSettings)
    );
    bad = FusionSettings::new(100.0, Frame::Ned);
    bad.acc_noise = f32::NAN;
    let mut ukf = Ukf::new(bad);
    assert_eq!(
        ukf.update(Vec3::ZERO, acc, None),
        Err(FusionError::InvalidSettings)
    );
}

#[test]
fn exp_and_log_are_accurate_in_f32_from_tiny_to_large_angles() {
    use ecompass_core::fusion::models::{exp, log};
    use glam::DQuat;
    let axes = [
        DVec3::new(1.0, 2.0, -0.5),
        DVec3::new(-0.3, 0.1, 0.9),
        DVec3::X,
    ];
    for axis in axes {
        let axis = axis.normalize();
        for angle in [
            1e-9, 1e-6, 1e-4, 0.01, 0.1, 0.199, 0.2, 0.201, 0.5, 1.0, 2.0, 3.0,
        ] {
            let v = axis * angle;
            let truth = DQuat::from_scaled_axis(v);
            let q = exp(v.as_vec3());
            // Component-wise against f64: the Taylor branch (< 0.2 rad) and sin/cos agree.
            let d = (q.as_dquat() - truth).length();
            assert!(d < 2e-7, "exp({angle}) off by {d}");
            // log ∘ exp is the identity, relatively, also where acos(w) would lose everything.
            let back = log(q).as_dvec3();
            let rel = (back - v).length() / angle;
            assert!(rel < 1e-5, "log(exp({angle})) relative error {rel}");
        }
    }
}

/// Heading RMS (degrees) of filter `F` after `from` s when each sample is fused with the field
/// read `lag` samples earlier (a magnetometer that late).
fn lagged_heading_rms<F: Filter>(
    config: &SimConfig,
    settings: FusionSettings,
    lag: usize,
    from: f64,
) -> f32 {
    let samples = config.simulate();
    let mut f = F::make(settings);
    let (mut sum, mut n) = (0.0, 0.0);
    for (i, s) in samples.iter().enumerate() {
        let mag = samples[i.saturating_sub(lag)].mag;
        let e = f.step(s.gyr, s.acc, Some(mag)).expect("finite sample");
        if s.time > from {
            let (h, _) = errors(e.quaternion, s.orientation());
            sum += h * h;
            n += 1.0;
        }
    }
    (sum / n).sqrt().to_degrees()
}

/// 250 Hz, quiet sensors (magnetometer 0.3 µT, accelerometer 0.03 m/s², gyro 0.002 rad/s): the
/// latency tests' configuration.
fn quiet_250_hz(seed: u64, duration: f64, frame: Frame, motion: Motion) -> SimConfig {
    SimConfig {
        seed,
        sample_rate: 250.0,
        duration,
        frame,
        motion,
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::default()
        },
        acc: AccErrors {
            noise_sigma: 0.03,
            ..AccErrors::default()
        },
        gyr: GyroErrors {
            noise_sigma: 0.002,
            ..GyroErrors::default()
        },
        ..SimConfig::default()
    }
}

/// A magnetometer that lags the gyro (BROAD's sensor: 2 samples at 286 Hz) pulls the heading
/// back during fast turns; `mag_delay` turns each reading forward by the gyro's rate over the
/// lag. The simulator has no latency, so the readings are delayed here: a 300 °/s turntable at
/// 250 Hz with the magnetometer 2 samples (8 ms) late.
#[test]
fn mag_delay_compensates_a_lagging_magnetometer_in_fast_turns() {
    for frame in [Frame::Ned, Frame::Enu] {
        let config = quiet_250_hz(
            11,
            20.0,
            frame,
            Motion::Turntable {
                initial_heading: 0.0,
                rate: 300f64.to_radians(),
                roll: 10f64.to_radians(),
                pitch: -5f64.to_radians(),
                wobble: 0.0,
            },
        );
        let base = settings_for(&config);
        let compensated = FusionSettings {
            mag_delay: 2.0 / 250.0,
            ..base
        };
        let synced = lagged_heading_rms::<Ekf>(&config, base, 0, 5.0);
        let lagging = lagged_heading_rms::<Ekf>(&config, base, 2, 5.0);
        let fixed = lagged_heading_rms::<Ekf>(&config, compensated, 2, 5.0);
        let ukf_fixed = lagged_heading_rms::<Ukf>(&config, compensated, 2, 5.0);
        println!(
            "{frame:?}: heading RMS synced {synced:.2}°, magnetometer 8 ms late {lagging:.2}°, with mag_delay {fixed:.2}° (UKF {ukf_fixed:.2}°)"
        );
        assert!(
            lagging > synced + 0.5,
            "the lag must matter: {lagging} vs {synced}"
        );
        assert!(
            fixed < synced + 0.1 * (lagging - synced),
            "{fixed} vs {synced} / {lagging}"
        );
        assert!(ukf_fixed < synced + 0.1 * (lagging - synced) + 0.2);
    }
}

/// The latency is learnt while fusing: back-and-forth turns about the vertical (±300 °/s,
/// reversing every 0.6 s) with the magnetometer 2 samples (8 ms) late and no `mag_delay` given.
/// A steady turn shows no latency (the test above); a changing rate does.
#[test]
fn the_magnetometer_latency_is_learnt_in_back_and_forth_turns() {
    for frame in [Frame::Ned, Frame::Enu] {
        let turn = |sign: f64| RateSegment {
            duration: 0.6,
            rate: DVec3::new(0.0, 0.0, sign * 300f64.to_radians()),
        };
        let config = quiet_250_hz(
            5,
            40.0,
            frame,
            Motion::Rates {
                initial: Pose::deg(0.0, 0.0, 0.0),
                segments: (0..64)
                    .map(|i| turn(if i % 2 == 0 { 1.0 } else { -1.0 }))
                    .collect(),
            },
        );
        let learning = settings_for(&config);
        let fixed = FusionSettings {
            mag_delay_learning: MagDelayLearning {
                max_delay: 0.0,
                ..learning.mag_delay_learning
            },
            ..learning
        };
        let synced = lagged_heading_rms::<Ekf>(&config, learning, 0, 10.0);
        let unlearnt = lagged_heading_rms::<Ekf>(&config, fixed, 2, 10.0);
        let learnt = lagged_heading_rms::<Ekf>(&config, learning, 2, 10.0);
        let ukf_learnt = lagged_heading_rms::<Ukf>(&config, learning, 2, 10.0);
        println!(
            "{frame:?}: heading RMS after 10 s: synced {synced:.2}°, 8 ms late {unlearnt:.2}°, learnt {learnt:.2}° (UKF {ukf_learnt:.2}°)"
        );
        assert!(
            unlearnt > 2.0 * synced + 0.05,
            "the lag must matter: {unlearnt} vs {synced}"
        );
        for l in [learnt, ukf_learnt] {
            assert!(
                l < synced + 0.25 * (unlearnt - synced),
                "{l} vs {synced} / {unlearnt}"
            );
        }
    }
}

/// The latency measured from a log is the one put in: a simulated tumble with the magnetometer
/// 0, 1 and 3 samples late; and what cannot be measured is a typed error.
#[test]
fn the_magnetometer_latency_is_measured_from_a_log() {
    use ecompass_core::fusion::latency::estimate_mag_delay;
    let config = SimConfig {
        seed: 5,
        sample_rate: 200.0,
        duration: 20.0,
        motion: Motion::tumble(),
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::default()
        },
        gyr: GyroErrors {
            noise_sigma: 0.002,
            ..GyroErrors::default()
        },
        ..SimConfig::default()
    };
    let samples = config.simulate();
    let gyr: Vec<Vec3> = samples.iter().map(|s| s.gyr).collect();
    for lag in [0usize, 1, 3] {
        let mag: Vec<Vec3> = (0..samples.len())
            .map(|i| samples[i.saturating_sub(lag)].mag)
            .collect();
        let delay = estimate_mag_delay(&gyr, &mag, 200.0, 8).unwrap();
        assert_eq!(
            (delay * 200.0).round() as usize,
            lag,
            "lag {lag}: {delay} s"
        );
    }
    let mag: Vec<Vec3> = samples.iter().map(|s| s.mag).collect();
    assert_eq!(
        estimate_mag_delay(&gyr[..10], &mag[..10], 200.0, 8),
        Err(FusionError::InsufficientMotion)
    );
    assert_eq!(
        estimate_mag_delay(&gyr, &mag, 200.0, usize::MAX),
        Err(FusionError::InsufficientMotion)
    );
    let still = vec![Vec3::ZERO; gyr.len()];
    assert_eq!(
        estimate_mag_delay(&still, &mag, 200.0, 8),
        Err(FusionError::InsufficientMotion)
    );
    assert_eq!(
        estimate_mag_delay(&gyr[1..], &mag, 200.0, 8),
        Err(FusionError::LengthMismatch)
    );
    let mut bad = mag.clone();
    bad[7].x = f32::NAN;
    assert_eq!(
        estimate_mag_delay(&gyr, &bad, 200.0, 8),
        Err(FusionError::NonFiniteInput)
    );
}
