//! Acceptance tests of the magnetometer calibration on simulated random devices.
//!
//! Run with `cargo test -p ecompass-core --test calibration -- --nocapture` to see the figures.
mod support;

use ecompass_core::calibration::{calibrate, CalibrationError, CalibrationSettings, MagModel};
use ecompass_core::sim::device::Draws;
use glam::{DQuat, Vec3};
use support::*;

/// Runs one case over [`DEVICES`] random devices: `orientations` draws the calibration
/// orientations, `corrupt` may spoil samples. Default settings, Auto model, tilted test poses.
/// Returns the per-device heading errors.
fn run_case(
    name: &str,
    seed: u64,
    count: usize,
    sigma: f64,
    orientations: impl FnMut(&mut Draws) -> DQuat,
    corrupt: impl FnMut(&mut Draws, &mut Vec<Vec3>),
) -> Vec<f64> {
    run_case_with(
        name,
        (seed, count, sigma),
        orientations,
        corrupt,
        &CalibrationSettings::default(),
    )
}

/// [`run_case`] with other settings; `(seed, samples, noise σ)`.
fn run_case_with(
    name: &str,
    (seed, count, sigma): (u64, usize, f64),
    mut orientations: impl FnMut(&mut Draws) -> DQuat,
    mut corrupt: impl FnMut(&mut Draws, &mut Vec<Vec3>),
    settings: &CalibrationSettings,
) -> Vec<f64> {
    let poses = &tilted_test_poses();
    let mut errors = Vec::new();
    let mut models = Vec::new();
    for device in 0..DEVICES as u64 {
        let mut draws = Draws::new(seed * 1000 + device);
        let mag = draws.mag_errors(sigma);
        let q: Vec<DQuat> = (0..count).map(|_| orientations(&mut draws)).collect();
        let mut samples = readings(mag, q, seed * 1000 + device);
        corrupt(&mut draws, &mut samples);
        let cal = calibrate(&samples, MagModel::Auto, settings)
            .unwrap_or_else(|e| panic!("{name}, device {device}: {e}"));
        models.push(cal.model);
        errors.push(heading_error(&cal, &mag, poses));
    }
    let full = models.iter().filter(|&&m| m == MagModel::Full).count();
    println!(
        "{name}: Auto chose Full for {full} of {} devices",
        models.len()
    );
    errors
}

fn tilted_test_poses() -> Vec<DQuat> {
    test_poses(99, 200, 30.0)
}

#[test]
fn full_sphere_500_samples() {
    let errors = run_case(
        "full sphere, 500 samples, σ 0.3 µT",
        1,
        500,
        0.3,
        |d| d.orientation(),
        |_, _| {},
    );
    let (median, _) = report("full sphere, 500 samples, σ 0.3 µT (f32 core)", &errors);
    assert!(median <= 0.10, "median {median}°");
}

#[test]
fn full_sphere_100_noisy_samples() {
    let errors = run_case(
        "full sphere, 100 samples, σ 1.0 µT",
        2,
        100,
        1.0,
        |d| d.orientation(),
        |_, _| {},
    );
    let (median, _) = report("full sphere, 100 samples, σ 1.0 µT", &errors);
    assert!(median <= 0.8, "median {median}°");
}

/// Few clean samples: the robust geometric fit within 1.05× of the best algebraic reference
/// (AN4246's 10-parameter quadric, Li–Griffiths), device by device the same data.
#[test]
fn few_samples_match_the_best_algebraic_fit() {
    let poses = &tilted_test_poses();
    let (mut ours, mut q10, mut lg) = (Vec::new(), Vec::new(), Vec::new());
    for device in 0..DEVICES as u64 {
        let seed = 2 * 1000 + device;
        let mut draws = Draws::new(seed);
        let mag = draws.mag_errors(1.0);
        let q: Vec<DQuat> = (0..100).map(|_| draws.orientation()).collect();
        let samples = readings(mag, q, seed);
        let cal = calibrate(&samples, MagModel::Auto, &CalibrationSettings::default()).unwrap();
        ours.push(heading_error(&cal, &mag, poses));
        let error = |fit: Option<_>| fit.map_or(f64::INFINITY, |c| heading_error(&c, &mag, poses));
        q10.push(error(reference::quadric10(&samples)));
        lg.push(error(reference::li_griffiths(&samples)));
    }
    let (ours, _) = report("100 samples, σ 1.0 µT, ecompass", &ours);
    let (q10, _) = report("100 samples, σ 1.0 µT, AN4246 10-parameter quadric", &q10);
    let (lg, _) = report("100 samples, σ 1.0 µT, Li–Griffiths", &lg);
    let best = q10.min(lg);
    println!("ecompass / best algebraic = {:.3}", ours / best);
    assert!(ours <= 1.05 * best, "{ours}° vs best algebraic {best}°");
}

