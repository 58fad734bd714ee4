//! Times `ECompass::update` over a BROAD trial dump (wall clock, best of 5):
//!
//! ```sh
//! cargo run --release -p ecompass-core --example ecompass_timing -- SAMPLES.f32 [RATE] [--out OUT.f32]
//! ```
//!
//! `SAMPLES.f32` holds little-endian f32 rows `gyr_xyz (rad/s), acc_xyz (m/s²), mag_xyz (µT)`
//! in the ENU/FLU body frame (as for the `broad` example); `RATE` is the sample rate in Hz
//! (default 2000/7, BROAD's). Prints ns per sample of `update` in a loop, of `update_batch`, and
//! of each of the batch stages (`ECompass::stages`);
//! `--out` writes every output as f32 rows
//! `w x y z heading roll pitch heading_sigma turn_rate disturbed accelerating` so that two
//! builds can be compared bit for bit.
#[path = "support/dump.rs"]
mod dump;
use ecompass_core::conventions::Frame;
use ecompass_core::ecompass::{
    ECompass, ECompassOutput, ECompassSettings, FilteredSample, MeasuredSample,
};
use ecompass_core::tilt::SampleError;
use glam::Vec3;
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .expect("usage: ecompass_timing SAMPLES.f32 [RATE] [--out OUT.f32]");
    let rate: f32 = args
        .get(2)
        .filter(|a| !a.starts_with("--"))
        .and_then(|a| a.parse().ok())
        .unwrap_or(2000.0 / 7.0);
    let out_path = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1));
    let rows: Vec<(Vec3, Vec3)> = dump::read_rows(path)
        .into_iter()
        .map(|[_, acc, mag]| (acc, mag))
        .collect();
    let settings = ECompassSettings::new(rate, Frame::Enu);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut compass = ECompass::new(settings);
        let start = Instant::now();
        for &(acc, mag) in &rows {
            let _ = black_box(compass.update(black_box(acc), black_box(mag)));
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!(
        "{} samples: update {:.1} ns/sample (best of 5)",
        rows.len(),
        best * 1e9 / rows.len() as f64
    );
    let (acc, mag): (Vec<Vec3>, Vec<Vec3>) = rows.iter().copied().unzip();
    let mut results = vec![Err(SampleError::FieldAlongGravity); rows.len()];
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut compass = ECompass::new(settings);
        let start = Instant::now();
        black_box(compass.update_batch(black_box(&acc), black_box(&mag), &mut results));
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!(
        "{} samples: update_batch {:.1} ns/sample (best of 5)",
        rows.len(),
        best * 1e9 / rows.len() as f64
    );
    stage_times(settings, &acc, &mag);
    if let Some(out_path) = out_path {
        let mut compass = ECompass::new(settings);
        let mut out = Vec::new();
        for &(acc, mag) in &rows {
            let row = match compass.update(acc, mag) {
                Ok(o) => fields(&o),
                Err(_) => [f32::NAN; 11],
            };
            out.extend(row.iter().flat_map(|v| v.to_le_bytes()));
        }
        std::fs::write(out_path, out).expect("write outputs");
        // The batch gives the same outputs bit for bit.
        let mut batch = ECompass::new(settings);
        batch.update_batch(&acc, &mag, &mut results);
        let mut again = ECompass::new(settings);
        for (i, &(a, m)) in rows.iter().enumerate() {
            assert_eq!(again.update(a, m), results[i], "row {i}");
        }
        assert_eq!(again, batch);
        println!("update_batch == update loop on all rows");
    }
}

/// The three batch stages one after another over the whole dump (2 048 rows per call, as the
/// Python pipeline does), each timed on its own: what each of the pipeline's two threads costs.
fn stage_times(settings: ECompassSettings, acc: &[Vec3], mag: &[Vec3]) {
    const CHUNK: usize = 2048;
    let n = acc.len();
    let mut best = [f64::INFINITY; 3];
    for _ in 0..5 {
        let mut compass = ECompass::new(settings);
        let (mut filter, finish) = compass.stages();
        let mut measured = vec![MeasuredSample::EMPTY; n];
        let mut filtered = vec![FilteredSample::EMPTY; n];
        let mut results = vec![Err(SampleError::FieldAlongGravity); n];
        let start = Instant::now();
        for ((a, m), out) in acc
            .chunks(CHUNK)
            .zip(mag.chunks(CHUNK))
            .zip(measured.chunks_mut(CHUNK))
        {
            filter.settings().measure_batch(a, m, out);
        }
        let measure_end = start.elapsed().as_secs_f64();
        for (m, out) in measured.chunks(CHUNK).zip(filtered.chunks_mut(CHUNK)) {
            filter.filter_batch(m, out);
        }
        let filter_end = start.elapsed().as_secs_f64();
        for ((m, f), out) in measured
            .chunks(CHUNK)
            .zip(filtered.chunks(CHUNK))
            .zip(results.chunks_mut(CHUNK))
        {
            finish.finish_batch(m, f, out);
        }
        let finish_end = start.elapsed().as_secs_f64();
        black_box(&results);
        for (b, t) in best.iter_mut().zip([
            measure_end,
            filter_end - measure_end,
            finish_end - filter_end,
        ]) {
            *b = b.min(t);
        }
    }
    let [measure, filter, finish] = best.map(|t| t * 1e9 / n as f64);
    println!(
        "{n} samples: stages measure {measure:.1}, filter {filter:.1}, finish {finish:.1} ns/sample \
         (best of 5; the Python pipeline runs the filter on a second thread)"
    );
}

fn fields(o: &ECompassOutput) -> [f32; 11] {
    let [w, x, y, z] = o.quaternion_wxyz();
    [
        w,
        x,
        y,
        z,
        o.heading,
        o.roll(),
        o.pitch(),
        o.heading_sigma,
        o.turn_rate,
        f32::from(u8::from(o.magnetic_disturbance)),
        f32::from(u8::from(o.accelerating)),
    ]
}
