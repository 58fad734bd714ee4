//! The process and measurement models and the policies both filters share, written once.
//!
//! Error state `δx = [δθ, δb]` (6): `q_true = exp(δθ) ⊗ q`, `b_true = b + δb`, `δθ` in the earth
//! frame. Every measurement is written as a **residual** `r(x)` of the state, with `r(x̂) ≈ δx_j`
//! for the error components `j` it observes (a one-hot measurement matrix, so the EKF updates are
//! scalar and closed-form):
//!
//! | measurement | residual | observes |
//! |---|---|---|
//! | accelerometer (gravity direction) | [`tilt_residual`]: the rotation that carries `R(q)·â` onto "up" | `δθ_x, δθ_y` |
//! | magnetometer (heading only) | [`heading_residual`]: the rotation about the vertical that carries the horizontal field onto magnetic north | `δθ_z` |
//! | rest (zero rate) | `ω − b` | `δb` |
//!
//! The UKF evaluates the same residuals at its sigma points. The policies (crate-internal, shared
//! by both filters) decide per sample which measurements are used and with what variance:
//! accelerometer trust from the filtered `|a|`, magnetometer gating by strength, dip and heading
//! innovation, rest detection.
//!
//! ```
//! use ecompass_core::conventions::{specific_force_at_rest, EarthField, EulerAngles, Frame};
//! use ecompass_core::fusion::models::{heading_residual, initial_orientation, tilt_residual};
//!
//! let frame = Frame::Enu;
//! let truth = EulerAngles { roll: 0.3, pitch: -0.2, yaw: 2.0 }.to_quat(frame);
//! let acc = specific_force_at_rest(truth, frame);
//! let mag = truth.inverse() * EarthField::default().vector(frame);
//! let q = initial_orientation(acc, Some(mag), frame).unwrap();
//! assert!(q.angle_between(truth) < 1e-3);
//! // At the truth both residuals vanish.
//! let [rx, ry] = tilt_residual(truth, acc, frame).unwrap();
//! assert!(rx.abs() < 1e-5 && ry.abs() < 1e-5);
//! assert!(heading_residual(truth, mag, frame, 0.0).unwrap().0.abs() < 1e-5);
//! ```
use super::{rest::RestDetector, Estimate, FusionError, FusionSettings};
use crate::conventions::{Frame, STANDARD_GRAVITY};
use crate::gating::{strength_and_dip, MagneticGate};
use glam::{Mat3, Quat, Vec3, Vec4};
use nalgebra::{Matrix6, Vector6};

/// Covariance of the 6-state error `[δθ (rad), δb (rad/s)]`.
pub type Covariance = Matrix6<f32>;

/// `exp` of a rotation vector (rad) as a unit quaternion.
pub fn exp(v: Vec3) -> Quat {
    let angle2 = v.length_squared();
    if angle2 < 0.04 {
        // |v| < 0.2 rad (every gyro step and correction): Taylor series of cos(|v|/2) and
        // sin(|v|/2)/|v|, exact to f32 precision there and far cheaper than sin/cos.
        let h2 = 0.25 * angle2;
        let c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 / 720.0));
        let s = 0.5 * (1.0 - h2 * (1.0 / 6.0 - h2 * (1.0 / 120.0 - h2 / 5040.0)));
        return Quat::from_xyzw(s * v.x, s * v.y, s * v.z, c).normalize();
    }
    let angle = libm::sqrtf(angle2);
    Quat::from_axis_angle(v / angle, angle)
}

/// `log` of a unit quaternion as a rotation vector (rad, angle in `[0, π]`). Uses `atan2`, not
/// `acos(w)`, which loses all precision for small angles in f32.
pub fn log(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = Vec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return 2.0 * v;
    }
    v * (2.0 * angle_per_sine(s, q.w))
}

/// `atan2(s, c) / s` for `s ≥ 0`: the angle of a rotation per unit of its (scaled) sine. For the
/// small angles of every correction and gyro step (`s < c/8`) a series of `atan(t)/t`, exact to
/// f32 rounding there (the first omitted term is `t¹⁰/11 < 1e-10`) and far cheaper than `atan2`.
pub(crate) fn angle_per_sine(s: f32, c: f32) -> f32 {
    if c > 0.0 && s < 0.125 * c {
        let t = s / c;
        let t2 = t * t;
        (1.0 - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 / 9.0)))) / c
    } else {
        libm::atan2f(s, c) / s
    }
}

/// `atan2(y, x)`, with the series of [`angle_per_sine`] for small angles (`|y| < x/8`).
pub(crate) fn small_atan2(y: f32, x: f32) -> f32 {
    if x > 0.0 && libm::fabsf(y) < 0.125 * x {
        let t = y / x;
        let t2 = t * t;
        t * (1.0 - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 / 9.0))))
    } else {
        libm::atan2f(y, x)
    }
}

/// Gyro integration over one sample: `q ⊗ exp(ω·dt)`, ω the bias-corrected body rate.
pub fn integrate(q: Quat, omega: Vec3, dt: f32) -> Quat {
    (q * exp(omega * dt)).normalize()
}