#[test]
fn mostly_level_400_samples() {
    let mut k = 0usize;
    let errors = run_case(
        "80 % within ±40° of level, 400 samples, σ 0.3 µT",
        3,
        400,
        0.3,
        |d| {
            k += 1;
            if k.is_multiple_of(5) {
                d.orientation()
            } else {
                d.tilted_orientation(40f64.to_radians())
            }
        },
        |_, _| {},
    );
    let (median, _) = report("80 % within ±40° of level, 400 samples, σ 0.3 µT", &errors);
    assert!(median <= 0.12, "median {median}°");
}

#[test]
fn hand_held_300_samples() {
    let errors = run_case(
        "hand-held (tilt ±60°), 300 samples, σ 0.5 µT",
        4,
        300,
        0.5,
        |d| d.tilted_orientation(60f64.to_radians()),
        |_, _| {},
    );
    let (median, _) = report("hand-held (tilt ±60°), 300 samples, σ 0.5 µT", &errors);
    assert!(median <= 0.30, "median {median}°");
}

/// 5 % of the samples (distinct ones) get +N(0, 20 µT) per axis.
fn spoil_5_percent(d: &mut Draws, samples: &mut [Vec3]) {
    let mut spoiled = vec![false; samples.len()];
    let mut count = 0;
    while count < samples.len() / 20 {
        let i = (d.uniform(0.0, samples.len() as f64) as usize).min(samples.len() - 1);
        if !spoiled[i] {
            spoiled[i] = true;
            samples[i] += (d.normal3() * 20.0).as_vec3();
            count += 1;
        }
    }
}

#[test]
fn full_sphere_with_5_percent_outliers() {
    let errors = run_case(
        "full sphere + 5 % outliers, 500 samples, σ 0.3 µT",
        5,
        500,
        0.3,
        |d| d.orientation(),
        |d, samples| spoil_5_percent(d, samples),
    );
    let (median, _) = report("full sphere + 5 % outliers, 500 samples, σ 0.3 µT", &errors);
    assert!(median <= 0.15, "median {median}°");
    // The robust loss is what rejects them: the same fit in plain least squares (a Cauchy
    // scale far beyond every residual) is several times worse.
    let least_squares = CalibrationSettings {
        outlier_scale: 1e6,
        ..CalibrationSettings::default()
    };
    let plain = run_case_with(
        "same, plain least squares",
        (5, 500, 0.3),
        |d| d.orientation(),
        |d, samples| spoil_5_percent(d, samples),
        &least_squares,
    );
    let (plain_median, _) = report(
        "full sphere + 5 % outliers, least squares (no robust loss)",
        &plain,
    );
    assert!(plain_median > 3.0 * median, "{plain_median}° vs {median}°");
}

#[test]
fn level_turntable_with_known_field() {
    let settings = CalibrationSettings {
        known_field: Some(field()),
        ..CalibrationSettings::default()
    };
    let level = level_poses(360);
    let mut errors = Vec::new();
    let mut fit_errors = Vec::new();
    for device in 0..DEVICES as u64 {
        let seed = 6000 + device;
        let mut draws = Draws::new(seed);
        let mag = draws.mag_errors(0.3);
        let q: Vec<DQuat> = (0..300)
            .map(|_| draws.tilted_orientation(3f64.to_radians()))
            .collect();
        let samples = readings(mag, q, seed);
        for model in [MagModel::HardIron, MagModel::AxisAligned, MagModel::Full] {
            let result = calibrate(&samples, model, &settings);
            // Too thin for a 3-D model, or thick enough but the offset along the turn axis
            // undetermined: both say the device turned about one axis.
            assert!(
                matches!(
                    result,
                    Err(CalibrationError::Planar { .. }
                        | CalibrationError::UndeterminedOffset { .. })
                ),
                "device {device}: {model:?} accepted on turntable data: {result:?}"
            );
        }
        let cal = calibrate(&samples, MagModel::Auto, &settings).unwrap();
        assert_eq!(cal.model, MagModel::Planar);
        fit_errors.push(cal.fit_error as f64);
        // With the known field the corrected level readings have the known intensity.
        let level_raw = readings(
            ecompass_core::sim::MagErrors {
                noise_sigma: 0.0,
                ..mag
            },
            level_poses(8),
            1,
        );
        for m in level_raw {
            let len = cal.apply(m).length();
            assert!((len - 50.0).abs() < 3.0, "device {device}: |B| {len}");
        }
        errors.push(heading_error(&cal, &mag, &level));
    }
    println!(
        "turntable planar fit error: median {:.2} %, max {:.2} %",
        percentile(&fit_errors, 50.0),
        percentile(&fit_errors, 100.0)
    );
    let (median, _) = report(
        "level turntable (tilt ±3°), known field, 300 samples, σ 0.3 µT, level test poses",
        &errors,
    );
    assert!(median <= 1.0, "median {median}°");
}

