//! The attitude filter: an error-state Kalman filter of the orientation and its rate in the
//! earth frame (ENU inside), measured by the accelerometer's and the magnetometer's directions.
//! See the [module documentation](super) for the model.
use super::covariance::{AxisModel, Covariance};
use super::measurement::{Measurement, Variances};
use crate::fastmath::{inv_sqrt, max, normalize};
use glam::{Quat, Vec3};

/// Rate model of the horizontal axes (tilting) and of the vertical axis (turning).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct RateModels {
    pub horizontal: AxisModel,
    pub vertical: AxisModel,
}

/// The direction of the reference field in the earth frame: `(0, cos, sin)` of its elevation
/// (negative where the field points down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct FieldDirection {
    pub cos_elevation: f32,
    pub sin_elevation: f32,
}

/// The innovations of one sample divided by their predicted σ (≈ N(0, 1) while the model fits).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Innovations {
    /// Tilt about east and north (accelerometer), and about east (the field's elevation).
    pub tilt: [f32; 3],
    /// Heading: the field's east component not explained by the tilt the accelerometer saw.
    pub heading: f32,
}

/// What a step takes besides the attitude and the sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct StepModel {
    /// Sample period, s.
    pub dt: f32,
    pub rates: RateModels,
    /// The reference field's direction.
    pub field: FieldDirection,
    /// The smallest squared horizontal length of the body's forward axis the heading's rate
    /// coupling divides by (> 0); infinite: no coupling.
    pub level_floor: f32,
}

/// One sample as the attitude filter takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Sample {
    pub measurement: Measurement,
    pub variances: Variances,
    /// rad² added to the field's variance for a suspect field; infinite: no field information
    /// in this sample.
    pub field_extra: f32,
}

/// Orientation (body FLU → ENU), earth-frame rate and the error covariance, which splits into
/// two independent blocks: the east axis `[θₑ, ωₑ]` and the north and up axes
/// `[θₙ, θᵤ, ωₙ, ωᵤ]` (the field, pointing north and down, couples only these two).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Attitude {
    pub orientation: Quat,
    /// rad/s, ENU.
    pub rate: Vec3,
    east: Covariance<2>,
    north_up: Covariance<4>,
}

/// `exp(v)` of a rotation vector to second order, as a quaternion of length `√(1 + |v|²/4)`
/// (`|v|` is one sample's rotation or correction, where the angle's error is below
/// `|v|³/12`): the product it multiplies is normalised once.
#[inline]
fn small_rotation(v: Vec3) -> Quat {
    let h = v * 0.5;
    Quat::from_xyzw(h.x, h.y, h.z, 1.0)
}

impl Attitude {
    /// All zero: a placeholder, not an attitude.
    pub const ZERO: Attitude = Attitude {
        orientation: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        rate: Vec3::ZERO,
        east: Covariance { p: [[0.0; 2]; 2] },
        north_up: Covariance { p: [[0.0; 4]; 4] },
    };

    /// At `orientation` with zero rate; angle variance `angle_var` (rad²) on each axis and rate
    /// variances `horizontal_rate_var`, `vertical_rate_var` (rad²/s²).
    pub fn new(
        orientation: Quat,
        angle_var: f32,
        horizontal_rate_var: f32,
        vertical_rate_var: f32,
    ) -> Self {
        Self {
            orientation,
            rate: Vec3::ZERO,
            east: Covariance::diagonal([angle_var, horizontal_rate_var]),
            north_up: Covariance::diagonal([
                angle_var,
                angle_var,
                horizontal_rate_var,
                vertical_rate_var,
            ]),
        }
    }

    /// Heading variance, rad².
    #[inline]
    pub fn heading_variance(&self) -> f32 {
        self.north_up.p[1][1]
    }

    /// Variance of the tilt, summed over both horizontal axes, rad².
    #[inline]
    pub fn tilt_variance(&self) -> f32 {
        self.east.p[0][0] + self.north_up.p[0][0]
    }

    /// The earth's up axis in body coordinates.
    #[inline]
    pub fn up_in_body(&self) -> Vec3 {
        self.orientation.inverse() * Vec3::Z
    }

    /// Adds `var` (rad²/s²) to the uncertainty of the horizontal and/or vertical rates.
    pub fn widen_rates(&mut self, horizontal: Option<f32>, vertical: Option<f32>) {
        if let Some(v) = horizontal {
            self.east.p[1][1] += v;
            self.north_up.p[2][2] += v;
        }
        if let Some(v) = vertical {
            self.north_up.p[3][3] += v;
        }
    }

