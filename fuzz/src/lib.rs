//! The bodies of the fuzz targets, shared by `fuzz_targets/*.rs` (libFuzzer, nightly) and by
//! `tests/regressions.rs` (a plain `cargo test` that replays every file under `regressions/`
//! and `corpus/`).
//!
//! Each body turns the fuzzer's bytes into inputs of one entry point and asserts the library's
//! input policy: no panic (the fuzzer catches those), no non-finite output, a rejected sample
//! leaves the estimator's state unchanged, an accepted calibration is a valid one.
#![forbid(unsafe_code)]

use ecompass_core::calibration::{
    self, AccelCalibration, AccelSettings, CalibrationSettings, GyroBiasEstimator,
    GyroBiasSettings, GyroCalibration, MagCalibration, MagCalibrator, MagModel, RECORD_LEN,
};
use ecompass_core::conventions::Frame;
use ecompass_core::ecompass::{ECompass, ECompassOutput, ECompassSettings};
use ecompass_core::fusion::{Ekf, Estimate, Fusion, FusionSettings, Ukf};
use glam::{Mat3, Quat, Vec3};

/// Reads fuzzer bytes as numbers. A tag byte before each value picks raw IEEE bits (anything:
/// NaN payloads, subnormals, ±∞), a special value, or a plausible sensor reading, so that the
/// fuzzer reaches both the rejection paths and the deep numerical ones.
pub struct Input<'a> {
    data: &'a [u8],
}

const SPECIAL: [f32; 12] = [
    0.0,
    -0.0,
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    f32::MIN,
    f32::MIN_POSITIVE,
    1.0e-40, // subnormal
    f32::EPSILON,
    1.0e30,
    -1.0e-30,
];

impl<'a> Input<'a> {
    /// Wraps the fuzzer's bytes.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }
    /// No bytes left.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
    /// One byte (0 when exhausted).
    pub fn byte(&mut self) -> u8 {
        match self.data.split_first() {
            Some((&b, rest)) => {
                self.data = rest;
                b
            }
            None => 0,
        }
    }
    fn i16(&mut self) -> i16 {
        i16::from_le_bytes([self.byte(), self.byte()])
    }
    /// One number around `scale` (the typical magnitude of the quantity).
    pub fn f32(&mut self, scale: f32) -> f32 {
        match self.byte() % 8 {
            0 => f32::from_bits(u32::from_le_bytes([
                self.byte(),
                self.byte(),
                self.byte(),
                self.byte(),
            ])),
            1 => SPECIAL[self.byte() as usize % SPECIAL.len()],
            // Plausible: ±1.0·scale in 1/32768 steps.
            2..=5 => self.i16() as f32 / 32768.0 * scale,
            // Plausible but up to 100× the scale (saturated, disturbed).
            _ => self.i16() as f32 / 327.68 * scale,
        }
    }
    /// A vector of three such numbers.
    pub fn vec3(&mut self, scale: f32) -> Vec3 {
        Vec3::new(self.f32(scale), self.f32(scale), self.f32(scale))
    }
    /// A vector near `base` (a plausible reading), or an arbitrary one, by a tag byte.
    pub fn vec3_near(&mut self, base: Vec3, scale: f32) -> Vec3 {
        if self.byte().is_multiple_of(4) {
            self.vec3(scale)
        } else {
            base + Vec3::new(self.i16() as f32, self.i16() as f32, self.i16() as f32) / 32768.0
                * scale
                * 0.3
        }
    }
    /// One of the calibration models.
    pub fn model(&mut self) -> MagModel {
        match self.byte() % 5 {
            0 => MagModel::Auto,
            1 => MagModel::HardIron,
            2 => MagModel::AxisAligned,
            3 => MagModel::Full,
            _ => MagModel::Planar,
        }
    }
}

fn assert_finite_vec(v: Vec3, what: &str) {
    assert!(v.is_finite(), "{what} not finite: {v:?}");
}

fn assert_finite_mat(m: Mat3, what: &str) {
    assert!(m.is_finite(), "{what} not finite: {m:?}");
}

