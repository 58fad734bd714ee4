//! Why a sample was not used.

/// Why a sample was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FusionError {
    /// A gyroscope, accelerometer or magnetometer component is NaN or infinite. Nothing changed.
    NonFiniteInput,
    /// A reading is finite but beyond any physical range (|ω| > 10⁴ rad/s, |a| > 10⁵ m/s²,
    /// |m| > 10⁶ µT). Nothing changed.
    OutOfRange,
    /// The arithmetic of this sample did not stay finite; the sample was undone. Nothing changed.
    NumericalFailure,
    /// The settings fail [`FusionSettings::is_valid`](super::FusionSettings::is_valid) (a non-positive rate, a negative or
    /// non-finite noise, ...): the filter does nothing until built with valid ones.
    InvalidSettings,
    /// [`Fusion::update_batch`](super::Fusion::update_batch) got slices of different lengths. Nothing changed.
    LengthMismatch,
    /// The filter is not yet initialised and this accelerometer sample (near zero, free fall)
    /// cannot give the gravity direction. Nothing changed.
    CannotInitialise,
    /// [`latency::estimate_mag_delay`](super::latency::estimate_mag_delay) got a log too short for its window and lags, or one in
    /// which the device never turns (without rotation a latency cannot be seen).
    InsufficientMotion,
}

impl core::fmt::Display for FusionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FusionError::NonFiniteInput => {
                f.write_str("non-finite sensor sample (state unchanged)")
            }
            FusionError::OutOfRange => {
                f.write_str("sensor sample beyond any physical range (state unchanged)")
            }
            FusionError::NumericalFailure => {
                f.write_str("non-finite arithmetic, sample undone (state unchanged)")
            }
            FusionError::InsufficientMotion => f.write_str(
                "the log is too short or never turns: the magnetometer's latency cannot be measured",
            ),
            FusionError::InvalidSettings => f.write_str("invalid fusion settings"),
            FusionError::LengthMismatch => f.write_str("batch slices of different lengths"),
            FusionError::CannotInitialise => {
                f.write_str("accelerometer sample too small to initialise the orientation")
            }
        }
    }
}
