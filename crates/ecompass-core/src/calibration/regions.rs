//! Equal-area regions of the sphere of field directions, for coverage.
//!
//! Six bands of latitude hold 3, 9, 15, 15, 9 and 3 regions. By Archimedes' hat-box theorem the
//! area of a band is proportional to its height in z, so bands whose heights are proportional to
//! their region counts give 54 regions of exactly equal area (4π/54 sr, about a 30° patch each).
use glam::Vec3;

/// Number of regions.
pub const REGION_COUNT: usize = 54;

/// Regions per band, from z = −1 to z = +1.
const BAND_REGIONS: [u8; 6] = [3, 9, 15, 15, 9, 3];
/// Upper z of each band (heights 2·count/54).
const BAND_TOP: [f32; 6] = [-8.0 / 9.0, -5.0 / 9.0, 0.0, 5.0 / 9.0, 8.0 / 9.0, 1.0];

/// The sector boundaries of a band of `c` regions: `(cos θₖ, sin θₖ)` of `θₖ = 2πk/c`,
/// `k = 1..c` (checked against libm in a test). A band's sectors are those of the azimuth
/// `atan2(y, x) + π`, i.e. of the angle of `(−x, −y)` from 0 to 2π.
const SECTOR_BOUNDARIES_3: [[f32; 2]; 2] = [[-0.5, 0.8660254], [-0.5, -0.8660254]];
/// See [`SECTOR_BOUNDARIES_3`].
const SECTOR_BOUNDARIES_9: [[f32; 2]; 8] = [
    [0.76604444, 0.64278764],
    [0.17364818, 0.9848077],
    [-0.5, 0.8660254],
    [-0.9396926, 0.34202015],
    [-0.9396926, -0.34202015],
    [-0.5, -0.8660254],
    [0.17364818, -0.9848077],
    [0.76604444, -0.64278764],
];
/// See [`SECTOR_BOUNDARIES_3`].
const SECTOR_BOUNDARIES_15: [[f32; 2]; 14] = [
    [0.9135454, 0.40673664],
    [0.6691306, 0.7431448],
    [0.309017, 0.95105654],
    [-0.104528464, 0.9945219],
    [-0.5, 0.8660254],
    [-0.809017, 0.58778524],
    [-0.9781476, 0.20791169],
    [-0.9781476, -0.20791169],
    [-0.809017, -0.58778524],
    [-0.5, -0.8660254],
    [-0.104528464, -0.9945219],
    [0.309017, -0.95105654],
    [0.6691306, -0.7431448],
    [0.9135454, -0.40673664],
];

/// The boundaries of a band of `count` regions (3, 9 or 15).
fn boundaries(count: u8) -> &'static [[f32; 2]] {
    match count {
        3 => &SECTOR_BOUNDARIES_3,
        9 => &SECTOR_BOUNDARIES_9,
        _ => &SECTOR_BOUNDARIES_15,
    }
}

/// The region (0..54) holding direction `v` (any length > 0; a zero or non-finite `v` counts
/// as +z).
///
/// Without a square root, a division or an arc tangent (this runs for every sample the
/// streaming calibrator takes): the band from `z|z|` against `top|top| |v|²` (`x|x|` is
/// monotonic, so this is `z/|v| ≤ top`), the sector by a binary search over the band's boundary
/// directions on the azimuth's half circle (a cross product's sign says on which side of a
/// boundary `(−x, −y)` lies; within a half circle that is monotonic in the boundary).
// Out of line: one copy for the calibrator's add, its filing and the fits' coverage (the
// filing's inlined copy was 0.3 KB on a Cortex-M4F; add called it out of line already). In the
// C calling convention: on hard-float ARM `v` comes in FPU registers, not through memory.
#[inline(never)]
pub extern "C" fn region_of(v: Vec3) -> usize {
    let length_squared = v.length_squared();
    let (x, y, z, l2) = if length_squared > 0.0 && length_squared < f32::INFINITY {
        (v.x, v.y, v.z, length_squared)
    } else {
        (0.0, 0.0, 1.0, 1.0)
    };
    let signed_z2 = z * libm::fabsf(z);
    let mut first = 0usize;
    for (band, (&top, &count)) in BAND_TOP.iter().zip(BAND_REGIONS.iter()).enumerate() {
        if signed_z2 <= top * libm::fabsf(top) * l2 || band == BAND_TOP.len() - 1 {
            let (px, py) = (-x, -y);
            let all = boundaries(count);
            // Boundaries up to π first (c is odd: none at π itself).
            let (upper, lower) = all.split_at(all.len() / 2);
            let beyond = |b: &[f32; 2]| b[0] * py - b[1] * px >= 0.0;
            let sector = if py >= 0.0 {
                upper.partition_point(beyond)
            } else {
                upper.len() + lower.partition_point(beyond)
            };
            return first + sector;
        }
        first += count as usize;
    }
    REGION_COUNT - 1
}

