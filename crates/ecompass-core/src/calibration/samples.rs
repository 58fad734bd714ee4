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
    let mut order = [0usize, 1, 2];
    order.sort_unstable_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let ev = order.map(|k| crate::fpu::sqrt(eigen.eigenvalues[k].max(0.0)));
    if ev[1] < DEGENERATE * ev[0] * 10.0 {
        return Err(CalibrationError::Degenerate { dimensions: 1 });
    }
    let axes = order.map(|k| {
        let c = eigen.eigenvectors.column(k);
        Vec3::new(c[0], c[1], c[2]).normalize_or_zero()
    });
    Ok(Spread {
        centroid,
        scale: crate::fpu::sqrt(trace),
        principal: ev,
        axes,
    })
}