/// The body rotation over one sample, `exp(ω·dt)`, to be applied as `q ⊗ increment`.
pub fn increment(omega: Vec3, dt: f32) -> Quat {
    exp(omega * dt)
}

/// The orientation (body → earth in `frame`) from one accelerometer sample and, if given, one
/// magnetometer sample (magnetic north; heading 0 without one). `None` if `acc` is too small.
pub fn initial_orientation(acc: Vec3, mag: Option<Vec3>, frame: Frame) -> Option<Quat> {
    let up = acc.try_normalize()?;
    // A horizontal reference in the body: the field's horizontal part, or body x, or body y.
    let horizontal = |v: Vec3| (v - up * v.dot(up)).try_normalize();
    let north = mag
        .and_then(horizontal)
        .or_else(|| horizontal(Vec3::X))
        .or_else(|| horizontal(Vec3::Y))?;
    let east = north.cross(up);
    // Columns of the earth → body matrix are the earth axes in the body; transpose for body → earth.
    let earth_to_body = match frame {
        Frame::Ned => Mat3::from_cols(north, east, -up),
        Frame::Enu => Mat3::from_cols(east, north, up),
    };
    Some(Quat::from_mat3(&earth_to_body.transpose()).normalize())
}

/// The rotation vector (earth frame, horizontal) that carries the measured gravity direction
/// `R(q)·â` onto "up": `≈ (δθ_x, δθ_y)`. `None` if `acc` is zero.
pub fn tilt_residual(q: Quat, acc: Vec3, frame: Frame) -> Option<[f32; 2]> {
    let u = q * acc.try_normalize()?;
    let up = frame.up();
    let axis = u.cross(up);
    let s = axis.length();
    let c = u.dot(up);
    // The small-angle series needs no guard against s = 0; atan2(s, c)/s does.
    let scale = if s > 1e-9 || c > 0.0 {
        angle_per_sine(s, c)
    } else {
        1.0
    };
    Some([axis.x * scale, axis.y * scale])
}

/// The rotation about the earth z axis (rad) that carries the horizontal part of the measured
/// field `R(q)·m` onto magnetic north (`declination` east of true north): `≈ δθ_z`. Also returns
/// the horizontal field strength (µT). `None` if the field has no horizontal part.
pub fn heading_residual(q: Quat, mag: Vec3, frame: Frame, declination: f32) -> Option<(f32, f32)> {
    heading_residual_to(q, mag, frame, heading_reference(frame, declination))
}

/// Magnetic north as a unit vector `[cos φ, sin φ]` in the horizontal plane (angle `φ`
/// counter-clockwise about +z from north), for [`heading_residual_to`]: computed once per filter.
pub(crate) fn heading_reference(frame: Frame, declination: f32) -> [f32; 2] {
    // Declination is clockwise from above: about +z that is −D in ENU (z up), +D in NED.
    let phi_ref = -frame.up().z * declination;
    let (sin, cos) = libm::sincosf(phi_ref);
    [cos, sin]
}

/// [`heading_residual`] with magnetic north given as [`heading_reference`]: the angle from the
/// measured horizontal field to the reference, as `atan2` of their cross and dot products (no
/// absolute heading, no wrap; the small-angle series for the usual small residual).
pub(crate) fn heading_residual_to(
    q: Quat,
    mag: Vec3,
    frame: Frame,
    reference: [f32; 2],
) -> Option<(f32, f32)> {
    let m = q * mag;
    let north = frame.north();
    let left = Vec3::Z.cross(north); // 90° counter-clockwise about +z from north
    let (mn, ml) = (m.dot(north), m.dot(left));
    let horizontal = libm::sqrtf(mn * mn + ml * ml);
    if horizontal.is_nan() || horizontal <= 1e-6 * m.length() || horizontal <= 0.0 {
        return None;
    }
    // φ_ref − φ with (cos φ, sin φ) = (mn, ml)/|B_h|: sin and cos of the difference, times |B_h|.
    let [cr, sr] = reference;
    let sin = sr * mn - cr * ml;
    let cos = cr * mn + sr * ml;
    Some((small_atan2(sin, cos), horizontal))
}

/// The sensitivity of [`heading_residual`] to the horizontal attitude error `(δθ_x, δθ_y)`:
/// `r ≈ δθ_z + h_x·δθ_x + h_y·δθ_y` with `h = −B_z·B_h/|B_h|²`, `B = R(q)·m` the measured field in
/// the earth frame. A tilt error about magnetic north swings the field's vertical part into the
/// horizontal and turns the measured heading by `tan(dip)` times the tilt error (2.2× at a 66°
/// dip): the magnetometer's heading is not independent of the tilt, and a filter that treats it
/// as such mistakes tilt errors (and the gyro bias that causes them) for heading errors.
/// `None` if the field has no horizontal part.
pub fn heading_tilt_sensitivity(q: Quat, mag: Vec3) -> Option<[f32; 2]> {
    let m = q * mag;
    let h2 = m.x * m.x + m.y * m.y;
    if h2.is_nan() || h2 <= 1e-12 * m.length_squared() || h2 <= 0.0 {
        return None;
    }
    let f = -m.z / h2;
    Some([f * m.x, f * m.y])
}

