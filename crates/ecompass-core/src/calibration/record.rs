//! Fixed-size byte records of the calibrations, for flash or EEPROM (format: [`RECORD_LEN`]).
use super::{AccelCalibration, GyroCalibration, MagCalibration, MagModel};
use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};
use glam::{Mat3, Vec3};

/// Length of every calibration record, bytes: 72, little-endian:
///
/// | bytes | content |
/// |---|---|
/// | 0..4 | magic `ECAL` |
/// | 4 | format version (1) |
/// | 5 | kind: 1 magnetometer, 2 accelerometer, 3 gyroscope |
/// | 6 | model (0 auto, 1 hard iron, 2 axis-aligned, 3 full, 4 planar) |
/// | 7 | reserved, 0 |
/// | 8..68 | 15 × f32 parameters (unused ones 0) |
/// | 68..72 | CRC-32 (ISO-HDLC, the zlib/Ethernet one) of bytes 0..68 |
///
/// Magnetometer: hard iron (3), soft iron column-major (9), field strength, fit error.
/// Accelerometer: bias (3), correction column-major (9), fit error. Gyroscope: bias (3),
/// standard error. A record that is too short, has another magic, version or kind, a bad CRC,
/// an unknown model or a non-finite parameter is rejected with a [`RecordError`].
pub const RECORD_LEN: usize = 72;
const MAGIC: [u8; 4] = *b"ECAL";
const VERSION: u8 = 1;
const PAYLOAD: usize = 15;
const CRC_AT: usize = 8 + 4 * PAYLOAD;
const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

const KIND_MAG: u8 = 1;
const KIND_ACCEL: u8 = 2;
const KIND_GYRO: u8 = 3;

/// Why a stored record was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecordError {
    /// Fewer bytes than a record.
    Truncated {
        /// Bytes given.
        len: usize,
        /// Bytes a record has.
        needed: usize,
    },
    /// The bytes do not start with the record magic: not a calibration record (erased flash?).
    BadMagic,
    /// A record format this version cannot read.
    UnsupportedVersion {
        /// The record's version.
        found: u8,
        /// The version this code reads.
        supported: u8,
    },
    /// A record of another calibration (e.g. an accelerometer record read as a magnetometer's).
    WrongKind {
        /// The record's kind code.
        found: u8,
        /// The kind expected.
        expected: u8,
    },
    /// The CRC does not match: the record is corrupted.
    BadChecksum {
        /// CRC stored in the record.
        stored: u32,
        /// CRC of the record's contents.
        computed: u32,
    },
    /// Unknown model code.
    InvalidModel(u8),
    /// A parameter is not finite or out of its domain.
    InvalidValue,
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Truncated { len, needed } => write!(
                f,
                "calibration record truncated: {len} bytes, a record has {needed}; re-read or recalibrate"
            ),
            Self::BadMagic => write!(
                f,
                "no calibration record here (bad magic); calibrate and store one"
            ),
            Self::UnsupportedVersion { found, supported } => write!(
                f,
                "calibration record version {found} is not supported (this code reads {supported}); recalibrate"
            ),
            Self::WrongKind { found, expected } => write!(
                f,
                "calibration record of kind {found}, expected kind {expected}; check the storage address"
            ),
            Self::BadChecksum { stored, computed } => write!(
                f,
                "calibration record corrupted (CRC {stored:#010x}, contents give {computed:#010x}); recalibrate"
            ),
            Self::InvalidModel(code) => write!(
                f,
                "calibration record has unknown model code {code}; recalibrate"
            ),
            Self::InvalidValue => write!(
                f,
                "calibration record holds an invalid parameter; recalibrate"
            ),
        }
    }
}

impl core::error::Error for RecordError {}

