//! The sensor log embedded in the image, and its binary format.
//!
//! `data/log.bin` is a simulated device (hard and soft iron on the board, noisy MEMS sensors),
//! made on the host by `cargo run --example gen_log --target <host>` with `ecompass-core`'s
//! simulator. Two segments, one after the other, at one sample rate:
//!
//! 1. **calibration**: the device is tumbled through all orientations (what a user does when the
//!    compass asks for a figure-of-eight), for the streaming magnetometer calibration;
//! 2. **run**: the device is carried and turned, for the heading estimators.
//!
//! Little-endian throughout. A 64-byte header, then one 40-byte record per sample:
//!
//! | offset | header field | type |
//! |---|---|---|
//! | 0 | magic `ECLG` | 4 bytes |
//! | 4 | format version (1) | u32 |
//! | 8 | samples in the calibration segment | u32 |
//! | 12 | samples in the run segment | u32 |
//! | 16 | sample rate, Hz | f32 |
//! | 20 | field intensity, µT | f32 |
//! | 24 | field inclination (dip), rad | f32 |
//! | 28 | declination, rad | f32 |
//! | 32 | frame: 0 = NED, 1 = ENU | u32 |
//! | 36 | seed of the simulation | u32 |
//! | 40 | true hard iron x, y, z, µT (what the calibration should find) | 3 × f32 |
//! | 52 | true gyroscope bias x, y, z, rad/s (what the EKF/UKF should find) | 3 × f32 |
//!
//! A record: accelerometer (specific force, m/s²), gyroscope (rad/s), magnetometer (µT), each
//! x, y, z as f32 in the body frame, then the true magnetic heading (rad, `[0, 2π)`), f32.
use ecompass_core::conventions::{EarthField, Frame};
use ecompass_core::glam::Vec3;

/// The first four bytes of a log.
pub const MAGIC: [u8; 4] = *b"ECLG";
/// The format version this crate reads and writes.
pub const VERSION: u32 = 2;
/// Header length, bytes.
pub const HEADER_LEN: usize = 64;
/// Record length, bytes.
pub const RECORD_LEN: usize = 40;

/// The log in the image. In the firmware it sits in its own flash section (`.ecompass_log`, see
/// `memory.x`) so that the code's own flash figure (`.text` + `.rodata`) does not include it.
#[cfg_attr(target_os = "none", link_section = ".ecompass_log")]
pub static LOG_BYTES: Aligned<{ include_bytes!("../data/log.bin").len() }> =
    Aligned(*include_bytes!("../data/log.bin"));

/// A 4-byte-aligned byte array (`include_bytes!` promises no alignment).
#[repr(C, align(4))]
pub struct Aligned<const N: usize>(pub [u8; N]);

/// One sample of the log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// Accelerometer (specific force), body frame, m/s².
    pub acc: Vec3,
    /// Gyroscope, body frame, rad/s.
    pub gyr: Vec3,
    /// Magnetometer (uncalibrated), body frame, µT.
    pub mag: Vec3,
    /// True magnetic heading of the body x axis, rad in `[0, 2π)` (the simulator's truth).
    pub heading: f32,
}

impl Record {
    /// The record as it is stored.
    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut out = [0u8; RECORD_LEN];
        let values = [
            self.acc.x,
            self.acc.y,
            self.acc.z,
            self.gyr.x,
            self.gyr.y,
            self.gyr.z,
            self.mag.x,
            self.mag.y,
            self.mag.z,
            self.heading,
        ];
        for (chunk, v) in out.chunks_exact_mut(4).zip(values) {
            chunk.copy_from_slice(&v.to_le_bytes());
        }
        out
    }

    fn from_bytes(b: &[u8]) -> Self {
        let f = |i: usize| f32_at(b, 4 * i);
        Record {
            acc: Vec3::new(f(0), f(1), f(2)),
            gyr: Vec3::new(f(3), f(4), f(5)),
            mag: Vec3::new(f(6), f(7), f(8)),
            heading: f(9),
        }
    }
}

/// What the header says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Header {
    /// Samples in the calibration segment (they come first).
    pub calibration_samples: u32,
    /// Samples in the run segment.
    pub run_samples: u32,
    /// Sample rate, Hz.
    pub sample_rate: f32,
    /// The Earth's field at the simulated site.
    pub field: EarthField,
    /// Earth and body frame convention of all vectors.
    pub frame: Frame,
    /// Seed of the simulation.
    pub seed: u32,
    /// The simulated board's hard iron, µT, body frame (the truth behind the calibration).
    pub hard_iron: Vec3,
    /// The simulated gyroscope's bias, rad/s, body frame (the truth behind the EKF/UKF bias).
    pub gyro_bias: Vec3,
}