/// Checks one sample: finite and within physical range (the limits keep every intermediate
/// product, e.g. `|a|²`, far from f32 overflow).
pub(crate) fn check_sample(gyr: Vec3, acc: Vec3, mag: Option<Vec3>) -> Result<(), FusionError> {
    let finite = gyr.is_finite() && acc.is_finite() && mag.is_none_or(|m| m.is_finite());
    if !finite {
        return Err(FusionError::NonFiniteInput);
    }
    let in_range = gyr.abs().max_element() <= 1e4
        && acc.abs().max_element() <= 1e5
        && mag.is_none_or(|m| m.abs().max_element() <= 1e6);
    if !in_range {
        return Err(FusionError::OutOfRange);
    }
    Ok(())
}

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
pub(crate) struct FilterState {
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
    #[inline(always)]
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
            return Ok(Some(self.estimate()));
        }
        if self.policy.needs_reinitialisation(acc) {
            reinitialise(
                &self.settings,
                &mut self.policy,
                &mut self.q,
                &mut self.cov,
                acc,
                mag,
            );
            return Ok(Some(self.estimate()));
        }
        Ok(None)
    }

    /// This sample's measurement plan ([`Policy::plan`]) from the state, `increment` being the
    /// gyro rotation the filter predicted.
    #[inline(always)]
    pub(crate) fn plan(
        &mut self,
        increment: Quat,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Plan {
        let tilt_variance = 0.5 * (self.cov[(0, 0)] + self.cov[(1, 1)]);
        self.policy.plan(
            &self.settings,
            &self.constants,
            self.q,
            self.bias,
            tilt_variance,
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

/// Attitude and bias process noise variances over one sample for body rate `omega` (rad/s).
pub(crate) fn process_noise(settings: &FusionSettings, omega: Vec3) -> (f32, f32) {
    let dt = settings.dt();
    let scale = settings.gyro_scale_error * omega.length();
    // The scale error is not white: a rate error that persists for the correlation time τ has
    // the weight of a white rate noise of density² `(k·|ω|)²·2τ`.
    let angle = (settings.gyro_noise_density * settings.gyro_noise_density
        + scale * scale * correlation(settings) * dt)
        * dt;
    let bias = settings.gyro_bias_random_walk * settings.gyro_bias_random_walk * dt;
    (angle, bias)
}

/// `2τ·f`: the factor by which the per-sample variance of a disturbance of correlation time τ is
/// inflated so that the samples within τ count as one measurement, not as `τ·f` independent ones.
pub(crate) fn correlation(settings: &FusionSettings) -> f32 {
    (2.0 * settings.disturbance_time * settings.sample_rate).max(1.0)
}

/// A scalar measurement update with a (possibly restricted) gain, in Joseph-equivalent form so
/// the covariance stays right for a gain that is not the optimal one.
///
/// `p` is the cross-covariance of the error state with the predicted measurement (`P·Hᵀ`), `s`
/// the innovation variance, `gain_mask` which error components this measurement may change.
/// The correction is accumulated into `dx`.
///
/// Where glam has 4-lane SIMD, the covariance columns are updated as vectors
/// ([`scalar_update_columns`]), elsewhere (Cortex-M) on the upper triangle
/// ([`scalar_update_triangle`]); both give the same result to the bit.
#[inline(always)] // the masks are constants at every call site: inlined, their tests vanish
pub(crate) fn scalar_update(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    p: &Vector6<f32>,
    s: f32,
    innovation: f32,
    gain_mask: [bool; 6],
) {
    if cfg!(any(target_feature = "sse2", target_feature = "neon")) {
        scalar_update_columns(cov, dx, p, s, innovation, gain_mask);
    } else {
        scalar_update_triangle(cov, dx, p, s, innovation, gain_mask);
    }
}

/// [`scalar_update`] on the upper triangle, mirrored (21 entries, scalar arithmetic).
#[inline(always)]
pub(crate) fn scalar_update_triangle(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    p: &Vector6<f32>,
    s: f32,
    innovation: f32,
    gain_mask: [bool; 6],
) {
    if s.is_nan() || s <= 0.0 {
        return;
    }
    // The optimal gain p/s, kept on the allowed components only (K = M·p/s, M the mask).
    let mut u = [0.0f32; 6];
    for i in 0..6 {
        u[i] = p[i] / s;
        if gain_mask[i] {
            dx[i] += u[i] * innovation;
        }
    }
    // P − K pᵀ − p Kᵀ + s K Kᵀ. With K optimal on the allowed components, entry (a, b) changes
    // by −p_a p_b / s if a or b is allowed (the s·K·Kᵀ term cancels one of the two others
    // exactly) and by 0 if neither is: the masked components keep their variance and mutual
    // covariance. On the upper triangle and mirrored (21 entries, exactly symmetric), on plain
    // arrays (column major, `c[col][row]`): no bounds checks, no iterator constructors.
    let c = &mut cov.data.0;
    for a in 0..6 {
        for b in a..6 {
            if gain_mask[a] || gain_mask[b] {
                let v = c[b][a] - p[a] * u[b];
                c[b][a] = v;
                c[a][b] = v;
            }
        }
    }
}

/// [`scalar_update_triangle`] on whole columns of 4-lane vectors: rows 0–3 and 2–5 of each
/// column (the overlap is computed twice, identically), each entry `c − p_a·u_b` exactly as
/// there; then the upper triangle is mirrored and the entries the mask keeps are put back.
#[inline(always)]
pub(crate) fn scalar_update_columns(
    cov: &mut Covariance,
    dx: &mut Vector6<f32>,
    p: &Vector6<f32>,
    s: f32,
    innovation: f32,
    gain_mask: [bool; 6],
) {
    if s.is_nan() || s <= 0.0 {
        return;
    }
    let c = &mut cov.data.0;
    let keep = |a: usize, b: usize| !(gain_mask[a] || gain_mask[b]);
    let mut kept = [[0.0f32; 6]; 6];
    for a in 0..6 {
        for b in 0..6 {
            if keep(a, b) {
                kept[b][a] = c[b][a];
            }
        }
    }
    let p_lo = Vec4::new(p[0], p[1], p[2], p[3]);
    let p_hi = Vec4::new(p[2], p[3], p[4], p[5]);
    let u_lo = p_lo / s;
    let u_hi = p_hi / s;
    let u = [u_lo.x, u_lo.y, u_lo.z, u_lo.w, u_hi.z, u_hi.w];
    for i in 0..6 {
        if gain_mask[i] {
            dx[i] += u[i] * innovation;
        }
    }
    for (b, column) in c.iter_mut().enumerate() {
        let ub = Vec4::splat(u[b]);
        let lo = Vec4::from_slice(&column[..4]) - p_lo * ub;
        let hi = Vec4::from_slice(&column[2..]) - p_hi * ub;
        hi.write_to_slice(&mut column[2..]);
        lo.write_to_slice(&mut column[..4]);
    }
    // Lower triangle from the upper: entry (row b, column a) = entry (row a, column b), a < b.
    for b in 1..6 {
        let (left, right) = c.split_at_mut(b);
        for (a, column_a) in left.iter_mut().enumerate() {
            column_a[b] = right[0][a];
        }
    }
    for a in 0..6 {
        for b in 0..6 {
            if keep(a, b) {
                c[b][a] = kept[b][a];
            }
        }
    }
}

/// Makes the covariance exactly symmetric (after sums of outer products in f32).
pub(crate) fn symmetrize(cov: &mut Covariance) {
    for a in 0..6 {
        for b in a + 1..6 {
            let v = 0.5 * (cov[(a, b)] + cov[(b, a)]);
            cov[(a, b)] = v;
            cov[(b, a)] = v;
        }
    }
}

/// Adds `variance` (rad²) to each attitude error component, each up to `cap` (rad²) or what
/// it already is.
pub(crate) fn inflate_attitude(cov: &mut Covariance, variance: f32, cap: f32) {
    if variance > 0.0 {
        for i in 0..3 {
            cov[(i, i)] = (cov[(i, i)] + variance).min(cov[(i, i)].max(cap));
        }
    }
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
pub(crate) fn condition(cov: &mut Covariance) {
    for i in 0..6 {
        let floor = if i < 3 { 1e-12 } else { 1e-16 };
        if cov[(i, i)].is_nan() || cov[(i, i)] <= floor {
            cov[(i, i)] = floor;
        }
    }
}

/// Gain masks: the accelerometer must not turn the heading, the magnetometer must not tilt.
pub(crate) const TILT_MASK: [bool; 6] = [true, true, false, true, true, true];
/// See [`TILT_MASK`].
pub(crate) const HEADING_MASK: [bool; 6] = [false, false, true, true, true, true];
/// The rest measurement may correct everything.
pub(crate) const FULL_MASK: [bool; 6] = [true; 6];

/// Low-pass filter of the specific force in a quasi-inertial frame (the idea of VQF, Laidig &
/// Seel 2023): rotated by the gyro-only orientation `q_I`, the accelerometer reads gravity plus a
/// linear acceleration whose mean over a time `T` is only `Δv / T`; filtering there removes the
/// linear acceleration without delaying the gravity direction. The filtered vector, rotated back
/// into the current body frame, is the accelerometer measurement of both filters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GravityFilter {
    q_inertial: Quat,
    stage1: Vec3,
    stage2: Vec3,
    /// Linear acceleration that kept its direction over the disturbance time: the mean of
    /// `specific force − filtered` (quasi-inertial frame) over that time, m/s².
    sustained: Vec3,
    /// Its magnitude, held at its peak and decaying over the filter time (as long as the
    /// filtered vector remembers it), m/s².
    level: f32,
    primed: bool,
}

impl GravityFilter {
    /// Feeds one sample (the body rotation over the sample, [`increment`]; specific force,
    /// m/s²); returns the filtered specific force in the current body frame, m/s².
    pub fn update(&mut self, settings: &FusionSettings, increment: Quat, acc: Vec3) -> Vec3 {
        self.update_with(&GravityConstants::new(settings), increment, acc)
    }

    /// [`GravityFilter::update`] with the gains of the settings computed once.
    pub(crate) fn update_with(&mut self, k: &GravityConstants, increment: Quat, acc: Vec3) -> Vec3 {
        if !self.primed {
            self.q_inertial = Quat::IDENTITY;
            self.stage1 = acc;
            self.stage2 = acc;
            self.primed = true;
            return acc;
        }
        self.q_inertial = (self.q_inertial * increment).normalize();
        let a_inertial = self.q_inertial * acc;
        // Two first-order stages of τ/2 each: a critically damped second-order low-pass.
        self.stage1 += (a_inertial - self.stage1) * k.alpha;
        self.stage2 += (self.stage1 - self.stage2) * k.alpha;
        // Oscillating accelerations (steps, vibration) average out over the disturbance time and
        // leave nothing behind the low-pass; an acceleration that keeps its direction does not.
        self.sustained += (a_inertial - self.stage2 - self.sustained) * k.beta;
        self.level = self.sustained.length().max(self.level * (1.0 - k.decay));
        self.q_inertial.inverse() * self.stage2
    }

    /// The sustained linear acceleration seen recently, m/s² (see the field docs): how much of
    /// the linear-acceleration allowance is really there.
    pub fn linear_acceleration_level(&self) -> f32 {
        self.level
    }
}

/// The gains of [`GravityFilter::update`] from the settings, computed once per filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GravityConstants {
    /// Gain of each low-pass stage per sample.
    alpha: f32,
    /// Gain of the sustained-acceleration mean per sample.
    beta: f32,
    /// Decay of the held level per sample.
    decay: f32,
}

impl GravityConstants {
    fn new(settings: &FusionSettings) -> Self {
        let dt = settings.dt();
        Self {
            alpha: (2.0 * dt / settings.acc_filter_time.max(dt)).min(1.0),
            beta: (dt / settings.disturbance_time.max(dt)).min(1.0),
            decay: (dt / settings.acc_filter_time.max(dt)).min(1.0),
        }
    }
}

/// The per-sample constants of the settings that the policies and the process noise use,
/// computed once per filter (each by the expression the per-sample code used, so the
/// arithmetic of a sample is unchanged). Kept by the filter beside its [`Policy`], not in it:
/// the policy is copied before every sample (to undo a failed one), the constants need not be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SampleConstants {
    /// Sample period, s.
    pub dt: f32,
    /// [`correlation`] of the settings.
    pub correlation: f32,
    /// Gyro noise density², (rad/s)²/Hz.
    pub gyro_noise2: f32,
    /// Bias process noise over one sample, (rad/s)².
    pub bias_process: f32,
    /// Variance of the zero-rate residual at rest, (rad/s)².
    pub rest_var: f32,
    /// Correlation inflation of the filtered accelerometer.
    pub acc_inflation: f32,
    /// Accelerometer noise², (m/s²)².
    pub acc_noise2: f32,
    /// Magnetometer noise², µT².
    pub mag_noise2: f32,
    /// Decay of the magnetic error level per sample.
    pub mag_decay: f32,
    rest: super::rest::RestConstants,
    gravity: GravityConstants,
}

impl SampleConstants {
    pub(crate) fn new(settings: &FusionSettings) -> Self {
        let s = settings;
        Self {
            dt: s.dt(),
            correlation: correlation(s),
            gyro_noise2: s.gyro_noise_density * s.gyro_noise_density,
            bias_process: s.gyro_bias_random_walk * s.gyro_bias_random_walk * s.dt(),
            rest_var: s.gyro_noise_density * s.gyro_noise_density * s.sample_rate
                + s.rest_rate_allowance * s.rest_rate_allowance,
            acc_inflation: (2.0 * s.acc_filter_time * s.sample_rate).max(1.0),
            acc_noise2: s.acc_noise * s.acc_noise,
            mag_noise2: s.mag_noise * s.mag_noise,
            mag_decay: (s.dt() / s.disturbance_time.max(s.dt())).min(1.0),
            rest: super::rest::RestConstants::new(s),
            gravity: GravityConstants::new(s),
        }
    }
}

/// [`process_noise`] from the constants computed once.
pub(crate) fn process_noise_with(
    settings: &FusionSettings,
    k: &SampleConstants,
    omega: Vec3,
) -> (f32, f32) {
    let scale = settings.gyro_scale_error * omega.length();
    let angle = (k.gyro_noise2 + scale * scale * k.correlation * k.dt) * k.dt;
    (angle, k.bias_process)
}

/// |a| within this of g (m/s²): still enough to take the accelerometer for gravity when
/// starting afresh (a horizontal acceleration tilts it by at most acos(g / (g + 0.5)) ≈ 18° then).
const STILL: f32 = 0.5;

/// Rotation during one burst of shocks (rad, as `√Σ(|ω|·dt)²`) beyond which the attitude is
/// started afresh (20°: far more than a tap's or a bump's, a fraction of a saturated burst's).
const SHOCK_ROTATION: f32 = 0.35;

/// Which measurements one sample provides, and their variances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Plan {
    /// Variance of each component of the zero-rate residual `ω − b`, (rad/s)², when at rest.
    pub rest: Option<f32>,
    /// Variance of each tilt residual component, rad², unless rejected.
    pub acc: Option<f32>,
    /// The accelerometer measurement: the filtered specific force in the body frame, m/s².
    pub gravity: Vec3,
    /// Variance of the heading residual, rad², unless the field is disturbed (norm, dip).
    pub mag: Option<f32>,
    /// The heading residual at the planning state, rad (when `mag` is `Some`).
    pub heading: f32,
    /// The magnetometer measurement: the reading turned forward over
    /// [`FusionSettings::mag_delay`], body frame, µT (when `mag` is `Some`).
    pub field: Vec3,
    /// Its sensitivity to the horizontal attitude error ([`heading_tilt_sensitivity`]).
    pub heading_tilt: [f32; 2],
    /// Variance to add to each attitude error component before the updates, rad²: during a
    /// shock or a saturated reading the gyro may be as wrong as its whole reading, so the
    /// sample's rotation `|ω|·dt` counts as unknown (0 otherwise).
    pub attitude_inflation: f32,
}