/// Centring and scaling keep f32 accurate even far from the origin: a board next to a speaker
/// magnet with 900 µT of hard iron (raw readings of ~1000 µT, where the quadric's normal
/// equations in raw units would span 12 orders of magnitude).
#[test]
fn f32_holds_with_a_large_offset() {
    let poses = tilted_test_poses();
    let mut errors = Vec::new();
    for device in 0..DEVICES as u64 {
        let mut draws = Draws::new(11_000 + device);
        let mut mag = draws.mag_errors(0.3);
        mag.hard_iron += glam::DVec3::new(600.0, -500.0, 450.0);
        let q: Vec<DQuat> = (0..500).map(|_| draws.orientation()).collect();
        let samples = readings(mag, q, 11_000 + device);
        let cal = calibrate(&samples, MagModel::Full, &CalibrationSettings::default()).unwrap();
        let offset_error = (cal.hard_iron.as_dvec3() - mag.hard_iron).length();
        assert!(
            offset_error < 0.2,
            "device {device}: hard iron off by {offset_error} µT"
        );
        errors.push(heading_error(&cal, &mag, &poses));
    }
    let (median, _) = report(
        "full sphere, 900 µT hard iron, 500 samples, σ 0.3 µT (f32)",
        &errors,
    );
    assert!(median <= 0.10, "median {median}°");
}

/// `Auto` picks the simplest model that is not significantly worse: hard iron only for a board
/// without soft iron, axis-aligned for soft iron along the sensor axes, full otherwise (the
/// other cases above: 24 of 24 full).
#[test]
fn auto_picks_the_simplest_adequate_model() {
    let poses = tilted_test_poses();
    for (name, expected) in [
        ("hard iron only", MagModel::HardIron),
        ("axis-aligned soft iron", MagModel::AxisAligned),
    ] {
        let mut chosen = Vec::new();
        let mut errors = Vec::new();
        for device in 0..DEVICES as u64 {
            let mut draws = Draws::new(12_000 + device);
            let mut mag = draws.mag_errors(0.3);
            mag.soft_iron = match expected {
                MagModel::HardIron => glam::DMat3::IDENTITY,
                _ => glam::DMat3::from_diagonal(glam::DVec3::new(
                    draws.uniform(0.75, 1.35),
                    draws.uniform(0.75, 1.35),
                    draws.uniform(0.75, 1.35),
                )),
            };
            let q: Vec<DQuat> = (0..500).map(|_| draws.orientation()).collect();
            let samples = readings(mag, q, 12_000 + device);
            let cal = calibrate(&samples, MagModel::Auto, &CalibrationSettings::default()).unwrap();
            chosen.push(cal.model);
            errors.push(heading_error(&cal, &mag, &poses));
        }
        let hits = chosen.iter().filter(|&&m| m == expected).count();
        println!(
            "{name}: Auto chose {expected:?} for {hits} of {}: {chosen:?}",
            chosen.len()
        );
        report(&format!("{name}, Auto"), &errors);
        // The F-test is at about the 99 % level: an occasional richer choice is expected.
        assert!(hits >= DEVICES * 9 / 10, "{name}: {chosen:?}");
    }
}

/// `Auto` between the planar and the 3-D models on a turntable that wobbles: planar while the
/// turn stays within about ±10° of level (the planar model absorbs the vertical field's
/// cross-coupling, which a thin 3-D fit cannot determine), 3-D beyond. Heading error on the
/// run's own (wobbling) poses, against the simulator's truth.
#[test]
fn auto_chooses_planar_for_a_near_level_turn_and_3d_for_a_wide_wobble() {
    use ecompass_core::calibration::{calibrate_report, Validity};
    let settings = CalibrationSettings {
        known_field: Some(field()),
        ..CalibrationSettings::default()
    };
    for (wobble_deg, expected) in [(8.0f64, MagModel::Planar), (25.0, MagModel::Full)] {
        for seed in [2026u64, 7] {
            let samples = wobbling_turntable(seed, wobble_deg).simulate();
            let mags: Vec<Vec3> = samples.iter().map(|s| s.mag).collect();
            let rms = |model: MagModel| {
                let cal = calibrate_report(&mags, model, &settings, Validity::Warn)
                    .unwrap()
                    .calibration;
                (turn_heading_error(&samples, &cal), cal.model)
            };
            let (auto, chosen) = rms(MagModel::Auto);
            let (planar, _) = rms(MagModel::Planar);
            let (full, _) = rms(MagModel::Full);
            println!(
                "wobble ±{wobble_deg}°, seed {seed}: Auto ({chosen:?}) {auto:.2}°, planar {planar:.2}°, full {full:.2}°"
            );
            assert_eq!(chosen, expected, "wobble ±{wobble_deg}°, seed {seed}");
            assert!(
                auto <= planar.min(full) + 1e-9,
                "wobble ±{wobble_deg}°, seed {seed}"
            );
        }
    }
}

