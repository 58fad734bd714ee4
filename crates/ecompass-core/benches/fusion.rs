//! Per-update cost of the fusion filters on the host.
//!
//! `cargo bench -p ecompass-core --bench fusion`
//!
//! Each iteration is one 9-D (or 6-D) update on a simulated hand-held walk at 100 Hz, cycling
//! through 2000 pre-computed samples (so the filters do real work: motion, rest detection,
//! gating). Short measurement times: the machine is shared.
use criterion::{criterion_group, criterion_main, Criterion};
use ecompass_core::conventions::Frame;
use ecompass_core::fusion::{Ekf, FusionSettings, Ukf};
use ecompass_core::sim::{AccErrors, GyroErrors, MagErrors, Motion, SimConfig};
use glam::Vec3;
use std::hint::black_box;
use std::time::Duration;

fn samples() -> Vec<(Vec3, Vec3, Vec3)> {
    let config = SimConfig {
        duration: 20.0,
        frame: Frame::Ned,
        motion: Motion::hand_held_walk(40.0),
        mag: MagErrors {
            noise_sigma: 0.3,
            ..MagErrors::IDEAL
        },
        acc: AccErrors::default(),
        gyr: GyroErrors::default(),
        ..SimConfig::default()
    };
    config
        .simulate()
        .iter()
        .map(|s| (s.gyr, s.acc, s.mag))
        .collect()
}

fn bench(c: &mut Criterion) {
    let data = samples();
    let settings = FusionSettings::new(100.0, Frame::Ned);
    let mut group = c.benchmark_group("fusion");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30);

    let mut ekf = Ekf::new(settings);
    let mut i = 0;
    group.bench_function("ekf_update_9d", |b| {
        b.iter(|| {
            let (g, a, m) = data[i % data.len()];
            i += 1;
            black_box(ekf.update(black_box(g), black_box(a), Some(black_box(m))))
        })
    });
    let mut ekf6 = Ekf::new(settings);
    group.bench_function("ekf_update_6d", |b| {
        b.iter(|| {
            let (g, a, _) = data[i % data.len()];
            i += 1;
            black_box(ekf6.update(black_box(g), black_box(a), None))
        })
    });
    let mut ukf = Ukf::new(settings);
    group.bench_function("ukf_update_9d", |b| {
        b.iter(|| {
            let (g, a, m) = data[i % data.len()];
            i += 1;
            black_box(ukf.update(black_box(g), black_box(a), Some(black_box(m))))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