/// The per-sample decisions both filters share: rest, accelerometer trust, magnetometer gating
/// (the crate's shared [`MagneticGate`]: field strength and dip against a learnt reference,
/// hold, recovery and re-learning of a new steady field).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Policy {
    rest: RestDetector,
    gravity: GravityFilter,
    gate: MagneticGate,
    /// Time the heading has been rejected by the innovation gate, s.
    heading_rejected_time: f32,
    /// Spread of the heading residual without the correlation inflation, rad² (for the gate).
    heading_spread: f32,
    /// Mean square of the visible field error (strength and dip against the gate's reference),
    /// µT², rising at once and decaying over the disturbance time: the evidence behind the
    /// magnetometer's disturbance allowance.
    mag_error_level: f32,
    /// Magnetic north, [`heading_reference`] of the settings' frame and declination.
    pub heading_reference: [f32; 2],
    /// Attitude variance the current burst of shocks has added, rad².
    shock_rotation: f32,
    /// Shocks came with a rotation beyond [`SHOCK_ROTATION`] (a saturated burst): the attitude
    /// and the low-pass are to be started afresh at the next still sample.
    lost: bool,
    /// Re-initialised without a usable field: the heading is to be taken from the first field
    /// the gate accepts.
    heading_unknown: bool,
    /// Whether the magnetic gate accepted the last magnetometer sample's strength and dip.
    field_accepted: bool,
    /// Flags of the last sample.
    pub flags: Flags,
}