/// The main example's board (moderate soft iron; a strongly coupled one, e.g. 0.25 between x
/// and z, makes a thin full fit run away: see BENCHMARKS.md) on a turntable at 5°/s for 72 s at
/// 25 Hz, wobbling ±`wobble_deg`: a cap of field directions.
fn wobbling_turntable(seed: u64, wobble_deg: f64) -> ecompass_core::sim::SimConfig {
    use ecompass_core::sim::{AccErrors, MagErrors, Motion, SimConfig};
    SimConfig {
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
    }
}

/// RMS heading error (degrees) of `cal` on a simulated run's own poses, tilt-compensated with
/// its accelerometer, against the simulator's truth.
fn turn_heading_error(
    samples: &[ecompass_core::sim::Sample],
    cal: &ecompass_core::calibration::MagCalibration,
) -> f64 {
    use ecompass_core::tilt::tilt_compensated_heading;
    let mut sum = 0.0;
    for s in samples {
        let h = tilt_compensated_heading(s.acc, cal.apply(s.mag)).unwrap() as f64;
        let e = (h - s.truth.heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        sum += e * e;
    }
    (sum / samples.len() as f64).sqrt().to_degrees()
}

/// Held-out |B| spread, % (as `scripts/realmag_eval.py` scores the real recordings): 5-fold
/// cross-validation over time-contiguous blocks, RMS over the folds of `100 · std / mean` of
/// |B| on the held-out block after `fit` on the other four.
fn held_out_field_spread(
    mags: &[Vec3],
    fit: impl Fn(&[Vec3]) -> ecompass_core::calibration::MagCalibration,
) -> f64 {
    let n = mags.len();
    let mut sum = 0.0;
    for k in 0..5 {
        let (a, b) = (n * k / 5, n * (k + 1) / 5);
        let train: Vec<Vec3> = mags[..a].iter().chain(&mags[b..]).copied().collect();
        let cal = fit(&train);
        let lengths: Vec<f64> = mags[a..b]
            .iter()
            .map(|m| cal.apply(*m).length() as f64)
            .collect();
        let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
        let var = lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lengths.len() as f64;
        let spread = 100.0 * var.sqrt() / mean;
        sum += spread * spread;
    }
    (sum / 5.0).sqrt()
}

/// On a cap of field directions the spread of |B| on held-out samples (issue 15's score of the
/// real recordings) cannot judge the offset along the cap's axis: a fit on the corrected
/// field's length (the real-recordings script's robust reference) scores a lower spread than
/// the library's distance fit, below the sensor's noise (0.5 µT at 50 µT: 1 %), by shrinking
/// the correction's gain along the samples' directions, with several times its heading error.
#[test]
fn on_a_cap_a_lower_field_spread_is_not_a_better_calibration() {
    use ecompass_core::calibration::{calibrate_report, Validity};
    let settings = CalibrationSettings::default();
    for seed in [2026u64, 7] {
        let samples = wobbling_turntable(seed, 25.0).simulate();
        let mags: Vec<Vec3> = samples.iter().map(|s| s.mag).collect();
        let ours = |m: &[Vec3]| {
            calibrate_report(m, MagModel::Full, &settings, Validity::Warn)
                .unwrap()
                .calibration
        };
        let length = |m: &[Vec3]| {
            let start = reference::li_griffiths(m).expect("an algebraic ellipsoid");
            reference::length_fit(m, &start).expect("an ellipsoid")
        };
        let (ours_cal, length_cal) = (ours(&mags), length(&mags));
        let (ours_heading, length_heading) = (
            turn_heading_error(&samples, &ours_cal),
            turn_heading_error(&samples, &length_cal),
        );
        let (ours_spread, length_spread) = (
            held_out_field_spread(&mags, ours),
            held_out_field_spread(&mags, length),
        );
        println!(
            "cap (wobble ±25°), seed {seed}: held-out |B| spread: ecompass {ours_spread:.3} %, \
             length fit {length_spread:.3} %; heading error {ours_heading:.2}° vs \
             {length_heading:.2}°; field strength {:.1} vs {:.1} µT (true 50.0)",
            ours_cal.field_strength, length_cal.field_strength
        );
        assert!(length_spread < ours_spread, "seed {seed}");
        assert!(length_heading > 2.0 * ours_heading, "seed {seed}");
    }
}
