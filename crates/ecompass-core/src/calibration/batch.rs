//! The batch magnetometer calibration: checks, algebraic start, robust refinement, model choice.
use super::convert::{mat_from_na, vec_from_na};
use super::quadric::{algebraic_fit, scatter, Ellipsoid, Shape};
use super::refine::{refine, Refined};
use super::regions::RegionSet;
use super::samples::{spread, SampleSet, Spread};
use super::{planar, CalibrationError, CalibrationSettings, MagCalibration, MagModel};
use glam::Vec3;
use nalgebra::{SymmetricEigen, Vector3};

/// How much worse (in clipped residual sum of squares per extra parameter, relative to the
/// better model's residual variance) a simpler model may be and still be chosen: an F-test at
/// roughly the 99 % level for the sample counts of a calibration.
const F_CRITICAL: f32 = 6.6;

/// Samples a magnetometer fit needs per free parameter.
pub(crate) const MAG_SAMPLES_PER_PARAMETER: usize = 3;

/// One fitted 3-D candidate.
struct Candidate {
    shape: Shape,
    refined: Refined,
}

/// Converts a normalised ellipsoid into the physical calibration with `det(W) = 1`.
pub(crate) fn to_physical(
    e: &Ellipsoid,
    spread: &Spread,
) -> Result<(Vec3, nalgebra::Matrix3<f32>, f32), CalibrationError> {
    let eigen = SymmetricEigen::new(e.w);
    if !(eigen.eigenvalues.min() > 0.0) {
        return Err(CalibrationError::NotAnEllipsoid);
    }
    let det = eigen.eigenvalues.product();
    let cube_root = libm::cbrtf(det);
    let hard_iron = spread.centroid + vec_from_na(&e.centre) * spread.scale;
    let w = e.w / cube_root;
    let field_strength = spread.scale / cube_root;
    Ok((hard_iron, w, field_strength))
}

/// Coverage (fraction of the 54 equal-area regions) of the samples around `centre`
/// (normalised coordinates).
pub(crate) fn coverage_around<S: SampleSet + ?Sized>(
    set: &S,
    spread: &Spread,
    centre: &Vector3<f32>,
) -> f32 {
    let c = vec_from_na(centre);
    let mut regions = RegionSet::default();
    for i in 0..set.count() {
        regions.insert(spread.normalise(set.sample(i)) - c);
    }
    regions.coverage()
}

fn clipped_rss<S: SampleSet + ?Sized>(set: &S, spread: &Spread, e: &Ellipsoid, clip: f32) -> f32 {
    let mut rss = 0.0f32;
    for i in 0..set.count() {
        let x = spread.normalise(set.sample(i));
        let r = (e.w * (Vector3::new(x.x, x.y, x.z) - e.centre)).norm() - 1.0;
        rss += (r * r).min(clip * clip);
    }
    rss
}

fn model_shape(model: MagModel) -> Option<Shape> {
    match model {
        MagModel::HardIron => Some(Shape::HardIron),
        MagModel::AxisAligned => Some(Shape::AxisAligned),
        MagModel::Full => Some(Shape::Full),
        MagModel::Auto | MagModel::Planar => None,
    }
}

fn shape_model(shape: Shape) -> MagModel {
    match shape {
        Shape::HardIron => MagModel::HardIron,
        Shape::AxisAligned => MagModel::AxisAligned,
        Shape::Full => MagModel::Full,
        Shape::Planar => MagModel::Planar,
    }
}

/// The fitted 3-D ellipsoid of one shape (normalised coordinates) with its robust σ, after the
/// model-independent checks.
pub(crate) struct Ellipsoid3 {
    pub spread: Spread,
    pub ellipsoid: Ellipsoid,
    pub sigma: f32,
    pub shape: Shape,
}

/// Minimum coverage a shape needs.
fn coverage_needed(shape: Shape, settings: &CalibrationSettings) -> f32 {
    match shape {
        Shape::Full => settings.min_coverage_full,
        _ => settings.min_coverage,
    }
}

