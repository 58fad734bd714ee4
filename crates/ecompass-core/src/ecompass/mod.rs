//! The eCompass estimator: orientation from a calibrated accelerometer and magnetometer alone
//! (no gyroscope), with an honest heading σ and disturbance flags.
//!
//! # The model
//!
//! One small error-state Kalman filter (`attitude.rs`) estimates the
//! orientation `q` and the angular rate `ω`, both in the earth frame: each sample `q` turns by
//! `ω·dt`, and `ω` is either nearly constant (at rest) or a Gauss–Markov process of a few
//! tenths of a second (moving). The vertical component of `ω` is the heading's rate (the
//! azimuth of the body's forward axis): tilting about a tilted axis turns the earth frame's up
//! too, and that part follows from the tilt rate and the forward axis's pitch (up to
//! [`Tuning::steep_pitch`]), so that a swaying device whose heading keeps still is modelled as
//! one. The error state is the small earth-frame rotation `δθ` between
//! the estimate and the truth and the rate error; the measurements are the sample's two
//! directions turned into the earth frame by the predicted `q`:
//!
//! * the unit specific force, whose east and north components read the tilt errors about north
//!   and east (`δθ × up`);
//! * the unit field, compared with the reference direction `(0, cos I, −sin I)` (north, up; `I`
//!   the dip): its component across the reference in the north–up plane reads the tilt about
//!   east, its east component `sin I·δθₙ + cos I·δθᵤ`, the heading together with the tilt about
//!   north.
//!
//! The measurement matrices are constant, and so the covariance splits exactly into an east
//! block `[θₑ, ωₑ]` (tilt only) and a north–up block `[θₙ, θᵤ, ωₙ, ωᵤ]` (tilt about north and
//! heading): a 2×2 and a 4×4 filter, updated one scalar at a time. Filtering the orientation
//! as a whole (rather than a heading composed with a separately filtered tilt) keeps the
//! heading right at large tilt, where the heading of a filtered x axis is ill-conditioned.
//!
//! The measurement variances (`measurement.rs`) follow the sensors' noise relative to the
//! vectors' lengths, plus what calibration and unmodelled accelerations always leave
//! ([`Tuning::linear_acceleration_allowance`], [`Tuning::field_direction_residual`]); while the
//! device accelerates, the mean of `(|a| − g)²` raises the accelerometer's variance (sideways
//! acceleration, which `|a|` does not show, is taken as [`Tuning::sideways_acceleration_ratio`]
//! times that power).
//!
//! Without a gyroscope no single process noise both smooths a compass at rest and follows a
//! turn. A manoeuvre detector (`motion.rs`) switches the horizontal axes (tilting) and the
//! vertical axis (turning) separately between the rest and the moving model, on the fading
//! mean of the normalised innovations and on the estimated rate (a turn rate counts only if it
//! keeps its sign, [`Tuning::turn_consistency`]: a rate that follows the heading's noise would
//! otherwise keep the turning model on); because it lags a motion's
//! start by a few samples, those samples are filtered again with the moving model
//! (`history.rs`). A turn rate on a device that is not accelerating is a steady turn (a
//! turntable, a vehicle): the vertical axis then keeps a constant-rate model, a little noisier
//! than at rest ([`Tuning::cruise_rate_noise`]), which follows it and still smooths; and a
//! turn the innovations reveal on such a device keeps its rate instead of letting it revert
//! towards zero as a hand's does.
//!
//! # Disturbances
//!
//! The reference |B| and dip are learned during [`Tuning::learning_time`] (or given, e.g. from
//! the World Magnetic Model), and so is their spread: the tolerance is a multiple of the spread
//! that the calibration actually leaves, learned robustly (samples beyond it do not widen it).
//! Beyond the tolerance the field is trusted less in proportion to the excess, never ignored
//! outright, so that a "held" heading cannot outlast a rotation the field still shows, and
//! it is trusted again as soon as it agrees; [`ECompassOutput::magnetic_disturbance`] is set
//! until the field has agreed for [`Tuning::recovery_time`]. The dip is measured against the
//! filter's own down and its tolerance includes that down's uncertainty, so a dip that swings
//! with an accelerating hand does not read as a magnet.
//!
//! A magnetometer slower than the accelerometer, read at the accelerometer's rate, returns its
//! last reading again; a bit-identical reading is taken as that and carries no field
//! information (the accelerometer alone corrects the attitude, and the disturbance logic does
//! not count it twice).
//!
//! A magnet that reaches a device at rest bends the heading before |B| or the dip leave their
//! tolerance; when they do, the orientation goes back to a rest anchor (`anchor.rs`) taken
//! [`Tuning::anchor_time`] to twice that before, if the accelerometer shows that the device
//! has not moved since.
//!
//! Limits (physics, not tuning): until the flag, and on a moving device, a bend is
//! indistinguishable from a turn without a gyroscope; a magnet fixed to the device is a change
//! of calibration; near pitch ±90° the heading of the x axis is undefined.
//!
//! ```
//! use ecompass_core::conventions::{EarthField, EulerAngles, Frame};
//! use ecompass_core::ecompass::{ECompass, ECompassSettings};
//!
//! let mut compass = ECompass::new(ECompassSettings::new(50.0, Frame::Ned));
//! // A device at rest, heading 120°, pitched up 10°.
//! let q = EulerAngles { roll: 0.0, pitch: 0.17, yaw: 120f32.to_radians() }.to_quat(Frame::Ned);
//! let acc = q.inverse() * Frame::Ned.gravity_specific_force();
//! let mag = q.inverse() * EarthField::default().vector(Frame::Ned);
//! let mut out = compass.update(acc, mag).unwrap();
//! for _ in 0..100 {
//!     out = compass.update(acc, mag).unwrap();
//! }
//! assert!((out.heading.to_degrees() - 120.0).abs() < 0.01);
//! assert!((out.pitch() - 0.17).abs() < 1e-4);
//! assert!(!out.magnetic_disturbance && !out.accelerating);
//! // Bad input is refused and changes nothing.
//! let before = compass.clone();
//! assert!(compass.update(acc, glam::Vec3::ZERO).is_err());
//! assert_eq!(compass, before);
//! ```
mod anchor;
mod attitude;
mod batch;
mod covariance;
mod disturbance;
mod filter;
mod history;
mod measurement;
mod motion;
mod output;
mod settings;

