//! USQUE-style unscented Kalman filter: the sigma points live on the 6-D error `[δθ, δb]` around
//! the quaternion and bias estimate (so every sigma point is a unit quaternion), with the same
//! process and measurement models and policies as the [`Ekf`](super::Ekf).
//!
//! 13 sigma points (`±√(n·P)` columns and the centre, weights `1/2n`, centre weight 0) carry the
//! gyro integration and each measurement's residual; the updates use the same gain masks as the
//! EKF (the magnetometer never tilts, the accelerometer never turns the heading).
//!
//! ```
//! use ecompass_core::conventions::{specific_force_at_rest, EarthField, EulerAngles, Frame};
//! use ecompass_core::fusion::{FusionSettings, Ukf};
//! use glam::Vec3;
//!
//! let frame = Frame::Enu;
//! let mut ukf = Ukf::new(FusionSettings::new(100.0, frame));
//! let q = EulerAngles { roll: 0.2, pitch: 0.1, yaw: 4.0 }.to_quat(frame);
//! let acc = specific_force_at_rest(q, frame);
//! let mag = q.inverse() * EarthField::default().vector(frame);
//! for _ in 0..300 {
//!     ukf.update(Vec3::ZERO, acc, Some(mag)).unwrap();
//! }
//! assert!(ukf.quaternion().angle_between(q).to_degrees() < 0.5);
//! ```
use super::filter::{Filter, Kernel, Sealed};
use super::models::{
    self, apply_correction, condition, exp, heading_residual_to, increment, integrate, log,
    process_noise_with, scalar_update, tilt_residual_unit, Covariance, FilterState, GainMask,
    Policy, FULL_MASK, HEADING_MASK, TILT_MASK,
};
use crate::conventions::wrap_pi;
use crate::fastmath::{normalize, try_normalize};
use glam::{Quat, Vec3};
use nalgebra::Vector6;

const N: usize = 6;
const POINTS: usize = 2 * N;
const WEIGHT: f32 = 1.0 / POINTS as f32;

/// The USQUE-style UKF. See the [module docs](self) and [`Filter`] for its methods.
pub type Ukf = Filter<UkfKernel>;

/// The Ukf's prediction and correction (see [`Kernel`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UkfKernel;

impl Sealed for UkfKernel {}

/// The columns of the lower Cholesky factor `L` of `n·P` (`L·Lᵀ = n·P`): the sigma points'
/// offsets are `±` these. nalgebra's column algorithm, the same operations in the same order
/// (so the same bits), on plain arrays and with the FPU's square root; where round-off made `P`
/// indefinite, the square roots of the diagonal instead (the spread stays right). Either way
/// column `j` is zero above row `j`: columns 3–5 leave the attitude where it is.
fn sigma_columns(cov: &Covariance) -> [[f32; N]; N] {
    let mut m = (*cov * N as f32).data.0; // column major, `m[col][row]`
    for j in 0..N {
        let (left, right) = m.split_at_mut(j);
        for column_k in left.iter() {
            let factor = column_k[j];
            for (y, x) in right[0][j..].iter_mut().zip(&column_k[j..]) {
                *y += -factor * x;
            }
        }
        let diag = m[j][j];
        if diag.is_nan() || diag <= 0.0 {
            let scaled = (*cov * N as f32).data.0;
            return core::array::from_fn(|c| {
                core::array::from_fn(|r| {
                    if r == c {
                        crate::fpu::sqrt(scaled[c][c].max(0.0))
                    } else {
                        0.0
                    }
                })
            });
        }
        let root = crate::fpu::sqrt(diag);
        m[j][j] = root;
        for value in &mut m[j][j + 1..] {
            *value /= root;
        }
    }
    for (j, column) in m.iter_mut().enumerate() {
        column[..j].fill(0.0);
    }
    m
}

