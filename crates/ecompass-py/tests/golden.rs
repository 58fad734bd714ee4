//! Golden outputs of the Rust API, for the Python tests to compare against.
//!
//! This test computes each bound function's output through the Rust API on fixed inputs and
//! checks it against `tests/data/golden.txt`; `test_golden.py` feeds the same inputs through the
//! Python package and checks against the same file. So Rust == file == Python.
//! Regenerate after an intended change: `ECOMPASS_BLESS=1 cargo test -p ecompass-py --test golden`.
use ecompass_core::calibration::{calibrate, CalibrationSettings, MagCalibrator, MagModel};
use ecompass_core::conventions::{heading_deg, Frame};
use ecompass_core::ecompass::{ECompass, ECompassSettings};
use ecompass_core::fusion::{Ekf, Fusion, FusionSettings, Ukf};
use ecompass_core::geomagnetic::magnetic_field;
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

/// The calibration input: a tumble of a board with hard and soft iron (`simulate("tumble",
/// duration=60, sample_rate=10, seed=5, hard_iron=HARD, soft_iron=SOFT, mag_noise=0.3)`).
fn distorted_log() -> Vec<ecompass_core::sim::Sample> {
    SimConfig {
        seed: 5,
        sample_rate: 10.0,
        duration: 60.0,
        motion: Motion::tumble(),
        mag: MagErrors {
            hard_iron: glam::DVec3::new(31.0, -44.0, 12.0),
            // Rows [[1.15, 0.05, -0.03], [0.05, 0.92, 0.06], [-0.03, 0.06, 1.02]] (symmetric).
            soft_iron: glam::DMat3::from_cols_array(&[
                1.15, 0.05, -0.03, 0.05, 0.92, 0.06, -0.03, 0.06, 1.02,
            ]),
            noise_sigma: 0.3,
            ..MagErrors::IDEAL
        },
        ..SimConfig::default()
    }
    .simulate()
}

fn quat_rows(q: impl Iterator<Item = glam::Quat>) -> Vec<Vec<f64>> {
    q.map(|q| vec![q.w as f64, q.x as f64, q.y as f64, q.z as f64])
        .collect()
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

    g.table("input.gyr", &vec_rows(samples.iter().map(|s| s.gyr)));
    let acc: Vec<glam::Vec3> = samples.iter().map(|s| s.acc).collect();
    let mag: Vec<glam::Vec3> = samples.iter().map(|s| s.mag).collect();
    let gyr: Vec<glam::Vec3> = samples.iter().map(|s| s.gyr).collect();

    // Estimators at 20 Hz, NED, default settings.
    let mut compass = ECompass::new(ECompassSettings::new(20.0, Frame::Ned));
    // The binding returns `quaternion_wxyz()` (sign chosen with w ≥ 0).
    let out: Vec<Vec<f64>> = acc
        .iter()
        .zip(&mag)
        .map(|(a, m)| {
            compass
                .update(*a, *m)
                .unwrap()
                .quaternion_wxyz()
                .map(f64::from)
                .to_vec()
        })
        .collect();
    g.table("ECompass.update_batch", &out);
    for (name, mut filter) in [
        (
            "Ekf.update_batch",
            Box::new(Ekf::new(FusionSettings::new(20.0, Frame::Ned))) as Box<dyn Fusion>,
        ),
        (
            "Ukf.update_batch",
            Box::new(Ukf::new(FusionSettings::new(20.0, Frame::Ned))),
        ),
    ] {
        let mut quats = vec![glam::Quat::IDENTITY; gyr.len()];
        let rejected = filter
            .update_batch(&gyr, &acc, Some(&mag), &mut quats)
            .unwrap();
        assert_eq!(rejected, 0);
        g.table(name, &quat_rows(quats.into_iter()));
    }

    // Calibration of the distorted board, batch and streamed.
    let distorted = distorted_log();
    let raw: Vec<glam::Vec3> = distorted.iter().map(|s| s.mag).collect();
    g.table("input.distorted_mag", &vec_rows(raw.iter().copied()));
    let cal = calibrate(&raw, MagModel::Auto, &CalibrationSettings::default()).unwrap();
    let soft = cal.soft_iron.transpose().to_cols_array();
    g.table(
        "calibrate",
        &[vec![
            cal.hard_iron.x as f64,
            cal.hard_iron.y as f64,
            cal.hard_iron.z as f64,
            cal.field_strength as f64,
            cal.fit_error as f64,
        ]],
    );
    g.table(
        "calibrate.soft_iron",
        &soft
            .chunks(3)
            .map(|r| r.iter().map(|v| *v as f64).collect())
            .collect::<Vec<_>>(),
    );
    g.table(
        "calibrate.apply",
        &vec_rows(raw.iter().map(|m| cal.apply(*m))),
    );
    let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
    for m in &raw {
        calibrator.add(*m).unwrap();
    }
    let streamed = calibrator.solve(MagModel::Auto).unwrap();
    g.table(
        "MagCalibrator.solve",
        &[vec![
            streamed.hard_iron.x as f64,
            streamed.hard_iron.y as f64,
            streamed.hard_iron.z as f64,
            streamed.field_strength as f64,
            calibrator.coverage() as f64,
        ]],
    );

    // WMM2025 at a few places and dates.
    let places = [
        (53.9f32, 27.57f32, 0.2f32, 2026.5f32),
        (-33.9, 151.2, 0.0, 2025.3),
        (80.0, 0.0, 0.0, 2025.0),
    ];
    let fields: Vec<Vec<f64>> = places
        .iter()
        .map(|&(lat, lon, h, year)| {
            let f = magnetic_field(lat, lon, h, year).unwrap();
            vec![
                (f.declination as f64).to_degrees(),
                (f.inclination as f64).to_degrees(),
                f.total_intensity as f64 * 1000.0,
                f.horizontal_intensity as f64 * 1000.0,
                f.north as f64 * 1000.0,
                f.east as f64 * 1000.0,
                f.down as f64 * 1000.0,
            ]
        })
        .collect();
    g.table("magnetic_field", &fields);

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
