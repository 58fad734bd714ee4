//! Calibration records: round trips, and every corruption rejected.
use crc::{Crc, CRC_32_ISO_HDLC};
use ecompass_core::calibration::{
    calibrate, AccelCalibration, CalibrationSettings, GyroCalibration, MagCalibration, MagModel,
    RecordError, RECORD_LEN,
};
use glam::{Mat3, Vec3};

fn a_calibration() -> MagCalibration {
    let golden = core::f32::consts::PI * (3.0 - 5f32.sqrt());
    let soft = Mat3::from_cols(
        Vec3::new(1.1, 0.05, -0.02),
        Vec3::new(0.05, 0.92, 0.03),
        Vec3::new(-0.02, 0.03, 1.0),
    );
    let samples: Vec<Vec3> = (0..300)
        .map(|k| {
            let z = 1.0 - (k as f32 + 0.5) / 150.0;
            let r = (1.0 - z * z).sqrt();
            let a = golden * k as f32;
            soft * (47.0 * Vec3::new(r * a.cos(), r * a.sin(), z)) + Vec3::new(12.0, -30.0, 7.0)
        })
        .collect();
    calibrate(&samples, MagModel::Full, &CalibrationSettings::default()).unwrap()
}

#[test]
fn magnetometer_record_round_trips() {
    let cal = a_calibration();
    let bytes = cal.to_bytes();
    assert_eq!(bytes.len(), RECORD_LEN);
    assert_eq!(MagCalibration::from_bytes(&bytes).unwrap(), cal);
    // A longer buffer (e.g. a flash page) holding the record is fine.
    let mut page = [0xFFu8; 256];
    page[..RECORD_LEN].copy_from_slice(&bytes);
    assert_eq!(MagCalibration::from_bytes(&page).unwrap(), cal);
}

#[test]
fn accelerometer_and_gyro_records_round_trip() {
    let acc = AccelCalibration {
        bias: Vec3::new(0.1, -0.2, 0.3),
        correction: Mat3::from_diagonal(Vec3::new(0.98, 1.01, 1.02)),
        fit_error: 0.05,
        model: MagModel::AxisAligned,
    };
    assert_eq!(AccelCalibration::from_bytes(&acc.to_bytes()).unwrap(), acc);
    let gyr = GyroCalibration {
        bias: Vec3::new(0.01, -0.003, 0.002),
        std_error: 1e-4,
    };
    assert_eq!(GyroCalibration::from_bytes(&gyr.to_bytes()).unwrap(), gyr);
    // Records of one kind are not read as another.
    assert!(matches!(
        MagCalibration::from_bytes(&acc.to_bytes()),
        Err(RecordError::WrongKind {
            found: 2,
            expected: 1
        })
    ));
    assert!(matches!(
        AccelCalibration::from_bytes(&gyr.to_bytes()),
        Err(RecordError::WrongKind { .. })
    ));
}

#[test]
fn every_single_bit_flip_is_rejected() {
    let bytes = a_calibration().to_bytes();
    for bit in 0..RECORD_LEN * 8 {
        let mut corrupted = bytes;
        corrupted[bit / 8] ^= 1 << (bit % 8);
        let result = MagCalibration::from_bytes(&corrupted);
        assert!(result.is_err(), "bit {bit} flipped and accepted");
        // Past magic (0..4), version (4) and kind (5) it is the CRC that catches it.
        if bit >= 48 {
            assert!(
                matches!(result, Err(RecordError::BadChecksum { .. })),
                "bit {bit}: {result:?}"
            );
        }
    }
}

#[test]
fn every_truncation_is_rejected() {
    let bytes = a_calibration().to_bytes();
    for len in 0..RECORD_LEN {
        assert_eq!(
            MagCalibration::from_bytes(&bytes[..len]),
            Err(RecordError::Truncated {
                len,
                needed: RECORD_LEN
            })
        );
    }
}

#[test]
fn wrong_version_magic_and_model_are_rejected() {
    let crc = Crc::<u32>::new(&CRC_32_ISO_HDLC);
    let reseal = |mut b: [u8; RECORD_LEN]| {
        let c = crc.checksum(&b[..RECORD_LEN - 4]);
        b[RECORD_LEN - 4..].copy_from_slice(&c.to_le_bytes());
        b
    };
    let bytes = a_calibration().to_bytes();
    // The CRC is the standard one over everything before it.
    assert_eq!(reseal(bytes), bytes);
    let mut v2 = bytes;
    v2[4] = 2;
    assert_eq!(
        MagCalibration::from_bytes(&reseal(v2)),
        Err(RecordError::UnsupportedVersion {
            found: 2,
            supported: 1
        })
    );
    let mut model = bytes;
    model[6] = 9;
    assert_eq!(
        MagCalibration::from_bytes(&reseal(model)),
        Err(RecordError::InvalidModel(9))
    );
    let erased = [0xFFu8; RECORD_LEN];
    assert_eq!(
        MagCalibration::from_bytes(&erased),
        Err(RecordError::BadMagic)
    );
    let mut nan = bytes;
    nan[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(
        MagCalibration::from_bytes(&reseal(nan)),
        Err(RecordError::InvalidValue)
    );
    for e in [
        RecordError::BadMagic,
        RecordError::Truncated { len: 3, needed: 72 },
        RecordError::InvalidValue,
    ] {
        assert!(e.to_string().len() > 20);
    }
}