/// Sigma point `i` (`0..2n`) of the columns: `+` column `i`, then `−` column `i − n`, as
/// attitude and bias offsets.
fn offset(columns: &[[f32; N]; N], i: usize) -> (Vec3, Vec3) {
    let c = &columns[i % N];
    let sign = if i < N { 1.0 } else { -1.0 };
    (
        Vec3::new(c[0], c[1], c[2]) * sign,
        Vec3::new(c[3], c[4], c[5]) * sign,
    )
}

/// Whether sigma point `i` leaves the attitude as it is (its column is zero above row `j`).
fn keeps_attitude(i: usize) -> bool {
    i % N >= 3
}

impl Kernel for UkfKernel {
    fn predict(state: &mut FilterState, gyr: Vec3) -> Quat {
        let dt = state.settings.dt();
        let increment = increment(gyr - state.bias, dt);
        let centre = normalize(state.q * increment);
        let centre_inv = centre.conjugate();
        let columns = sigma_columns(&state.cov);
        let mut propagated = [[0.0f32; N]; POINTS];
        let mut mean = [0.0f32; N];
        for (i, out) in propagated.iter_mut().enumerate() {
            let (dtheta, db) = offset(&columns, i);
            let start = if keeps_attitude(i) {
                state.q
            } else {
                exp(dtheta) * state.q
            };
            let qi = integrate(start, gyr - state.bias - db, dt);
            let e = log(qi * centre_inv);
            *out = [e.x, e.y, e.z, db.x, db.y, db.z];
            for (m, o) in mean.iter_mut().zip(out.iter()) {
                *m += *o * WEIGHT;
            }
        }
        // Σ W·c·cᵀ on the upper triangle, mirrored: each entry's products are the same in
        // either order, so the full sum was exactly symmetric and this is it to the bit.
        let mut p = [[0.0f32; N]; N];
        for d in &propagated {
            let c: [f32; N] = core::array::from_fn(|k| d[k] - mean[k]);
            for (b, column) in p.iter_mut().enumerate() {
                for (a, entry) in column[..=b].iter_mut().enumerate() {
                    *entry += c[a] * c[b] * WEIGHT;
                }
            }
        }
        for b in 1..N {
            let (left, right) = p.split_at_mut(b);
            for (a, column_a) in left.iter_mut().enumerate() {
                column_a[b] = right[0][a];
            }
        }
        // Built in place: a local conditioned out of line would be copied in (144 bytes).
        let (q_angle, q_bias) =
            process_noise_with(&state.settings, &state.constants, gyr - state.bias);
        let cov = &mut state.cov;
        *cov = Covariance::from_data(nalgebra::ArrayStorage(p));
        for i in 0..3 {
            cov[(i, i)] += q_angle[i];
            cov[(3 + i, 3 + i)] += q_bias;
        }
        condition(cov);
        let (q, bias) = apply_correction(centre, state.bias, &Vector6::from(mean));
        state.q = q;
        state.bias = bias;
        increment
    }

    fn correct(state: &mut FilterState, increment: Quat, gyr: Vec3, acc: Vec3, mag: Option<Vec3>) {
        let s = state.settings;
        let plan = state.plan(increment, gyr, acc, mag);
        // At most 1 rad² per axis: beyond it the sigma points wrap around.
        models::inflate_attitude(&mut state.cov, plan.attitude_inflation, 1.0);
        if let Some(var) = plan.rest {
            unscented_update::<3, FULL_MASK>(
                state,
                var,
                Sees::Bias,
                |_, b| Some((gyr - b).to_array()),
                false,
                |_, _, _| true,
            );
        }
        if let Some((var, up)) = plan.acc.zip(try_normalize(plan.gravity)) {
            unscented_update::<2, TILT_MASK>(
                state,
                var,
                Sees::Attitude,
                |q, _| Some(tilt_residual_unit(q, up, s.frame)),
                false,
                |_, _, _| true,
            );
        }
        if let Some(var) = plan.mag {
            let m = plan.field;
            let reference = state.policy.heading_reference;
            unscented_update::<1, HEADING_MASK>(
                state,
                var,
                Sees::Attitude,
                |q, _| heading_residual_to(q, m, s.frame, reference).map(|(r, _)| [r]),
                true,
                |policy, nu, pzz| policy.accept_heading(&s, nu[0], pzz[0][0] - var),
            );
        }
    }
}

