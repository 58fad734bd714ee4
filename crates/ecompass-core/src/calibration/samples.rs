//! Sample sets and their spread: what every fit checks before it starts.
//!
//! All fits work on centred and scaled samples `x = (m − centroid) / scale`, with `scale` the RMS
//! distance from the centroid, so that the entries of the normal equations are of order one and
//! f32 keeps about seven significant digits for them (in raw µT with a 60 µT offset, the
//! 10-coefficient normal matrix spans some 10 orders of magnitude and f32 fails).
use super::convert::vec_to_na;
use super::eigen::eigen3;
use super::CalibrationError;
use glam::Vec3;
use nalgebra::Matrix3;

/// Random access to a set of samples without owning them (a slice, or the streaming store).
/// The fits take it as `&dyn SampleSet`: one copy of each fit for every kind of set (the
/// streaming store and its in-plane view were two copies of the refinement, 4 KB more on a
/// Cortex-M4F); a sample read costs an indirect call.
pub(crate) trait SampleSet {
    /// Number of samples.
    fn count(&self) -> usize;
    /// Sample `i`, `i < count()`. In the C calling convention: on hard-float ARM it returns
    /// the three components in FPU registers, where Rust's returns a 12-byte struct through
    /// memory (three stores and three loads per read, the fits' most frequent call).
    extern "C" fn sample(&self, i: usize) -> Vec3;
}

impl SampleSet for &[Vec3] {
    fn count(&self) -> usize {
        self.len()
    }
    extern "C" fn sample(&self, i: usize) -> Vec3 {
        self[i]
    }
}

/// The samples in the coordinates of a turn plane (`plane`'s columns: two in-plane unit
/// vectors and the normal), with the normal component dropped, for the planar fit.
pub(crate) struct InPlane<'a> {
    pub set: &'a dyn SampleSet,
    pub plane: glam::Mat3,
}

impl SampleSet for InPlane<'_> {
    fn count(&self) -> usize {
        self.set.count()
    }
    extern "C" fn sample(&self, i: usize) -> Vec3 {
        let m = self.set.sample(i);
        let p = self.plane.transpose() * m;
        Vec3::new(p.x, p.y, 0.0)
    }
}

/// Centroid, scale and principal spreads of a sample set.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Spread {
    /// Mean of the samples.
    pub centroid: Vec3,
    /// RMS distance of the samples from the centroid (> 0).
    pub scale: f32,
    /// Principal standard deviations, largest first.
    pub principal: [f32; 3],
    /// The principal directions in the same order (unit vectors); the last is the normal of
    /// the plane the samples lie nearest to.
    pub axes: [Vec3; 3],
}

impl Spread {
    /// Smallest over largest principal standard deviation, 0..1.
    pub fn thickness(&self) -> f32 {
        self.principal[2] / self.principal[0]
    }

    /// Sample `m` centred and scaled.
    pub fn normalise(&self, m: Vec3) -> Vec3 {
        (m - self.centroid) / self.scale
    }
}

/// `v.normalize_or_zero()`, out of line: one copy for the three axes (0.2 KB on a Cortex-M4F),
/// in the C calling convention (`v` in FPU registers on hard-float ARM).
#[inline(never)]
extern "C" fn unit_or_zero(v: Vec3) -> Vec3 {
    v.normalize_or_zero()
}

/// Relative spread below which samples count as identical or collinear.
const DEGENERATE: f32 = 1e-4;

/// Checks the samples for finiteness and computes their [`Spread`]; rejects point-like and
/// collinear sets.
pub(crate) fn spread(set: &dyn SampleSet) -> Result<Spread, CalibrationError> {
    let n = set.count();
    if n == 0 {
        return Err(CalibrationError::TooFewSamples { needed: 1, got: 0 });
    }
    let mut sum = Vec3::ZERO;
    for i in 0..n {
        let m = set.sample(i);
        if !m.is_finite() {
            return Err(CalibrationError::NonFiniteInput { index: i });
        }
        sum += m;
    }
    // Two passes (mean first) so that a large common offset does not cancel digits.
    let centroid = sum / n as f32;
    let mut cov = Matrix3::<f32>::zeros();
    for i in 0..n {
        let d = vec_to_na(set.sample(i) - centroid);
        cov += d * d.transpose();
    }
    cov /= n as f32;
    let trace = cov.trace();
    let magnitude = centroid.length().max(1.0);
    if !(crate::fpu::sqrt(trace) > DEGENERATE * magnitude) {
        return Err(CalibrationError::Degenerate { dimensions: 0 });
    }
    // Samples so large that their squares overflow f32 (|m| > 1e19 µT) cannot be calibrated.
    let eigen = eigen3(&cov).ok_or(CalibrationError::Singular)?;
    // Largest first, by a stable insertion sort on the three (eigenvalue, vector) pairs: what
    // `sort_unstable_by` did on their indices (an insertion sort at this length), without the
    // generic sort and `array::map` instances it linked (0.8 KB on a Cortex-M4F).
    let column = |k: usize| {
        let c = eigen.eigenvectors.column(k);
        Vec3::new(c[0], c[1], c[2])
    };
    let values = eigen.eigenvalues;
    let mut sorted = [
        (values[0], column(0)),
        (values[1], column(1)),
        (values[2], column(2)),
    ];
    let before = |a: &(f32, Vec3), b: &(f32, Vec3)| a.0.total_cmp(&b.0).is_gt();
    if before(&sorted[1], &sorted[0]) {
        sorted.swap(0, 1);
    }
    if before(&sorted[2], &sorted[1]) {
        sorted.swap(1, 2);
        if before(&sorted[1], &sorted[0]) {
            sorted.swap(0, 1);
        }
    }
    let [(v0, a0), (v1, a1), (v2, a2)] = sorted;
    let deviation = |v: f32| crate::fpu::sqrt(v.max(0.0));
    let ev = [deviation(v0), deviation(v1), deviation(v2)];
    if ev[1] < DEGENERATE * ev[0] * 10.0 {
        return Err(CalibrationError::Degenerate { dimensions: 1 });
    }
    let axes = [unit_or_zero(a0), unit_or_zero(a1), unit_or_zero(a2)];
    Ok(Spread {
        centroid,
        scale: crate::fpu::sqrt(trace),
        principal: ev,
        axes,
    })
}
