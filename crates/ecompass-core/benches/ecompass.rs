//! Per-update cost of tilt compensation and of the eCompass estimator (host CPU).
//!
//! `cargo bench -p ecompass-core --bench ecompass -- --warm-up-time 1 --measurement-time 3`
use criterion::{criterion_group, criterion_main, Criterion};
use ecompass_core::conventions::{EarthField, Frame};
use ecompass_core::ecompass::{ECompass, ECompassSettings};
use ecompass_core::sim::{AccErrors, MagErrors, Motion, SimConfig};
use ecompass_core::tilt::{roll_pitch, tilt_compensated_heading, tilt_compensated_orientation};
use std::hint::black_box;

fn samples() -> Vec<(glam::Vec3, glam::Vec3)> {
    SimConfig {
        sample_rate: 50.0,
        duration: 20.0,
        field: EarthField::from_degrees(50.0, 66.0, 0.0),
        motion: Motion::hand_held_walk(135.0),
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
    .simulate()
    .into_iter()
    .map(|s| (s.acc, s.mag))
    .collect()
}

fn bench(c: &mut Criterion) {
    let data = samples();
    let mut i = 0;
    let mut next = || {
        i = (i + 1) % data.len();
        data[i]
    };
    c.bench_function("tilt_compensated_heading", |b| {
        b.iter(|| {
            let (acc, mag) = next();
            tilt_compensated_heading(black_box(acc), black_box(mag))
        })
    });
    c.bench_function("roll_pitch", |b| {
        b.iter(|| roll_pitch(black_box(next().0), Frame::Ned))
    });
    c.bench_function("tilt_compensated_orientation", |b| {
        b.iter(|| {
            let (acc, mag) = next();
            tilt_compensated_orientation(black_box(acc), black_box(mag), Frame::Ned)
        })
    });
    let mut compass = ECompass::new(ECompassSettings::new(50.0, Frame::Ned));
    c.bench_function("ECompass::update", |b| {
        b.iter(|| {
            let (acc, mag) = next();
            compass.update(black_box(acc), black_box(mag))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
