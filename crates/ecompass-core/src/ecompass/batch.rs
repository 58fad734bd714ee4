//! Whole logs: [`ECompass::update_batch`] and its stages, for callers that run them on
//! threads of their own.
use super::measurement::{BatchVector, MeasuredSample};
use super::output::{ECompassOutput, Filtered};
use super::{ECompass, ECompassSettings};
use crate::tilt::SampleError;

/// One sample's result from [`FilterStage::filter_batch`], which [`FinishStage::finish_batch`]
/// completes, or why it was rejected.
#[derive(Clone, Copy, Debug)]
pub struct FilteredSample(pub(super) Result<Filtered, SampleError>);

impl FilteredSample {
    /// A placeholder to fill a buffer with (a rejected sample).
    pub const EMPTY: Self = Self(Err(SampleError::FieldAlongGravity));
}

/// Rows per block of [`ECompass::update_batch`] (the measured block stays in L1).
const BLOCK: usize = 32;

impl ECompass {
    /// [`ECompass::update`] on each pair `(acc[i], mag[i])` in turn, with each result written
    /// to `results[i]`: the same results and the same final state, bit for bit. Rows beyond
    /// the shortest of the three slices are left alone; returns the number of rows processed.
    /// The rows may be `Vec3`, `[f32; 3]` or `[f64; 3]` ([`BatchVector`]).
    ///
    /// ```
    /// use ecompass_core::conventions::{EarthField, Frame};
    /// use ecompass_core::ecompass::{ECompass, ECompassSettings};
    /// use ecompass_core::tilt::SampleError;
    ///
    /// let acc = vec![Frame::Ned.gravity_specific_force(); 100];
    /// let mut mag = vec![EarthField::default().vector(Frame::Ned); 100];
    /// mag[7] = glam::Vec3::ZERO; // rejected, as `update` would
    /// let mut one_by_one = ECompass::new(ECompassSettings::default());
    /// let mut batched = one_by_one.clone();
    /// let mut results = vec![Err(SampleError::FieldAlongGravity); 100];
    /// assert_eq!(batched.update_batch(&acc, &mag, &mut results), 100);
    /// for (i, (a, m)) in acc.iter().zip(&mag).enumerate() {
    ///     assert_eq!(one_by_one.update(*a, *m), results[i]);
    /// }
    /// assert!(results[7].is_err());
    /// assert_eq!(one_by_one, batched);
    /// ```
    pub fn update_batch<V: BatchVector>(
        &mut self,
        acc: &[V],
        mag: &[V],
        results: &mut [Result<ECompassOutput, SampleError>],
    ) -> usize {
        let n = acc.len().min(mag.len()).min(results.len());
        let mut measured = [MeasuredSample::EMPTY; BLOCK];
        let mut filtered = [FilteredSample::EMPTY; BLOCK];
        for ((acc, mag), results) in acc[..n]
            .chunks(BLOCK)
            .zip(mag[..n].chunks(BLOCK))
            .zip(results[..n].chunks_mut(BLOCK))
        {
            let k = acc.len();
            let (measured, filtered) = (&mut measured[..k], &mut filtered[..k]);
            self.settings.measure_batch(acc, mag, measured);
            let (mut filter, finish) = self.stages();
            filter.filter_batch(measured, filtered);
            finish.finish_batch(measured, filtered, results);
        }
        n
    }

    /// The estimator's stages after [`ECompassSettings::measure_batch`], for running
    /// [`ECompass::update_batch`] yourself, e.g. as a pipeline on two threads: the filter
    /// ([`FilterStage`]), which must see the samples in order, and the outputs' composition
    /// ([`FinishStage`]: the declination, the frame, σ), which needs nothing but the settings.
    /// Fed the same rows in the same order, they give `update`'s results and leave its state,
    /// bit for bit.
    ///
    /// ```
    /// use ecompass_core::conventions::{EarthField, Frame};
    /// use ecompass_core::ecompass::{ECompass, ECompassSettings, FilteredSample, MeasuredSample};
    /// use ecompass_core::tilt::SampleError;
    ///
    /// let acc = vec![Frame::Ned.gravity_specific_force(); 10];
    /// let mag = vec![EarthField::default().vector(Frame::Ned); 10];
    /// let mut compass = ECompass::new(ECompassSettings::default());
    /// let mut reference = compass.clone();
    /// let mut measured = vec![MeasuredSample::EMPTY; 10];
    /// let mut filtered = vec![FilteredSample::EMPTY; 10];
    /// let mut results = vec![Err(SampleError::FieldAlongGravity); 10];
    /// let (mut filter, finish) = compass.stages();
    /// filter.settings().measure_batch(&acc, &mag, &mut measured); // stage 1
    /// filter.filter_batch(&measured, &mut filtered); // stage 2 (one thread)
    /// finish.finish_batch(&measured, &filtered, &mut results); // stage 3 (another)
    /// for (i, (a, m)) in acc.iter().zip(&mag).enumerate() {
    ///     assert_eq!(reference.update(*a, *m), results[i]);
    /// }
    /// assert_eq!(compass, reference);
    /// ```
    pub fn stages(&mut self) -> (FilterStage<'_>, FinishStage<'_>) {
        (
            FilterStage {
                compass_settings: &self.settings,
                coefficients: &self.coefficients,
                filter: &mut self.filter,
            },
            FinishStage {
                settings: &self.settings,
                declination_rotation: self.declination_rotation,
            },
        )
    }
}

/// Stage 2 of a batch ([`ECompass::stages`]): the filter.
#[derive(Debug)]
pub struct FilterStage<'a> {
    compass_settings: &'a ECompassSettings,
    coefficients: &'a super::filter::Coefficients,
    filter: &'a mut super::filter::Filter,
}

impl FilterStage<'_> {
    /// The estimator's settings (for [`ECompassSettings::measure_batch`]).
    pub fn settings(&self) -> &ECompassSettings {
        self.compass_settings
    }

    /// Each sample measured by [`ECompassSettings::measure_batch`] through the filter in turn,
    /// its result into `filtered[i]` (a rejected sample changes nothing). Returns the number of
    /// samples processed (the shorter slice's length).
    pub fn filter_batch(
        &mut self,
        measured: &[MeasuredSample],
        filtered: &mut [FilteredSample],
    ) -> usize {
        let n = measured.len().min(filtered.len());
        for (m, f) in measured[..n].iter().zip(&mut filtered[..n]) {
            f.0 = m.0.and_then(|m| self.filter.step(self.coefficients, &m));
        }
        n
    }
}

/// Stage 3 of a batch ([`ECompass::stages`]): the outputs.
#[derive(Clone, Copy, Debug)]
pub struct FinishStage<'a> {
    settings: &'a ECompassSettings,
    declination_rotation: glam::Quat,
}

impl FinishStage<'_> {
    /// `results[i]` receives what [`ECompass::update`] returns for the sample of `measured[i]`
    /// and `filtered[i]` (the same rows in the same order). Returns the number of rows
    /// processed (the shortest slice's length).
    pub fn finish_batch(
        &self,
        measured: &[MeasuredSample],
        filtered: &[FilteredSample],
        results: &mut [Result<ECompassOutput, SampleError>],
    ) -> usize {
        let n = measured.len().min(filtered.len()).min(results.len());
        let s = self.settings;
        for ((r, m), f) in results[..n].iter_mut().zip(measured).zip(filtered) {
            *r = match (&m.0, &f.0) {
                (Err(e), _) | (_, Err(e)) => Err(*e),
                (Ok(_), Ok(f)) => Ok(f.output(s.frame, s.declination, self.declination_rotation)),
            };
        }
        n
    }
}