impl Header {
    /// The header as it is stored.
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut out = [0u8; HEADER_LEN];
        out[0..4].copy_from_slice(&MAGIC);
        out[4..8].copy_from_slice(&VERSION.to_le_bytes());
        out[8..12].copy_from_slice(&self.calibration_samples.to_le_bytes());
        out[12..16].copy_from_slice(&self.run_samples.to_le_bytes());
        out[16..20].copy_from_slice(&self.sample_rate.to_le_bytes());
        out[20..24].copy_from_slice(&self.field.intensity.to_le_bytes());
        out[24..28].copy_from_slice(&self.field.inclination.to_le_bytes());
        out[28..32].copy_from_slice(&self.field.declination.to_le_bytes());
        let frame: u32 = match self.frame {
            Frame::Ned => 0,
            Frame::Enu => 1,
        };
        out[32..36].copy_from_slice(&frame.to_le_bytes());
        out[36..40].copy_from_slice(&self.seed.to_le_bytes());
        let vectors = [self.hard_iron, self.gyro_bias];
        for (i, v) in vectors.iter().flat_map(|v| v.to_array()).enumerate() {
            out[40 + 4 * i..44 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        out
    }
}

/// Why a byte string is not a log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogError {
    /// Shorter than its header, or than the records its header announces.
    Truncated,
    /// Not `ECLG`.
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion(u32),
    /// A frame code other than 0 (NED) or 1 (ENU).
    BadFrame(u32),
}

impl LogError {
    /// Writes what `Display` shows, through `write_str` alone (no `core::fmt` machinery in the
    /// firmware: see [`crate::report`]).
    pub fn write_to<W: core::fmt::Write + ?Sized>(&self, w: &mut W) -> core::fmt::Result {
        match *self {
            LogError::Truncated => w.write_str("truncated"),
            LogError::BadMagic => w.write_str("not an ECLG log"),
            LogError::UnsupportedVersion(v) => {
                w.write_str("unsupported format version ")?;
                crate::report::write_u32(w, v)
            }
            LogError::BadFrame(code) => {
                w.write_str("unknown frame code ")?;
                crate::report::write_u32(w, code)
            }
        }
    }
}

impl core::fmt::Display for LogError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        self.write_to(f)
    }
}

/// A parsed log: its header and its records, decoded on access (the bytes stay in flash).
#[derive(Clone, Copy, Debug)]
pub struct Log<'a> {
    /// The header.
    pub header: Header,
    bytes: &'a [u8],
    records: &'a [u8],
}

impl<'a> Log<'a> {
    /// The log embedded in this image.
    pub fn embedded() -> Result<Log<'static>, LogError> {
        Log::parse(&LOG_BYTES.0)
    }

    /// Reads a log's header and checks that all its records are there.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, LogError> {
        if bytes.len() < HEADER_LEN {
            return Err(LogError::Truncated);
        }
        if bytes[0..4] != MAGIC {
            return Err(LogError::BadMagic);
        }
        let version = u32_at(bytes, 4);
        if version != VERSION {
            return Err(LogError::UnsupportedVersion(version));
        }
        let frame = match u32_at(bytes, 32) {
            0 => Frame::Ned,
            1 => Frame::Enu,
            other => return Err(LogError::BadFrame(other)),
        };
        let header = Header {
            calibration_samples: u32_at(bytes, 8),
            run_samples: u32_at(bytes, 12),
            sample_rate: f32_at(bytes, 16),
            field: EarthField {
                intensity: f32_at(bytes, 20),
                inclination: f32_at(bytes, 24),
                declination: f32_at(bytes, 28),
            },
            frame,
            seed: u32_at(bytes, 36),
            hard_iron: Vec3::new(f32_at(bytes, 40), f32_at(bytes, 44), f32_at(bytes, 48)),
            gyro_bias: Vec3::new(f32_at(bytes, 52), f32_at(bytes, 56), f32_at(bytes, 60)),
        };
        let count = header.calibration_samples as usize + header.run_samples as usize;
        let records = &bytes[HEADER_LEN..];
        if records.len() < count * RECORD_LEN {
            return Err(LogError::Truncated);
        }
        Ok(Log {
            header,
            bytes: &bytes[..HEADER_LEN + count * RECORD_LEN],
            records: &records[..count * RECORD_LEN],
        })
    }

    /// Number of records (both segments).
    pub fn len(&self) -> usize {
        self.records.len() / RECORD_LEN
    }

    /// Whether the log has no records.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// Record `index` of the whole log (`None` past the end).
    pub fn record(&self, index: usize) -> Option<Record> {
        let start = index.checked_mul(RECORD_LEN)?;
        let bytes = self.records.get(start..start + RECORD_LEN)?;
        Some(Record::from_bytes(bytes))
    }

    /// The calibration segment's records.
    pub fn calibration(&self) -> impl Iterator<Item = Record> + 'a {
        let n = self.header.calibration_samples as usize;
        self.records[..n * RECORD_LEN]
            .chunks_exact(RECORD_LEN)
            .map(Record::from_bytes)
    }

    /// The run segment's records.
    pub fn run(&self) -> impl Iterator<Item = Record> + 'a {
        let n = self.header.calibration_samples as usize;
        self.records[n * RECORD_LEN..]
            .chunks_exact(RECORD_LEN)
            .map(Record::from_bytes)
    }

    /// FNV-1a (32-bit) of the header and the records: the firmware prints it so that the host
    /// test can check that both sides ran on the same data.
    pub fn checksum(&self) -> u32 {
        self.bytes.iter().fold(0x811c_9dc5u32, |h, &b| {
            (h ^ b as u32).wrapping_mul(0x0100_0193)
        })
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_at(b, at))
}
