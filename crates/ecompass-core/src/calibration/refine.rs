//! Geometric refinement: robust Levenberg–Marquardt on the distance to the ellipsoid.
//!
//! The algebraic fit minimises a residual that is not a distance, so it is biased (towards
//! flatter ellipsoids where coverage is thin) and any outlier pulls it. This refinement starts
//! from it and minimises the Cauchy loss `Σ c²/2 · ln(1 + (rᵢ/c)²)` of the geometric residual
//! `rᵢ` (see [`residual`]: the distance of sample `i` from the surface `|W (x − v)| = 1`), with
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
use super::convert::{mat_from_na, mat_to_na, vec_from_na, vec_to_na};
use super::quadric::{Ellipsoid, Shape};
use super::samples::{SampleSet, Spread};
use glam::{Mat3, Vec3};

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

/// Weight of the soft-iron prior per sample (in squared normalised units).
///
/// A hemisphere of field directions (a device that is never turned upside down) leaves the
/// ellipsoid's extent towards the missing side weakly determined. A weak prior that the
/// correction is isotropic, `P · ‖W − (tr W / 3) I‖²_F` with `P = 1e-4 · n`, keeps the fit from
/// wandering along that direction: on a full sphere its pull is about 1e-4 of the data's (a
/// bias of ~1e-4 in `W`, ≈ 0.005° of heading), while along an undetermined direction it
/// decides.
const PRIOR_PER_SAMPLE: f32 = 1e-4;

/// (row, column) of the symmetric parameters w00, w11, w22, w01, w02, w12.
const SYMMETRIC_ENTRY: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Parameters: centre (3) and the six entries of the symmetric `W`
/// (order w00, w11, w22, w01, w02, w12).
#[derive(Clone, Copy, Debug)]
struct Params {
    v: Vec3,
    w: [f32; 6],
}

