//! The robust residual scale σ = 1.4826 · median |rᵢ|, by histogram passes without a buffer.
use super::geometry::{residual, Params};
use crate::calibration::samples::{SampleSet, Spread};
use glam::{Mat3, Vec3};

/// A sample's `|r|` for the median (infinite for a sample at the centre), `r` its residual.
pub(super) fn abs_for_median(r: Option<f32>) -> f32 {
    r.map_or(f32::INFINITY, libm::fabsf)
}

/// Median of `|rᵢ|` without a buffer: by Markov's inequality it lies below `√2 · RMS`; three
/// passes of a 32-bin histogram then narrow it to 3e-5 of that bound. `squares` is
/// `Σ abs_for_median(rᵢ)²` at `(w, v)` if a loss pass has just formed it (see [`super::cauchy_loss`]),
/// else `None` and a first pass forms it.
pub(super) fn median_abs_residual(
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
pub(super) fn robust_sigma(
    set: &dyn SampleSet,
    spread: &Spread,
    p: &Params,
    squares: Option<f32>,
) -> f32 {
    1.4826 * median_abs_residual(set, spread, &p.matrix(), p.v, squares)
}
