//! Golden outputs of the Rust API, for the Python tests to compare against.
//!
//! This test computes each bound function's output through the Rust API on fixed inputs and
//! checks it against `tests/data/golden.txt`; `test_golden.py` feeds the same inputs through the
//! Python package and checks against the same file. So Rust == file == Python.
//! Regenerate after an intended change: `ECOMPASS_BLESS=1 cargo test -p ecompass-py --test golden`.
use ecompass_core::conventions::{heading_deg, Frame};
use ecompass_core::sim::{MagErrors, Motion, SimConfig};
use ecompass_core::tilt::tilt_compensated_heading;
use std::fmt::Write as _;
use std::path::PathBuf;

struct Golden(String);

impl Golden {
    fn table(&mut self, name: &str, rows: &[Vec<f64>]) {
        let cols = rows.first().map_or(0, Vec::len);
        writeln!(self.0, "{name} {} {cols}", rows.len()).unwrap();
        for row in rows {
            let line: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
            writeln!(self.0, "{}", line.join(" ")).unwrap();
        }
    }
}

fn log() -> Vec<ecompass_core::sim::Sample> {
    SimConfig {
        seed: 11,
        sample_rate: 20.0,
        duration: 10.0,
        motion: Motion::tumble(),
        mag: MagErrors {
            noise_sigma: 0.4,
            ..MagErrors::IDEAL
        },
        ..SimConfig::default()
    }
    .simulate()
}

fn vec_rows(v: impl Iterator<Item = glam::Vec3>) -> Vec<Vec<f64>> {
    v.map(|v| vec![v.x as f64, v.y as f64, v.z as f64])
        .collect()
}

#[test]
fn golden_outputs_match_the_committed_file() {
    let samples = log();
    let mut g = Golden(String::from(
        "# Rust API outputs for the Python binding tests (see tests/golden.rs)\n",
    ));
    g.table("input.acc", &vec_rows(samples.iter().map(|s| s.acc)));
    g.table("input.mag", &vec_rows(samples.iter().map(|s| s.mag)));
    let quats: Vec<Vec<f64>> = samples
        .iter()
        .map(|s| {
            let q = s.orientation();
            vec![q.w as f64, q.x as f64, q.y as f64, q.z as f64]
        })
        .collect();
    g.table("input.quat", &quats);

    let tilt: Vec<Vec<f64>> = samples
        .iter()
        .map(|s| vec![(tilt_compensated_heading(s.acc, s.mag).unwrap() as f64).to_degrees()])
        .collect();
    g.table("tilt_heading", &tilt);
    for frame in [Frame::Ned, Frame::Enu] {
        let h: Vec<Vec<f64>> = samples
            .iter()
            .map(|s| vec![heading_deg(s.orientation(), frame) as f64])
            .collect();
        g.table(&format!("heading.{frame:?}"), &h);
    }

    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden.txt");
    if std::env::var_os("ECOMPASS_BLESS").is_some() {
        std::fs::write(&path, &g.0).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run with ECOMPASS_BLESS=1 to create it)",
            path.display()
        )
    });
    assert!(
        committed == g.0,
        "the Rust API's outputs changed: if intended, regenerate with ECOMPASS_BLESS=1 cargo test -p ecompass-py --test golden"
    );
}