fn encode(kind: u8, model: u8, values: &[f32]) -> [u8; RECORD_LEN] {
    let mut out = [0u8; RECORD_LEN];
    out[0..4].copy_from_slice(&MAGIC);
    out[4] = VERSION;
    out[5] = kind;
    out[6] = model;
    for (i, v) in values.iter().take(PAYLOAD).enumerate() {
        out[8 + 4 * i..12 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    let crc = CRC32.checksum(&out[..CRC_AT]);
    out[CRC_AT..].copy_from_slice(&crc.to_le_bytes());
    out
}

fn decode(bytes: &[u8], kind: u8) -> Result<(u8, [f32; PAYLOAD]), RecordError> {
    if bytes.len() < RECORD_LEN {
        return Err(RecordError::Truncated {
            len: bytes.len(),
            needed: RECORD_LEN,
        });
    }
    let record = &bytes[..RECORD_LEN];
    if record[0..4] != MAGIC {
        return Err(RecordError::BadMagic);
    }
    // The version first: another version may lay out (and checksum) its record differently.
    if record[4] != VERSION {
        return Err(RecordError::UnsupportedVersion {
            found: record[4],
            supported: VERSION,
        });
    }
    let stored = u32::from_le_bytes([
        record[CRC_AT],
        record[CRC_AT + 1],
        record[CRC_AT + 2],
        record[CRC_AT + 3],
    ]);
    let computed = CRC32.checksum(&record[..CRC_AT]);
    if stored != computed {
        return Err(RecordError::BadChecksum { stored, computed });
    }
    if record[5] != kind {
        return Err(RecordError::WrongKind {
            found: record[5],
            expected: kind,
        });
    }
    let mut values = [0f32; PAYLOAD];
    for (i, v) in values.iter_mut().enumerate() {
        let at = 8 + 4 * i;
        *v = f32::from_le_bytes([record[at], record[at + 1], record[at + 2], record[at + 3]]);
        if !v.is_finite() {
            return Err(RecordError::InvalidValue);
        }
    }
    Ok((record[6], values))
}

fn mat(values: &[f32]) -> Mat3 {
    let mut cols = [0f32; 9];
    cols.copy_from_slice(&values[..9]);
    Mat3::from_cols_array(&cols)
}

impl MagCalibration {
    /// The calibration as a [`RECORD_LEN`]-byte record (format: [`RECORD_LEN`]).
    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut v = [0f32; PAYLOAD];
        v[0..3].copy_from_slice(&self.hard_iron.to_array());
        v[3..12].copy_from_slice(&self.soft_iron.to_cols_array());
        v[12] = self.field_strength;
        v[13] = self.fit_error;
        encode(KIND_MAG, self.model.code(), &v)
    }

    /// Reads a record written by [`to_bytes`](Self::to_bytes) (the first [`RECORD_LEN`] bytes
    /// of `bytes`).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RecordError> {
        let (model, v) = decode(bytes, KIND_MAG)?;
        let model = MagModel::from_code(model).ok_or(RecordError::InvalidModel(model))?;
        if !(v[12] > 0.0) {
            return Err(RecordError::InvalidValue);
        }
        Ok(Self {
            hard_iron: Vec3::from_slice(&v[0..3]),
            soft_iron: mat(&v[3..12]),
            field_strength: v[12],
            fit_error: v[13],
            model,
        })
    }
}

impl AccelCalibration {
    /// The calibration as a [`RECORD_LEN`]-byte record.
    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut v = [0f32; PAYLOAD];
        v[0..3].copy_from_slice(&self.bias.to_array());
        v[3..12].copy_from_slice(&self.correction.to_cols_array());
        v[12] = self.fit_error;
        encode(KIND_ACCEL, self.model.code(), &v)
    }

    /// Reads a record written by [`to_bytes`](Self::to_bytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RecordError> {
        let (model, v) = decode(bytes, KIND_ACCEL)?;
        let model = MagModel::from_code(model).ok_or(RecordError::InvalidModel(model))?;
        Ok(Self {
            bias: Vec3::from_slice(&v[0..3]),
            correction: mat(&v[3..12]),
            fit_error: v[12],
            model,
        })
    }
}

impl GyroCalibration {
    /// The calibration as a [`RECORD_LEN`]-byte record.
    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut v = [0f32; PAYLOAD];
        v[0..3].copy_from_slice(&self.bias.to_array());
        v[3] = self.std_error;
        encode(KIND_GYRO, 0, &v)
    }

    /// Reads a record written by [`to_bytes`](Self::to_bytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RecordError> {
        let (_, v) = decode(bytes, KIND_GYRO)?;
        Ok(Self {
            bias: Vec3::from_slice(&v[0..3]),
            std_error: v[3],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_the_standard_crc32() {
        assert_eq!(CRC32.checksum(b"123456789"), 0xCBF4_3926);
    }
}
