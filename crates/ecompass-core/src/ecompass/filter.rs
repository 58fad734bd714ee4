//! One sample through the estimator: the disturbance assessment, the attitude filter, the
//! manoeuvre detector and, at a detected onset, the re-filtering of the last samples. Each step
//! works on copies and commits only a finite result, so a rejected sample changes nothing.
use super::anchor::{AnchorCoefficients, RestAnchor, Stillness};
use super::attitude::{Attitude, FieldDirection, Sample, StepModel};
use super::disturbance::{Disturbance, DisturbanceCoefficients};
use super::history::History;
use super::measurement::{Measurement, NoiseModel};
use super::motion::{MotionCoefficients, MotionDetector};
use super::output::Filtered;
use super::settings::ECompassSettings;
use crate::conventions::Frame;
use crate::fastmath::max;
use crate::tilt::{tilt_compensated_orientation, SampleError, Sensor};

/// Every number the filter uses, derived once from the settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Coefficients {
    dt: f32,
    noise: NoiseModel,
    motion: MotionCoefficients,
    disturbance: DisturbanceCoefficients,
    anchor: AnchorCoefficients,
    /// rad²/s² added to a rate's variance at a detected onset.
    onset_rate_var: f32,
    /// Samples re-filtered at an onset (the current one included).
    onset_samples: usize,
    /// Initial variances: angle (rad²), horizontal and vertical rate (rad²/s²).
    initial: [f32; 3],
    /// `cos²` of [`Tuning::steep_pitch`](super::Tuning::steep_pitch), at least the smallest
    /// positive `f32` (see [`StepModel::level_floor`]).
    level_floor: f32,
}

impl Coefficients {
    pub fn new(s: &ECompassSettings) -> Self {
        let t = &s.tuning;
        Self {
            dt: 1.0 / s.sample_rate,
            noise: NoiseModel::new(s),
            motion: MotionCoefficients::new(s),
            disturbance: DisturbanceCoefficients::new(s),
            anchor: AnchorCoefficients::new(s),
            onset_rate_var: t.onset_rate * t.onset_rate,
            onset_samples: t.onset_samples,
            initial: [0.01, t.tilt_rate * t.tilt_rate, t.turn_rate * t.turn_rate],
            level_floor: {
                let cos = crate::sincos::cos(t.steep_pitch.min(core::f32::consts::FRAC_PI_2));
                max(cos * cos, f32::MIN_POSITIVE)
            },
        }
    }
}

/// The running part, from the first accepted sample on (the attitude is the history's).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Running {
    motion: MotionDetector,
    anchor: RestAnchor,
}

/// The estimator's state.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Filter {
    running: Option<Running>,
    disturbance: Disturbance,
    history: History,
}

impl Filter {
    pub fn new(settings: &ECompassSettings) -> Self {
        Self {
            running: None,
            disturbance: Disturbance::new(settings.magnetic_reference),
            history: History::empty(),
        }
    }

    /// The estimate after the last accepted sample (its attitude is the history's current
    /// one, its flags the disturbance state's), rebuilt when asked for rather than stored
    /// with every sample.
    pub fn last(&self) -> Option<Filtered> {
        let d = &self.disturbance;
        self.running
            .is_some()
            .then(|| Filtered::new(self.history.current(), d.is_disturbed(), d.accelerating))
    }

    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    pub fn disturbance_mut(&mut self) -> &mut Disturbance {
        &mut self.disturbance
    }

    /// Takes one validated sample. An error (only for values that validation cannot foresee,
    /// e.g. an ill-conditioned update) leaves the state as it was.
    #[inline]
    pub fn step(&mut self, c: &Coefficients, m: &Measurement) -> Result<Filtered, SampleError> {
        let not_finite = SampleError::NotFinite(Sensor::Magnetometer);
        let fresh = self.running.is_none();
        let running = match &mut self.running {
            Some(r) => r,
            none => {
                // The sample on its own (TRIAD), body FLU → ENU.
                let orientation = tilt_compensated_orientation(m.acc, m.mag, Frame::Enu)?;
                let [angle, horizontal, vertical] = c.initial;
                let start = Attitude::new(orientation, angle, horizontal, vertical);
                self.history.restart(start);
                none.insert(Running {
                    motion: MotionDetector::new(&c.motion),
                    anchor: RestAnchor::default(),
                })
            }
        };
        // The state changes in place (the attitude into the history's next entry, which is
        // scratch until committed); what a failure must restore is the detector and the
        // disturbance state.
        let (motion_before, disturbance_before) = (running.motion, self.disturbance);
        match advance(c, running, &mut self.disturbance, &mut self.history, m) {
            Some(out) => {
                self.history.commit();
                Ok(out)
            }
            None => {
                if fresh {
                    self.running = None;
                    self.history.clear();
                } else if let Some(r) = &mut self.running {
                    r.motion = motion_before;
                }
                self.disturbance = disturbance_before;
                Err(not_finite)
            }
        }
    }
}

