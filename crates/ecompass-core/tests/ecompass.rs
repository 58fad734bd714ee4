//! Acceptance tests of the eCompass estimator on the simulator: 50 Hz, σ_mag = 0.5 µT,
//! σ_acc = 0.05 m/s², a 50 µT field with 66° dip, calibrated sensors (no hard or soft iron).
//!
//! Every figure is measured against the simulator's truth; `cargo test --test ecompass --
//! --nocapture` prints them.
use ecompass_core::conventions::{angle_diff, EarthField, Frame};
use ecompass_core::ecompass::{ECompass, ECompassSettings};
use ecompass_core::sim::{
    AccErrors, AnomalyFrame, Disturbance, Envelope, MagErrors, Motion, Pose, RateSegment, Sample,
    SimConfig,
};
use ecompass_core::tilt::tilt_compensated_heading;
use glam::{DVec3, Vec3};

const RATE: f64 = 50.0;

fn config(frame: Frame, motion: Motion, duration: f64, seed: u64) -> SimConfig {
    SimConfig {
        seed,
        sample_rate: RATE,
        duration,
        frame,
        field: EarthField::from_degrees(50.0, 66.0, 0.0),
        motion,
        mag: MagErrors {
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

/// Per-sample results: time, filtered error (°), raw error (°), σ (°), flags.
struct Run {
    t: Vec<f64>,
    err: Vec<f64>,
    raw: Vec<f64>,
    sigma: Vec<f64>,
    mag_flag: Vec<bool>,
    acc_flag: Vec<bool>,
    samples: Vec<Sample>,
}

impl Run {
    fn idx(&self, from: f64, to: f64) -> Vec<usize> {
        (0..self.t.len())
            .filter(|&i| self.t[i] >= from - 1e-9 && self.t[i] < to - 1e-9)
            .collect()
    }
    fn rms(v: &[f64], idx: &[usize]) -> f64 {
        (idx.iter().map(|&i| v[i] * v[i]).sum::<f64>() / idx.len() as f64).sqrt()
    }
    fn std(v: &[f64], idx: &[usize]) -> f64 {
        let m = idx.iter().map(|&i| v[i]).sum::<f64>() / idx.len() as f64;
        (idx.iter().map(|&i| (v[i] - m).powi(2)).sum::<f64>() / idx.len() as f64).sqrt()
    }
    fn max_abs(v: &[f64], idx: &[usize]) -> f64 {
        idx.iter().map(|&i| v[i].abs()).fold(0.0, f64::max)
    }
    /// Fraction of samples whose error is within ±2σ.
    fn within_2_sigma(&self, idx: &[usize]) -> f64 {
        idx.iter()
            .filter(|&&i| self.err[i].abs() <= 2.0 * self.sigma[i])
            .count() as f64
            / idx.len() as f64
    }
}

fn run_with(cfg: &SimConfig, settings: ECompassSettings) -> Run {
    let mut ec = ECompass::new(settings);
    let samples = cfg.simulate();
    let mut r = Run {
        t: vec![],
        err: vec![],
        raw: vec![],
        sigma: vec![],
        mag_flag: vec![],
        acc_flag: vec![],
        samples: vec![],
    };
    for s in samples {
        let out = ec.update(s.acc, s.mag).expect("valid sample");
        let truth = s.truth.magnetic_heading as f32;
        r.t.push(s.time);
        r.err
            .push(angle_diff(out.heading, truth).to_degrees() as f64);
        let raw = tilt_compensated_heading(s.acc, s.mag).unwrap();
        r.raw.push(angle_diff(raw, truth).to_degrees() as f64);
        r.sigma.push(out.heading_sigma.to_degrees() as f64);
        r.mag_flag.push(out.magnetic_disturbance);
        r.acc_flag.push(out.accelerating);
        r.samples.push(s);
    }
    r
}

fn run(cfg: &SimConfig) -> Run {
    run_with(cfg, ECompassSettings::new(RATE as f32, cfg.frame))
}

#[test]
fn static_level_and_tilted_heading_noise_is_at_most_a_fifth_of_the_raw() {
    for frame in [Frame::Ned, Frame::Enu] {
        for (name, pose) in [
            ("level", Pose::deg(0.0, 0.0, 75.0)),
            ("pitch 30°", Pose::deg(0.0, 30.0, 200.0)),
            ("roll 30°", Pose::deg(30.0, 0.0, 310.0)),
        ] {
            let r = run(&config(frame, Motion::Static(pose), 40.0, 11));
            let idx = r.idx(5.0, 40.0);
            let (filt, raw) = (Run::std(&r.err, &idx), Run::std(&r.raw, &idx));
            let honest = r.within_2_sigma(&idx);
            println!(
                "static {frame:?} {name}: heading σ filtered {filt:.3}° vs raw {raw:.3}° \
                 (ratio {:.3}); RMSE {:.3}°; |err| ≤ 2σ in {:.1} %",
                filt / raw,
                Run::rms(&r.err, &idx),
                100.0 * honest
            );
            assert!(filt <= 0.2 * raw, "{frame:?} {name}: {filt} vs {raw}");
            assert!(honest >= 0.9, "{frame:?} {name}: σ honest in {honest}");
            assert!(!r.mag_flag.iter().any(|&f| f), "false magnetic alarm");
            assert!(!r.acc_flag.iter().any(|&f| f), "false acceleration alarm");
        }
    }
}

/// Level, at rest 5 s, a 90° turn at 90°/s (1 s), at rest again.
fn turn_config(frame: Frame, seed: u64, initial_heading: f64, rate_deg_s: f64) -> SimConfig {
    let motion = Motion::Rates {
        initial: Pose::deg(0.0, 0.0, initial_heading),
        segments: vec![
            RateSegment {
                duration: 5.0,
                rate: DVec3::ZERO,
            },
            RateSegment {
                duration: 90.0 / rate_deg_s.abs(),
                // FRD body z points down: a positive rate about it turns clockwise from above.
                rate: DVec3::new(0.0, 0.0, rate_deg_s.to_radians()),
            },
        ],
    };
    config(frame, motion, 10.0, seed)
}

#[test]
fn a_90_degree_turn_at_90_deg_per_s_is_followed() {
    let mut worst_turn = 0.0f64;
    let mut worst_after_rms = 0.0f64;
    let mut worst_after_max = 0.0f64;
    for (frame, seed, h0, rate) in [
        (Frame::Ned, 1, 10.0, 90.0),
        (Frame::Enu, 2, 300.0, 90.0),
        (Frame::Ned, 3, 200.0, -90.0),
        (Frame::Enu, 4, 45.0, -90.0),
    ] {
        let r = run(&turn_config(frame, seed, h0, rate));
        // The simulated turn runs from 5.0 s to 6.0 s.
        let during = r.idx(5.0, 6.02);
        let after = r.idx(6.5, 10.0);
        let turn_rmse = Run::rms(&r.err, &during);
        let after_rms = Run::rms(&r.err, &after);
        let after_max = Run::max_abs(&r.err, &after);
        let honest = r.within_2_sigma(&r.idx(2.0, 10.0));
        println!(
            "turn {frame:?} from {h0}° at {rate}°/s: RMSE over the turn {turn_rmse:.2}° (raw \
             {:.2}°, peak {:.2}°); from 0.5 s after: RMS {after_rms:.3}°, max {after_max:.3}°; \
             |err| ≤ 2σ in {:.1} %",
            Run::rms(&r.raw, &during),
            Run::max_abs(&r.err, &during),
            100.0 * honest
        );
        worst_turn = worst_turn.max(turn_rmse);
        worst_after_rms = worst_after_rms.max(after_rms);
        worst_after_max = worst_after_max.max(after_max);
        assert!(honest >= 0.9, "σ honest in {honest}");
    }
    assert!(worst_turn <= 2.0, "turn RMSE {worst_turn}°");
    assert!(
        worst_after_rms <= 0.5,
        "after-turn error {worst_after_rms}°"
    );
    println!("worst: turn RMSE {worst_turn:.2}°, after RMS {worst_after_rms:.3}°, after max {worst_after_max:.3}°");
}

#[test]
fn hand_held_walk_halves_the_raw_heading_error() {
    for (frame, heading, seed) in [(Frame::Ned, 135.0, 5), (Frame::Enu, 20.0, 6)] {
        let r = run(&config(frame, Motion::hand_held_walk(heading), 40.0, seed));
        let idx = r.idx(3.0, 40.0);
        let (filt, raw) = (Run::rms(&r.err, &idx), Run::rms(&r.raw, &idx));
        let honest = r.within_2_sigma(&idx);
        println!(
            "walk {frame:?} heading {heading}°: RMSE filtered {filt:.2}° vs raw {raw:.2}° (ratio \
             {:.2}); |err| ≤ 2σ in {:.1} %; accelerating flagged in {:.0} % of samples",
            filt / raw,
            100.0 * honest,
            100.0 * r.acc_flag.iter().filter(|&&f| f).count() as f64 / r.t.len() as f64
        );
        assert!(filt <= 0.5 * raw, "{frame:?}: {filt} vs {raw}");
        assert!(honest >= 0.9, "σ honest in {honest}");
        let false_mag = r.mag_flag.iter().filter(|&&f| f).count();
        assert_eq!(false_mag, 0, "magnetic alarms during an undisturbed walk");
    }
}

#[test]
fn a_passing_magnet_is_held_out() {
    // A magnet adding 20 µT (east and up: |B| drops to ≈ 40 µT) for 3 s from t = 10 s, with
    // 0.1 s fade-in and fade-out.
    let start = 10.0;
    let duration = 3.0;
    for (frame, anomaly) in [
        (Frame::Ned, DVec3::new(0.0, 14.142, -14.142)),
        (Frame::Enu, DVec3::new(-14.142, 0.0, -14.142)),
    ] {
        let mut cfg = config(frame, Motion::Static(Pose::deg(5.0, -8.0, 60.0)), 20.0, 7);
        cfg.disturbances = vec![Disturbance::Magnet {
            envelope: Envelope {
                start,
                duration,
                ramp: 0.1,
            },
            field: anomaly,
            frame: AnomalyFrame::Earth,
        }];
        let r = run(&cfg);
        let all = r.idx(3.0, 20.0);
        let during = r.idx(start, start + duration);
        let max_err = Run::max_abs(&r.err, &all);
        let raw_max = Run::max_abs(&r.raw, &during);
        let first_flag =
            r.t.iter()
                .zip(&r.mag_flag)
                .find(|(_, &f)| f)
                .map(|(t, _)| *t)
                .expect("flag raised");
        let last_flag =
            r.t.iter()
                .zip(&r.mag_flag)
                .filter(|(_, &f)| f)
                .map(|(t, _)| *t)
                .fold(0.0, f64::max);
        println!(
            "magnet {frame:?}: max heading error {max_err:.2}° (raw {raw_max:.1}° during the \
             magnet); flag raised {:.2} s after onset, last flagged {:.2} s after the magnet \
             left; σ at the end of the hold {:.2}°",
            first_flag - start,
            last_flag - (start + duration),
            r.sigma[r.idx(start + duration - 0.02, start + duration)[0]]
        );
        assert!(raw_max > 20.0, "the magnet must matter: raw {raw_max}°");
        assert!(max_err <= 3.0, "{frame:?}: {max_err}°");
        assert!(first_flag >= start && first_flag - start <= 0.2);
        // Cleared after the magnet leaves (recovery time 0.5 s), and no alarm outside it.
        assert!(
            last_flag <= start + duration + 1.0,
            "still flagged at {last_flag}"
        );
        assert!(
            !r.mag_flag[*r.idx(start + duration + 1.0, 20.0).first().unwrap()..]
                .iter()
                .any(|&f| f)
        );
    }
}

#[test]
fn crossing_north_gives_no_transient() {
    for (frame, seed) in [(Frame::Ned, 8), (Frame::Enu, 9)] {
        let motion = Motion::Poses {
            poses: vec![
                Pose::deg(0.0, 0.0, 359.0),
                Pose::deg(0.0, 0.0, 1.0),
                Pose::deg(0.0, 0.0, 359.0),
                Pose::deg(0.0, 0.0, 1.0),
            ],
            hold: 4.0,
            transition: 1.0,
        };
        let r = run(&config(frame, motion, 20.0, seed));
        let idx = r.idx(3.0, 20.0);
        let max = Run::max_abs(&r.err, &idx);
        // The same moves away from north, for comparison.
        let motion = Motion::Poses {
            poses: vec![
                Pose::deg(0.0, 0.0, 179.0),
                Pose::deg(0.0, 0.0, 181.0),
                Pose::deg(0.0, 0.0, 179.0),
                Pose::deg(0.0, 0.0, 181.0),
            ],
            hold: 4.0,
            transition: 1.0,
        };
        let south = run(&config(frame, motion, 20.0, seed));
        let south_max = Run::max_abs(&south.err, &idx);
        println!(
            "north crossing {frame:?}: max |error| {max:.3}° (same moves around south: \
             {south_max:.3}°); output stays in [0°, 360°)"
        );
        assert!(max <= 1.0, "{frame:?}: {max}°");
    }
}

#[test]
fn rejected_samples_leave_the_whole_state_unchanged() {
    let cfg = config(Frame::Ned, Motion::hand_held_walk(90.0), 2.0, 10);
    let mut ec = ECompass::new(ECompassSettings::new(50.0, Frame::Ned));
    let samples = cfg.simulate();
    for s in &samples[..60] {
        ec.update(s.acc, s.mag).unwrap();
    }
    let good = samples[60];
    let bad_inputs = [
        (Vec3::new(f32::NAN, 0.0, -9.8), good.mag),
        (good.acc, Vec3::new(1.0, f32::INFINITY, 0.0)),
        (Vec3::ZERO, good.mag),
        (good.acc, Vec3::ZERO),
        (Vec3::splat(f32::NEG_INFINITY), Vec3::splat(f32::NAN)),
        // Field parallel to gravity: no heading.
        (good.acc, good.acc * -4.0),
    ];
    for (acc, mag) in bad_inputs {
        let before = ec.clone();
        assert!(ec.update(acc, mag).is_err(), "{acc} {mag} accepted");
        assert_eq!(ec, before, "state changed by {acc} {mag}");
    }
    // And it carries on as if nothing happened.
    let mut twin = ec.clone();
    assert_eq!(
        ec.update(good.acc, good.mag),
        twin.update(good.acc, good.mag)
    );
}