/// Fits a 3-D ellipsoid: `shape` fixed, or `None` for the automatic choice. Shared by the
/// magnetometer and the accelerometer calibration. `Ok(None)` means the data is planar and the
/// caller may fall back to a planar fit (only when `shape` is `None`).
pub(crate) fn fit_3d<S: SampleSet + ?Sized>(
    set: &S,
    shape: Option<Shape>,
    settings: &CalibrationSettings,
    per_parameter: usize,
) -> Result<Option<Ellipsoid3>, CalibrationError> {
    let min_samples = |s: Shape| per_parameter * s.parameters();
    let n = set.count();
    let needed = min_samples(shape.unwrap_or(Shape::HardIron));
    if n < needed {
        return Err(CalibrationError::TooFewSamples { needed, got: n });
    }
    let spread = spread(set)?;
    let thickness = spread.thickness();
    if thickness < settings.min_thickness {
        return match shape {
            None => Ok(None),
            Some(_) => Err(CalibrationError::Planar {
                thickness,
                min: settings.min_thickness,
            }),
        };
    }
    let m = scatter(set, &spread);
    let sphere = algebraic_fit(&m, Shape::HardIron)?;
    let coverage = coverage_around(set, &spread, &sphere.centre);
    let candidates = [Shape::HardIron, Shape::AxisAligned, Shape::Full];
    let mut fitted: [Option<Candidate>; 3] = [None, None, None];
    let mut first_error = None;
    for (slot, &s) in fitted.iter_mut().zip(candidates.iter()) {
        if shape.is_some_and(|wanted| wanted != s) {
            continue;
        }
        let needed_coverage = coverage_needed(s, settings);
        let attempt = if n < min_samples(s) {
            Err(CalibrationError::TooFewSamples {
                needed: min_samples(s),
                got: n,
            })
        } else if coverage < needed_coverage {
            Err(CalibrationError::InsufficientCoverage {
                coverage,
                needed: needed_coverage,
            })
        } else {
            let start = if s == Shape::HardIron {
                Ok(sphere)
            } else {
                algebraic_fit(&m, s)
            };
            start.and_then(|start| {
                let refined = refine(set, &spread, &start, s, settings.outlier_scale);
                let (_, _, field) = to_physical(&refined.ellipsoid, &spread)?;
                check_range(
                    field,
                    settings.min_field_strength,
                    settings.max_field_strength,
                )?;
                Ok(Candidate { shape: s, refined })
            })
        };
        match attempt {
            Ok(c) => *slot = Some(c),
            Err(e) => {
                first_error.get_or_insert(e);
                // An automatic choice stops at the first model the data cannot support: the
                // richer ones need at least as much.
                if shape.is_none() {
                    break;
                }
            }
        }
    }
    // The best (lowest σ) candidate sets the clipping level, then the simplest model that is
    // not significantly worse than the best wins.
    let best = fitted
        .iter()
        .flatten()
        .min_by(|a, b| a.refined.sigma.total_cmp(&b.refined.sigma));
    let Some(best) = best else {
        return Err(first_error.unwrap_or(CalibrationError::Singular));
    };
    let clip = 3.0 * best.refined.sigma.max(1e-6);
    let best_rss = clipped_rss(set, &spread, &best.refined.ellipsoid, clip);
    let best_params = best.shape.parameters();
    let mut chosen = best;
    for c in fitted.iter().flatten() {
        if c.shape.parameters() >= chosen.shape.parameters() {
            continue;
        }
        let extra = (best_params - c.shape.parameters()) as f32;
        let dof = (n - best_params).max(1) as f32;
        let rss = clipped_rss(set, &spread, &c.refined.ellipsoid, clip);
        if rss <= best_rss * (1.0 + F_CRITICAL * extra / dof) {
            chosen = c;
        }
    }
    Ok(Some(Ellipsoid3 {
        spread,
        ellipsoid: chosen.refined.ellipsoid,
        sigma: chosen.refined.sigma,
        shape: chosen.shape,
    }))
}

pub(crate) fn check_range(field: f32, min: f32, max: f32) -> Result<(), CalibrationError> {
    if field.is_finite() && field >= min && field <= max {
        Ok(())
    } else {
        Err(CalibrationError::FieldOutOfRange {
            field_strength: field,
            min,
            max,
        })
    }
}

/// The batch calibration of any sample set (slice or streaming store).
pub(crate) fn calibrate_set<S: SampleSet + ?Sized>(
    set: &S,
    model: MagModel,
    settings: &CalibrationSettings,
) -> Result<MagCalibration, CalibrationError> {
    if model == MagModel::Planar {
        return planar::fit(set, settings);
    }
    let Some(fit) = fit_3d(set, model_shape(model), settings, MAG_SAMPLES_PER_PARAMETER)? else {
        return planar::fit(set, settings);
    };
    let (hard_iron, w, field_strength) = to_physical(&fit.ellipsoid, &fit.spread)?;
    Ok(MagCalibration {
        hard_iron,
        soft_iron: mat_from_na(&w),
        field_strength,
        fit_error: 100.0 * fit.sigma,
        model: shape_model(fit.shape),
    })
}