/// What a residual depends on: the sigma points that do not move it have the centre's value.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Sees {
    /// The attitude only (the bias argument is unused).
    Attitude,
    /// The bias only (the attitude argument is unused).
    Bias,
}

/// The most components of a measurement (the rest's three).
const MAX_COMPONENTS: usize = 3;

/// One unscented update of an `M`-dimensional residual `r(q, b)` (with `r(x̂) ≈ δx` on the
/// observed components, `M` ≤ [`MAX_COMPONENTS`]) of per-component variance `var`. Returns
/// `false` (no change) if the residual is undefined at a sigma point, the innovation gate
/// `accept` says no (given the innovation, its first `M` entries, and the lower triangle of its
/// covariance) or that covariance is not positive definite.
///
/// Only the residuals at the sigma points are this function's own; their statistics and the
/// update are one copy for every measurement ([`correct_from_residuals`]).
fn unscented_update<const M: usize, const MASK: GainMask>(
    state: &mut FilterState,
    var: f32,
    sees: Sees,
    residual: impl Fn(Quat, Vec3) -> Option<[f32; M]>,
    wrap: bool,
    mut accept: impl FnMut(&mut Policy, &[f32; MAX_COMPONENTS], &Lower) -> bool,
) -> bool {
    let Some(r0) = residual(state.q, state.bias) else {
        return false;
    };
    let columns = sigma_columns(&state.cov);
    // Component-major (`h[component][point]`), as the statistics read them.
    let mut h = [[0.0f32; POINTS]; M];
    let mut mean = [0.0f32; M];
    #[allow(clippy::needless_range_loop)] // `i` is the point in every component's row
    for i in 0..POINTS {
        let (dtheta, db) = offset(&columns, i);
        let ri = if sees == Sees::Attitude && keeps_attitude(i) {
            r0
        } else {
            let q = match sees {
                Sees::Attitude => exp(dtheta) * state.q,
                Sees::Bias => state.q,
            };
            let Some(ri) = residual(q, state.bias + db) else {
                return false;
            };
            ri
        };
        for m in 0..M {
            // Angles: keep every sigma point on the centre's branch.
            let r = if wrap {
                r0[m] + wrap_pi(ri[m] - r0[m])
            } else {
                ri[m]
            };
            h[m][i] = -r;
            mean[m] += h[m][i] * WEIGHT;
        }
    }
    correct_from_residuals(
        state,
        &columns,
        &mut h,
        &mean,
        var,
        &mut accept,
        scalar_update::<MASK>,
    )
}

/// `x` as a value the optimiser cannot see through on the M4F, so that the loops over it stay
/// rolled (`core::hint::black_box`); elsewhere `x` itself (the loops unrolled, as fast).
#[inline(always)]
fn rolled<T>(x: T) -> T {
    if cfg!(any(target_feature = "sse2", target_feature = "neon")) {
        x
    } else {
        core::hint::black_box(x)
    }
}

/// The lower triangle of a measurement's innovation covariance (`[row][col]`, the rest 0).
type Lower = [[f32; MAX_COMPONENTS]; MAX_COMPONENTS];

