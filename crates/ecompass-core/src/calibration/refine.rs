//! Geometric refinement: robust Levenberg–Marquardt on the distance to the ellipsoid.
//!
//! The algebraic fit minimises a residual that is not a distance, so it is biased (towards
//! flatter ellipsoids where coverage is thin) and any outlier pulls it. This refinement starts
//! from it and minimises the Cauchy loss `Σ c²/2 · ln(1 + (rᵢ/c)²)` of the geometric residual
//! `rᵢ` (see [`geometry::residual`]: the distance of sample `i` from the surface `|W (x − v)| = 1`), with
//! `c` a multiple of the robust residual scale `σ = 1.4826 · median |rᵢ|`. Each step is the
//! iteratively reweighted Gauss–Newton step (weights `1 / (1 + (r/c)²)`) with
//! Levenberg–Marquardt damping; a step is kept only if it lowers the loss, so the result is
//! never worse than the start. A first round of plain least squares brings a poor start (the
//! algebraic fit on partial coverage, or with 5 % outliers) into the right basin; up to three
//! robust rounds then re-estimate `c` from the improved fit.
//!
//! The loss is redescending: with the default `c = 4 σ` a sample 10 σ off the ellipsoid has 14 %
//! of the weight of a good one and one 30 σ off 2 %, so a passing magnet does not drag the fit.
//!
//! The per-sample loops use glam and plain arrays (they run thousands of times per solve and
//! must stay fast in unoptimised test builds too), and so does the Cholesky solve of the
//! damped normal equations over the shape's parameters.
mod cholesky;
mod geometry;
mod prior;
mod robust_scale;

use super::quadric::{Ellipsoid, Shape};
use super::samples::{SampleSet, Spread};
use cholesky::cholesky_solve;
pub(crate) use geometry::sample_residual;
use geometry::{mean_radius, project, residual, used, Params};
use prior::{accumulate_prior, prior, PRIOR_PER_SAMPLE};
use robust_scale::{abs_for_median, robust_sigma};

/// Floor of the robust scale (normalised units), so noise-free data still converges.
const MIN_SIGMA: f32 = 1e-5;
/// Rounds: one least-squares round, then up to three robust ones.
const ROUNDS: usize = 4;
/// A Cauchy scale far beyond any residual: the loss is then least squares.
const LEAST_SQUARES_C: f32 = 1e3;
/// Gauss–Newton iterations per round (a good start converges in 2–4).
const ITERATIONS: usize = 30;
/// Damping increases tried before a round gives up improving.
const DAMPING_TRIES: usize = 6;

/// The Cauchy loss at `p` with scale `c`, and the sum of squares [`robust_scale::median_abs_residual`]
/// starts from, formed in the same pass over the samples (the same residuals in the same
/// order, so the same bits as its own pass); `None` for a degenerate `p` (no pass made).
fn cauchy_loss(
    set: &dyn SampleSet,
    spread: &Spread,
    p: &Params,
    shape: Shape,
    c: f32,
) -> (f32, Option<f32>) {
    let w = p.matrix();
    if mean_radius(&w, shape).is_none() {
        return (f32::INFINITY, None);
    }
    let c2 = c * c;
    let weight = PRIOR_PER_SAMPLE * set.count() as f32;
    let mut loss = 0.5 * weight * prior(p, shape).0.iter().map(|r| r * r).sum::<f32>();
    let mut squares = 0.0f32;
    for i in 0..set.count() {
        let residual = residual(&w, p.v, spread.normalise(set.sample(i)), None);
        // A sample at the centre counts as an outlier at distance c.
        let r = residual.unwrap_or(c);
        loss += 0.5 * c2 * libm::log1pf(r * r / c2);
        let a = abs_for_median(residual);
        squares += a * a;
    }
    (loss, Some(squares))
}

/// The robust loss of ellipsoid `e` with Cauchy scale `c` (to compare starting points). Out of
/// line: one copy for `fit_3d`'s two calls.
#[inline(never)]
pub(crate) fn loss_of(
    set: &dyn SampleSet,
    spread: &Spread,
    e: &Ellipsoid,
    shape: Shape,
    c: f32,
) -> f32 {
    cauchy_loss(set, spread, &Params::from_ellipsoid(e), shape, c).0
}

/// Adds `weight · j jᵀ` and `weight · r · j` to the normal equations (upper triangle) over
/// the slots `0..SPAN`, beyond which `j` is zero: a constant bound, so that the loops unroll.
#[inline(always)]
fn accumulate_span<const SPAN: usize>(
    h: &mut [[f32; 9]; 9],
    g: &mut [f32; 9],
    j: &[f32; 9],
    r: f32,
    weight: f32,
) {
    for a in 0..SPAN {
        let wa = weight * j[a];
        if wa == 0.0 {
            continue;
        }
        g[a] += wa * r;
        for b in a..SPAN {
            h[a][b] += wa * j[b];
        }
    }
}

/// [`accumulate_span`] over the slots that hold every parameter `shape` uses (see
/// [`project`]), unrolled per 3-D shape: the per-sample accumulation is the solve's inner
/// loop. The planar shape (slots 0, 1, 3, 4, 6) shares the full one's copy: its unused rows
/// are skipped by their zero weight and its entries beyond slot 6 are never read, so the sums
/// it reads are the same; a planar fit pays ten more products per sample, and the image 0.6 KB
/// less for a fit the 3-D solve does not run.
#[inline(always)]
fn accumulate(
    h: &mut [[f32; 9]; 9],
    g: &mut [f32; 9],
    j: &[f32; 9],
    r: f32,
    weight: f32,
    shape: Shape,
) {
    match shape {
        Shape::HardIron => accumulate_span::<4>(h, g, j, r, weight),
        Shape::AxisAligned => accumulate_span::<6>(h, g, j, r, weight),
        Shape::Planar | Shape::Full => accumulate_span::<9>(h, g, j, r, weight),
    }
}