/// The unit direction at the middle of region `index` (0..54).
pub fn region_centre(index: usize) -> Vec3 {
    let mut first = 0usize;
    let mut bottom = -1.0f32;
    for (&top, &count) in BAND_TOP.iter().zip(BAND_REGIONS.iter()) {
        let count = count as usize;
        if index < first + count {
            let z = 0.5 * (bottom + top);
            let azimuth = ((index - first) as f32 + 0.5) / count as f32 * core::f32::consts::TAU
                - core::f32::consts::PI;
            let r = crate::fpu::sqrt((1.0 - z * z).max(0.0));
            let (sin, cos) = crate::sincos::sin_cos(azimuth);
            return Vec3::new(r * cos, r * sin, z);
        }
        first += count;
        bottom = top;
    }
    Vec3::Z
}

/// A set of regions as a bit mask (bit `i` = region `i`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RegionSet(pub u64);

impl RegionSet {
    /// Adds the region of direction `v`.
    pub fn insert(&mut self, v: Vec3) {
        self.0 |= 1 << region_of(v);
    }

    /// Fraction of the sphere covered, 0..1.
    pub fn coverage(&self) -> f32 {
        self.0.count_ones() as f32 / REGION_COUNT as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_region_contains_its_centre_and_counts_add_up() {
        assert_eq!(
            BAND_REGIONS.iter().map(|&c| c as usize).sum::<usize>(),
            REGION_COUNT
        );
        for i in 0..REGION_COUNT {
            assert_eq!(region_of(region_centre(i)), i, "region {i}");
        }
    }

    #[test]
    fn sector_boundaries_are_the_azimuths() {
        for &count in &BAND_REGIONS {
            let b = boundaries(count);
            assert_eq!(b.len(), count as usize - 1);
            for (k, [c, s]) in b.iter().enumerate() {
                let theta = core::f32::consts::TAU * (k + 1) as f32 / count as f32;
                assert!((c - libm::cosf(theta)).abs() < 1e-6, "{count} {k}");
                assert!((s - libm::sinf(theta)).abs() < 1e-6, "{count} {k}");
            }
        }
    }

    /// The same regions as the arc tangent of the azimuth gives, away from the boundaries.
    #[test]
    fn regions_follow_the_azimuth_and_height() {
        use core::f32::consts::{PI, TAU};
        // (s >> 8)/2²⁴·2 − 1 is exactly `symmetric`'s (s >> 8)/2²³ − 1.
        let mut rng = crate::test_rng::Lcg::new(7);
        let mut next = || rng.symmetric();
        for _ in 0..20_000 {
            let v = Vec3::new(next(), next(), next()) * 40.0;
            let (z, azimuth) = (v.z / v.length(), libm::atan2f(v.y, v.x) + PI);
            let mut first = 0;
            for (&top, &count) in BAND_TOP.iter().zip(BAND_REGIONS.iter()) {
                if z <= top {
                    let position = azimuth * count as f32 / TAU;
                    let near_edge = (position - libm::roundf(position)).abs() < 1e-4;
                    if !near_edge && (z - top).abs() > 1e-5 {
                        let expected = first + (position as usize).min(count as usize - 1);
                        assert_eq!(region_of(v), expected, "{v}");
                    }
                    break;
                }
                first += count as usize;
            }
        }
        assert_eq!(region_of(Vec3::ZERO), region_of(Vec3::Z));
        assert_eq!(region_of(Vec3::new(f32::NAN, 0.0, 0.0)), region_of(Vec3::Z));
    }

    #[test]
    fn regions_have_equal_area() {
        // Uniform directions (a Fibonacci lattice) fall equally into all regions.
        let n = 54_000;
        let mut counts = [0u32; REGION_COUNT];
        let golden = core::f32::consts::PI * (3.0 - crate::fpu::sqrt(5.0));
        for k in 0..n {
            let z = 1.0 - (k as f32 + 0.5) * 2.0 / n as f32;
            let r = crate::fpu::sqrt(1.0 - z * z);
            let a = golden * k as f32;
            counts[region_of(Vec3::new(r * libm::cosf(a), r * libm::sinf(a), z))] += 1;
        }
        for (i, &c) in counts.iter().enumerate() {
            assert!((c as i32 - 1000).abs() < 40, "region {i}: {c}");
        }
    }
}
