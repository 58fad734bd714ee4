//! Degenerate and bad inputs give the right typed error, never a panic or NaN.
use ecompass_core::calibration::{
    calibrate, calibrate_report, CalibrationError, CalibrationSettings, MagModel, Validity,
};
use glam::Vec3;

const MODELS_3D: [MagModel; 3] = [MagModel::HardIron, MagModel::AxisAligned, MagModel::Full];
const ALL: [MagModel; 5] = [
    MagModel::Auto,
    MagModel::HardIron,
    MagModel::AxisAligned,
    MagModel::Full,
    MagModel::Planar,
];

fn fib_sphere(n: usize, radius: f32, centre: Vec3) -> Vec<Vec3> {
    let golden = core::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - (k as f32 + 0.5) * 2.0 / n as f32;
            let r = (1.0 - z * z).sqrt();
            let a = golden * k as f32;
            centre + radius * Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

fn settings() -> CalibrationSettings {
    CalibrationSettings::default()
}

#[test]
fn zero_samples() {
    for model in ALL {
        let e = calibrate(&[], model, &settings()).unwrap_err();
        assert!(
            matches!(e, CalibrationError::TooFewSamples { got: 0, .. }),
            "{model:?}: {e:?}"
        );
    }
}

#[test]
fn too_few_samples_for_the_model() {
    let samples = fib_sphere(20, 50.0, Vec3::new(10.0, 0.0, 0.0));
    let e = calibrate(&samples, MagModel::Full, &settings()).unwrap_err();
    assert_eq!(
        e,
        CalibrationError::TooFewSamples {
            needed: 27,
            got: 20
        }
    );
    // The hard-iron model needs only 12 and works.
    let cal = calibrate(&samples, MagModel::HardIron, &settings()).unwrap();
    assert!((cal.hard_iron - Vec3::new(10.0, 0.0, 0.0)).length() < 0.01);
}

#[test]
fn one_repeated_sample() {
    let samples = vec![Vec3::new(20.0, -5.0, 40.0); 200];
    for model in ALL {
        let e = calibrate(&samples, model, &settings()).unwrap_err();
        assert_eq!(
            e,
            CalibrationError::Degenerate { dimensions: 0 },
            "{model:?}"
        );
    }
}

#[test]
fn collinear_samples() {
    let samples: Vec<Vec3> = (0..200)
        .map(|k| Vec3::new(10.0, 20.0, 30.0) + Vec3::new(1.0, -2.0, 0.5) * (k as f32 * 0.3 - 30.0))
        .collect();
    for model in ALL {
        let e = calibrate(&samples, model, &settings()).unwrap_err();
        assert_eq!(
            e,
            CalibrationError::Degenerate { dimensions: 1 },
            "{model:?}"
        );
    }
}

#[test]
fn a_plane_through_the_origin() {
    // A circle of 50 µT in a tilted plane through the origin.
    let u = Vec3::X;
    let v = Vec3::new(0.0, 30f32.to_radians().cos(), 30f32.to_radians().sin());
    let samples: Vec<Vec3> = (0..300)
        .map(|k| {
            let a = k as f32 * 0.021;
            50.0 * (a.cos() * u + a.sin() * v)
        })
        .collect();
    for model in MODELS_3D {
        let e = calibrate(&samples, model, &settings()).unwrap_err();
        assert!(
            matches!(e, CalibrationError::Planar { thickness, .. } if thickness < 1e-3),
            "{model:?}: {e:?}"
        );
    }
    // Auto does not accept a 3-D model either: it falls back to the planar fit.
    let cal = calibrate(&samples, MagModel::Auto, &settings()).unwrap();
    assert_eq!(cal.model, MagModel::Planar);
    // A turn about the sensor's y axis (a board on its side, or a log with swapped axes): the
    // planar fit finds the axis in the data and fits the circle in the x–z plane.
    let centre = Vec3::new(-20.0, 35.0, 8.0);
    let about_y: Vec<Vec3> = (0..300)
        .map(|k| {
            let a = k as f32 * 0.021;
            centre + 40.0 * Vec3::new(a.cos(), 0.0, a.sin())
        })
        .collect();
    let report = calibrate_report(&about_y, MagModel::Auto, &settings(), Validity::Refuse).unwrap();
    assert_eq!(report.calibration.model, MagModel::Planar);
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert_eq!(report.turn_axis, Some(Vec3::Y));
    for m in &about_y {
        let b = report.calibration.apply(*m);
        // The in-plane field has the circle's radius; the axial offset is unknown (taken 0).
        assert!(
            (Vec3::new(b.x, 0.0, b.z).length() - 40.0).abs() < 0.01,
            "{b}"
        );
    }
}

#[test]
fn non_finite_samples() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut samples = fib_sphere(200, 50.0, Vec3::ZERO);
        samples[7].y = bad;
        for model in ALL {
            let e = calibrate(&samples, model, &settings()).unwrap_err();
            assert_eq!(
                e,
                CalibrationError::NonFiniteInput { index: 7 },
                "{model:?}"
            );
        }
    }
}