/// The refined ellipsoid and its robust residual scale.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Refined {
    pub ellipsoid: Ellipsoid,
    /// Robust σ of the geometric residual, normalised units.
    pub sigma: f32,
    /// The same as a fraction of the ellipsoid's mean radius.
    pub sigma_fraction: f32,
}

/// Robust LM refinement of `start`, `outlier_scale` the Cauchy `c` in units of σ. Out of line:
/// one copy for the 3-D and the planar fits.
#[inline(never)]
pub(crate) fn refine(
    set: &dyn SampleSet,
    spread: &Spread,
    start: &Ellipsoid,
    shape: Shape,
    outlier_scale: f32,
) -> Refined {
    let mut p = Params::from_ellipsoid(start);
    match shape {
        // z is zero in the samples; pin the out-of-plane entries at a harmless identity.
        Shape::Planar => {
            p.v.z = 0.0;
            p.w[2] = 1.0;
            p.w[4] = 0.0;
            p.w[5] = 0.0;
        }
        Shape::HardIron => {
            let s = (p.w[0] + p.w[1] + p.w[2]) / 3.0;
            p.w = [s, s, s, 0.0, 0.0, 0.0];
        }
        Shape::AxisAligned => p.w[3..].fill(0.0),
        Shape::Full => {}
    }
    let n = set.count();
    let prior_weight = PRIOR_PER_SAMPLE * n as f32;
    let mut sigma = f32::INFINITY;
    // The median's sum of squares at `p`, from the last loss pass at `p` (see `cauchy_loss`).
    let mut squares = None;
    // The robust scale at the final `p` when a settled round ended the loop (`p` has not moved
    // since it was taken).
    let mut final_sigma = None;
    for round in 0..ROUNDS {
        if round > 0 {
            let raw = robust_sigma(set, spread, &p, squares);
            let new_sigma = raw.max(MIN_SIGMA);
            // The scale has settled: another round would repeat the last one.
            let settled = round > 1 && libm::fabsf(new_sigma - sigma) < 0.05 * sigma;
            sigma = new_sigma;
            if settled {
                final_sigma = Some(raw);
                break;
            }
        }
        // Round 0 is plain least squares (c so large that every weight is 1): convex enough to
        // reach the right basin from a poor start, where a redescending loss could settle on a
        // subset of the samples. The robust rounds then discount the outliers.
        let c = if round == 0 {
            LEAST_SQUARES_C
        } else {
            outlier_scale * sigma
        };
        let c2 = c * c;
        let mut loss;
        (loss, squares) = cauchy_loss(set, spread, &p, shape, c);
        let mut lambda = 1e-3f32;
        for _ in 0..ITERATIONS {
            let w = p.matrix();
            let mut h = [[0.0f32; 9]; 9];
            let mut g = [0.0f32; 9];
            let mut j = [0.0f32; 9];
            for i in 0..n {
                let Some(r) = residual(&w, p.v, spread.normalise(set.sample(i)), Some(&mut j))
                else {
                    continue;
                };
                project(shape, &mut j);
                accumulate(&mut h, &mut g, &j, r, 1.0 / (1.0 + r * r / c2), shape);
            }
            accumulate_prior(&mut h, &mut g, &p, shape, prior_weight);
            // The shape's slots, in order (the others stay zero in a step).
            let mut slots = [0usize; 9];
            let mut n = 0;
            for k in (0..9).filter(|&k| used(shape, k)) {
                slots[n] = k;
                n += 1;
            }
            let mut improved = false;
            let mut converged = false;
            for _ in 0..DAMPING_TRIES {
                // Lower triangle of the damped normal matrix, and −g.
                let mut damped = [[0.0f32; 9]; 9];
                let mut delta_n = [0.0f32; 9];
                for a in 0..n {
                    for b in 0..=a {
                        damped[a][b] = h[slots[b]][slots[a]];
                    }
                    let diagonal = h[slots[a]][slots[a]];
                    damped[a][a] += lambda * diagonal.max(1e-9);
                    delta_n[a] = -g[slots[a]];
                }
                if cholesky_solve(&mut damped, &mut delta_n, &slots, n).is_none()
                    || !delta_n.iter().all(|d| d.is_finite())
                {
                    lambda *= 10.0;
                    continue;
                }
                let mut delta = [0.0f32; 9];
                for (&slot, d) in slots.iter().zip(delta_n).take(n) {
                    delta[slot] = d;
                }
                let candidate = p.step(shape, &delta);
                let (candidate_loss, candidate_squares) =
                    cauchy_loss(set, spread, &candidate, shape, c);
                if candidate_loss < loss {
                    // Converged when the step or the gain is at the level of f32 rounding.
                    let step2: f32 = delta.iter().map(|d| d * d).sum();
                    converged = step2 < 1e-10 || loss - candidate_loss < 1e-6 * loss;
                    p = candidate;
                    loss = candidate_loss;
                    squares = candidate_squares;
                    lambda = (lambda / 3.0).max(1e-7);
                    improved = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved || converged {
                break;
            }
        }
    }
    let rho = mean_radius(&p.matrix(), shape).unwrap_or(f32::INFINITY);
    let sigma = final_sigma.unwrap_or_else(|| robust_sigma(set, spread, &p, squares));
    Refined {
        ellipsoid: p.ellipsoid(),
        sigma,
        sigma_fraction: sigma / rho,
    }
}