/// Rest and disturbance flags of the last sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Flags {
    /// At rest.
    pub rest: bool,
    /// Magnetometer not used (disturbed or absent).
    pub mag_disturbed: bool,
    /// Accelerometer not used (linear acceleration).
    pub accelerating: bool,
}

impl Policy {
    /// The policies in their initial state.
    pub fn new(settings: &FusionSettings) -> Self {
        Self {
            rest: RestDetector::default(),
            gravity: GravityFilter::default(),
            gate: MagneticGate::new(settings.mag_gate),
            heading_rejected_time: 0.0,
            heading_spread: 0.0,
            mag_error_level: 0.0,
            heading_reference: heading_reference(settings.frame, settings.declination),
            shock_rotation: 0.0,
            lost: false,
            heading_unknown: false,
            field_accepted: false,
            flags: Flags::default(),
        }
    }

    /// Whether the filter is to start afresh from this sample (`acc`, m/s²): at the first still
    /// sample after a burst of shocks with fast rotation (saturated readings), or, after a
    /// re-initialisation without a usable field, once the gate accepts one. Asked once per
    /// sample, before the prediction.
    pub fn needs_reinitialisation(&self, acc: Vec3) -> bool {
        (self.lost || (self.heading_unknown && self.field_accepted))
            && libm::fabsf(acc.length() - STANDARD_GRAVITY) <= STILL
    }