/// The end of [`unscented_update`], the same for every measurement: from the residuals `h` at
/// the sigma points (`h[component][point]`, centred here in place; their mean `mean`; the
/// points' offsets `±columns`), the innovation, its covariance (with the measurement variance
/// `var`) and the state's cross-covariance with it, the gate `accept`, then the update by the
/// measurement's `scalar_update` (its gain mask's).
///
/// The update is the EKF's: the innovation covariance factored as `L·D·Lᵀ` (`L` unit lower
/// triangular) makes the measurement's components uncorrelated (`L⁻¹·z`), and the joint update
/// with the gain mask is then exactly the sum of one [`scalar_update`] per component, each with
/// the cross-covariance `Pxz·L⁻ᵀ`'s column, the variance `D_j` and the innovation `(L⁻¹·ν)_j`
/// (all computed before the first is applied): `P − G` on the entries the mask lets change,
/// `G = Pxz·Pzz⁻¹·Pxzᵀ`, as the Joseph form of the masked gain is.
///
/// Every sum runs over the points in their order, as one loop over the points would form it,
/// here one entry (or one row of 6) at a time. Out of line on the M4F, its loops over the points
/// rolled ([`rolled`]: slices of a length the optimiser is not shown): one copy for the three measurements.
#[cfg_attr(
    not(any(target_feature = "sse2", target_feature = "neon")),
    inline(never)
)]
fn correct_from_residuals(
    state: &mut FilterState,
    columns: &[[f32; N]; N],
    h: &mut [[f32; POINTS]],
    mean: &[f32],
    var: f32,
    accept: &mut dyn FnMut(&mut Policy, &[f32; MAX_COMPONENTS], &Lower) -> bool,
    scalar_update: fn(&mut Covariance, &mut Vector6<f32>, &Vector6<f32>, f32, f32),
) -> bool {
    let m = h.len().min(MAX_COMPONENTS);
    let mut pzz: Lower = [[0.0; MAX_COMPONENTS]; MAX_COMPONENTS];
    let mut pxz = [[0.0f32; N]; MAX_COMPONENTS];
    let mut nu = [0.0f32; MAX_COMPONENTS];
    let columns: &[[f32; N]] = rolled(columns);
    for (row, mean) in h.iter_mut().zip(mean) {
        for c in rolled(&mut row[..]) {
            *c -= mean;
        }
    }
    for a in 0..m {
        let c: &[f32] = rolled(&h[a]);
        // Point `i`'s offset is `+columns[i]`, then `−columns[i − n]`: its term `(d·c)·W` is
        // then exactly `−(column·c)·W`.
        let (plus, minus) = c.split_at(rolled(N).min(c.len()));
        let mut row = [0.0f32; N];
        for (column, ci) in columns.iter().zip(plus) {
            for (p, x) in row.iter_mut().zip(column) {
                *p += x * ci * WEIGHT;
            }
        }
        for (column, ci) in columns.iter().zip(minus) {
            for (p, x) in row.iter_mut().zip(column) {
                *p -= x * ci * WEIGHT;
            }
        }
        pxz[a] = row;
        for b in 0..=a {
            let mut sum = 0.0;
            for (ca, cb) in c.iter().zip(&h[b]) {
                sum += ca * cb * WEIGHT;
            }
            pzz[a][b] = sum;
        }
        pzz[a][a] += var;
        nu[a] = -mean.get(a).copied().unwrap_or(0.0);
    }
    if !accept(&mut state.policy, &nu, &pzz) {
        return false;
    }
    // L·D·Lᵀ by elimination: component j's variance is what is left of it after the earlier
    // ones; its cross-covariance and innovation likewise.
    for j in 0..m {
        let d = pzz[j][j];
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        for i in j + 1..m {
            let l = pzz[i][j] / d;
            let (upper, lower) = pzz.split_at_mut(i);
            for (k, row_k) in upper.iter().enumerate().skip(j + 1) {
                lower[0][k] -= l * row_k[j];
            }
            lower[0][i] -= l * lower[0][j];
            let (earlier, later) = pxz.split_at_mut(i);
            for (p, q) in later[0].iter_mut().zip(&earlier[j]) {
                *p -= l * q;
            }
            nu[i] -= l * nu[j];
        }
    }
    let mut dx = Vector6::zeros();
    for j in 0..m {
        let p = Vector6::from(pxz[j]);
        scalar_update(&mut state.cov, &mut dx, &p, pzz[j][j], nu[j]);
    }
    condition(&mut state.cov);
    let (q, bias) = apply_correction(state.q, state.bias, &dx);
    state.q = q;
    state.bias = bias;
    true
}
