//! The filter shell both filters share: state, checks, initialisation, undo, process noise.
use super::*;

/// Whether a state is finite (the last line of defence: a sample that breaks it is undone).
pub(crate) fn state_finite(q: Quat, bias: Vec3, cov: &Covariance) -> bool {
    // A NaN or infinity anywhere makes the sum non-finite (the range check on the inputs keeps
    // finite entries far from overflow): additions instead of 36 tests, on 4-lane vectors in a
    // tree (9 columns of 4, not a chain of 36 dependent additions).
    let c = cov.as_slice();
    let v = |i: usize| Vec4::from_slice(&c[4 * i..]);
    let sum = ((v(0) + v(1)) + (v(2) + v(3))) + ((v(4) + v(5)) + (v(6) + v(7))) + v(8);
    q.is_finite() && bias.is_finite() && sum.is_finite()
}

/// What both filters carry, and the part of their `update` around their own predict and
/// correct: the checks, the first sample's initialisation, the re-initialisation after a lost
/// attitude, and the undo of a sample that breaks the state.
#[derive(Clone, Debug, PartialEq)]
#[doc(hidden)]
pub struct FilterState {
    pub(crate) settings: FusionSettings,
    pub(crate) q: Quat,
    pub(crate) bias: Vec3,
    pub(crate) cov: Covariance,
    pub(crate) policy: Policy,
    /// The per-sample constants of `settings`.
    pub(crate) constants: SampleConstants,
    pub(crate) initialised: bool,
    /// `settings.is_valid()`, checked once.
    pub(crate) valid: bool,
}

/// What a fused sample may change, kept until [`FilterState::finish`] knows it is finite.
pub(crate) struct Backup(Quat, Vec3, Covariance, Policy);

impl FilterState {
    /// A filter that initialises itself from its first sample.
    pub(crate) fn new(settings: FusionSettings) -> Self {
        Self {
            settings,
            q: Quat::IDENTITY,
            bias: Vec3::ZERO,
            cov: initial_covariance(&settings, true),
            policy: Policy::new(&settings),
            constants: SampleConstants::new(&settings),
            initialised: false,
            valid: settings.is_valid(),
        }
    }

    /// Before the filter's predict and correct: `Ok(Some(estimate))` when the sample is used up
    /// here (the first valid sample initialises the filter; after a lost attitude the next
    /// still sample re-initialises it), `Ok(None)` when the filter fuses it, an error (state
    /// unchanged) for a sample that is refused.
    ///
    /// Out of line: one copy for both kernels (the call costs a few instructions per sample).
    #[inline(never)]
    pub(crate) fn begin(
        &mut self,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Result<Option<Estimate>, FusionError> {
        if !self.valid {
            return Err(FusionError::InvalidSettings);
        }
        check_sample(gyr, acc, mag)?;
        if !self.initialised {
            let q = initial_orientation(acc, mag, self.settings.frame)
                .ok_or(FusionError::CannotInitialise)?;
            self.q = q;
            self.bias = Vec3::ZERO;
            self.cov = initial_covariance(&self.settings, mag.is_some());
            self.policy.initialise(&self.settings, acc, mag);
            self.initialised = true;
        } else if self.policy.needs_reinitialisation(acc) {
            reinitialise(
                &self.settings,
                &mut self.policy,
                &mut self.q,
                &mut self.cov,
                acc,
                mag,
            );
        } else {
            return Ok(None);
        }
        // One estimate for both ways of starting (inlined, it was one copy each).
        Ok(Some(self.estimate()))
    }

    /// This sample's measurement plan ([`Policy::plan`]) from the state, `increment` being the
    /// gyro rotation the filter predicted.
    ///
    /// Out of line on the M4F: one copy for both kernels (with [`Policy::plan`] inlined into
    /// it there).
    #[cfg_attr(
        not(any(target_feature = "sse2", target_feature = "neon")),
        inline(never)
    )]
    pub(crate) fn plan(
        &mut self,
        increment: Quat,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Plan {
        let tilt_variance = 0.5 * (self.cov[(0, 0)] + self.cov[(1, 1)]);
        let bias_variance = self.cov[(3, 3)].max(self.cov[(4, 4)]).max(self.cov[(5, 5)]);
        self.policy.plan(
            &self.settings,
            &self.constants,
            self.q,
            self.bias,
            tilt_variance,
            bias_variance,
            increment,
            gyr,
            acc,
            mag,
        )
    }

    /// What the filter's predict and correct may change (not the settings).
    #[inline(always)]
    pub(crate) fn backup(&self) -> Backup {
        Backup(self.q, self.bias, self.cov, self.policy.clone())
    }

    /// After the filter's predict and correct: the estimate, or, if the sample broke the state
    /// (the last line of defence), the state as it was and [`FusionError::NumericalFailure`].
    #[inline(always)]
    pub(crate) fn finish(&mut self, backup: Backup) -> Result<Estimate, FusionError> {
        if !state_finite(self.q, self.bias, &self.cov) {
            Backup(self.q, self.bias, self.cov, self.policy) = backup;
            return Err(FusionError::NumericalFailure);
        }
        Ok(self.estimate())
    }

    /// The public estimate from the state.
    pub(crate) fn estimate(&self) -> Estimate {
        estimate(
            &self.settings,
            self.q,
            self.bias,
            &self.cov,
            self.policy.flags,
        )
    }
}

