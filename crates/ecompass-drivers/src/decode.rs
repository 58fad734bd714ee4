//! Pure decoding helpers shared by the chips (no bus, no state).
use glam::Vec3;

use crate::AxisRemap;

/// Three little-endian i16 (x, y, z) from 6 bytes.
pub(crate) fn i16x3_le(b: &[u8]) -> [i16; 3] {
    [
        i16::from_le_bytes([b[0], b[1]]),
        i16::from_le_bytes([b[2], b[3]]),
        i16::from_le_bytes([b[4], b[5]]),
    ]
}

/// Three big-endian i16 from 6 bytes, in register order.
pub(crate) fn i16x3_be(b: &[u8]) -> [i16; 3] {
    [
        i16::from_be_bytes([b[0], b[1]]),
        i16::from_be_bytes([b[2], b[3]]),
        i16::from_be_bytes([b[4], b[5]]),
    ]
}

/// True if any axis sits at an end of the i16 code range (a saturated output).
pub(crate) fn i16_saturated(raw: [i16; 3]) -> bool {
    raw.iter().any(|&v| v == i16::MIN || v == i16::MAX)
}

/// Raw counts (chip axes) × scale (SI units per count) → body frame.
pub(crate) fn to_body(raw: [i32; 3], scale: f32, remap: &AxisRemap) -> Vec3 {
    remap.apply(Vec3::new(raw[0] as f32, raw[1] as f32, raw[2] as f32) * scale)
}

/// i16 → i32 for [`to_body`].
pub(crate) fn widen(raw: [i16; 3]) -> [i32; 3] {
    [raw[0] as i32, raw[1] as i32, raw[2] as i32]
}

/// Conversion factors to SI.
pub(crate) mod si {
    /// µT per gauss.
    pub const UT_PER_GAUSS: f32 = 100.0;
    /// m/s² per mg (standard gravity).
    pub const MPS2_PER_MG: f32 = 9.80665e-3;
    /// m/s² per g.
    pub const MPS2_PER_G: f32 = 9.80665;
    /// rad/s per °/s.
    pub const RADPS_PER_DPS: f32 = core::f32::consts::PI / 180.0;
}
