//! Geometric refinement: robust Levenberg–Marquardt on `|W (x − v)| − 1`.
//!
//! The algebraic fit minimises a residual that is not a distance, so it is biased (towards
//! flatter ellipsoids where coverage is thin) and any outlier pulls it. This refinement starts
//! from it and minimises the Cauchy loss `Σ c²/2 · ln(1 + (rᵢ/c)²)` of the geometric residual
//! `rᵢ = |W (xᵢ − v)| − 1` (a fraction of the radius), with `c` a multiple of the robust residual
//! scale `σ = 1.4826 · median |rᵢ|`. Each step is the iteratively reweighted Gauss–Newton step
//! (weights `1 / (1 + (r/c)²)`) with Levenberg–Marquardt damping; a step is kept only if it
//! lowers the loss, so the result is never worse than the start. Three rounds re-estimate `c`
//! from the improved fit: the algebraic start is off by several σ when 5 % of the samples are
//! outliers.
//!
//! The loss is redescending: a sample 10 σ off the ellipsoid has about 5 % of the weight of a
//! good one, and one 20 σ off about 1 %, so a passing magnet does not drag the fit.
use super::quadric::{Ellipsoid, Shape};
use super::samples::{SampleSet, Spread};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Floor of the robust scale (fraction of the radius), so noise-free data still converges.
const MIN_SIGMA: f32 = 1e-5;
/// Rounds of scale re-estimation and inner LM iterations.
const ROUNDS: usize = 3;
const ITERATIONS: usize = 30;

/// Parameters: centre (3) and the six entries of the symmetric `W`
/// (order w00, w11, w22, w01, w02, w12).
#[derive(Clone, Copy, Debug)]
struct Params {
    v: Vector3<f32>,
    w: [f32; 6],
}

impl Params {
    fn from_ellipsoid(e: &Ellipsoid) -> Self {
        let w = e.w;
        Self {
            v: e.centre,
            w: [
                w[(0, 0)],
                w[(1, 1)],
                w[(2, 2)],
                0.5 * (w[(0, 1)] + w[(1, 0)]),
                0.5 * (w[(0, 2)] + w[(2, 0)]),
                0.5 * (w[(1, 2)] + w[(2, 1)]),
            ],
        }
    }

    fn matrix(&self) -> Matrix3<f32> {
        let w = &self.w;
        Matrix3::new(w[0], w[3], w[4], w[3], w[1], w[5], w[4], w[5], w[2])
    }

    fn ellipsoid(&self) -> Ellipsoid {
        Ellipsoid {
            centre: self.v,
            w: self.matrix(),
        }
    }

    /// Applies a step in the model's parameter slots (see [`project`]).
    fn step(&self, shape: Shape, delta: &SVector<f32, 9>) -> Self {
        let mut p = *self;
        for i in 0..3 {
            p.v[i] += delta[i];
        }
        match shape {
            Shape::Full => {
                for i in 0..6 {
                    p.w[i] += delta[3 + i];
                }
            }
            Shape::AxisAligned => {
                for i in 0..3 {
                    p.w[i] += delta[3 + i];
                }
            }
            Shape::HardIron => {
                for i in 0..3 {
                    p.w[i] += delta[3];
                }
            }
            Shape::Planar => {
                p.w[0] += delta[3];
                p.w[1] += delta[4];
                p.w[3] += delta[6];
            }
        }
        p
    }
}

/// Which of the 9 slots a shape uses.
fn used(shape: Shape, k: usize) -> bool {
    match shape {
        Shape::Full => true,
        Shape::AxisAligned => k < 6,
        Shape::HardIron => k < 4,
        Shape::Planar => matches!(k, 0 | 1 | 3 | 4 | 6),
    }
}

/// Maps the full Jacobian row (v, w00, w11, w22, w01, w02, w12) onto the shape's slots.
fn project(shape: Shape, j: &SVector<f32, 9>) -> SVector<f32, 9> {
    let mut out = SVector::<f32, 9>::zeros();
    match shape {
        Shape::Full => out = *j,
        Shape::AxisAligned => out.fixed_rows_mut::<6>(0).copy_from(&j.fixed_rows::<6>(0)),
        Shape::HardIron => {
            out.fixed_rows_mut::<3>(0).copy_from(&j.fixed_rows::<3>(0));
            out[3] = j[3] + j[4] + j[5];
        }
        Shape::Planar => {
            out[0] = j[0];
            out[1] = j[1];
            out[3] = j[3];
            out[4] = j[4];
            out[6] = j[6];
        }
    }
    out
}

/// Geometric residual of one normalised sample and, if wanted, its Jacobian row.
fn residual(w: &Matrix3<f32>, v: &Vector3<f32>, x: Vector3<f32>) -> (f32, Option<SVector<f32, 9>>) {
    let d = x - v;
    let u = w * d;
    let len = u.norm();
    if !(len > 1e-12) {
        return (-1.0, None);
    }
    let n = u / len;
    let dv = -(w * n); // W symmetric
    let j = SVector::<f32, 9>::from([
        dv[0],
        dv[1],
        dv[2],
        n[0] * d[0],
        n[1] * d[1],
        n[2] * d[2],
        n[0] * d[1] + n[1] * d[0],
        n[0] * d[2] + n[2] * d[0],
        n[1] * d[2] + n[2] * d[1],
    ]);
    (len - 1.0, Some(j))
}

