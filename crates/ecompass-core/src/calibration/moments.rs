//! Exact moment sums of the streaming store, and the sphere fit they give.
use super::eigen::eigen;
use glam::Vec3;

/// Exact sums over the stored samples (in store counts, 1/16 µT) of `q`, `q qᵀ` and `q |q|²`:
/// what a sphere fit needs. |q| ≤ 32 752, so with 540 samples the largest sum, of `q |q|²`, stays
/// below 6·10¹⁶, well inside `i64`, and the sums of `q` below 1.8·10⁷, inside `i32` (on a
/// 32-bit core one add each instead of two).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Moments {
    /// Σ x, Σ y, Σ z.
    first: [i32; 3],
    /// Σ xx, yy, zz, xy, xz, yz; Σ x|q|², y|q|², z|q|².
    sums: [i64; 9],
}

/// One sample's terms below the third power: `q` and `q qᵀ` (xx, yy, zz, xy, xz, yz) in `i32`
/// (|q| ≤ 32 752, so a product of two counts is below 1.08·10⁹), and `|q|²`.
#[inline(always)]
fn low_terms(q: [i16; 3]) -> ([i32; 9], i64) {
    let [x, y, z] = q.map(i32::from);
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let r2 = i64::from(xx as u32 + yy as u32 + zz as u32);
    ([x, y, z, xx, yy, zz, x * y, x * z, y * z], r2)
}

/// One sample's terms in [`Moments::sums`]: `q qᵀ` and `q |q|²`; only the third powers need
/// 64-bit products, the one costly operation on a 32-bit core.
#[inline(always)]
fn terms(q: [i16; 3]) -> [i64; 9] {
    let (low, r2) = low_terms(q);
    let mut t = [0i64; 9];
    for (t, l) in t.iter_mut().zip(&low[3..]) {
        *t = i64::from(*l);
    }
    for (t, c) in t[6..].iter_mut().zip(q) {
        *t = i64::from(c) * r2;
    }
    t
}

/// Component `i` of `n² Σ u |u|²` from the exact sums (see [`Moments::sphere`]): `row` is
/// row `i` of `Σ q qᵀ`, `s1` is `Σ q`, `third` the component's `Σ q |q|²`, `trace` that of
/// `Σ q qᵀ` and `s1_sq` `|Σ q|²`. Out of line: `i128` arithmetic is long on a 32-bit core,
/// and one copy serves the three components.
#[inline(never)]
fn third_moment(
    n: i128,
    row: &[i64; 3],
    s1: &[i128; 3],
    third: i64,
    trace: i128,
    s1_sq: i128,
    s1_i: i128,
) -> i128 {
    let s2_s1: i128 = (0..3).map(|j| i128::from(row[j]) * s1[j]).sum();
    n * n * i128::from(third) - 2 * n * s2_s1 - n * s1_i * trace + 2 * s1_i * s1_sq
}

impl Moments {
    /// Adds sample `new` in place of `old`: one pass over the sums. The differences of the
    /// terms below the third power fit `i32` (at most 2 · 32 752² < 2³¹ − 1), so only the
    /// third powers take 64-bit arithmetic before the sums do.
    pub fn replace(&mut self, old: [i16; 3], new: [i16; 3]) {
        let ((a, ra), (r, rr)) = (low_terms(new), low_terms(old));
        for ((sum, a), r) in self.first.iter_mut().zip(a).zip(r) {
            *sum += a - r;
        }
        for ((sum, a), r) in self.sums.iter_mut().zip(&a[3..]).zip(&r[3..]) {
            *sum += i64::from(a - r);
        }
        for ((sum, n), o) in self.sums[6..].iter_mut().zip(new).zip(old) {
            *sum += i64::from(n) * ra - i64::from(o) * rr;
        }
    }

    /// Adds one sample.
    pub fn add(&mut self, q: [i16; 3]) {
        let t = terms(q);
        for (sum, c) in self.first.iter_mut().zip(q) {
            *sum += i32::from(c);
        }
        for (sum, t) in self.sums.iter_mut().zip(t) {
            *sum += t;
        }
    }

    /// Removes one sample (added before).
    pub fn remove(&mut self, q: [i16; 3]) {
        let t = terms(q);
        for (sum, c) in self.first.iter_mut().zip(q) {
            *sum -= i32::from(c);
        }
        for (sum, t) in self.sums.iter_mut().zip(t) {
            *sum -= t;
        }
    }