/// The eigenvalues of a symmetric 3×3 matrix are all positive (Sylvester's criterion).
fn positive_definite(m: Mat3) -> bool {
    let a = m.to_cols_array_2d();
    let d1 = a[0][0];
    let d2 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    d1 > 0.0 && d2 > 0.0 && m.determinant() > 0.0
}

/// A returned magnetometer calibration is a usable one.
pub fn check_mag_calibration(c: &MagCalibration, settings: &CalibrationSettings) {
    assert_finite_vec(c.hard_iron, "hard iron");
    assert_finite_mat(c.soft_iron, "soft iron");
    assert!(c.field_strength.is_finite() && c.fit_error.is_finite());
    assert!(c.model != MagModel::Auto, "model Auto returned");
    assert!(
        positive_definite(c.soft_iron),
        "soft iron not PD: {:?}",
        c.soft_iron
    );
    assert!(
        c.field_strength >= settings.min_field_strength * 0.999
            && c.field_strength <= settings.max_field_strength * 1.001,
        "field strength {} out of range",
        c.field_strength
    );
}

/// Calibration solver: a sample set (batch), the same samples streamed into a
/// [`MagCalibrator`], and the accelerometer calibration on the first few as poses.
pub fn calibrate(data: &[u8]) {
    let mut input = Input::new(data);
    let model = input.model();
    // The samples lie around a random ellipsoid (so the solver gets past the easy rejections)
    // or are arbitrary, per sample.
    let centre = input.vec3(50.0);
    let radius = 20.0 + (input.byte() as f32);
    let mut samples = Vec::new();
    while !input.is_empty() && samples.len() < 600 {
        let s = if input.byte().is_multiple_of(3) {
            input.vec3(60.0)
        } else {
            let d = Vec3::new(input.i16() as f32, input.i16() as f32, input.i16() as f32);
            let d = d.try_normalize().unwrap_or(Vec3::X);
            centre + d * radius
        };
        samples.push(s);
    }
    let settings = CalibrationSettings::default();
    if let Ok(c) = calibration::calibrate(&samples, model, &settings) {
        check_mag_calibration(&c, &settings);
        for s in &samples {
            let _ = c.apply(*s);
        }
    }
    let mut streaming = MagCalibrator::new(settings);
    for s in &samples {
        let before = streaming.clone();
        if streaming.add(*s).is_err() {
            assert_eq!(
                format!("{before:?}"),
                format!("{streaming:?}"),
                "rejected sample changed the calibrator"
            );
        }
    }
    let coverage = streaming.coverage();
    assert!((0.0..=1.0).contains(&coverage), "coverage {coverage}");
    let _ = streaming.gaps();
    if let Ok(c) = streaming.solve(model) {
        check_mag_calibration(&c, &settings);
        let q = streaming.quality(&c);
        assert!(q.coverage.is_finite() && q.fit_error.is_finite());
    }
    let poses: Vec<Vec3> = samples.iter().take(30).map(|s| *s * 0.2).collect();
    if let Ok(c) = calibration::calibrate_accel(&poses, model, &AccelSettings::default()) {
        assert_finite_vec(c.bias, "accel bias");
        assert_finite_mat(c.correction, "accel correction");
        assert!(c.fit_error.is_finite());
    }
}

fn check_ecompass_output(o: &ECompassOutput) {
    let q = o.orientation;
    assert!(q.is_finite(), "orientation {q:?}");
    assert!(
        (q.length() - 1.0).abs() < 1e-3,
        "orientation not unit: {q:?}"
    );
    for (name, v) in [
        ("heading", o.heading),
        ("roll", o.roll()),
        ("pitch", o.pitch()),
        ("heading_sigma", o.heading_sigma),
        ("turn_rate", o.turn_rate),
    ] {
        assert!(v.is_finite(), "{name} = {v}");
    }
    assert!(
        (0.0..core::f32::consts::TAU).contains(&o.heading),
        "heading {}",
        o.heading
    );
}

