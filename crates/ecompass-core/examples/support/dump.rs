//! The BROAD dump the timing examples read: little-endian f32 rows `gyr_xyz (rad/s),
//! acc_xyz (m/s²), mag_xyz (µT)` (what `scripts/broad_eval.py` writes from a trial's CSV).
use glam::Vec3;

/// The rows `[gyr, acc, mag]` of the dump at `path`; panics with the path if it cannot be read.
pub fn read_rows(path: &str) -> Vec<[Vec3; 3]> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
    let values: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    values
        .chunks_exact(9)
        .map(|r| {
            [
                Vec3::new(r[0], r[1], r[2]),
                Vec3::new(r[3], r[4], r[5]),
                Vec3::new(r[6], r[7], r[8]),
            ]
        })
        .collect()
}