    /// The least-squares sphere `|q − c|² = ρ²` through the `n` samples (the algebraic, Kåsa fit:
    /// the same as the quadric fit of [`Shape::HardIron`](super::quadric::Shape)), as
    /// `(c, ρ, thickness)` in counts, with the samples' thickness (smallest over largest
    /// principal standard deviation); `None` if the samples do not determine it.
    ///
    /// In centred coordinates `u = q − μ` the normal equations are `2 C c_u = Σ u |u|²` with
    /// `C = Σ u uᵀ`; both are exact integers times powers of `n`, formed before any rounding.
    /// `C`'s eigen-decomposition gives the thickness and solves them.
    pub fn sphere(&self, n: usize) -> Option<(Vec3, f32, f32)> {
        if n < 4 {
            return None;
        }
        let n64 = n as i64;
        let [x, y, z] = self.first.map(i64::from);
        let [xx, yy, zz, xy, xz, yz, x3, y3, z3] = self.sums;
        let (s1, third) = ([x, y, z], [x3, y3, z3]);
        let s2 = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]];
        // n² C = n Σ q qᵀ − Σq Σqᵀ: each term < 4·10¹⁴.
        let c_n2: [[i64; 3]; 3] =
            core::array::from_fn(|i| core::array::from_fn(|j| n64 * s2[i][j] - s1[i] * s1[j]));
        // n² Σ u |u|² = n² Σ q|q|² − 2n (Σqqᵀ)(Σq) − n Σq tr(Σqqᵀ) + 2 Σq |Σq|²  (up to 10²²).
        let (n128, trace) = (i128::from(n64), i128::from(xx + yy + zz));
        let s1w = s1.map(i128::from);
        let s1_sq: i128 = s1w.iter().map(|v| v * v).sum();
        let t: [i128; 3] = core::array::from_fn(|i| {
            third_moment(n128, &s2[i], &s1w, third[i], trace, s1_sq, s1w[i])
        });
        // In f32 from here: C/n (counts²) and Σ u|u|²/n; c_u = C⁻¹ Σ u|u|² / 2.
        let n_f = n as f32;
        let scale = 1.0 / (n_f * n_f);
        let cov: [[f32; 3]; 3] = c_n2.map(|row| row.map(|c| c as f32 * scale));
        let rhs = Vec3::from_array(t.map(|t| (t as f32) * scale / n_f * 0.5));
        let e = eigen(&cov)?;
        let (lo, hi) = (e.min(), e.max());
        if !(lo > 0.0 && hi > 0.0) {
            return None;
        }
        let thickness = crate::fpu::sqrt(lo / hi);
        // C⁻¹ rhs = Σ_k v_k (v_k · rhs) / λ_k.
        let c_u = (0..3).fold(Vec3::ZERO, |acc, k| {
            let v = Vec3::from_array(e.vectors[k]);
            acc + v * (v.dot(rhs) / e.values[k])
        });
        let mean = Vec3::new(s1[0] as f32, s1[1] as f32, s1[2] as f32) / n_f;
        // ρ² = |c_u|² + mean |u|²  (from the fit's constant term).
        let radius = crate::fpu::sqrt(c_u.length_squared() + (cov[0][0] + cov[1][1] + cov[2][2]));
        let centre = mean + c_u;
        (centre.is_finite() && radius.is_finite()).then_some((centre, radius, thickness))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A replacement is the removal and the addition, exactly, at the extremes of the counts
    /// (where the `i32` differences are largest).
    #[test]
    fn replace_is_remove_then_add_at_the_extremes() {
        const MAX: i16 = 32_752;
        let samples = [
            [MAX, -MAX, MAX],
            [-MAX, MAX, -MAX],
            [MAX, MAX, MAX],
            [-MAX, -MAX, -MAX],
            [0, MAX, -7],
        ];
        for old in samples {
            for new in samples {
                let mut base = Moments::default();
                base.add([12, -5, 300]);
                base.add(old);
                let mut replaced = base;
                replaced.replace(old, new);
                let mut expected = base;
                expected.remove(old);
                expected.add(new);
                assert_eq!(replaced, expected, "{old:?} -> {new:?}");
            }
        }
    }
}