impl Params {
    fn from_ellipsoid(e: &Ellipsoid) -> Self {
        let w = e.w;
        Self {
            v: vec_from_na(&e.centre),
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

    fn matrix(&self) -> Mat3 {
        let w = &self.w;
        Mat3::from_cols(
            Vec3::new(w[0], w[3], w[4]),
            Vec3::new(w[3], w[1], w[5]),
            Vec3::new(w[4], w[5], w[2]),
        )
    }

    fn ellipsoid(&self) -> Ellipsoid {
        Ellipsoid {
            centre: vec_to_na(self.v),
            w: mat_to_na(self.matrix()),
        }
    }

    /// Applies a step in the model's parameter slots (see [`project`]).
    fn step(&self, shape: Shape, delta: &[f32; 9]) -> Self {
        let mut p = *self;
        p.v += Vec3::new(delta[0], delta[1], delta[2]);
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
                p.v.z = 0.0;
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

/// Maps a full Jacobian row (v, w00, w11, w22, w01, w02, w12) onto the shape's slots.
fn project(shape: Shape, j: &mut [f32; 9]) {
    match shape {
        Shape::Full => {}
        Shape::AxisAligned => j[6..].fill(0.0),
        Shape::HardIron => {
            j[3] += j[4] + j[5];
            j[4..].fill(0.0);
        }
        Shape::Planar => {
            j[2] = 0.0;
            j[5] = 0.0;
            j[7] = 0.0;
            j[8] = 0.0;
        }
    }
}

/// Geometric-mean radius of the ellipsoid `|W d| = 1` (1/∛det W; 1/√det for the planar shape,
/// whose pinned `w22 = 1`), or `None` if the determinant is not positive.
fn mean_radius(w: &Mat3, shape: Shape) -> Option<f32> {
    let det = w.determinant();
    if !(det > 0.0) || !det.is_finite() {
        return None;
    }
    Some(match shape {
        Shape::Planar => 1.0 / crate::fpu::sqrt(det),
        _ => 1.0 / crate::fastmath::cbrt(det),
    })
}

/// Residual of one normalised sample `x` (normalised units: times the data scale for µT), and,
/// if `jacobian` is given, its exact Jacobian row in the full parameter slots. `None` for a
/// sample at the centre.
///
/// The residual is the first-order geometric distance to the ellipsoid,
/// `(|W d| − 1) / |W n|` with `d = x − v` and `n = W d / |W d|` (`W n` is the gradient of
/// `|W d|`). The plain radial residual `|W d| − 1` would measure distance in the stretched
/// space of `W`: a fit could then hide noise by shrinking `W` along a direction the data does
/// not constrain (a needle-shaped ellipsoid on hemisphere data). For a sphere both agree. It is
/// an absolute distance: dividing by the fitted radius would reward ever larger ellipsoids.
/// The Jacobian is exact (an approximate one stalls far from the optimum).
fn residual(w: &Mat3, v: Vec3, x: Vec3, jacobian: Option<&mut [f32; 9]>) -> Option<f32> {
    let d = x - v;
    let u = *w * d;
    let len = crate::fastmath::length(u);
    if !(len > 1e-12) {
        return None;
    }
    let n = u / len;
    let a = *w * n;
    let g = crate::fastmath::length(a);
    if !(g > 1e-12) {
        return None;
    }
    let f = len - 1.0;
    let Some(j) = jacobian else {
        return Some(f / g);
    };
    // For each parameter θ: with ∂u = ∂W d − W ∂v, ∂f = nᵀ∂u, ∂n = (∂u − n ∂f) / |u|,
    // ∂a = ∂W n + W ∂n, ∂g = aᵀ∂a / g, and ∂r = ∂f / g − f ∂g / g². W is symmetric, so with
    // wa = W a (wa·n = g²) aᵀ∂a = aᵀ∂W n + (waᵀ∂u − g² ∂f) / |u|: a few products per parameter
    // of vectors formed once per sample.
    let wa = *w * a;
    let (g2, inv_len, inv_g) = (g * g, 1.0 / len, 1.0 / g);
    let curvature = f * inv_g * inv_g * inv_g; // f / g³
    let slope = |df: f32, a_da: f32| df * inv_g - curvature * a_da;
    // Centre: ∂u = −W e_k, so ∂f = −a_k and waᵀ∂u = −(W wa)_k.
    let b = *w * wa;
    for k in 0..3 {
        j[k] = slope(-a[k], (g2 * a[k] - b[k]) * inv_len);
    }
    // Entry (r, c) of W: ∂W = e_r e_cᵀ + e_c e_rᵀ (once on the diagonal).
    for (jk, &(r, c)) in j[3..].iter_mut().zip(SYMMETRIC_ENTRY.iter()) {
        let (df, a_dwn, wa_du) = if r == c {
            (n[r] * d[r], a[r] * n[r], wa[r] * d[r])
        } else {
            (
                n[r] * d[c] + n[c] * d[r],
                a[r] * n[c] + a[c] * n[r],
                wa[r] * d[c] + wa[c] * d[r],
            )
        };
        *jk = slope(df, a_dwn + (wa_du - g2 * df) * inv_len);
    }
    Some(f / g)
}

/// A sample's `|r|` for the median (infinite for a sample at the centre), `r` its residual.
fn abs_for_median(r: Option<f32>) -> f32 {
    r.map_or(f32::INFINITY, libm::fabsf)
}

/// Median of `|rᵢ|` without a buffer: by Markov's inequality it lies below `√2 · RMS`; three
/// passes of a 32-bin histogram then narrow it to 3e-5 of that bound. `squares` is
/// `Σ abs_for_median(rᵢ)²` at `(w, v)` if a loss pass has just formed it (see [`cauchy_loss`]),
/// else `None` and a first pass forms it.
fn median_abs_residual(
    set: &dyn SampleSet,
    spread: &Spread,
    w: &Mat3,
    v: Vec3,
    squares: Option<f32>,
) -> f32 {
    const BINS: usize = 32;
    let n = set.count();
    let abs_residual =
        |i: usize| abs_for_median(residual(w, v, spread.normalise(set.sample(i)), None));
    let sum = squares.unwrap_or_else(|| {
        let mut sum = 0.0f32;
        for i in 0..n {
            let r = abs_residual(i);
            sum += r * r;
        }
        sum
    });
    let mut lo = 0.0f32;
    let mut hi = crate::fpu::sqrt(2.0 * sum / n.max(1) as f32);
    if !hi.is_finite() {
        return f32::INFINITY;
    }
    let half = n.div_ceil(2);
    for _ in 0..3 {
        let width = (hi - lo) / BINS as f32;
        if !(width > 0.0) {
            break;
        }
        let mut below = 0usize;
        let mut counts = [0u32; BINS];
        for i in 0..n {
            let r = abs_residual(i);
            if r < lo {
                below += 1;
            } else if r < hi {
                counts[(((r - lo) / width) as usize).min(BINS - 1)] += 1;
            }
        }
        let mut k = BINS - 1;
        for (bin, &c) in counts.iter().enumerate() {
            below += c as usize;
            if below >= half {
                k = bin;
                break;
            }
        }
        lo += width * k as f32;
        hi = lo + width;
    }
    hi
}

/// Robust residual scale σ = 1.4826 · median |r| (normalised units); `squares` as for
/// [`median_abs_residual`], at `p`.
fn robust_sigma(set: &dyn SampleSet, spread: &Spread, p: &Params, squares: Option<f32>) -> f32 {
    1.4826 * median_abs_residual(set, spread, &p.matrix(), p.v, squares)
}

/// Residual of one raw sample on a normalised ellipsoid (see [`residual`]), normalised units;
/// `None` if the ellipsoid is degenerate or the sample at its centre.
pub(crate) fn sample_residual(
    e: &Ellipsoid,
    shape: Shape,
    spread: &Spread,
    m: Vec3,
) -> Option<f32> {
    let w = mat_from_na(&e.w);
    mean_radius(&w, shape)?;
    residual(&w, vec_from_na(&e.centre), spread.normalise(m), None)
}

/// The prior's residuals (see [`PRIOR_PER_SAMPLE`]) and their Jacobian rows in the full
/// parameter slots; none for the planar shape, whose z entries are pinned.
fn prior(p: &Params, shape: Shape) -> ([f32; 6], [[f32; 9]; 6]) {
    let mut r = [0.0f32; 6];
    let mut j = [[0.0f32; 9]; 6];
    if shape == Shape::Planar {
        return (r, j);
    }
    let mean = (p.w[0] + p.w[1] + p.w[2]) / 3.0;
    for i in 0..3 {
        r[i] = p.w[i] - mean;
        for k in 0..3 {
            j[i][3 + k] = if i == k { 2.0 / 3.0 } else { -1.0 / 3.0 };
        }
    }
    for i in 3..6 {
        // Off-diagonal entries appear twice in the Frobenius norm.
        r[i] = core::f32::consts::SQRT_2 * p.w[i];
        j[i][3 + i] = core::f32::consts::SQRT_2;
    }
    (r, j)
}

/// The Cauchy loss at `p` with scale `c`, and the sum of squares [`median_abs_residual`]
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

/// The robust loss of ellipsoid `e` with Cauchy scale `c` (to compare starting points).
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

/// The slots `0..span` that hold every parameter `shape` uses (see [`project`]).
fn span(shape: Shape) -> usize {
    match shape {
        Shape::HardIron => 4,
        Shape::AxisAligned => 6,
        Shape::Planar => 7,
        Shape::Full => 9,
    }
}

/// Adds the prior's rows (see [`prior`]) at `p`, with weight `weight` each, to the normal
/// equations over the slots `0..span(shape)`: out of line with a rolled loop (the same
/// arithmetic as [`accumulate_span`]; its six rows unrolled per shape were 24 call sites,
/// and unrolled per shape as well it was 2.4 KB more on a Cortex-M4F).
#[inline(never)]
fn accumulate_prior(
    h: &mut [[f32; 9]; 9],
    g: &mut [f32; 9],
    p: &Params,
    shape: Shape,
    weight: f32,
) {
    let span = span(shape).min(9);
    let (pr, pj) = prior(p, shape);
    for (&r, j) in pr.iter().zip(pj.iter()) {
        let mut j = *j;
        project(shape, &mut j);
        for a in 0..span {
            let wa = weight * j[a];
            if wa == 0.0 {
                continue;
            }
            g[a] += wa * r;
            for b in a..span {
                h[a][b] += wa * j[b];
            }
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

/// Solves `A x = b` in place for the symmetric positive definite leading `n`×`n` block of `a`
/// (its lower triangle is read and overwritten by the Cholesky factor), `None` if it is not
/// positive definite. Out of line with a run-time size (the shape's parameter count): one
/// small copy instead of nalgebra's `Cholesky` on the 9×9 system with unit rows for the unused
/// slots. `slots[k]` is the slot (0..9) of row `k`; the arithmetic is nalgebra's to the bit:
/// the same left-looking factorisation and substitutions (the unused slots only added exact
/// zeros), and the first row's back-substitution dot product in its eight partial sums over
/// slots 1–8.
// Indices, not iterators: the factor is read by rows and by columns.
#[allow(clippy::needless_range_loop)]
#[inline(never)]
fn cholesky_solve(
    a: &mut [[f32; 9]; 9],
    b: &mut [f32; 9],
    slots: &[usize; 9],
    n: usize,
) -> Option<()> {
    let n = n.min(9);
    for j in 0..n {
        for k in 0..j {
            let f = a[j][k];
            for i in j..n {
                a[i][j] -= f * a[i][k];
            }
        }
        let d = a[j][j];
        if !(d > 0.0) {
            return None;
        }
        let d = crate::fpu::sqrt(d);
        a[j][j] = d;
        for i in j + 1..n {
            a[i][j] /= d;
        }
    }
    // L y = b, then Lᵀ x = y.
    for i in 0..n {
        let c = b[i] / a[i][i];
        b[i] = c;
        for r in i + 1..n {
            b[r] -= c * a[r][i];
        }
    }
    for i in (0..n).rev() {
        let mut dot = 0.0f32;
        if slots[i] == 0 {
            let mut partial = [0.0f32; 8];
            for r in i + 1..n {
                if let Some(p) = partial.get_mut(slots[r].wrapping_sub(1)) {
                    *p = a[r][i] * b[r];
                }
            }
            for k in 0..4 {
                dot += partial[k] + partial[k + 4];
            }
        } else {
            for r in i + 1..n {
                dot += a[r][i] * b[r];
            }
        }
        b[i] = (b[i] - dot) / a[i][i];
    }
    Some(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_differences() {
        let p = Params {
            v: Vec3::new(0.1, -0.2, 0.05),
            w: [1.1, 0.9, 1.05, 0.08, -0.05, 0.03],
        };
        let x = Vec3::new(0.7, 0.5, -0.6);
        let mut j = [0.0f32; 9];
        let r0 = residual(&p.matrix(), p.v, x, Some(&mut j)).unwrap();
        let h = 1e-3f32;
        for k in 0..9 {
            let mut delta = [0.0f32; 9];
            delta[k] = h;
            let plus = p.step(Shape::Full, &delta);
            let minus = p.step(Shape::Full, &delta.map(|d| -d));
            let rp = residual(&plus.matrix(), plus.v, x, None).unwrap();
            let rm = residual(&minus.matrix(), minus.v, x, None).unwrap();
            let numeric = (rp - rm) / (2.0 * h);
            assert!(
                (numeric - j[k]).abs() < 2e-3,
                "slot {k}: {numeric} vs {} (r {r0})",
                j[k]
            );
        }
    }
}
