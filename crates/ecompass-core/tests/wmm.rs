//! The geomagnetic module against the official WMM2025 test values.
//!
//! The values live in `tests/data/WMM2025_TEST_VALUES.txt` (a copy of
//! `shared/data/wmm/`, see `tests/data/README.md`); a missing or empty file fails the test.
use ecompass_core::conventions::{angle_diff, EarthField, Frame};
use ecompass_core::geomagnetic::{magnetic_field, FieldWarning};
use std::path::Path;

/// One row: (year, height km, lat, lon, X, Y, Z, H, F nT, I, D deg).
type Row = (f32, f32, f32, f32, f64, f64, f64, f64, f64, f64, f64);

fn test_values() -> Vec<Row> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/WMM2025_TEST_VALUES.txt");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("WMM2025 test values missing at {}: {e}", path.display()));
    // If the shared copy is beside the clone (as in CI), it must be the same file.
    let shared = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/wmm/WMM2025_TEST_VALUES.txt");
    if let Ok(shared_text) = std::fs::read_to_string(&shared) {
        assert_eq!(
            shared_text,
            text,
            "the in-repo copy differs from {}",
            shared.display()
        );
    }
    let rows: Vec<Row> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect();
            assert!(v.len() >= 11, "short row: {l}");
            (
                v[0] as f32,
                v[1] as f32,
                v[2] as f32,
                v[3] as f32,
                v[4],
                v[5],
                v[6],
                v[7],
                v[8],
                v[9],
                v[10],
            )
        })
        .collect();
    assert_eq!(rows.len(), 12, "the official table has 12 points");
    rows
}

#[test]
fn wmm2025_official_test_values() {
    let mut worst = [0.0f64; 3];
    for (year, h, lat, lon, x, y, z, hh, f, incl, decl) in test_values() {
        let m = magnetic_field(lat, lon, h, year).unwrap();
        let d_err = (m.declination.to_degrees() as f64 - decl).abs();
        let i_err = (m.inclination.to_degrees() as f64 - incl).abs();
        let f_err = (m.total_intensity as f64 * 1000.0 - f).abs();
        worst = [
            worst[0].max(d_err),
            worst[1].max(i_err),
            worst[2].max(f_err),
        ];
        assert!(
            d_err <= 0.01,
            "{year} {lat} {lon} {h}: D {} vs {decl}",
            m.declination.to_degrees()
        );
        assert!(
            i_err <= 0.01,
            "{year} {lat} {lon} {h}: I {} vs {incl}",
            m.inclination.to_degrees()
        );
        assert!(
            f_err <= 1.0,
            "{year} {lat} {lon} {h}: F {} nT vs {f}",
            m.total_intensity * 1000.0
        );
        // Components too (the table prints them to 0.1 nT).
        for (got, want) in [
            (m.north, x),
            (m.east, y),
            (m.down, z),
            (m.horizontal_intensity, hh),
        ] {
            assert!(
                (got as f64 * 1000.0 - want).abs() <= 1.0,
                "{got} µT vs {want} nT"
            );
        }
        // None of the official points is near a pole.
        assert_eq!(m.warning, None);
    }
    println!(
        "WMM2025 test values: worst |ΔD| {:.4}°, |ΔI| {:.4}°, |ΔF| {:.2} nT",
        worst[0], worst[1], worst[2]
    );
}

#[test]
fn blackout_and_caution_zones_follow_the_horizontal_intensity() {
    // Walk towards the north magnetic pole (≈ 85.8° N, 139° E in 2025): H falls below 6 µT
    // (caution) and below 2 µT (blackout).
    let mut seen = [false; 3];
    for k in 0..=60 {
        let lat = 68.0 + k as f32 * 0.3;
        let m = magnetic_field(lat, 139.0, 0.0, 2025.5).unwrap();
        let expected = if m.horizontal_intensity < 2.0 {
            Some(FieldWarning::Blackout)
        } else if m.horizontal_intensity < 6.0 {
            Some(FieldWarning::Caution)
        } else {
            None
        };
        assert_eq!(
            m.warning, expected,
            "lat {lat}: H {} µT",
            m.horizontal_intensity
        );
        seen[match m.warning {
            None => 0,
            Some(FieldWarning::Caution) => 1,
            Some(FieldWarning::Blackout) => 2,
        }] = true;
    }
    assert_eq!(seen, [true; 3], "the walk crosses all three zones");
    assert_eq!(FieldWarning::Blackout.as_str(), "blackout");
}

#[test]
fn true_heading_is_magnetic_heading_plus_declination() {
    // West declination: Vancouver (≈ +15.5° E in 2026) and east: Minsk. Built from the model,
    // the simulator's field gives the same vector in either frame.
    let m = magnetic_field(49.25, -123.1, 0.0, 2026.0).unwrap();
    assert!(m.declination.to_degrees() > 14.0 && m.declination.to_degrees() < 17.0);
    let t = m.true_heading(355f32.to_radians());
    assert!(angle_diff(t, (355.0 + m.declination.to_degrees()).to_radians()).abs() < 1e-5);
    assert!(
        (0.0..std::f32::consts::TAU).contains(&t),
        "wrapped into [0, 2π)"
    );
    let site: EarthField = m.earth_field();
    let v = site.vector(Frame::Ned);
    assert!(
        (v.x - m.north).abs() < 1e-3 && (v.y - m.east).abs() < 1e-3 && (v.z - m.down).abs() < 1e-3
    );
    let r = m.magnetic_reference();
    assert!((r.field_strength - m.total_intensity).abs() < 1e-6 && r.dip == m.inclination);
}
