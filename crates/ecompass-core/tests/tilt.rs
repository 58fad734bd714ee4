//! Tilt compensation against an independent rotation-matrix reference, and the source paper's
//! printed formulas shown wrong.
//!
//! The reference builds the body → NED rotation matrix `R = Rz(ψ)·Ry(θ)·Rx(φ)` by hand in f64,
//! never touching the crate's quaternion code, and feeds the library `Rᵀ·(0, 0, −g)` and
//! `Rᵀ·B` rounded to f32, as a sensor would deliver them.
use ecompass_core::conventions::{angle_diff, Frame, STANDARD_GRAVITY};
use ecompass_core::tilt::{roll_pitch, tilt_compensated_heading, tilt_compensated_orientation};
use glam::{DMat3, DVec3, Vec3};

/// Site field: 50 µT, dip 66°, in NED (f64).
fn field_ned() -> DVec3 {
    let dip = 66f64.to_radians();
    DVec3::new(50.0 * dip.cos(), 0.0, 50.0 * dip.sin())
}

/// Body (FRD) → NED rotation matrix for roll φ, pitch θ, yaw ψ (radians), written out.
fn rotation(roll: f64, pitch: f64, yaw: f64) -> DMat3 {
    let (sf, cf) = roll.sin_cos();
    let (st, ct) = pitch.sin_cos();
    let (sp, cp) = yaw.sin_cos();
    let rz = DMat3::from_cols(DVec3::new(cp, sp, 0.0), DVec3::new(-sp, cp, 0.0), DVec3::Z);
    let ry = DMat3::from_cols(DVec3::new(ct, 0.0, -st), DVec3::Y, DVec3::new(st, 0.0, ct));
    let rx = DMat3::from_cols(DVec3::X, DVec3::new(0.0, cf, sf), DVec3::new(0.0, -sf, cf));
    rz * ry * rx
}

/// Accelerometer (specific force at rest) and magnetometer readings in FRD, f32.
fn readings(r: DMat3) -> (Vec3, Vec3) {
    let acc = r.transpose() * DVec3::new(0.0, 0.0, -STANDARD_GRAVITY as f64);
    let mag = r.transpose() * field_ned();
    (acc.as_vec3(), mag.as_vec3())
}

/// FRD → FLU body vector.
fn flu(v: Vec3) -> Vec3 {
    Vec3::new(v.x, -v.y, -v.z)
}

fn err_deg(a: f32, b: f64) -> f64 {
    (angle_diff(a, b as f32) as f64).to_degrees().abs()
}

/// Every orientation on a 5° grid of roll and yaw and a 1° pitch grid to ±89°, plus
/// pitches of ±89.5°, ±89.7° and ±89.9°: heading, roll and pitch within 0.01° of the reference, in NED and ENU.
#[test]
fn heading_roll_and_pitch_match_the_rotation_matrix_reference_over_the_sphere() {
    let mut pitches: Vec<f64> = (-89..=89).map(|k| k as f64).collect();
    pitches.extend([-89.9, -89.7, -89.5, 89.5, 89.7, 89.9]);
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    let mut count = 0;
    for &pitch_deg in &pitches {
        for roll_k in -36..36 {
            for yaw_k in 0..72 {
                let (roll, pitch, yaw) = (
                    (roll_k as f64 * 5.0 + 0.3).to_radians(),
                    pitch_deg.to_radians(),
                    (yaw_k as f64 * 5.0 + 0.7).to_radians(),
                );
                let (acc, mag) = readings(rotation(roll, pitch, yaw));
                for (frame, acc, mag) in [(Frame::Ned, acc, mag), (Frame::Enu, flu(acc), flu(mag))]
                {
                    let h = tilt_compensated_heading(acc, mag).unwrap();
                    let (r, p) = roll_pitch(acc, frame).unwrap();
                    let e = (err_deg(h, yaw), err_deg(r, roll), err_deg(p, pitch));
                    assert!(
                        e.0 <= 0.01 && e.1 <= 0.01 && e.2 <= 0.01,
                        "{frame:?} roll {roll_k}, pitch {pitch_deg}, yaw {yaw_k}: errors {e:?} °"
                    );
                    worst = (worst.0.max(e.0), worst.1.max(e.1), worst.2.max(e.2));
                    count += 1;
                }
            }
        }
    }
    println!(
        "{count} orientations: worst heading {:.5}°, roll {:.5}°, pitch {:.5}°",
        worst.0, worst.1, worst.2
    );
}

/// The TRIAD orientation has no singularity at all: even at pitch exactly ±90° it reproduces the
/// reference rotation.
#[test]
fn orientation_matches_the_reference_including_pitch_90() {
    let mut worst = 0.0f64;
    for pitch_deg in [-90.0f64, -89.99, -60.0, 0.0, 45.0, 89.99, 90.0] {
        for k in 0..24 {
            let (roll, yaw) = (
                (k as f64 * 15.0 - 180.0).to_radians(),
                (k as f64 * 37.0).to_radians(),
            );
            let r = rotation(roll, pitch_deg.to_radians(), yaw);
            let (acc, mag) = readings(r);
            let q = tilt_compensated_orientation(acc, mag, Frame::Ned).unwrap();
            let m = DMat3::from_quat(q.as_dquat());
            // Largest angle between corresponding columns.
            for (a, b) in [
                (m.x_axis, r.x_axis),
                (m.y_axis, r.y_axis),
                (m.z_axis, r.z_axis),
            ] {
                worst = worst.max(a.angle_between(b).to_degrees());
            }
        }
    }
    println!("TRIAD worst axis error {worst:.5}°");
    assert!(worst <= 0.01, "{worst}°");
}

