//! The batch magnetometer calibration: checks, algebraic start, robust refinement, model choice.
use super::convert::{mat_from_na, vec_from_na};
use super::eigen::eigen3;
use super::quadric::{algebraic_fit, scatter, Ellipsoid, Shape};
use super::refine::{loss_of, refine, sample_residual, Refined};
use super::regions::RegionSet;
use super::samples::{spread, SampleSet, Spread};
use super::{planar, CalibrationError, CalibrationSettings, MagCalibration, MagModel};
use glam::Vec3;
use nalgebra::Vector3;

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
    let eigen = eigen3(&e.w).ok_or(CalibrationError::Singular)?;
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

fn clipped_rss<S: SampleSet + ?Sized>(
    set: &S,
    spread: &Spread,
    e: &Ellipsoid,
    shape: Shape,
    clip: f32,
) -> f32 {
    let mut rss = 0.0f32;
    for i in 0..set.count() {
        let r = sample_residual(e, shape, spread, set.sample(i)).unwrap_or(clip);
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
    let last = shape.unwrap_or(Shape::Full);
    let mut fitted: [Option<Candidate>; 3] = [None, None, None];
    let mut first_error = None;
    // Each richer shape starts from the better (lower robust loss) of its algebraic fit and the
    // refined simpler shape: on partial coverage the algebraic ellipsoid is often not an
    // ellipsoid at all, while the geometric refinement from the sphere still converges.
    let mut previous: Option<Refined> = None;
    let mut simpler: [Option<Refined>; 3] = [None, None, None];
    for (index, (slot, s)) in fitted
        .iter_mut()
        .zip([Shape::HardIron, Shape::AxisAligned, Shape::Full])
        .enumerate()
    {
        let wanted = shape.is_none_or(|w| w == s);
        if wanted {
            let needed_coverage = coverage_needed(s, settings);
            let unsupported = if n < min_samples(s) {
                Some(CalibrationError::TooFewSamples {
                    needed: min_samples(s),
                    got: n,
                })
            } else if coverage < needed_coverage {
                Some(CalibrationError::InsufficientCoverage {
                    coverage,
                    needed: needed_coverage,
                })
            } else {
                None
            };
            if let Some(e) = unsupported {
                first_error.get_or_insert(e);
                // The richer shapes need at least as much.
                break;
            }
        }
        let algebraic = if s == Shape::HardIron {
            Ok(sphere)
        } else {
            algebraic_fit(&m, s)
        };
        // Candidate starts: the algebraic fit, and every refined simpler shape.
        let mut start = algebraic;
        let c = settings.outlier_scale * previous.map_or(1.0, |p| p.sigma.max(1e-5));
        let mut start_loss = match &start {
            Ok(a) => loss_of(set, &spread, a, s, c),
            Err(_) => f32::INFINITY,
        };
        for p in simpler.iter().flatten() {
            let l = loss_of(set, &spread, &p.ellipsoid, s, c);
            if l < start_loss || start.is_err() {
                start = Ok(p.ellipsoid);
                start_loss = l;
            }
        }
        let refined = match start {
            Ok(start) => refine(set, &spread, &start, s, settings.outlier_scale),
            Err(e) => {
                first_error.get_or_insert(e);
                break;
            }
        };
        previous = Some(refined);
        simpler[index] = Some(refined);
        if wanted {
            let valid = to_physical(&refined.ellipsoid, &spread)
                .and_then(|(_, _, field)| {
                    check_range(
                        field,
                        settings.min_field_strength,
                        settings.max_field_strength,
                    )
                })
                .and_then(|()| check_fit(refined.sigma_fraction, settings.max_fit_error));
            match valid {
                Ok(()) => *slot = Some(Candidate { shape: s, refined }),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if s == last {
            break;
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
    let best_rss = clipped_rss(set, &spread, &best.refined.ellipsoid, best.shape, clip);
    let best_params = best.shape.parameters();
    let mut chosen = best;
    for c in fitted.iter().flatten() {
        if c.shape.parameters() >= chosen.shape.parameters() {
            continue;
        }
        let extra = (best_params - c.shape.parameters()) as f32;
        let dof = (n - best_params).max(1) as f32;
        let rss = clipped_rss(set, &spread, &c.refined.ellipsoid, c.shape, clip);
        if rss <= best_rss * (1.0 + F_CRITICAL * extra / dof) {
            chosen = c;
        }
    }
    Ok(Some(Ellipsoid3 {
        spread,
        ellipsoid: chosen.refined.ellipsoid,
        sigma: chosen.refined.sigma_fraction,
        shape: chosen.shape,
    }))
}

/// Refuses a fit whose error (`sigma_fraction`, a fraction) exceeds `max` percent.
pub(crate) fn check_fit(sigma_fraction: f32, max: f32) -> Result<(), CalibrationError> {
    let fit_error = 100.0 * sigma_fraction;
    if fit_error <= max {
        Ok(())
    } else {
        Err(CalibrationError::PoorFit { fit_error, max })
    }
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