    /// At a re-initialisation: forgets everything but the magnetic gate (its reference is
    /// good); `heading_known` says whether the heading came from an accepted field.
    pub fn reinitialise(&mut self, settings: &FusionSettings, heading_known: bool) {
        let gate = self.gate.clone();
        *self = Self::new(settings);
        self.gate = gate;
        self.heading_unknown = !heading_known;
    }

    /// Whether the magnetic gate accepted the last magnetometer sample's strength and dip.
    pub fn field_accepted(&self) -> bool {
        self.field_accepted
    }

    /// Decides which measurements this sample gives (state `q`, `bias` after the prediction,
    /// `tilt_variance` the per-axis variance of its tilt, rad²; `increment` the gyro rotation
    /// of this sample, [`increment`]; `k` the [`SampleConstants`] of `settings`).
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        &mut self,
        settings: &FusionSettings,
        k: &SampleConstants,
        q: Quat,
        bias: Vec3,
        tilt_variance: f32,
        increment: Quat,
        gyr: Vec3,
        acc: Vec3,
        mag: Option<Vec3>,
    ) -> Plan {
        // The magnetometer reading is `mag_delay` older than the gyro's: the field it saw has
        // turned by −ω·delay in the body frame since (dm/dt = m × ω for a fixed field).
        let mag = mag.map(|m| m + m.cross(gyr - bias) * settings.mag_delay);
        let rest = self.rest.update_with(gyr, acc, bias, &k.rest);
        let filtered = self.gravity.update_with(&k.gravity, increment, acc);
        let rest_var = rest.then_some(k.rest_var);
        self.field_accepted = false;
        let acc_deviation = libm::fabsf(acc.length() - STANDARD_GRAVITY);
        // A shock or a saturated reading: the gyro may be as wrong as the accelerometer.
        let shock = acc_deviation > settings.shock_threshold;
        let inflation = if shock {
            let angle = (gyr - bias).length() * k.dt;
            angle * angle
        } else {
            0.0
        };
        self.shock_rotation += inflation;
        if !shock {
            if self.shock_rotation > SHOCK_ROTATION * SHOCK_ROTATION {
                // The burst of shocks came with fast (or saturated) rotation: the attitude, and
                // the low-pass integrated in the gyro-only frame, may be off by tens of degrees.
                self.lost = true;
            }
            self.shock_rotation = 0.0;
        }

        // Evidence of linear acceleration left after the filter: its |a| differs from g.
        let deviation = libm::fabsf(filtered.length() - STANDARD_GRAVITY);
        let acc_var = (deviation <= settings.acc_rejection && filtered.length() > 0.0).then(|| {
            // The filtered vector's errors are correlated over the filter time.
            let inflation = k.acc_inflation;
            // The allowance bounds the linear acceleration left after the low-pass; how much
            // is left shows in the acceleration that kept its direction recently.
            let allowance = self
                .gravity
                .linear_acceleration_level()
                .min(settings.linear_acceleration_allowance);
            let sigma2 = (k.acc_noise2 + allowance * allowance + deviation * deviation) * inflation;
            sigma2 / (STANDARD_GRAVITY * STANDARD_GRAVITY)
        });

        let mut heading = 0.0;
        let mut heading_tilt = [0.0; 2];
        let mag_var = mag.and_then(|m| {
            // The dip is measured against "down": at rest the accelerometer gives it to its noise;
            // so it does, by assumption, while the gate learns the field right after start-up
            // (as the initialisation trusts the first accelerometer sample); in motion the
            // filter's own estimate does (not the raw accelerometer, which linear acceleration
            // bends), its uncertainty widening the dip tolerance.
            let (down, down_sigma) = if rest || self.gate.reference().is_none() {
                (-acc, settings.acc_noise / STANDARD_GRAVITY)
            } else {
                (
                    q.inverse() * settings.frame.down(),
                    libm::sqrtf(tilt_variance),
                )
            };
            // `MagneticGate::update` without its finiteness and time-step checks, which every
            // argument here passes (checked sample, finite state, valid settings): only the two
            // zero-length rejections remain.
            let down_unit = down.try_normalize()?;
            if m.length_squared() <= f32::MIN_POSITIVE {
                return None;
            }
            let (strength, dip) = strength_and_dip(m, down_unit);
            let status = self.gate.update_measured(k.dt, strength, dip, down_sigma);
            self.field_accepted = !status.disturbed && status.weight > 0.0;
            if !self.field_accepted {
                return None;
            }
            let (residual, horizontal) =
                heading_residual_to(q, m, settings.frame, self.heading_reference)?;
            heading = residual;
            heading_tilt = heading_tilt_sensitivity(q, m).unwrap_or([0.0; 2]);
            // The allowance is an upper bound on the residual magnetic error; how much of it is
            // there now shows in the part of the error the gate sees (strength and dip against
            // its reference): an anomaly that turns the field also changes these. The level
            // rises at once (a new anomaly is trusted less from its first sample) and decays
            // over the disturbance time; while the gate is still learning, the full allowance.
            let error2 = 2.0 * status.field_strength_error * status.field_strength_error;
            let decay = k.mag_decay;
            self.mag_error_level = if error2 > self.mag_error_level {
                error2
            } else {
                self.mag_error_level + (error2 - self.mag_error_level) * decay
            };
            let bound = settings.mag_disturbance_allowance;
            let allowance = if status.learning {
                bound
            } else {
                libm::sqrtf(self.mag_error_level).min(bound)
            };
            let noise2 = k.mag_noise2;
            let h2 = horizontal * horizontal;
            self.heading_spread = (noise2 + allowance * allowance) / h2;
            Some((noise2 + allowance * allowance * k.correlation) / (h2 * status.weight))
        });

        self.flags = Flags {
            rest,
            mag_disturbed: mag_var.is_none(),
            accelerating: acc_var.is_none(),
        };
        Plan {
            rest: rest_var,
            acc: acc_var,
            gravity: filtered,
            mag: mag_var,
            heading,
            field: mag.unwrap_or(Vec3::ZERO),
            heading_tilt,
            attitude_inflation: inflation,
        }
    }

    /// The innovation gate of the heading: whether a heading innovation `nu` (rad) is used, given
    /// the predicted heading variance `p_heading` (rad²). The gate compares `nu` with the spread
    /// one sample really has (heading variance + magnetometer noise + disturbance allowance, not
    /// the correlation-inflated weight). A heading that stays rejected for the gate's `relearn_time` is
    /// used again (the filter's heading σ has grown by then, so it converges to the magnetometer).
    pub fn accept_heading(&mut self, settings: &FusionSettings, nu: f32, p_heading: f32) -> bool {
        let gate = settings.heading_gate;
        if nu * nu <= gate * gate * (p_heading + self.heading_spread) {
            self.heading_rejected_time = 0.0;
            true
        } else if self.heading_rejected_time >= settings.mag_gate.relearn_time {
            // Rejected for long: trust the magnetometer again until its innovations are normal.
            true
        } else {
            self.heading_rejected_time += settings.dt();
            self.flags.mag_disturbed = true;
            false
        }
    }

    /// Starts afresh from the initialising sample, which is also the gate's first sample for
    /// learning the field's strength and dip.
    pub fn initialise(&mut self, settings: &FusionSettings, acc: Vec3, mag: Option<Vec3>) {
        *self = Self::new(settings);
        if let Some(m) = mag {
            let down_sigma = settings.acc_noise / STANDARD_GRAVITY;
            // A zero field or accelerometer is simply not learnt from.
            let _ = self.gate.update(settings.dt(), m, -acc, down_sigma);
        }
        self.flags = Flags {
            rest: false,
            mag_disturbed: mag.is_none(),
            accelerating: false,
        };
    }
}

