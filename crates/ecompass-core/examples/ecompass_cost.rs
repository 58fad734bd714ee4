//! Runs `ECompass::update` N times over a simulated hand-held walk, for instruction counting:
//!
//! ```sh
//! cargo build --release -p ecompass-core --example ecompass_cost
//! for n in 0 2000; do valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/ecompass_cost $n 2>&1 | grep refs; done
//! # per update = (refs of the 2000 run − refs of the 0 run) / 2000
//! ```
//!
//! With a second argument `batch` the N samples go through one `ECompass::update_batch` call
//! instead (`... ecompass_cost $n batch`).
use ecompass_core::conventions::Frame;
use ecompass_core::ecompass::{ECompass, ECompassSettings};
use ecompass_core::sim::{AccErrors, MagErrors, Motion, SimConfig};
use ecompass_core::tilt::SampleError;
use std::hint::black_box;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0);
    let config = SimConfig {
        sample_rate: 50.0,
        duration: 100.0,
        motion: Motion::hand_held_walk(30.0),
        mag: MagErrors {
            noise_sigma: 0.5,
            ..MagErrors::IDEAL
        },
        acc: AccErrors {
            noise_sigma: 0.05,
            ..AccErrors::IDEAL
        },
        ..SimConfig::default()
    };
    let data: Vec<_> = config.simulate().iter().map(|s| (s.acc, s.mag)).collect();
    let mut compass = ECompass::new(ECompassSettings::new(50.0, Frame::Ned));
    if std::env::args().nth(2).as_deref() == Some("batch") {
        let (acc, mag): (Vec<_>, Vec<_>) = (0..n).map(|i| data[i % data.len()]).unzip();
        let mut results = vec![Err(SampleError::FieldAlongGravity); n];
        black_box(compass.update_batch(black_box(&acc), black_box(&mag), &mut results));
        black_box(&results);
        return;
    }
    for i in 0..n {
        let (acc, mag) = data[i % data.len()];
        black_box(compass.update(black_box(acc), black_box(mag)).ok());
    }
}
