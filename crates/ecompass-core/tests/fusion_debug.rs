use ecompass_core::conventions::Frame;
use ecompass_core::fusion::{Ekf, FusionSettings};
use ecompass_core::sim::{GyroErrors, Motion, SimConfig};
use glam::DVec3;

#[test]
fn debug() {
    for frame in [Frame::Ned, Frame::Enu] {
    let cfg = SimConfig { duration: 60.0, frame, motion: Motion::tumble(), gyr: GyroErrors { bias: DVec3::new(0.01, -0.01, 0.02), ..GyroErrors::IDEAL }, ..SimConfig::default() };
    let samples = cfg.simulate();
    let mut ekf = Ekf::new(FusionSettings::new(100.0, frame));
    for (i, s) in samples.iter().enumerate() {
        let e = ekf.update(s.gyr, s.acc, Some(s.mag)).unwrap();
        if i % 500 == 0 {
            let err = e.quaternion.angle_between(s.orientation()).to_degrees();
            println!("{frame:?} t={:.1} err={err:.3} bias={:?} hs={:.3} is={:.3}", s.time, e.gyro_bias, e.heading_sigma.to_degrees(), e.inclination_sigma.to_degrees());
        }
    }
    }
}