    /// One sample from this attitude into `after`: predict over the sample period, then
    /// correct with the sample's gravity and field directions. Returns the normalised
    /// innovations, or `None` if an update was ill-conditioned (`after` is then as it was).
    // One copy for the sample and the re-filtering at an onset (inlined, each would be ~2 KB).
    #[inline(never)]
    pub fn step_into(
        &self,
        after: &mut Attitude,
        model: &StepModel,
        sample: &Sample,
    ) -> Option<Innovations> {
        // On a copy, so that the covariances stay in registers (through a reference they
        // cannot: the sample might alias it, for all the compiler knows).
        let mut a = *self;
        let innovations = a.step_local(model, sample)?;
        *after = a;
        Some(innovations)
    }

    /// [`Attitude::step_into`] in place.
    #[inline(never)]
    pub fn step(&mut self, model: &StepModel, sample: &Sample) -> Option<Innovations> {
        let before = *self;
        before.step_into(self, model, sample)
    }

    #[inline(always)]
    fn step_local(&mut self, model: &StepModel, sample: &Sample) -> Option<Innovations> {
        let (dt, models, field) = (model.dt, &model.rates, model.field);
        let (m, var, field_extra) = (&sample.measurement, sample.variances, sample.field_extra);
        let (h, v) = (models.horizontal, models.vertical);
        // The vertical rate is the heading's: the azimuth of the forward axis `x` keeps still
        // under a rate ω when ω's up component is x_z (ω·x_h)/|x_h|² — tilting about a tilted
        // axis turns the earth frame's up too (a walk's sway, a wobbling turntable). `x` is the
        // rotation's first column: `q * Vec3::X` would multiply by the zeros.
        let q = self.orientation;
        let x = Vec3::new(
            1.0 - 2.0 * (q.y * q.y + q.z * q.z),
            2.0 * (q.x * q.y + q.w * q.z),
            2.0 * (q.x * q.z - q.w * q.y),
        );
        let level_sq = max(x.x * x.x + x.y * x.y, model.level_floor);
        let sway_turn = x.z * (self.rate.x * x.x + self.rate.y * x.y) / level_sq;
        let rate = Vec3::new(self.rate.x, self.rate.y, self.rate.z + sway_turn);
        self.orientation = normalize(small_rotation(rate * dt) * self.orientation);
        self.rate *= Vec3::new(h.decay, h.decay, v.decay);
        self.east.predict(dt, &[h]);
        self.north_up.predict(dt, &[h, v]);

        // Predicted earth-frame directions: a small error δθ shows as δθ × (true direction).
        let acc = self.orientation * m.acc;
        let mag = self.orientation * m.mag;
        let (c, s) = (field.cos_elevation, field.sin_elevation);
        let mut east_x = [0.0; 2];
        let mut north_up_x = [0.0; 4];
        let r_acc = var.gravity;
        let s1 = self
            .east
            .update_component(&mut east_x, 0, -1.0, acc.y, r_acc)?;
        let s2 = self
            .north_up
            .update_component(&mut north_up_x, 0, 1.0, acc.x, r_acc)?;
        let r_mag = var.field + field_extra;
        // A field of infinite variance (a held reading, see `Filter::step`) tells nothing: the
        // accelerometer alone corrects the attitude, and no field innovation is evidence.
        let (elevation_innovation, heading_innovation) = if r_mag < f32::INFINITY {
            // The field's component perpendicular to it in the north–up plane reads the tilt
            // about east; its east component reads heading and tilt about north together.
            let elevation = -s * mag.y + c * mag.z;
            let elevation_residual = elevation - east_x[0];
            let s3 = self
                .east
                .update_component(&mut east_x, 0, 1.0, elevation, r_mag)?;
            let heading_residual = mag.x - (s * north_up_x[0] - c * north_up_x[1]);
            let heading_var =
                self.north_up
                    .update_pair(&mut north_up_x, (0, s), (1, -c), mag.x, r_mag)?;
            (
                elevation_residual * inv_sqrt(s3),
                heading_residual * inv_sqrt(heading_var),
            )
        } else {
            (0.0, 0.0)
        };

        let angle = Vec3::new(east_x[0], north_up_x[0], north_up_x[1]);
        self.orientation = normalize(small_rotation(-angle) * self.orientation);
        self.rate -= Vec3::new(east_x[1], north_up_x[2], north_up_x[3]);
        let innovations = Innovations {
            tilt: [
                acc.y * inv_sqrt(s1),
                acc.x * inv_sqrt(s2),
                elevation_innovation,
            ],
            heading: heading_innovation,
        };
        // One sum of everything the step produced is finite exactly when each value is (see
        // `Covariance::upper_sum`).
        let q = self.orientation;
        let [t0, t1, t2] = innovations.tilt;
        let sum = (q.x + q.y + q.z + q.w)
            + (self.rate.x + self.rate.y + self.rate.z)
            + self.east.upper_sum()
            + self.north_up.upper_sum()
            + (innovations.heading + t0 + t1 + t2);
        sum.is_finite().then_some(innovations)
    }
}
