//! The batch magnetometer calibration: checks, algebraic start, robust refinement, model choice.
use super::convert::mat_from_na;
use super::dilution::offset_dilution;
use super::quadric::{algebraic_fit, scatter, to_physical, Ellipsoid, Shape};
use super::refine::{loss_of, refine, sample_residual, Refined};
use super::report::{CalibrationReport, Warnings};
use super::samples::{spread, SampleSet, Spread};
pub(crate) use super::validity::{check_fit, check_range};
use super::validity::{coverage_around, coverage_needed, sphere_coverage};
use super::{planar, CalibrationError, CalibrationSettings, MagCalibration, MagModel};

/// How much worse (in clipped residual sum of squares per extra parameter, relative to the
/// better model's residual variance) a simpler model may be and still be chosen: an F-test at
/// roughly the 99 % level for the sample counts of a calibration.
const F_CRITICAL: f32 = 6.6;

/// Samples a magnetometer fit needs per free parameter.
pub(crate) const MAG_SAMPLES_PER_PARAMETER: usize = 3;

/// One fitted 3-D candidate and the validity checks it failed (lenient mode only; in strict
/// mode a candidate that fails one is not kept).
struct Candidate {
    shape: Shape,
    refined: Refined,
    warnings: Warnings,
}

fn clipped_rss(
    set: &dyn SampleSet,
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

/// The fitted 3-D ellipsoid of one shape (normalised coordinates) with its robust σ and the
/// measures its validity was judged by.
pub(crate) struct Ellipsoid3 {
    pub spread: Spread,
    pub ellipsoid: Ellipsoid,
    pub sigma: f32,
    pub shape: Shape,
    pub warnings: Warnings,
    pub coverage: f32,
    pub offset_uncertainty: f32,
}

/// Fits a 3-D ellipsoid: `shape` fixed, or `None` for the automatic choice. Shared by the
/// magnetometer and the accelerometer calibration. `Ok(None)` means the data is planar and the
/// caller may fall back to a planar fit (only when `shape` is `None`).
///
/// Every shape up to the richest wanted is fitted first; then each wanted one is checked
/// (thickness, offset uncertainty, coverage, field range, fit error, in that order), the
/// simplest adequate one is chosen among those that pass (among all when none does), and
/// `strict` refuses the choice with its first failed check.
// Out of line: 1 KB less flash on a Cortex-M4F than inlined into its one caller there.
#[inline(never)]
pub(crate) fn fit_3d(
    set: &dyn SampleSet,
    shape: Option<Shape>,
    settings: &CalibrationSettings,
    per_parameter: usize,
    strict: bool,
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
        let planar = CalibrationError::Planar {
            thickness,
            min: settings.min_thickness,
        };
        match (shape, strict) {
            (None, _) => return Ok(None),
            // The first check of every shape: refuse before fitting (a plane may not even
            // give a sphere).
            (Some(_), true) => return Err(planar),
            (Some(_), false) => {}
        }
    }
    let m = scatter(set, &spread);
    let sphere = algebraic_fit(&m, Shape::HardIron)?;
    let coverage = coverage_around(set, &spread, &sphere.centre);
    let shapes = [Shape::HardIron, Shape::AxisAligned, Shape::Full];
    let last = shape.unwrap_or(Shape::Full);
    // Phase 1: every shape up to `last`. Each richer shape starts from the better (lower robust
    // loss) of its algebraic fit and the refined simpler shapes: on partial coverage the
    // algebraic ellipsoid is often not an ellipsoid at all, while the geometric refinement from
    // the sphere still converges.
    let mut refined: [Option<Refined>; 3] = [None, None, None];
    let mut error = None;
    for (index, &s) in shapes.iter().enumerate() {
        if n < min_samples(s) {
            error = Some(CalibrationError::TooFewSamples {
                needed: min_samples(s),
                got: n,
            });
            break;
        }
        let start = if s == Shape::HardIron {
            Ok(sphere)
        } else {
            let mut start = algebraic_fit(&m, s);
            let sigma = refined[index - 1].map_or(1.0, |p| p.sigma.max(1e-5));
            let c = settings.outlier_scale * sigma;
            let mut start_loss = match &start {
                Ok(a) => loss_of(set, &spread, a, s, c),
                Err(_) => f32::INFINITY,
            };
            for p in refined.iter().flatten() {
                let l = loss_of(set, &spread, &p.ellipsoid, s, c);
                if l < start_loss || start.is_err() {
                    start = Ok(p.ellipsoid);
                    start_loss = l;
                }
            }
            start
        };
        match start {
            Ok(start) => {
                refined[index] = Some(refine(set, &spread, &start, s, settings.outlier_scale))
            }
            Err(e) => {
                error = Some(e);
                break;
            }
        }
        if s == last {
            break;
        }
    }
    // The offset's standard error: the directions' dilution times the noise, i.e. the σ of the
    // best-fitting shape (a simpler shape's σ also holds its misfit).
    let Some(sphere_fit) = refined[0] else {
        return Err(error.unwrap_or(CalibrationError::Singular));
    };
    let (dilution, weakest) = offset_dilution(set, &spread, &sphere_fit.ellipsoid);
    let noise = refined
        .iter()
        .flatten()
        .map(|r| r.sigma_fraction)
        .fold(f32::INFINITY, f32::min);
    let uncertainty = 100.0 * dilution * noise;
    if !(uncertainty <= settings.max_offset_uncertainty) && shape.is_none() {
        return Ok(None);
    }
    // Phase 2: the checks of each wanted shape, after those that hold for every shape.
    let mut common = Warnings::default();
    if thickness < settings.min_thickness {
        common.push(CalibrationError::Planar {
            thickness,
            min: settings.min_thickness,
        });
    }
    if !(uncertainty <= settings.max_offset_uncertainty) {
        let undetermined = CalibrationError::UndeterminedOffset {
            uncertainty,
            max: settings.max_offset_uncertainty,
            axis: weakest.to_array(),
        };
        // Refused whatever else holds: the data cannot determine a 3-D offset.
        if strict {
            return Err(undetermined);
        }
        common.push(undetermined);
    }
    let mut fitted: [Option<Candidate>; 3] = [None, None, None];
    for ((slot, &s), fit) in fitted.iter_mut().zip(shapes.iter()).zip(refined) {
        let Some(fit) = fit else { continue };
        if !shape.is_none_or(|w| w == s) {
            continue;
        }
        let Ok((_, _, field)) = to_physical(&fit.ellipsoid, &spread) else {
            error = Some(CalibrationError::NotAnEllipsoid);
            continue;
        };
        let mut warnings = common;
        let needed_coverage = coverage_needed(s, settings);
        if coverage < needed_coverage {
            warnings.push(CalibrationError::InsufficientCoverage {
                coverage,
                needed: needed_coverage,
            });
        }
        for check in [
            check_range(
                field,
                settings.min_field_strength,
                settings.max_field_strength,
            ),
            check_fit(fit.sigma_fraction, settings.max_fit_error),
        ] {
            if let Err(e) = check {
                warnings.push(e);
            }
        }
        *slot = Some(Candidate {
            shape: s,
            refined: fit,
            warnings,
        });
    }
    // Valid candidates first; the others when none is valid.
    let any_valid = fitted.iter().flatten().any(|c| c.warnings.is_empty());
    let eligible = |c: &&Candidate| !any_valid || c.warnings.is_empty();
    // The best (lowest σ) candidate sets the clipping level, then the simplest model that is
    // not significantly worse than the best wins.
    let best = fitted
        .iter()
        .flatten()
        .filter(eligible)
        .min_by(|a, b| a.refined.sigma.total_cmp(&b.refined.sigma));
    let Some(best) = best else {
        return Err(error.unwrap_or(CalibrationError::Singular));
    };
    let clip = 3.0 * best.refined.sigma.max(1e-6);
    let best_rss = clipped_rss(set, &spread, &best.refined.ellipsoid, best.shape, clip);
    let best_params = best.shape.parameters();
    let mut chosen = best;
    for c in fitted.iter().flatten().filter(eligible) {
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
    let warnings = chosen.warnings;
    if let (true, Some(e)) = (strict, warnings.first()) {
        return Err(e);
    }
    Ok(Some(Ellipsoid3 {
        spread,
        ellipsoid: chosen.refined.ellipsoid,
        sigma: chosen.refined.sigma_fraction,
        shape: chosen.shape,
        warnings,
        coverage,
        offset_uncertainty: uncertainty,
    }))
}

/// The batch calibration of any sample set (slice or streaming store); `strict` as for
/// [`fit_3d`].
pub(crate) fn calibrate_set(
    set: &dyn SampleSet,
    model: MagModel,
    settings: &CalibrationSettings,
    strict: bool,
) -> Result<CalibrationReport, CalibrationError> {
    if model == MagModel::Planar {
        return planar::fit(set, settings, strict);
    }
    let Some(fit) = fit_3d(
        set,
        model_shape(model),
        settings,
        MAG_SAMPLES_PER_PARAMETER,
        strict,
    )?
    else {
        // Thin data: the planar fit; if it fails a check too, data that do not even cover the
        // directions a 3-D fit needs say so, which is the more useful advice.
        return planar::fit(set, settings, strict).map_err(|e| {
            match (e.is_validity_check(), sphere_coverage(set)) {
                (true, Some(coverage)) if coverage < settings.min_coverage => {
                    CalibrationError::InsufficientCoverage {
                        coverage,
                        needed: settings.min_coverage,
                    }
                }
                _ => e,
            }
        });
    };
    let (hard_iron, w, field_strength) = to_physical(&fit.ellipsoid, &fit.spread)?;
    Ok(CalibrationReport {
        calibration: MagCalibration {
            hard_iron,
            soft_iron: mat_from_na(&w),
            field_strength,
            fit_error: 100.0 * fit.sigma,
            model: shape_model(fit.shape),
        },
        warnings: fit.warnings,
        coverage: fit.coverage,
        thickness: fit.spread.thickness(),
        offset_uncertainty: fit.offset_uncertainty,
        turn_axis: None,
    })
}