/// The covariance right after initialisation.
pub(crate) fn initial_covariance(settings: &FusionSettings, with_mag: bool) -> Covariance {
    let tilt = settings.initial_tilt_sigma * settings.initial_tilt_sigma;
    // Without a magnetometer the heading is arbitrary: say so (1 rad), rather than pretend.
    let heading = if with_mag {
        settings.initial_heading_sigma * settings.initial_heading_sigma
    } else {
        1.0
    };
    let bias = settings.gyro_bias_sigma * settings.gyro_bias_sigma;
    Covariance::from_diagonal(&Vector6::new(tilt, tilt, heading, bias, bias, bias))
}

/// Attitude and bias process noise variances over one sample for body rate `omega` (rad/s),
/// from the constants computed once: per earth axis of the attitude error (rad²; roll and pitch
/// with [`FusionSettings::turn_tilt_error`] on top) and per bias component ((rad/s)²).
pub(crate) fn process_noise_with(
    settings: &FusionSettings,
    k: &SampleConstants,
    omega: Vec3,
) -> (Vec3, f32) {
    // The scale error is not white: a rate error that persists for the correlation time τ has
    // the weight of a white rate noise of density² `(k·|ω|)²·2τ`.
    let rate = crate::fastmath::length(omega);
    let scale = settings.gyro_scale_error * rate;
    let heading = (k.gyro_noise2 + scale * scale * k.correlation * k.dt) * k.dt;
    let tilt_rate = (settings.turn_tilt_error * rate).min(settings.turn_tilt_error_max) * rate;
    let tilt = heading + tilt_rate * tilt_rate * k.correlation * k.dt * k.dt;
    (Vec3::new(tilt, tilt, heading), k.bias_process)
}

/// `2τ·f`: the factor by which the per-sample variance of a disturbance of correlation time τ is
/// inflated so that the samples within τ count as one measurement, not as `τ·f` independent ones.
pub(crate) fn correlation(settings: &FusionSettings) -> f32 {
    (2.0 * settings.disturbance_time * settings.sample_rate).max(1.0)
}

/// Starts a filter again from this sample after its attitude was lost (see
/// [`FusionSettings::shock_threshold`]): tilt from the accelerometer, heading from the
/// magnetometer if the gate accepted the last field, else the heading held so far. The gyro
/// bias, its covariance and the magnetic reference are kept; the attitude's covariance is as at
/// start-up, uncorrelated with the bias.
pub(crate) fn reinitialise(
    settings: &FusionSettings,
    policy: &mut Policy,
    q: &mut Quat,
    cov: &mut Covariance,
    acc: Vec3,
    mag: Option<Vec3>,
) {
    let frame = settings.frame;
    let field = mag.filter(|_| policy.field_accepted());
    let horizontal_reference = field.unwrap_or(q.inverse() * frame.north());
    if let Some(fresh) = initial_orientation(acc, Some(horizontal_reference), frame) {
        *q = fresh;
    }
    let mut fresh = initial_covariance(settings, field.is_some());
    for i in 3..6 {
        for j in 3..6 {
            fresh[(i, j)] = cov[(i, j)];
        }
    }
    *cov = fresh;
    policy.reinitialise(settings, field.is_some());
}

/// Keeps the covariance's diagonal positive (f32 round-off).
///
/// Out of line: called after every update of both kernels, one copy instead of one per update.
#[inline(never)]
pub(crate) fn condition(cov: &mut Covariance) {
    for i in 0..6 {
        let floor = if i < 3 { 1e-12 } else { 1e-16 };
        // One comparison for both cases: false for NaN as for a value at or below the floor.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(cov[(i, i)] > floor) {
            cov[(i, i)] = floor;
        }
    }
}
