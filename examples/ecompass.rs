//! The whole ecompass pipeline on a simulated device, end to end.
//!
//! `cargo run --release --example ecompass`
//!
//! A device with hard and soft iron on its board and noisy sensors turns a full circle on a
//! slightly wobbling table at a mid-latitude site. Each stage of the pipeline is run in turn —
//! raw tilt compensation, calibration, the eCompass Kalman filter, gyro-aided EKF/UKF fusion —
//! and its heading error against the simulator's truth is printed.
use ecompass::calibration::{
    calibrate, CalibrationSettings, MagCalibration, MagCalibrator, MagModel,
};
use ecompass::conventions::{angle_diff, EarthField, Frame};
use ecompass::ecompass::{ECompass, ECompassSettings};
use ecompass::fusion::{Ekf, Estimate, FusionSettings, Ukf};
use ecompass::glam::{DMat3, DVec3, Quat, Vec3};
use ecompass::sim::{
    AccErrors, AnomalyFrame, Disturbance, Envelope, GyroErrors, MagErrors, Motion, Sample,
    SimConfig,
};
use ecompass::tilt::tilt_compensated_heading;

fn rms(values: &[f64]) -> f64 {
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

fn main() {
    let field = EarthField::from_degrees(50.0, 66.0, 3.5);
    let hard_iron = DVec3::new(28.0, -41.0, 12.5);
    let soft_iron = DMat3::from_cols(
        DVec3::new(1.12, 0.06, -0.03),
        DVec3::new(0.06, 0.91, 0.08),
        DVec3::new(-0.03, 0.08, 1.04),
    );
    let config = SimConfig {
        seed: 2026,
        sample_rate: 50.0,
        duration: 72.0,
        field,
        motion: Motion::wobbling_turntable(5.0, 8.0),
        mag: MagErrors {
            hard_iron,
            soft_iron,
            noise_sigma: 0.5,
            ..MagErrors::default()
        },
        acc: AccErrors {
            noise_sigma: 0.05,
            ..AccErrors::default()
        },
        gyr: GyroErrors::default(),
        ..SimConfig::default()
    };
    let samples = config.simulate();

    println!(
        "ecompass {} — simulated device, {} samples at {} Hz",
        env!("CARGO_PKG_VERSION"),
        samples.len(),
        config.sample_rate
    );
    println!();
    println!(
        "Site:      |B| = {:.1} µT, dip = {:.1}°, declination = {:+.1}°",
        field.intensity,
        field.inclination.to_degrees(),
        field.declination.to_degrees()
    );
    println!(
        "Device:    hard iron = ({:+.1}, {:+.1}, {:+.1}) µT",
        hard_iron.x, hard_iron.y, hard_iron.z
    );
    println!(
        "           soft iron = [{:.2} {:+.2} {:+.2}; {:+.2} {:.2} {:+.2}; {:+.2} {:+.2} {:.2}]",
        soft_iron.x_axis.x,
        soft_iron.y_axis.x,
        soft_iron.z_axis.x,
        soft_iron.x_axis.y,
        soft_iron.y_axis.y,
        soft_iron.z_axis.y,
        soft_iron.x_axis.z,
        soft_iron.y_axis.z,
        soft_iron.z_axis.z
    );
    println!(
        "           noise σ: mag {} µT, acc {} m/s²",
        config.mag.noise_sigma, config.acc.noise_sigma
    );
    println!("Motion:    a full turn at 5°/s on a table wobbling ±8°");
    println!();
    println!("Stage 1 — uncalibrated tilt-compensated compass (raw sensors → heading)");
    println!(
        "  {:>6}  {:>9}  {:>9}  {:>9}  {:>9}  {:>8}",
        "t [s]", "roll [°]", "pitch [°]", "true [°]", "raw [°]", "err [°]"
    );
    let mut errors = Vec::with_capacity(samples.len());
    for (i, s) in samples.iter().enumerate() {
        let Ok(raw) = tilt_compensated_heading(s.acc, s.mag) else {
            continue;
        };
        // The compass measures magnetic heading; the declination turns it into true heading.
        let raw_true = raw as f64 + field.declination as f64;
        let err = angle_diff(raw_true as f32, s.truth.heading as f32).to_degrees() as f64;
        errors.push(err);
        if i % 300 == 0 {
            println!(
                "  {:>6.1}  {:>9.1}  {:>9.1}  {:>9.1}  {:>9.1}  {:>+8.1}",
                s.time,
                s.truth.roll.to_degrees(),
                s.truth.pitch.to_degrees(),
                s.truth.heading.to_degrees(),
                raw_true.to_degrees().rem_euclid(360.0),
                err
            );
        }
    }
    let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    println!("  heading error: RMS {:.1}°, max {:.1}°", rms(&errors), max);
    let calibration = stage_calibration(&config, &samples);
    stage_ecompass(&config, &samples, &calibration);
    stage_fusion(&config, &calibration);
}

/// RMS and max |error| (degrees) of the heading over `samples`, with the magnetometer corrected
/// by `correct`.
fn heading_errors(
    config: &SimConfig,
    samples: &[Sample],
    correct: impl Fn(Vec3) -> Vec3,
) -> (f64, f64) {
    let mut errors = Vec::with_capacity(samples.len());
    for s in samples {
        let Ok(h) = tilt_compensated_heading(s.acc, correct(s.mag)) else {
            continue;
        };
        let h_true = h + config.field.declination;
        errors.push(angle_diff(h_true, s.truth.heading as f32).to_degrees() as f64);
    }
    let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    (rms(&errors), max)
}

/// Stage: magnetometer calibration. The user first turns the device through a one-minute
/// calibration tumble (streamed into the 4 KiB `MagCalibrator`, which shows coverage and what
/// is missing); the solution is compared with the simulator's truth and applied to the
/// turntable run. A planar fit of the turntable run itself (with the site's field) is shown as
/// the alternative for devices that cannot be tumbled.
fn stage_calibration(config: &SimConfig, samples: &[Sample]) -> MagCalibration {
    println!();
    println!("Stage 2 — magnetometer calibration (hard and soft iron)");
    // The calibration dance: the same device, a 60 s tumble at 10 Hz.
    let dance = SimConfig {
        seed: config.seed + 1,
        sample_rate: 10.0,
        duration: 60.0,
        motion: Motion::tumble(),
        ..config.clone()
    };
    let mut calibrator = MagCalibrator::new(CalibrationSettings::default());
    println!(
        "  tumble, streamed into the {}-byte calibrator:",
        core::mem::size_of::<MagCalibrator>()
    );
    for (i, s) in dance.simulate().iter().enumerate() {
        if calibrator.add(s.mag).is_err() {
            continue; // a bad sample is rejected and changes nothing
        }
        if (i + 1) % 100 == 0 {
            let hints: Vec<&str> = calibrator
                .gaps()
                .iter()
                .map(|a| a.hint(Frame::Ned))
                .collect();
            println!(
                "    t = {:>4.0} s  coverage {:>3.0} %  {}",
                s.time,
                calibrator.coverage() * 100.0,
                if hints.is_empty() {
                    "every axis has pointed along the field".to_string()
                } else {
                    format!("still to do: {}", hints.join(", "))
                }
            );
        }
    }
    let cal = match calibrator.solve(MagModel::Auto) {
        Ok(cal) => cal,
        Err(e) => {
            println!("  calibration failed: {e}");
            return MagCalibration::default();
        }
    };
    let quality = calibrator.quality(&cal);
    let (h, t) = (cal.hard_iron, config.mag.hard_iron);
    println!(
        "  model {:?} from {} stored samples: fit error {:.2} %, residual {:.2} µT RMS",
        cal.model,
        calibrator.len(),
        quality.fit_error,
        quality.residual_rms
    );
    println!(
        "  hard iron found ({:+6.2}, {:+6.2}, {:+6.2}) µT",
        h.x, h.y, h.z
    );
    println!(
        "            true  ({:+6.2}, {:+6.2}, {:+6.2}) µT",
        t.x, t.y, t.z
    );
    // W·S is the identity times the field's scale for a perfect symmetric correction.
    let ws = cal.soft_iron.as_dmat3() * config.mag.soft_iron;
    let scale = ws.determinant().cbrt();
    let off = (ws / scale - ecompass::glam::DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0f64, |m, e| m.max(e.abs()));
    println!(
        "  soft iron: W·S = {:.4}·(I + E), max |E| = {:.4} (0 = perfect); field strength {:.1} µT",
        scale, off, cal.field_strength
    );
    let (raw_rms, raw_max) = heading_errors(config, samples, |m| m);
    let (cal_rms, cal_max) = heading_errors(config, samples, |m| cal.apply(m));
    println!("  turntable heading error: raw RMS {raw_rms:.2}° (max {raw_max:.1}°) → calibrated RMS {cal_rms:.2}° (max {cal_max:.1}°)");
    // What the calibration alone contributes: noise-free readings of the same poses, true tilt.
    let clean: Vec<Sample> = samples
        .iter()
        .map(|s| {
            let mut c = *s;
            c.mag = (config.mag.soft_iron * s.truth.field_body + config.mag.hard_iron).as_vec3();
            c.acc = s.truth.specific_force.as_vec3();
            c
        })
        .collect();
    let (only_rms, only_max) = heading_errors(config, &clean, |m| cal.apply(m));
    println!("  of which the calibration itself (noise-free readings, true tilt): RMS {only_rms:.3}° (max {only_max:.3}°); the rest is sensor noise");
    // The alternative without a tumble: a planar fit of the turntable run, with the site's field.
    let mags: Vec<Vec3> = samples.iter().map(|s| s.mag).collect();
    let planar_settings = CalibrationSettings {
        known_field: Some(config.field),
        ..CalibrationSettings::default()
    };
    match calibrate(&mags, MagModel::Auto, &planar_settings) {
        Ok(planar) => {
            let (p_rms, p_max) = heading_errors(config, samples, |m| planar.apply(m));
            println!(
                "  planar fit of the turntable run itself: model {:?} → heading RMS {p_rms:.2}° (max {p_max:.1}°)",
                planar.model
            );
        }
        Err(e) => println!("  planar fit of the turntable run: {e}"),
    }
    let record = cal.to_bytes();
    println!(
        "  stored as a {}-byte record (CRC-32); read back equal: {}",
        record.len(),
        MagCalibration::from_bytes(&record) == Ok(cal)
    );
    cal
}

/// Stage: the Kalman-filtered eCompass (tilt compensation + heading filter + disturbance
/// gating), raw vs filtered heading error, true heading with the declination.
fn stage_ecompass(config: &SimConfig, samples: &[Sample], calibration: &MagCalibration) {
    println!();
    println!("Stage 3 — eCompass Kalman filter (calibrated sensors → heading, σ, flags)");
    let settings = ECompassSettings {
        mag_noise: config.mag.noise_sigma as f32,
        acc_noise: config.acc.noise_sigma as f32,
        // The compass measures magnetic heading; the site's declination makes it true heading.
        declination: config.field.declination,
        ..ECompassSettings::new(config.sample_rate as f32, config.frame)
    };
    let mut compass = ECompass::new(settings);
    println!(
        "  {:>6}  {:>9}  {:>9}  {:>9}  {:>8}  {:>8}  {:>7}  {:>5}",
        "t [s]", "true [°]", "raw [°]", "filt [°]", "raw err", "filt err", "σ [°]", "flags"
    );
    let (mut raw_errors, mut filtered_errors) = (Vec::new(), Vec::new());
    let mut within_2_sigma = 0usize;
    for (i, s) in samples.iter().enumerate() {
        let mag = calibration.apply(s.mag);
        let Ok(out) = compass.update(s.acc, mag) else {
            continue;
        };
        let Ok(raw) = tilt_compensated_heading(s.acc, mag) else {
            continue;
        };
        let raw_true = raw + config.field.declination;
        let truth = s.truth.heading as f32;
        let raw_err = angle_diff(raw_true, truth).to_degrees() as f64;
        let err = angle_diff(out.heading, truth).to_degrees() as f64;
        // Skip the first second while the filter and the field reference settle.
        if s.time >= 1.0 {
            raw_errors.push(raw_err);
            filtered_errors.push(err);
            if err.abs() <= 2.0 * out.heading_sigma.to_degrees() as f64 {
                within_2_sigma += 1;
            }
        }
        if i % 300 == 0 {
            let flags = match (out.magnetic_disturbance, out.accelerating) {
                (true, true) => "M A",
                (true, false) => "M",
                (false, true) => "A",
                (false, false) => "-",
            };
            println!(
                "  {:>6.1}  {:>9.1}  {:>9.1}  {:>9.1}  {:>+8.2}  {:>+8.2}  {:>7.2}  {:>5}",
                s.time,
                s.truth.heading.to_degrees(),
                raw_true.to_degrees().rem_euclid(360.0),
                out.heading.to_degrees(),
                raw_err,
                err,
                out.heading_sigma.to_degrees(),
                flags
            );
        }
    }
    let max = |v: &[f64]| v.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    println!(
        "  heading error from 1 s: raw tilt-compensated RMS {:.2}° (max {:.1}°), filtered RMS {:.2}° (max {:.1}°)",
        rms(&raw_errors),
        max(&raw_errors),
        rms(&filtered_errors),
        max(&filtered_errors)
    );
    println!(
        "  σ honest: |error| ≤ 2σ in {:.0} % of samples",
        100.0 * within_2_sigma as f64 / filtered_errors.len().max(1) as f64
    );

    {
        // True north for a real place: Minsk (the source paper's city), mid-2026.
        let site = ecompass::geomagnetic::magnetic_field(53.9, 27.57, 0.2, 2026.5)
            .expect("inside the WMM's range");
        println!(
            "  WMM2025 at 53.90° N 27.57° E, 2026.5: D = {:+.2}°, I = {:.2}°, F = {:.0} nT, \
             H = {:.0} nT, warning: {}",
            site.declination.to_degrees(),
            site.inclination.to_degrees(),
            site.total_intensity * 1000.0,
            site.horizontal_intensity * 1000.0,
            site.warning.map_or("none", |w| w.as_str())
        );
        if let Some(out) = compass.output() {
            let magnetic = out.heading - config.field.declination;
            println!(
                "  there the last magnetic heading {:.1}° would be a true heading of {:.1}°",
                ecompass::conventions::wrap_360_deg(magnetic.to_degrees()),
                site.true_heading(magnetic).to_degrees()
            );
        }
    }
}

/// Heading and inclination error (degrees) of an estimate against the truth.
fn fusion_errors(q: Quat, truth: Quat) -> (f64, f64) {
    let mut e = q * truth.inverse();
    if e.w < 0.0 {
        e = -e;
    }
    let heading = 2.0 * (e.z / e.w).abs().atan();
    let incl = 2.0 * (e.w * e.w + e.z * e.z).sqrt().min(1.0).acos();
    (heading.to_degrees() as f64, incl.to_degrees() as f64)
}

/// Stage: gyro-aided fusion (EKF and UKF): orientation, heading and inclination σ, gyro bias,
/// rest / disturbance flags, through a magnetic disturbance.
fn stage_fusion(config: &SimConfig, calibration: &MagCalibration) {
    let bias_deg = DVec3::new(0.6, -0.4, 0.9);
    let magnet = Disturbance::Magnet {
        envelope: Envelope {
            start: 40.0,
            duration: 10.0,
            ramp: 0.5,
        },
        field: DVec3::new(15.0, -12.0, 5.0), // µT, fixed in the room
        frame: AnomalyFrame::Earth,
    };
    let config = SimConfig {
        gyr: GyroErrors {
            bias: bias_deg * 1f64.to_radians(),
            ..config.gyr
        },
        disturbances: vec![magnet],
        ..config.clone()
    };
    let samples = config.simulate();
    println!();
    println!(
        "Stage 4 — gyro-aided fusion, EKF and UKF (gyro + accelerometer + calibrated magnetometer)"
    );
    println!(
        "  the same turn, now with a gyro bias of ({:+.1}, {:+.1}, {:+.1}) °/s and a magnet near the path at 40–50 s",
        bias_deg.x, bias_deg.y, bias_deg.z
    );
    let mut settings = FusionSettings::new(config.sample_rate as f32, config.frame);
    settings.declination = config.field.declination; // true heading out
    settings.mag_noise = config.mag.noise_sigma as f32;
    settings.acc_noise = config.acc.noise_sigma as f32;
    settings.gyro_noise_density = (config.gyr.noise_sigma / config.sample_rate.sqrt()) as f32;
    settings.gyro_bias_random_walk = config.gyr.bias_random_walk as f32;
    let mut ekf = Ekf::new(settings);
    let mut ukf = Ukf::new(settings);
    println!(
        "  {:>6}  {:>9}  {:>9}  {:>8}  {:>8}  {:>8}  {:>8}  {:>11}  {:>6}",
        "t [s]",
        "true [°]",
        "EKF [°]",
        "err [°]",
        "σ_h [°]",
        "incl [°]",
        "UKF err",
        "bias_z[°/s]",
        "magnet"
    );
    let (mut ekf_h, mut ekf_i, mut ukf_h) = (Vec::new(), Vec::new(), Vec::new());
    let mut last: Option<Estimate> = None;
    for (i, s) in samples.iter().enumerate() {
        let mag = calibration.apply(s.mag);
        let (Ok(e), Ok(u)) = (
            ekf.update(s.gyr, s.acc, Some(mag)),
            ukf.update(s.gyr, s.acc, Some(mag)),
        ) else {
            continue;
        };
        let (h, incl) = fusion_errors(e.quaternion, s.orientation());
        let (uh, _) = fusion_errors(u.quaternion, s.orientation());
        // As in stage 3, the first second (the start-up) is left out of the figures.
        if s.time >= 1.0 {
            ekf_h.push(h);
            ekf_i.push(incl);
            ukf_h.push(uh);
        }
        if i % 300 == 0 {
            println!(
                "  {:>6.1}  {:>9.1}  {:>9.1}  {:>8.2}  {:>8.2}  {:>8.2}  {:>8.2}  {:>11.3}  {:>6}",
                s.time,
                s.truth.heading.to_degrees(),
                e.euler().yaw.to_degrees(),
                h,
                e.heading_sigma.to_degrees(),
                incl,
                uh,
                e.gyro_bias.z.to_degrees(),
                if e.mag_disturbed { "held" } else { "used" }
            );
        }
        last = Some(e);
    }
    let max = |v: &[f64]| v.iter().fold(0.0f64, |m, e| m.max(*e));
    // The first 5 s are the start-up with an unknown bias; after them the worst error counts.
    let settled = (4.0 * config.sample_rate) as usize;
    let after = |v: &[f64]| max(v.get(settled..).unwrap_or(&[]));
    println!(
        "  EKF heading error from 1 s: RMS {:.2}°, max {:.2}° (after the first 5 s {:.2}°); inclination RMS {:.2}°",
        rms(&ekf_h),
        max(&ekf_h),
        after(&ekf_h),
        rms(&ekf_i)
    );
    println!(
        "  UKF heading error from 1 s: RMS {:.2}°, max {:.2}° (after the first 5 s {:.2}°)",
        rms(&ukf_h),
        max(&ukf_h),
        after(&ukf_h)
    );
    if let Some(e) = last {
        let b = e.gyro_bias * 57.29578;
        println!(
            "  gyro bias learnt: ({:+.2}, {:+.2}, {:+.2}) °/s (true ({:+.1}, {:+.1}, {:+.1}))",
            b.x, b.y, b.z, bias_deg.x, bias_deg.y, bias_deg.z
        );
    }
}