/// The paper's eqs. (3)–(7) exactly as printed.
mod printed {
    /// Eqs. (3), (4): `roll = atan(Ay / (Ax² + Az²))`, `pitch = atan(Ax / (Ax² + Az²))`.
    pub fn roll_pitch(a: [f64; 3]) -> (f64, f64) {
        let den = a[0] * a[0] + a[2] * a[2];
        ((a[1] / den).atan(), (a[0] / den).atan())
    }
    /// Eq. (5) `XH = mx cos β + my sin β sin α + mz sin β cos α` (this one is right).
    pub fn xh(m: [f64; 3], roll: f64, pitch: f64) -> f64 {
        m[0] * pitch.cos() + m[1] * pitch.sin() * roll.sin() + m[2] * pitch.sin() * roll.cos()
    }
    /// Eq. (6) as printed: `YH = my cos α + mz cos β`.
    pub fn yh(m: [f64; 3], roll: f64, pitch: f64) -> f64 {
        m[1] * roll.cos() + m[2] * pitch.cos()
    }
    /// Eq. (7) as printed: `γ = atan(−YH / XH)`, mapped to [0, 360°).
    pub fn heading(xh: f64, yh: f64) -> f64 {
        (-yh / xh).atan().rem_euclid(std::f64::consts::TAU)
    }
}

/// The corrected Euler-angle formulas (NED): roll/pitch with atan2 and the square root, eq. (6) as
/// `YH = my cos φ − mz sin φ`, eq. (7) as `atan2(−YH, XH)`.
mod corrected {
    pub fn roll_pitch(a: [f64; 3]) -> (f64, f64) {
        // Down = −a.
        let d = [-a[0], -a[1], -a[2]];
        (
            d[1].atan2(d[2]),
            (-d[0]).atan2((d[1] * d[1] + d[2] * d[2]).sqrt()),
        )
    }
    pub fn yh(m: [f64; 3], roll: f64) -> f64 {
        m[1] * roll.cos() - m[2] * roll.sin()
    }
    pub fn heading(xh: f64, yh: f64) -> f64 {
        (-yh).atan2(xh).rem_euclid(std::f64::consts::TAU)
    }
}

fn circ_err_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d).to_degrees()
}

/// Each printed error on its own makes headings wrong; with all of them fixed the Euler
/// formulas agree with the reference (and with the vector formulation).
#[test]
fn the_papers_printed_equations_give_wrong_headings() {
    let mut worst = [0.0f64; 5]; // printed all, eqs 3-4 only, eq 6 only, eq 7 only, corrected
    let mut sum_sq = [0.0f64; 5];
    let mut n_wrong_quadrant = 0;
    let mut n = 0;
    for roll_k in -6..=6 {
        for pitch_k in -6..=6 {
            for yaw_k in 0..36 {
                let (roll, pitch, yaw) = (
                    (roll_k as f64 * 7.0).to_radians(),
                    (pitch_k as f64 * 7.0).to_radians(),
                    (yaw_k as f64 * 10.0 + 3.0).to_radians(),
                );
                let (acc, mag) = readings(rotation(roll, pitch, yaw));
                let a = [acc.x as f64, acc.y as f64, acc.z as f64];
                let m = [mag.x as f64, mag.y as f64, mag.z as f64];
                let (pr, pp) = printed::roll_pitch(a);
                let (cr, cp) = corrected::roll_pitch(a);
                let all_printed = printed::heading(printed::xh(m, pr, pp), printed::yh(m, pr, pp));
                let only_34 = corrected::heading(printed::xh(m, pr, pp), corrected::yh(m, pr));
                let only_6 = corrected::heading(printed::xh(m, cr, cp), printed::yh(m, cr, cp));
                let only_7 = printed::heading(printed::xh(m, cr, cp), corrected::yh(m, cr));
                let fixed = corrected::heading(printed::xh(m, cr, cp), corrected::yh(m, cr));
                for ((w, s2), h) in worst.iter_mut().zip(sum_sq.iter_mut()).zip([
                    all_printed,
                    only_34,
                    only_6,
                    only_7,
                    fixed,
                ]) {
                    let e = circ_err_deg(h, yaw);
                    *w = w.max(e);
                    *s2 += e * e;
                }
                if circ_err_deg(only_7, yaw) > 170.0 {
                    n_wrong_quadrant += 1;
                }
                n += 1;
            }
        }
    }
    println!(
        "{n} attitudes with |roll|, |pitch| ≤ 42°: worst heading error — printed eqs. (3)–(7) \
         {:.1}°, only (3)–(4) {:.1}°, only (6) {:.1}°, only (7) {:.1}° ({n_wrong_quadrant} \
         attitudes off by 180°), corrected {:.6}°",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    let rms: Vec<f64> = sum_sq.iter().map(|s2| (s2 / n as f64).sqrt()).collect();
    println!(
        "RMS heading error: printed {:.1}°, only (3)–(4) {:.1}°, only (6) {:.1}°, only (7) {:.1}°, \
         corrected {:.6}°",
        rms[0], rms[1], rms[2], rms[3], rms[4]
    );
    assert!(
        rms[1] > 5.0 && rms[2] > 5.0,
        "typical, not just worst-case, errors"
    );
    assert!(worst[0] > 30.0, "printed formulas: {}°", worst[0]);
    assert!(
        worst[1] > 30.0,
        "eqs. (3)-(4) without the square root: {}°",
        worst[1]
    );
    assert!(worst[2] > 30.0, "eq. (6) as printed: {}°", worst[2]);
    // atan instead of atan2 puts every heading between 90° and 270° in the wrong half.
    assert!(n_wrong_quadrant > n / 3, "{n_wrong_quadrant} of {n}");
    assert!(worst[4] < 1e-3, "corrected Euler formulas: {}°", worst[4]);
}