#[test]
fn a_cap_is_fitted_and_a_tiny_cap_refused() {
    // Directions within 48° of +z (a sixth of the sphere): the full model is fitted, its
    // unseen directions held by the isotropy prior, and so is Auto's choice.
    let cap = |cos_half_angle: f32| -> Vec<Vec3> {
        fib_sphere(2000, 50.0, Vec3::ZERO)
            .into_iter()
            .filter(|m| m.z > 50.0 * cos_half_angle)
            .map(|m| m + Vec3::new(5.0, 5.0, 5.0))
            .collect()
    };
    let samples = cap(48f32.to_radians().cos());
    let full = calibrate(&samples, MagModel::Full, &settings()).unwrap();
    assert!(
        (full.hard_iron - Vec3::splat(5.0)).length() < 0.05,
        "{full:?}"
    );
    let cal = calibrate(&samples, MagModel::Auto, &settings()).unwrap();
    assert!(
        (cal.hard_iron - Vec3::splat(5.0)).length() < 0.05,
        "{cal:?}"
    );
    assert!((cal.soft_iron - glam::Mat3::IDENTITY).abs_diff_eq(glam::Mat3::ZERO, 1e-3));
    // Within 25° of +z: 5 % of the sphere, below the 10 % any 3-D model needs.
    let tiny = cap(25f32.to_radians().cos());
    let e = calibrate(&tiny, MagModel::Auto, &settings()).unwrap_err();
    assert!(
        matches!(e, CalibrationError::InsufficientCoverage { coverage, needed } if coverage < needed),
        "{e:?}"
    );
}

#[test]
fn implausible_field_strength() {
    let samples = fib_sphere(300, 300.0, Vec3::new(1.0, 2.0, 3.0));
    let e = calibrate(&samples, MagModel::HardIron, &settings()).unwrap_err();
    assert!(
        matches!(e, CalibrationError::FieldOutOfRange { field_strength, .. } if (field_strength - 300.0).abs() < 1.0),
        "{e:?}"
    );
    // Widening the range accepts it.
    let wide = CalibrationSettings {
        max_field_strength: 400.0,
        ..settings()
    };
    let cal = calibrate(&samples, MagModel::Auto, &wide).unwrap();
    assert!((cal.field_strength - 300.0).abs() < 0.1);
}

