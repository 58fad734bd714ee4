//! Cost of the calibration: per streamed sample and per solve.
//!
//! `cargo bench -p ecompass-core --bench calibration -- --measurement-time 3 --warm-up-time 1`
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use ecompass_core::calibration::{calibrate, CalibrationSettings, MagCalibrator, MagModel};
use ecompass_core::conventions::EarthField;
use ecompass_core::sim::device::Draws;
use ecompass_core::sim::{Motion, SimConfig};
use glam::Vec3;
use std::hint::black_box;

/// A 60 s tumble at 10 Hz of a random device: 600 samples.
fn tumble() -> Vec<Vec3> {
    let mut draws = Draws::new(42);
    SimConfig {
        seed: 42,
        sample_rate: 10.0,
        duration: 60.0,
        field: EarthField::from_degrees(50.0, 66.0, 0.0),
        motion: Motion::tumble(),
        mag: draws.mag_errors(0.3),
        ..SimConfig::default()
    }
    .simulate()
    .iter()
    .map(|s| s.mag)
    .collect()
}

fn streaming(c: &mut Criterion) {
    let samples = tumble();
    let settings = CalibrationSettings::default();
    let mut group = c.benchmark_group("streaming");
    group.throughput(Throughput::Elements(samples.len() as u64));
    // Everything a firmware loop does per sample (filing, replacement, the centre re-estimate
    // every 25 samples), amortised over a 600-sample tumble.
    group.bench_function("add 600 samples (per-sample cost = time / 600)", |b| {
        b.iter_batched_ref(
            || MagCalibrator::new(settings),
            |cal| {
                for &m in &samples {
                    cal.add(black_box(m)).unwrap();
                }
            },
            BatchSize::SmallInput,
        )
    });
    group.finish();
    let mut full = MagCalibrator::new(settings);
    for &m in &samples {
        full.add(m).unwrap();
    }
    println!("store holds {} samples", full.len());
    let mut group = c.benchmark_group("solve");
    group.bench_function("streaming store, Auto", |b| {
        b.iter(|| full.solve(black_box(MagModel::Auto)).unwrap())
    });
    group.bench_function("coverage + gaps", |b| {
        b.iter(|| (black_box(&full).coverage(), full.gaps()))
    });
    group.finish();
}

fn batch(c: &mut Criterion) {
    let samples = tumble();
    let settings = CalibrationSettings::default();
    let mut group = c.benchmark_group("batch 600 samples");
    for model in [
        MagModel::HardIron,
        MagModel::AxisAligned,
        MagModel::Full,
        MagModel::Auto,
    ] {
        // A forced model that does not fit this device (hard iron only, with soft iron drawn)
        // is refused with `PoorFit` after the same work: the time is the attempt's either way.
        group.bench_function(format!("{model:?}"), |b| {
            b.iter(|| calibrate(black_box(&samples), model, &settings).is_ok())
        });
    }
    group.finish();
}

criterion_group!(benches, streaming, batch);
criterion_main!(benches);
