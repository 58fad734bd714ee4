//! The filter both kinds share: [`Filter`] is the state, the checks, the first sample's
//! initialisation and the undo of a sample that breaks the state (the shell of
//! [`models`](super::models)); a [`Kernel`] is the one thing that differs, how the estimate is
//! predicted and corrected ([`Ekf`](super::Ekf): linearised, closed form; [`Ukf`](super::Ukf):
//! sigma points).
use super::models::{Covariance, FilterState};
use super::{Estimate, Fusion, FusionError, FusionSettings};
use core::marker::PhantomData;
use glam::{Quat, Vec3};

mod sealed {
    pub trait Sealed {}
}

/// How one kind of filter predicts and corrects (implemented by [`EkfKernel`](super::ekf::EkfKernel)
/// and [`UkfKernel`](super::ukf::UkfKernel) only).
pub trait Kernel: sealed::Sealed + Clone + core::fmt::Debug + PartialEq {
    /// Propagates the state over one gyro sample; returns the body rotation of the sample.
    #[doc(hidden)]
    fn predict(state: &mut FilterState, gyr: Vec3) -> Quat;
    /// Applies the sample's measurements (as the shared policy plans them).
    #[doc(hidden)]
    fn correct(state: &mut FilterState, increment: Quat, gyr: Vec3, acc: Vec3, mag: Option<Vec3>);
}

pub(crate) use sealed::Sealed;

/// A gyro-aided orientation filter with kernel `K`: use [`Ekf`](super::Ekf) or
/// [`Ukf`](super::Ukf).
#[derive(Clone, Debug, PartialEq)]
pub struct Filter<K: Kernel> {
    state: FilterState,
    kernel: PhantomData<K>,
}

impl<K: Kernel> Filter<K> {
    /// A filter that initialises itself from its first sample.
    pub fn new(settings: FusionSettings) -> Self {
        Self {
            state: FilterState::new(settings),
            kernel: PhantomData,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &FusionSettings {
        &self.state.settings
    }

    /// Forgets everything: the next sample initialises the filter again.
    pub fn reset(&mut self) {
        *self = Self::new(self.state.settings);
    }

    /// Whether the filter has been initialised.
    pub fn is_initialised(&self) -> bool {
        self.state.initialised
    }

    /// Fuses one sample: gyroscope (rad/s), accelerometer (m/s², specific force) and, for 9-D,
    /// magnetometer (µT, calibrated), all in the body frame of the settings' frame.
    ///
    /// A non-finite component returns [`FusionError::NonFiniteInput`], an absurd one
    /// [`FusionError::OutOfRange`]; either leaves the state exactly as it was.
    pub fn update(
        &mut self,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Result<Estimate, FusionError> {
        if let Some(estimate) = self.state.begin(gyr, acc, mag)? {
            return Ok(estimate);
        }
        let backup = self.state.backup();
        let increment = K::predict(&mut self.state, gyr);
        K::correct(&mut self.state, increment, gyr, acc, mag);
        self.state.finish(backup)
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        self.state.estimate()
    }

    /// The current orientation (body → earth).
    pub fn quaternion(&self) -> Quat {
        self.state.q
    }

    /// The error covariance `[δθ (rad, earth frame), δb (rad/s)]`.
    pub fn covariance(&self) -> &Covariance {
        &self.state.cov
    }
}

impl<K: Kernel> Fusion for Filter<K> {
    fn update(&mut self, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) -> Result<Estimate, FusionError> {
        Filter::update(self, gyr, acc, mag)
    }
    fn quaternion(&self) -> Quat {
        Filter::quaternion(self)
    }
}
