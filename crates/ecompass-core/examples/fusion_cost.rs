//! Runs `N` fusion updates on a simulated hand-held walk, for instruction counting:
//!
//! ```sh
//! cargo build --release -p ecompass-core --example fusion_cost
//! for n in 0 2000; do valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/fusion_cost $n ekf 2>&1 | grep refs; done
//! ```
//!
//! (instructions of the `2000` run − those of the `0` run) / 2000 = instructions per update on
//! the host (x86-64); the Cortex-M4F count is for the firmware example to measure.
use ecompass_core::conventions::Frame;
use ecompass_core::fusion::{Ekf, Fusion, FusionSettings, Ukf};
use ecompass_core::sim::{AccErrors, GyroErrors, MagErrors, Motion, SimConfig};
use std::hint::black_box;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let filter = args.next().unwrap_or_else(|| "ekf".into());
    let six_d = args.next().is_some_and(|a| a == "6d");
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
    let data: Vec<_> = config
        .simulate()
        .iter()
        .map(|s| (s.gyr, s.acc, s.mag))
        .collect();
    let settings = FusionSettings::new(100.0, Frame::Ned);
    let mut f: Box<dyn Fusion> = match filter.as_str() {
        "ukf" => Box::new(Ukf::new(settings)),
        _ => Box::new(Ekf::new(settings)),
    };
    for i in 0..n {
        let (g, a, m) = data[i % data.len()];
        let mag = (!six_d).then_some(m);
        black_box(f.update(black_box(g), black_box(a), mag).ok());
    }
}
