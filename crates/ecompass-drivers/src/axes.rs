//! Chip mounting: which chip axis, with which sign, is each body axis.
//!
//! A chip reports in its own frame (the axes printed in its datasheet). [`AxisRemap`] turns a
//! chip-frame vector into the body frame. It is a signed permutation with determinant +1 (a
//! proper rotation by multiples of 90°), so a right-handed chip frame stays right-handed, which
//! the tilt compensation needs.
//!
//! ```
//! use ecompass_drivers::{AxisRemap, SignedAxis};
//! use glam::Vec3;
//! // Chip flat on the board, top up, its x forward: chip frame is FLU; the body frame is FRD.
//! let remap = AxisRemap::FLU_TO_FRD;
//! assert_eq!(remap.apply(Vec3::new(1.0, 2.0, 3.0)), Vec3::new(1.0, -2.0, -3.0));
//! // Chip rotated 90° on the board: body x is chip y, body y is chip −x.
//! let r = AxisRemap::new(SignedAxis::PlusY, SignedAxis::MinusX, SignedAxis::PlusZ).unwrap();
//! assert_eq!(r.apply(Vec3::new(1.0, 2.0, 3.0)), Vec3::new(2.0, -1.0, 3.0));
//! assert_eq!(r.inverse().apply(r.apply(Vec3::new(1.0, 2.0, 3.0))), Vec3::new(1.0, 2.0, 3.0));
//! // A mirror (determinant −1) is rejected.
//! assert!(AxisRemap::new(SignedAxis::PlusX, SignedAxis::PlusY, SignedAxis::MinusZ).is_none());
//! ```
use glam::Vec3;

/// One chip axis with a sign.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt-03", derive(defmt::Format))]
pub enum SignedAxis {
    /// Chip +x.
    PlusX,
    /// Chip −x.
    MinusX,
    /// Chip +y.
    PlusY,
    /// Chip −y.
    MinusY,
    /// Chip +z.
    PlusZ,
    /// Chip −z.
    MinusZ,
}

impl SignedAxis {
    const fn index(self) -> usize {
        match self {
            SignedAxis::PlusX | SignedAxis::MinusX => 0,
            SignedAxis::PlusY | SignedAxis::MinusY => 1,
            SignedAxis::PlusZ | SignedAxis::MinusZ => 2,
        }
    }
    const fn negative(self) -> bool {
        matches!(
            self,
            SignedAxis::MinusX | SignedAxis::MinusY | SignedAxis::MinusZ
        )
    }
    const fn from_parts(index: usize, negative: bool) -> Self {
        match (index, negative) {
            (0, false) => SignedAxis::PlusX,
            (0, true) => SignedAxis::MinusX,
            (1, false) => SignedAxis::PlusY,
            (1, true) => SignedAxis::MinusY,
            (_, false) => SignedAxis::PlusZ,
            (_, true) => SignedAxis::MinusZ,
        }
    }
}

/// Chip frame → body frame, as a validated signed axis permutation (a proper rotation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt-03", derive(defmt::Format))]
pub struct AxisRemap {
    axes: [SignedAxis; 3],
}

impl Default for AxisRemap {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl AxisRemap {
    /// Body frame = chip frame.
    pub const IDENTITY: Self = Self {
        axes: [SignedAxis::PlusX, SignedAxis::PlusY, SignedAxis::PlusZ],
    };
    /// Chip x forward, y left, z up (a chip lying flat, top up) → body forward-right-down (the
    /// NED body convention): `(x, −y, −z)`.
    pub const FLU_TO_FRD: Self = Self {
        axes: [SignedAxis::PlusX, SignedAxis::MinusY, SignedAxis::MinusZ],
    };

    /// Body x, y, z are the given chip axes. `None` unless each chip axis appears exactly once
    /// and the result is a rotation (determinant +1, not a mirror).
    pub const fn new(x: SignedAxis, y: SignedAxis, z: SignedAxis) -> Option<Self> {
        let (i, j, k) = (x.index(), y.index(), z.index());
        if i == j || j == k || i == k {
            return None;
        }
        // Permutation parity: even for the cyclic orders.
        let even = (i + 1) % 3 == j;
        let negatives = x.negative() as u8 + y.negative() as u8 + z.negative() as u8;
        let det_positive = even == (negatives & 1 == 0);
        if det_positive {
            Some(Self { axes: [x, y, z] })
        } else {
            None
        }
    }

    /// The chip axes that body x, y, z are taken from.
    pub const fn axes(&self) -> [SignedAxis; 3] {
        self.axes
    }

    /// Chip-frame vector → body-frame vector.
    pub fn apply(&self, chip: Vec3) -> Vec3 {
        let c = chip.to_array();
        let pick = |a: SignedAxis| {
            let v = c[a.index()];
            if a.negative() {
                -v
            } else {
                v
            }
        };
        Vec3::new(pick(self.axes[0]), pick(self.axes[1]), pick(self.axes[2]))
    }

    /// Body frame → chip frame (the inverse rotation).
    pub const fn inverse(&self) -> Self {
        let mut out = [SignedAxis::PlusX; 3];
        let mut body = 0;
        while body < 3 {
            let a = self.axes[body];
            out[a.index()] = SignedAxis::from_parts(body, a.negative());
            body += 1;
        }
        Self { axes: out }
    }

    /// `self` first, then `next`: `then(next).apply(v) == next.apply(self.apply(v))`.
    pub const fn then(&self, next: &Self) -> Self {
        let mut out = [SignedAxis::PlusX; 3];
        let mut body = 0;
        while body < 3 {
            // next picks an axis of self's output; self picks that from the chip.
            let n = next.axes[body];
            let s = self.axes[n.index()];
            out[body] = SignedAxis::from_parts(s.index(), s.negative() != n.negative());
            body += 1;
        }
        Self { axes: out }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use SignedAxis::*;

    const ALL: [SignedAxis; 6] = [PlusX, MinusX, PlusY, MinusY, PlusZ, MinusZ];

    fn det(r: &AxisRemap) -> f32 {
        let m = glam::Mat3::from_cols(r.apply(Vec3::X), r.apply(Vec3::Y), r.apply(Vec3::Z));
        m.determinant()
    }

    #[test]
    fn exactly_the_24_rotations_are_accepted() {
        let mut n = 0;
        for x in ALL {
            for y in ALL {
                for z in ALL {
                    let distinct =
                        x.index() != y.index() && y.index() != z.index() && x.index() != z.index();
                    match AxisRemap::new(x, y, z) {
                        Some(r) => {
                            n += 1;
                            assert_eq!(det(&r), 1.0);
                            let v = Vec3::new(1.0, -2.0, 5.0);
                            assert_eq!(r.inverse().apply(r.apply(v)), v);
                            assert_eq!(r.apply(r.inverse().apply(v)), v);
                        }
                        None => assert!(
                            !distinct || {
                                let m = [x, y, z];
                                // a mirror: build it unchecked and look at its determinant
                                det(&AxisRemap { axes: m }) < 0.0
                            }
                        ),
                    }
                }
            }
        }
        assert_eq!(n, 24);
    }

    #[test]
    fn composition_matches_sequential_application() {
        let a = AxisRemap::new(PlusY, MinusX, PlusZ).unwrap();
        let b = AxisRemap::new(MinusZ, PlusY, PlusX).unwrap();
        let v = Vec3::new(1.0, 2.0, 3.0);
        assert_eq!(a.then(&b).apply(v), b.apply(a.apply(v)));
        assert_eq!(a.then(&a.inverse()), AxisRemap::IDENTITY);
    }
}
