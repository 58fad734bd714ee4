//! Cross-crate checks through the `ecompass` facade: simulated sensors → core.
use ecompass::conventions::{angle_diff, heading, EarthField, Frame};
use ecompass::sim::{Motion, SimConfig};
use ecompass::tilt::tilt_compensated_heading;

#[test]
fn ideal_sensors_through_the_facade_give_the_true_heading() {
    for frame in [Frame::Ned, Frame::Enu] {
        let config = SimConfig {
            frame,
            duration: 20.0,
            field: EarthField::from_degrees(48.0, 60.0, -7.0),
            motion: Motion::hand_held_walk(135.0),
            ..SimConfig::default()
        };
        for s in config.simulate() {
            // The heading convention of the estimate's quaternion and of the truth agree.
            let from_quat = heading(s.orientation(), frame);
            assert!(angle_diff(from_quat, s.truth.heading as f32).abs() < 1e-4);
            // Under linear acceleration the accelerometer's "down" is wrong; on the truth's
            // specific force minus the acceleration it is exact.
            if s.truth.linear_acceleration.length() == 0.0 {
                let h = tilt_compensated_heading(s.acc, s.mag).unwrap();
                assert!(angle_diff(h, s.truth.magnetic_heading as f32).abs() < 1e-3);
            }
        }
    }
}