/// Skip the inputs of the reported bugs (FUZZING.md, "Known bugs") so that the fuzzer explores
/// past them; `--features unguarded` feeds them too (and then finds them at once).
/// (The ECompass bug it guarded against is fixed, so nothing is skipped any more.)
pub const GUARD_KNOWN_BUGS: bool = false;

/// BUG (reported, `ecompass.rs` / `gating.rs` not ours to change): `ECompass::update` accepts a
/// finite but absurd accelerometer sample (|a| ≳ 10¹⁸ m/s²); its squared norm overflows in the
/// acceleration gate, the heading covariance becomes NaN, and every later sample is rejected.
pub fn known_ecompass_bug(acc: Vec3, mag: Vec3) -> bool {
    acc.abs().max_element() > 1.0e5 || mag.abs().max_element() > 1.0e6
}

/// The eCompass filter on a stream of (acc, mag) pairs.
pub fn ecompass_update(data: &[u8]) {
    ecompass_update_guarded(data, GUARD_KNOWN_BUGS);
}

/// [`ecompass_update`], skipping the known bug's inputs if `guard`.
pub fn ecompass_update_guarded(data: &[u8], guard: bool) {
    let mut input = Input::new(data);
    let frame = if input.byte().is_multiple_of(2) {
        Frame::Ned
    } else {
        Frame::Enu
    };
    let rate = [50.0, 1.0, 1000.0, 13.0][input.byte() as usize % 4];
    let mut compass = ECompass::new(ECompassSettings::new(rate, frame));
    let g = frame.gravity_specific_force();
    let field = Vec3::new(20.0, 0.0, if frame == Frame::Ned { 45.0 } else { -45.0 });
    while !input.is_empty() {
        let acc = input.vec3_near(g, 10.0);
        let mag = input.vec3_near(field, 50.0);
        if guard && known_ecompass_bug(acc, mag) {
            continue;
        }
        let before = compass.clone();
        match compass.update(acc, mag) {
            Ok(o) => check_ecompass_output(&o),
            Err(e) => assert!(
                before == compass,
                "rejected sample ({e:?}, acc {acc:?}, mag {mag:?}) changed the eCompass:\n{before:?}\n{compass:?}"
            ),
        }
    }
}

fn check_estimate(e: &Estimate) {
    assert!(e.quaternion.is_finite(), "quaternion {:?}", e.quaternion);
    assert!(
        (e.quaternion.length() - 1.0).abs() < 1e-3,
        "not unit: {:?}",
        e.quaternion
    );
    assert!(e.euler().roll.is_finite() && e.euler().pitch.is_finite() && e.euler().yaw.is_finite());
    assert!(e.heading_sigma.is_finite() && e.inclination_sigma.is_finite());
    assert_finite_vec(e.gyro_bias, "gyro bias");
}

fn fusion_stream<F: Fusion + Clone + PartialEq>(data: &[u8], make: fn(FusionSettings) -> F) {
    let mut input = Input::new(data);
    let frame = if input.byte().is_multiple_of(2) {
        Frame::Ned
    } else {
        Frame::Enu
    };
    let rate = [100.0, 1.0, 1000.0, 13.0][input.byte() as usize % 4];
    let nine_d = input.byte().is_multiple_of(2);
    let batch = input.byte().is_multiple_of(4);
    let mut filter = make(FusionSettings::new(rate, frame));
    let g = frame.gravity_specific_force();
    let field = Vec3::new(20.0, 0.0, if frame == Frame::Ned { 45.0 } else { -45.0 });
    let (mut gs, mut accs, mut mags) = (Vec::new(), Vec::new(), Vec::new());
    while !input.is_empty() {
        let gyr = input.vec3_near(Vec3::ZERO, 3.0);
        let acc = input.vec3_near(g, 10.0);
        let mag = nine_d.then(|| input.vec3_near(field, 50.0));
        if batch {
            gs.push(gyr);
            accs.push(acc);
            mags.push(mag.unwrap_or(field));
            continue;
        }
        let before = filter.clone();
        match filter.update(gyr, acc, mag) {
            Ok(e) => check_estimate(&e),
            Err(_) => assert!(before == filter, "rejected sample changed the filter"),
        }
    }
    if batch {
        let mut out = vec![Quat::IDENTITY; gs.len()];
        let mag = nine_d.then_some(&mags[..]);
        let rejected = filter.update_batch(&gs, &accs, mag, &mut out).unwrap();
        assert!(rejected <= gs.len());
        assert!(out.iter().all(|q| q.is_finite()), "non-finite batch output");
        // A length mismatch is an error, before anything is fused.
        let before = filter.clone();
        if !gs.is_empty() {
            let mut short = vec![Quat::IDENTITY; gs.len() - 1];
            assert!(filter.update_batch(&gs, &accs, mag, &mut short).is_err());
            assert!(before == filter);
        }
    }
    assert!(filter.quaternion().is_finite());
}