#[test]
fn a_hyperboloid_is_not_accepted_as_an_ellipsoid() {
    // x² + y² − z² = 40²: a one-sheet hyperboloid.
    let samples: Vec<Vec3> = (0..600)
        .map(|k| {
            let z = (k % 30) as f32 * 2.0 - 30.0;
            let a = k as f32 * 0.37;
            let r = (40.0f32 * 40.0 + z * z).sqrt();
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect();
    for model in [MagModel::Full, MagModel::Auto] {
        let result = calibrate(&samples, model, &settings());
        println!("hyperboloid, {model:?}: {result:?}");
        assert!(result.is_err(), "{result:?}");
    }
}

#[test]
fn every_error_explains_itself() {
    let errors = [
        CalibrationError::TooFewSamples { needed: 27, got: 3 },
        CalibrationError::NonFiniteInput { index: 4 },
        CalibrationError::SampleOutOfRange {
            magnitude: 3000.0,
            max: 2047.0,
        },
        CalibrationError::Degenerate { dimensions: 0 },
        CalibrationError::Degenerate { dimensions: 1 },
        CalibrationError::Planar {
            thickness: 0.01,
            min: 0.2,
        },
        CalibrationError::UndeterminedOffset {
            uncertainty: 6.4,
            max: 1.0,
            axis: [0.0, 1.0, 0.0],
        },
        CalibrationError::HorizontalFieldOutOfRange {
            horizontal_intensity: 120.0,
            max: 100.0,
        },
        CalibrationError::InsufficientCoverage {
            coverage: 0.2,
            needed: 0.35,
        },
        CalibrationError::IncompleteTurn {
            coverage: 0.5,
            needed: 0.75,
        },
        CalibrationError::NotAnEllipsoid,
        CalibrationError::PoorFit {
            fit_error: 16.0,
            max: 5.0,
        },
        CalibrationError::FieldOutOfRange {
            field_strength: 300.0,
            min: 15.0,
            max: 100.0,
        },
        CalibrationError::Singular,
    ];
    for e in errors {
        let text = e.to_string();
        assert!(text.len() > 30, "{e:?}: {text}");
    }
}

#[test]
fn a_magnet_moved_halfway_through_is_refused() {
    // Half of the calibration with a magnet's +15 µT offset on the board, half without: no
    // single ellipsoid explains the data.
    let mut samples = fib_sphere(500, 50.0, Vec3::new(20.0, -10.0, 5.0));
    for (i, m) in samples.iter_mut().enumerate() {
        if i % 2 == 0 {
            *m += Vec3::new(15.0, 0.0, 0.0);
        }
    }
    for model in [MagModel::Auto, MagModel::Full] {
        let e = calibrate(&samples, model, &settings()).unwrap_err();
        assert!(
            matches!(e, CalibrationError::PoorFit { fit_error, max } if fit_error > max),
            "{model:?}: {e:?}"
        );
    }
}

#[test]
fn absurdly_large_samples_are_refused_without_hanging() {
    for radius in [1e18f32, 1e30, f32::MAX / 4.0] {
        let samples = fib_sphere(100, radius, Vec3::ZERO);
        for model in ALL {
            let result = calibrate(&samples, model, &settings());
            assert!(result.is_err(), "{radius} {model:?}: {result:?}");
        }
    }
}

#[test]
fn a_fit_that_fails_every_check_keeps_every_warning() {
    // A noisy half sphere judged by limits it cannot meet: thickness, offset uncertainty,
    // coverage, field range and fit error all fail, and the lenient report lists all five in
    // order.
    let samples: Vec<Vec3> = fib_sphere(600, 50.0, Vec3::new(5.0, -3.0, 2.0))
        .into_iter()
        .filter(|m| m.z > 2.0)
        .enumerate()
        .map(|(i, m)| m * (1.0 + 0.01 * ((i as f32) * 0.7).sin()))
        .collect();
    let strict_limits = CalibrationSettings {
        min_thickness: 0.99,
        max_offset_uncertainty: 1e-6,
        min_coverage_full: 1.0,
        max_field_strength: 40.0,
        min_field_strength: 10.0,
        max_fit_error: 1e-6,
        ..settings()
    };
    let report =
        calibrate_report(&samples, MagModel::Full, &strict_limits, Validity::Warn).unwrap();
    let kinds: Vec<&str> = report
        .warnings
        .iter()
        .map(|w| match w {
            CalibrationError::Planar { .. } => "thickness",
            CalibrationError::UndeterminedOffset { .. } => "offset",
            CalibrationError::InsufficientCoverage { .. } => "coverage",
            CalibrationError::FieldOutOfRange { .. } => "range",
            CalibrationError::PoorFit { .. } => "fit",
            _ => "other",
        })
        .collect();
    assert_eq!(kinds, ["thickness", "offset", "coverage", "range", "fit"]);
    // Strictly, the first of them is the error.
    assert!(matches!(
        calibrate(&samples, MagModel::Full, &strict_limits),
        Err(CalibrationError::Planar { .. })
    ));
}