fn normalised<S: SampleSet + ?Sized>(set: &S, spread: &Spread, i: usize) -> Vector3<f32> {
    let x = spread.normalise(set.sample(i));
    Vector3::new(x.x, x.y, x.z)
}

/// Median of `|rᵢ|` without a buffer: bisection on the value (24 passes, ~1e-7 relative).
pub(crate) fn median_abs_residual<S: SampleSet + ?Sized>(
    set: &S,
    spread: &Spread,
    e: &Ellipsoid,
) -> f32 {
    let n = set.count();
    let mut hi = 0.0f32;
    for i in 0..n {
        hi = hi.max(
            residual(&e.w, &e.centre, normalised(set, spread, i))
                .0
                .abs(),
        );
    }
    let mut lo = 0.0f32;
    let half = n.div_ceil(2);
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        let below = (0..n)
            .filter(|&i| {
                residual(&e.w, &e.centre, normalised(set, spread, i))
                    .0
                    .abs()
                    <= mid
            })
            .count();
        if below >= half {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Robust residual scale σ (fraction of the radius) of an ellipsoid on the samples.
pub(crate) fn robust_sigma<S: SampleSet + ?Sized>(set: &S, spread: &Spread, e: &Ellipsoid) -> f32 {
    1.4826 * median_abs_residual(set, spread, e)
}

fn cauchy_loss<S: SampleSet + ?Sized>(set: &S, spread: &Spread, p: &Params, c: f32) -> f32 {
    let w = p.matrix();
    let c2 = c * c;
    let mut loss = 0.0f32;
    for i in 0..set.count() {
        let (r, _) = residual(&w, &p.v, normalised(set, spread, i));
        loss += 0.5 * c2 * libm::log1pf(r * r / c2);
    }
    loss
}

/// The refined ellipsoid and its robust residual scale.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Refined {
    pub ellipsoid: Ellipsoid,
    /// Robust σ of the geometric residual, fraction of the radius.
    pub sigma: f32,
}

/// Robust LM refinement of `start`, `outlier_scale` the Cauchy `c` in units of σ.
pub(crate) fn refine<S: SampleSet + ?Sized>(
    set: &S,
    spread: &Spread,
    start: &Ellipsoid,
    shape: Shape,
    outlier_scale: f32,
) -> Refined {
    let mut p = Params::from_ellipsoid(start);
    if shape == Shape::Planar {
        // z is zero in the samples; pin the out-of-plane entries at a harmless identity.
        p.v[2] = 0.0;
        p.w[2] = 1.0;
        p.w[4] = 0.0;
        p.w[5] = 0.0;
    }
    if shape == Shape::HardIron {
        let s = (p.w[0] + p.w[1] + p.w[2]) / 3.0;
        p.w = [s, s, s, 0.0, 0.0, 0.0];
    }
    if shape == Shape::AxisAligned {
        p.w[3] = 0.0;
        p.w[4] = 0.0;
        p.w[5] = 0.0;
    }
    let n = set.count();
    for _ in 0..ROUNDS {
        let sigma = robust_sigma(set, spread, &p.ellipsoid()).max(MIN_SIGMA);
        let c = outlier_scale * sigma;
        let c2 = c * c;
        let mut loss = cauchy_loss(set, spread, &p, c);
        let mut lambda = 1e-3f32;
        for _ in 0..ITERATIONS {
            let w = p.matrix();
            let mut h = SMatrix::<f32, 9, 9>::zeros();
            let mut g = SVector::<f32, 9>::zeros();
            for i in 0..n {
                let (r, j) = residual(&w, &p.v, normalised(set, spread, i));
                let Some(j) = j else { continue };
                let j = project(shape, &j);
                let weight = 1.0 / (1.0 + r * r / c2);
                h.syger(weight, &j, &j, 1.0);
                g += j * (weight * r);
            }
            for k in 0..9 {
                if !used(shape, k) {
                    h[(k, k)] = 1.0;
                    g[k] = 0.0;
                }
            }
            let mut improved = false;
            let mut small = false;
            for _ in 0..10 {
                let mut damped = h;
                for k in 0..9 {
                    damped[(k, k)] += lambda * h[(k, k)].max(1e-9);
                }
                let Some(chol) = damped.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let delta = -chol.solve(&g);
                if !delta.iter().all(|d| d.is_finite()) {
                    lambda *= 10.0;
                    continue;
                }
                let candidate = p.step(shape, &delta);
                let candidate_loss = cauchy_loss(set, spread, &candidate, c);
                if candidate_loss < loss {
                    small = delta.norm() < 1e-6;
                    p = candidate;
                    loss = candidate_loss;
                    lambda = (lambda / 3.0).max(1e-7);
                    improved = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved || small {
                break;
            }
        }
    }
    let ellipsoid = p.ellipsoid();
    Refined {
        ellipsoid,
        sigma: robust_sigma(set, spread, &ellipsoid),
    }
}