/// The EKF on a stream of (gyr, acc, mag?) samples, one at a time or as a batch.
pub fn ekf_update(data: &[u8]) {
    fusion_stream(data, Ekf::new);
}

/// The UKF on a stream of (gyr, acc, mag?) samples, one at a time or as a batch.
pub fn ukf_update(data: &[u8]) {
    fusion_stream(data, Ukf::new);
}

/// Rewrites the CRC of a 72-byte record so the fuzzer gets past the checksum to the fields.
fn fix_crc(record: &mut [u8]) {
    use crc::{Crc, CRC_32_ISO_HDLC};
    const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);
    let crc = CRC32.checksum(&record[..RECORD_LEN - 4]);
    record[RECORD_LEN - 4..RECORD_LEN].copy_from_slice(&crc.to_le_bytes());
}

/// The record parsers, on raw bytes and (first byte odd) on bytes with a valid header and CRC.
pub fn records(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    if mode % 2 == 1 && bytes.len() >= RECORD_LEN {
        if mode & 2 != 0 {
            bytes[0..5].copy_from_slice(b"ECAL\x01");
        }
        fix_crc(&mut bytes);
    }
    if let Ok(c) = MagCalibration::from_bytes(&bytes) {
        assert_finite_vec(c.hard_iron, "hard iron");
        assert_finite_mat(c.soft_iron, "soft iron");
        assert!(c.field_strength.is_finite() && c.field_strength > 0.0);
        assert!(c.fit_error.is_finite());
        // What was read is what is written back.
        assert_eq!(MagCalibration::from_bytes(&c.to_bytes()), Ok(c));
        let _ = c.apply(Vec3::new(20.0, 0.0, 45.0));
    }
    if let Ok(c) = AccelCalibration::from_bytes(&bytes) {
        assert_finite_vec(c.bias, "accel bias");
        assert_finite_mat(c.correction, "accel correction");
        assert_eq!(AccelCalibration::from_bytes(&c.to_bytes()), Ok(c));
    }
    if let Ok(c) = GyroCalibration::from_bytes(&bytes) {
        assert_finite_vec(c.bias, "gyro bias");
        assert!(c.std_error.is_finite());
        assert_eq!(GyroCalibration::from_bytes(&c.to_bytes()), Ok(c));
    }
    // The gyro bias estimator on the same bytes as a stream, for good measure.
    let mut input = Input::new(rest);
    let mut est = GyroBiasEstimator::new(GyroBiasSettings::default());
    while !input.is_empty() {
        let gyr = input.vec3_near(Vec3::ZERO, 0.1);
        let acc = input.vec3_near(Vec3::new(0.0, 0.0, 9.8), 1.0);
        let dt = input.f32(0.01);
        let before = est;
        if est.update(gyr, acc, dt).is_err() {
            assert!(
                before == est,
                "rejected sample changed the gyro bias estimator"
            );
        }
        if let Some(c) = est.calibration() {
            assert_finite_vec(c.bias, "gyro bias");
        }
    }
}

pub mod drivers;