pub use batch::{FilterStage, FilteredSample, FinishStage};
pub use measurement::{BatchVector, MeasuredSample};
pub use output::ECompassOutput;
pub use settings::{
    Bound, ECompassSettings, Tuning, TuningError, TuningField, MAX_ONSET_SAMPLES, TUNING_FIELDS,
};

use crate::gating::MagneticReference;
use crate::tilt::SampleError;
use filter::{Coefficients, Filter};
use glam::{Quat, Vec3};
use measurement::Measurement;

/// The eCompass estimator. See the [module documentation](self) for the model.
///
/// The whole state is plain data (`Clone`, `PartialEq`): a rejected sample provably leaves it
/// unchanged, and a copy can be taken to try something.
#[derive(Clone, Debug, PartialEq)]
pub struct ECompass {
    settings: ECompassSettings,
    coefficients: Coefficients,
    /// The declination as a rotation about the vertical (ENU).
    declination_rotation: Quat,
    filter: Filter,
}

impl ECompass {
    /// A new estimator. It initialises itself from the first valid sample.
    ///
    /// Settings out of range are brought into range (a sample rate ≤ 0 or non-finite becomes
    /// 50 Hz, negative noises become their absolute values, a given reference that is not a
    /// field is ignored), so that construction cannot fail.
    pub fn new(settings: ECompassSettings) -> Self {
        let settings = settings.repaired();
        Self {
            settings,
            coefficients: Coefficients::new(&settings),
            declination_rotation: crate::sincos::quat_from_rotation_z(-settings.declination),
            filter: Filter::new(&settings),
        }
    }

    /// The settings in use (repaired as in [`ECompass::new`]).
    pub fn settings(&self) -> &ECompassSettings {
        &self.settings
    }

    /// The last estimate, `None` before the first valid sample.
    pub fn output(&self) -> Option<ECompassOutput> {
        let s = &self.settings;
        self.filter
            .last()
            .map(|f| f.output(s.frame, s.declination, self.declination_rotation))
    }

    /// The magnetic reference in use (`None` while still learning it).
    pub fn magnetic_reference(&self) -> Option<MagneticReference> {
        self.filter.disturbance().reference().map(|r| r.to_public())
    }

    /// Sets the magnetic reference (e.g. once the WMM field at the user's position is known);
    /// its tolerance is learned again. A reference that is not a field (non-positive strength,
    /// dip beyond ±90°) is ignored.
    pub fn set_magnetic_reference(&mut self, reference: MagneticReference) {
        if settings::is_field(&reference) {
            self.filter.disturbance_mut().set_reference(reference);
        }
    }

    /// Sets the declination (rad, positive east) added to the magnetic heading.
    /// A non-finite value is ignored.
    pub fn set_declination(&mut self, declination: f32) {
        if declination.is_finite() {
            self.settings.declination = declination;
            self.declination_rotation = crate::sincos::quat_from_rotation_z(-declination);
        }
    }

    /// Starts again from the next sample (keeps the settings and a given magnetic reference).
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// Processes one pair of calibrated samples: `acc` specific force (m/s²) and `mag` field
    /// (µT), both in the body frame of the settings' frame.
    ///
    /// # Errors
    /// A non-finite, zero-length or absurdly large vector, or a field parallel to gravity
    /// ([`SampleError`]). The estimator's state is then exactly as before the call.
    pub fn update(&mut self, acc: Vec3, mag: Vec3) -> Result<ECompassOutput, SampleError> {
        let m = Measurement::new(self.settings.frame, acc, mag)?;
        let f = self.filter.step(&self.coefficients, &m)?;
        let s = &self.settings;
        Ok(f.output(s.frame, s.declination, self.declination_rotation))
    }
}