/// [`Filter::step`] on the state in place, the sample and its attitude written into the
/// history's next entry; returns the output, or `None` if an update was ill-conditioned (the
/// caller restores the state).
#[inline]
fn advance(
    c: &Coefficients,
    running: &mut Running,
    disturbance: &mut Disturbance,
    history: &mut History,
    m: &Measurement,
) -> Option<Filtered> {
    disturbance.accelerate(&c.disturbance, m.acc_length);
    // A magnetometer slower than the accelerometer, read at the accelerometer's rate, returns
    // its last reading again (29 % of BROAD's samples): that is no new information about the
    // field, and counting it again would overweight a reading that is also older. Only a
    // bit-identical vector counts; independent noisy readings practically never are.
    let repeated = history
        .previous()
        .is_some_and(|previous| previous.sample.measurement.mag == m.mag);
    let was_disturbed = disturbance.is_disturbed();
    let (before, entry) = history.current_and_next()?;
    let sin_elevation = m.mag.dot(before.up_in_body());
    let assessment = disturbance.assess(
        &c.disturbance,
        &c.noise,
        m,
        sin_elevation,
        before.tilt_variance(),
        repeated,
    );
    let reference = disturbance.current_reference()?;
    let field = FieldDirection {
        cos_elevation: reference.cos_elevation,
        sin_elevation: reference.sin_elevation,
    };
    let variances = c
        .noise
        .variances(m.mag_length, disturbance.acceleration_level);
    let stillness = Stillness {
        acc: m.acc,
        accelerating: disturbance.accelerating,
        field_agrees: assessment.field_extra == 0.0 && !assessment.disturbed,
    };
    let pinned = running
        .anchor
        .is_pinned(&c.anchor, &stillness, assessment.disturbed);
    let field_extra = if pinned {
        c.disturbance.most_disturbed_extra()
    } else {
        assessment.field_extra
    };
    let held = field_extra > 0.0;
    let model = StepModel {
        dt: c.dt,
        rates: running.motion.modes(held).models(&c.motion),
        field,
        // While the heading is held, no field corrects it, and the tilt rate (seen by the
        // accelerometer alone) is too noisy to turn it.
        level_floor: if held { f32::INFINITY } else { c.level_floor },
    };
    entry.sample = Sample {
        measurement: *m,
        variances,
        field_extra: if repeated { f32::INFINITY } else { field_extra },
    };
    let innovations = before.step_into(&mut entry.after, &model, &entry.sample)?;
    let onset = running.motion.update(
        &c.motion,
        &innovations,
        entry.after.rate,
        held,
        disturbance.accelerating,
    );
    let field_onset = assessment.disturbed && !was_disturbed;
    // A still device that a magnet reached goes back to its attitude from before the magnet.
    // (Nothing after a restore can fail, and the anchor changes only once nothing can.)
    let restored = field_onset
        && running
            .anchor
            .restore(&c.anchor, &stillness, &mut entry.after);
    if !restored && (onset.tilting || onset.turning || field_onset) {
        // At a detected change (a motion starting, or the field leaving its tolerance) the
        // last samples are filtered again as they should have been: the detectors lag.
        let earlier = c.onset_samples.saturating_sub(1);
        let mut refiltered = None;
        if let Some((before, entries)) = history.last(earlier).filter(|_| earlier > 0) {
            let mut attitude = *before;
            let widen = |on: bool| on.then_some(c.onset_rate_var);
            attitude.widen_rates(widen(onset.tilting), widen(onset.turning && !held));
            let model = StepModel {
                rates: running.motion.modes(held).models(&c.motion),
                ..model
            };
            for e in entries {
                // The field that bent the heading before it left the tolerance is trusted as
                // little as the one that did.
                let sample = Sample {
                    field_extra: max(e.sample.field_extra, field_extra),
                    ..e.sample
                };
                attitude.step(&model, &sample)?;
            }
            attitude.step(&model, &history.peek_next().sample)?;
            refiltered = Some(attitude);
        }
        if let Some(attitude) = refiltered {
            history.next_entry().after = attitude;
        }
    }
    let after = &history.next_entry().after;
    if !restored {
        running.anchor.observe(&c.anchor, after, stillness, pinned);
    }
    Some(Filtered::new(
        after,
        disturbance.is_disturbed(),
        disturbance.accelerating,
    ))
}
