//! Times `Ekf::update` (or `Ukf::update`) over a recorded log, in ns per sample: the best of 5
//! whole passes, and the sum over 1000-row chunks of each chunk's fastest time in 20 passes
//! (the same work; steadier on a shared, loaded machine where every whole pass is preempted).
//!
//! ```sh
//! cargo build --release -p ecompass-core --example fusion_time
//! target/release/examples/fusion_time /tmp/broad02.f32        # also: ... ukf, ... ekf 6d
//! ```
//!
//! The log is raw little-endian f32, 9 per row: gyroscope xyz (rad/s), accelerometer xyz
//! (m/s²), magnetometer xyz (µT), ENU body frame, sampled at 2000/7 Hz (a BROAD trial dump).
//! Arguments after the path, in any order after the filter name: `6d` (no magnetometer),
//! `check` (first print a hash of every reported value after every sample, to compare two
//! builds' outputs bit for bit), `once` (a single pass, for callgrind or perf).
#[path = "support/dump.rs"]
mod dump;
use ecompass_core::conventions::Frame;
use ecompass_core::fusion::{Ekf, Fusion, FusionSettings, Ukf};
use glam::Vec3;
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().map_or("/tmp/broad02.f32", String::as_str);
    let filter = args.get(1).map_or("ekf", String::as_str);
    let six_d = args.iter().any(|a| a == "6d");
    let check = args.iter().any(|a| a == "check");
    // `once`: one pass only (for callgrind / perf).
    let passes = if args.iter().any(|a| a == "once") {
        1
    } else {
        5
    };
    let rows: Vec<(Vec3, Vec3, Vec3)> = dump::read_rows(path)
        .into_iter()
        .map(|[gyr, acc, mag]| (gyr, acc, mag))
        .collect();
    let settings = FusionSettings::new(2000.0 / 7.0, Frame::Enu);
    let make = || -> Box<dyn Fusion> {
        match filter {
            "ukf" => Box::new(Ukf::new(settings)),
            _ => Box::new(Ekf::new(settings)),
        }
    };
    if check {
        // Everything the filter reports after each sample, bit for bit.
        let (mut hash, mut sum) = (0u64, 0f64);
        let mut mix = |v: f32| {
            hash = (hash.rotate_left(5) ^ u64::from(v.to_bits())).wrapping_mul(0x100_0000_01b3);
            sum += f64::from(v);
        };
        let mut ekf = Ekf::new(settings);
        let mut ukf = Ukf::new(settings);
        for &(g, a, m) in &rows {
            let mag = (!six_d).then_some(m);
            let e = if filter == "ukf" {
                ukf.update(g, a, mag)
            } else {
                ekf.update(g, a, mag)
            };
            if let Ok(e) = e {
                let q = e.quaternion;
                let b = e.gyro_bias;
                for v in [q.w, q.x, q.y, q.z, b.x, b.y, b.z] {
                    mix(v);
                }
                for v in [e.heading_sigma, e.inclination_sigma] {
                    mix(v);
                }
                let u = &e.euler();
                for v in [u.roll, u.pitch, u.yaw] {
                    mix(v);
                }
                mix(f32::from(
                    u8::from(e.rest)
                        | u8::from(e.mag_disturbed) << 1
                        | u8::from(e.accelerating) << 2,
                ));
                if filter != "ukf" {
                    for v in ekf.covariance().iter() {
                        mix(*v);
                    }
                }
            } else {
                mix(-1.0);
            }
        }
        println!("checksum {hash:016x} sum {sum:.9}");
    }
    // Best of 5 whole passes; and, for a shared machine where every pass gets preempted, the
    // sum over 1000-row chunks of each chunk's fastest time in 20 passes (the same work).
    let chunk = 1000;
    let mut chunk_best = vec![f64::INFINITY; rows.len().div_ceil(chunk)];
    let mut best = f64::INFINITY;
    for pass in 0..if passes == 1 { 1 } else { 20 } {
        let mut f = make();
        let start = Instant::now();
        for (c, block) in rows.chunks(chunk).enumerate() {
            let t = Instant::now();
            for &(g, a, m) in block {
                let mag = (!six_d).then_some(m);
                black_box(f.update(black_box(g), black_box(a), mag).ok());
            }
            chunk_best[c] = chunk_best[c].min(t.elapsed().as_secs_f64());
        }
        if pass < passes {
            let ns = start.elapsed().as_secs_f64() * 1e9 / rows.len() as f64;
            best = best.min(ns);
        }
    }
    let chunked = chunk_best.iter().sum::<f64>() * 1e9 / rows.len() as f64;
    println!(
        "{filter}{}: {best:.1} ns/sample (best of {passes}, {} rows); {chunked:.1} ns/sample \
         (fastest 1000-row chunks of 20 passes)",
        if six_d { " 6d" } else { "" },
        rows.len()
    );
}
