//! Runs the fusion EKF or UKF over one BROAD trial for `scripts/broad_eval.py`.
//!
//! `cargo run --release -p ecompass-core --example broad -- SAMPLES.f32 RATE --filter ekf|ukf
//!  --out QUATS.f32 [--param name=value ...]`
//!
//! `SAMPLES.f32` holds little-endian f32 rows `gyr_xyz (rad/s), acc_xyz (m/s²), mag_xyz (µT)`
//! (the script decompresses the gzip CSV, so no gzip crate is needed here). The filter runs in
//! ENU (BROAD's reference is IMU → ENU) with the default settings unless `--param` overrides
//! one (SI units, names as in `FusionSettings`); it writes `[w, x, y, z]` f32 rows to `--out` and
//! prints the time spent in the update loop, in seconds.
#[path = "support/dump.rs"]
mod dump;
use ecompass_core::conventions::Frame;
use ecompass_core::ecompass::{ECompass, ECompassSettings};
use ecompass_core::fusion::{Ekf, FusionSettings, Ukf};
use std::time::Instant;

fn set(s: &mut FusionSettings, name: &str, v: f32) {
    if name == "onset_samples" {
        s.mag_gate.onset_samples = v as u8;
        return;
    }
    let field = match name {
        "gyro_noise_density" => &mut s.gyro_noise_density,
        "gyro_scale_error" => &mut s.gyro_scale_error,
        "gyro_bias_random_walk" => &mut s.gyro_bias_random_walk,
        "gyro_bias_sigma" => &mut s.gyro_bias_sigma,
        "acc_noise" => &mut s.acc_noise,
        "linear_acceleration_allowance" => &mut s.linear_acceleration_allowance,
        "acc_rejection" => &mut s.acc_rejection,
        "acc_filter_time" => &mut s.acc_filter_time,
        "mag_noise" => &mut s.mag_noise,
        "mag_delay" => &mut s.mag_delay,
        "mag_disturbance_allowance" => &mut s.mag_disturbance_allowance,
        "disturbance_time" => &mut s.disturbance_time,
        "field_strength_tolerance" => &mut s.mag_gate.field_strength_tolerance,
        "dip_tolerance" => &mut s.mag_gate.dip_tolerance,
        "learning_time" => &mut s.mag_gate.learning_time,
        "recovery_time" => &mut s.mag_gate.recovery_time,
        "relearn_time" => &mut s.mag_gate.relearn_time,
        "heading_gate" => &mut s.heading_gate,
        "rest_gyro_deviation" => &mut s.rest.gyro_deviation,
        "rest_max_rate" => &mut s.rest.max_rate,
        "rest_acc_deviation" => &mut s.rest.acc_deviation,
        "rest_time" => &mut s.rest.min_rest_time,
        "rest_filter_time" => &mut s.rest.filter_time,
        "rest_rate_allowance" => &mut s.rest_rate_allowance,
        "initial_tilt_sigma" => &mut s.initial_tilt_sigma,
        "initial_heading_sigma" => &mut s.initial_heading_sigma,
        "shock_threshold" => &mut s.shock_threshold,
        "turn_tilt_error" => &mut s.turn_tilt_error,
        "turn_tilt_error_max" => &mut s.turn_tilt_error_max,
        "mag_delay_max" => &mut s.mag_delay_learning.max_delay,
        "mag_delay_learning_time" => &mut s.mag_delay_learning.learning_time,
        "mag_delay_min_rate" => &mut s.mag_delay_learning.min_rate,
        "mag_delay_contrast_time" => &mut s.mag_delay_learning.contrast_time,
        _ => panic!("unknown setting {name}"),
    };
    *field = v;
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage =
        "usage: broad SAMPLES.f32 RATE --filter ekf|ukf --out QUATS.f32 [--param name=value]";
    let input = args.first().expect(usage);
    let rate: f32 = args
        .get(1)
        .expect(usage)
        .parse()
        .expect("RATE must be a number");
    let mut settings = FusionSettings::new(rate, Frame::Enu);
    let (mut filter, mut out, mut diag) = (String::from("ekf"), None, None::<String>);
    let mut i = 2;
    while i < args.len() {
        let value = args.get(i + 1).expect(usage);
        match args[i].as_str() {
            "--filter" => filter = value.clone(),
            "--out" => out = Some(value.clone()),
            "--diag" => diag = Some(value.clone()),
            "--param" => {
                let (k, v) = value.split_once('=').expect("--param name=value");
                set(
                    &mut settings,
                    k,
                    v.parse().expect("setting value must be a number"),
                );
            }
            _ => panic!("{usage}"),
        }
        i += 2;
    }
    assert!(settings.is_valid(), "invalid settings");
    let rows = dump::read_rows(input);
    let mut quats = vec![[1.0f32, 0.0, 0.0, 0.0]; rows.len()];
    let mut diags = vec![[0.0f32; 8]; rows.len()];
    let mut ekf = Ekf::new(settings);
    let mut ukf = Ukf::new(settings);
    let mut cs = ECompassSettings::new(rate, Frame::Enu);
    for (k, v) in std::env::var("EC_PARAMS")
        .unwrap_or_default()
        .split(',')
        .filter_map(|kv| kv.split_once('='))
    {
        let v: f64 = v.parse().expect("EC_PARAMS: name=number");
        if let Err(e) = cs.tuning.set(k, v) {
            panic!("EC_PARAMS: {k}={v}: {e}");
        }
    }
    let mut compass = ECompass::new(cs);
    let start = Instant::now();
    for ((row, q_out), d_out) in rows.iter().zip(quats.iter_mut()).zip(diags.iter_mut()) {
        let [gyr, acc, mag] = *row;
        let result = match filter.as_str() {
            "ekf" => ekf.update(gyr, acc, Some(mag)),
            "ukf" => ukf.update(gyr, acc, Some(mag)),
            "ecompass" => {
                if let Ok(e) = compass.update(acc, mag) {
                    let [w, x, y, z] = e.quaternion_wxyz();
                    *q_out = [w, x, y, z];
                }
                continue;
            }
            other => panic!("unknown filter {other}"),
        };
        // A rejected sample keeps the previous orientation (the state is unchanged).
        let q = match result {
            Ok(e) => {
                if diag.is_some() {
                    let b = e.gyro_bias;
                    let flag = |f: bool| if f { 1.0 } else { 0.0 };
                    *d_out = [
                        e.heading_sigma,
                        e.inclination_sigma,
                        b.x,
                        b.y,
                        b.z,
                        flag(e.rest),
                        flag(e.mag_disturbed),
                        flag(e.accelerating),
                    ];
                }
                e.quaternion
            }
            Err(_) if filter == "ekf" => ekf.quaternion(),
            Err(_) => ukf.quaternion(),
        };
        *q_out = [q.w, q.x, q.y, q.z];
    }
    let seconds = start.elapsed().as_secs_f64();
    println!("{seconds:.6}");
    if let Some(path) = out {
        let bytes: Vec<u8> = quats
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(path, bytes).expect("cannot write quaternions");
    }
    if let Some(path) = diag {
        // Diagnostics: heading σ, inclination σ (rad), bias xyz (rad/s), rest, mag-disturbed, accelerating.
        let bytes: Vec<u8> = diags
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(path, bytes).expect("cannot write diagnostics");
    }
}