/// Applies an error-state correction `dx` to orientation and bias.
pub(crate) fn apply_correction(q: Quat, bias: Vec3, dx: &Vector6<f32>) -> (Quat, Vec3) {
    let dtheta = Vec3::new(dx[0], dx[1], dx[2]);
    let db = Vec3::new(dx[3], dx[4], dx[5]);
    ((exp(dtheta) * q).normalize(), bias + db)
}

/// The public estimate from the state.
pub(crate) fn estimate(
    settings: &FusionSettings,
    q: Quat,
    bias: Vec3,
    cov: &Covariance,
    flags: Flags,
) -> Estimate {
    let sqrt = |v: f32| libm::sqrtf(v.max(0.0));
    Estimate {
        quaternion: q,
        frame: settings.frame,
        heading_sigma: sqrt(cov[(2, 2)]),
        inclination_sigma: sqrt(cov[(0, 0)] + cov[(1, 1)]),
        gyro_bias: bias,
        rest: flags.rest,
        mag_disturbed: flags.mag_disturbed,
        accelerating: flags.accelerating,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator of values in [−1, 1).
    fn values(seed: u32) -> impl FnMut() -> f32 {
        let mut x = seed;
        move || {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 8) as f32 / (1u32 << 23) as f32 - 1.0
        }
    }

    #[test]
    fn the_column_and_triangle_scalar_updates_agree_to_the_bit() {
        for seed in 0..50 {
            let mut next = values(seed);
            // A covariance-like matrix (positive diagonal), slightly asymmetric as one is after
            // the f32 prediction, with the cross-covariance of one of its columns.
            let mut cov = Covariance::from_fn(|_, _| 1e-3 * next());
            for i in 0..6 {
                cov[(i, i)] = 1e-2 + 1e-3 * next().abs();
            }
            let j = seed as usize % 6;
            let p = Vector6::from(cov.data.0[j]);
            let s = p[j] + 1e-3 * (1.5 + next());
            let innovation = 0.1 * next();
            for mask in [TILT_MASK, HEADING_MASK, FULL_MASK] {
                let dx0 = Vector6::from_fn(|_, _| 1e-3 * next());
                let (mut c1, mut dx1) = (cov, dx0);
                let (mut c2, mut dx2) = (cov, dx0);
                scalar_update_triangle(&mut c1, &mut dx1, &p, s, innovation, mask);
                scalar_update_columns(&mut c2, &mut dx2, &p, s, innovation, mask);
                let bits = |m: &Covariance| m.map(f32::to_bits);
                assert_eq!(bits(&c1), bits(&c2), "seed {seed}, mask {mask:?}");
                assert_eq!(dx1.map(f32::to_bits), dx2.map(f32::to_bits));
                assert_ne!(bits(&c1), bits(&cov), "the update changed something");
            }
        }
    }
}
