//! Kalman arithmetic of one covariance block: `S/2` rotation axes, each an angle error and a
//! rate error, ordered `[θ₀ … θₙ, ω₀ … ωₙ]`.

/// The rate model of one axis over one sample: `ω ← decay · ω`, driven by white angular
/// acceleration of power `noise` (rad²/s³).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct AxisModel {
    pub decay: f32,
    pub noise: f32,
}

/// A symmetric `S × S` covariance (rad², rad²/s, rad²/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Covariance<const S: usize> {
    pub p: [[f32; S]; S],
}

impl<const S: usize> Covariance<S> {
    /// A diagonal covariance.
    pub fn diagonal(d: [f32; S]) -> Self {
        let mut p = [[0.0; S]; S];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = d[i];
        }
        Self { p }
    }

    /// `P ← F P Fᵀ + Q` for `θ ← θ + dt·ω`, `ω ← decay·ω` on each axis (`models[i]` for axis
    /// `i`), with the exact white-acceleration `Q` of an integrated rate.
    #[inline]
    pub fn predict(&mut self, dt: f32, models: &[AxisModel]) {
        let axes = S / 2;
        let p = &mut self.p;
        for (i, m) in models.iter().enumerate().take(axes) {
            let r = i + axes;
            let rate_row = p[r];
            for (a, b) in p[i].iter_mut().zip(rate_row) {
                *a += dt * b;
            }
            for v in p[r].iter_mut() {
                *v *= m.decay;
            }
            for row in p.iter_mut() {
                row[i] += dt * row[r];
                row[r] *= m.decay;
            }
            let (dt2, dt3) = (dt * dt * 0.5, dt * dt * dt * (1.0 / 3.0));
            p[i][i] += m.noise * dt3;
            p[i][r] += m.noise * dt2;
            p[r][i] += m.noise * dt2;
            p[r][r] += m.noise * dt;
        }
        self.mirror_upper();
    }

    /// Copies the upper triangle into the lower, so that rounding never makes `P` asymmetric.
    #[inline]
    fn mirror_upper(&mut self) {
        for i in 1..S {
            for c in 0..i {
                self.p[i][c] = self.p[c][i];
            }
        }
    }

    /// The scalar update of the error estimate `x` with measurement `z = h·x + noise` of
    /// variance `r`. Returns the innovation variance `h P h + r`, or `None` (nothing changed)
    /// if it is not a positive finite number. (The reference the sparse updates are tested
    /// against.)
    #[cfg(test)]
    pub fn update(&mut self, x: &mut [f32; S], h: &[f32; S], z: f32, r: f32) -> Option<f32> {
        let mut ph = [0.0; S];
        for (row, out) in self.p.iter().zip(ph.iter_mut()) {
            *out = row.iter().zip(h).map(|(a, b)| a * b).sum();
        }
        let s = h.iter().zip(&ph).map(|(a, b)| a * b).sum::<f32>() + r;
        let predicted = h.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f32>();
        self.apply(x, &ph, s, z - predicted)
    }

    /// [`Covariance::update`] for a measurement of one component, `h = sign · eᵢ`: the same
    /// result without the products by zero.
    #[inline]
    pub fn update_component(
        &mut self,
        x: &mut [f32; S],
        i: usize,
        sign: f32,
        z: f32,
        r: f32,
    ) -> Option<f32> {
        let mut ph = [0.0; S];
        for (row, out) in self.p.iter().zip(ph.iter_mut()) {
            *out = sign * row[i];
        }
        let s = self.p[i][i] + r;
        self.apply(x, &ph, s, z - sign * x[i])
    }

    /// [`Covariance::update`] for a measurement of two components, `h = hᵢ·eᵢ + hⱼ·eⱼ`: the same
    /// result without the products by zero.
    #[inline]
    pub fn update_pair(
        &mut self,
        x: &mut [f32; S],
        (i, hi): (usize, f32),
        (j, hj): (usize, f32),
        z: f32,
        r: f32,
    ) -> Option<f32> {
        let mut ph = [0.0; S];
        for (row, out) in self.p.iter().zip(ph.iter_mut()) {
            *out = row[i] * hi + row[j] * hj;
        }
        let s = hi * ph[i] + hj * ph[j] + r;
        self.apply(x, &ph, s, z - (hi * x[i] + hj * x[j]))
    }

    /// The gain `P h / s` applied to `x` and `P` (upper triangle, then mirrored), given
    /// `ph = P h`, the innovation variance `s` and the innovation.
    #[inline]
    fn apply(&mut self, x: &mut [f32; S], ph: &[f32; S], s: f32, innovation: f32) -> Option<f32> {
        if !crate::fastmath::is_positive_finite(s) {
            return None;
        }
        let inv = 1.0 / s;
        for i in 0..S {
            let k = ph[i] * inv;
            x[i] += k * innovation;
            for (pc, phc) in self.p[i][i..].iter_mut().zip(&ph[i..]) {
                *pc -= k * phc;
            }
        }
        self.mirror_upper();
        Some(s)
    }

    /// The sum of the upper triangle: finite exactly when every entry is (the matrix is kept
    /// symmetric; a non-finite entry makes the sum NaN or infinite), short of a sum beyond
    /// `f32::MAX`, which no covariance of angles reaches. One addition per entry instead of a
    /// test and a branch.
    #[inline]
    pub fn upper_sum(&self) -> f32 {
        let mut sum = 0.0;
        for (i, row) in self.p.iter().enumerate() {
            for v in &row[i..] {
                sum += v;
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predict_is_f_p_ft_plus_q() {
        let dt = 0.1;
        let m = AxisModel {
            decay: 0.9,
            noise: 2.0,
        };
        let mut c = Covariance::<2>::diagonal([1.0, 4.0]);
        c.predict(dt, &[m]);
        // F = [[1, dt], [0, d]]: FPFᵀ = [[1 + 4dt², 4·dt·d], [4·dt·d, 4d²]].
        let expect = [
            [
                1.0 + 4.0 * dt * dt + 2.0 * dt * dt * dt / 3.0,
                4.0 * dt * 0.9 + dt * dt,
            ],
            [4.0 * dt * 0.9 + dt * dt, 4.0 * 0.81 + 2.0 * dt],
        ];
        for (got, want) in c.p.iter().flatten().zip(expect.iter().flatten()) {
            assert!((got - want).abs() < 1e-6, "{:?}", c.p);
        }
    }

    #[test]
    fn update_halves_an_equal_variance_and_rejects_a_bad_one() {
        let mut c = Covariance::<2>::diagonal([1.0, 1.0]);
        let mut x = [0.0; 2];
        assert_eq!(c.update(&mut x, &[1.0, 0.0], 2.0, 1.0), Some(2.0));
        assert_eq!(x, [1.0, 0.0]);
        assert_eq!(c.p[0][0], 0.5);
        let before = c;
        assert_eq!(c.update(&mut x, &[1.0, 0.0], 2.0, f32::NAN), None);
        assert_eq!(c, before);
    }

    #[test]
    fn the_sparse_updates_equal_the_dense_one() {
        let p = [
            [2.0, 0.3, -0.2, 0.1],
            [0.3, 1.5, 0.05, -0.4],
            [-0.2, 0.05, 3.0, 0.2],
            [0.1, -0.4, 0.2, 0.7],
        ];
        for (i, sign) in [(0, 1.0), (1, -1.0), (3, 1.0)] {
            let (mut dense, mut sparse) = (Covariance { p }, Covariance { p });
            let (mut xd, mut xs) = ([0.1, -0.2, 0.3, 0.05], [0.1, -0.2, 0.3, 0.05]);
            let mut h = [0.0; 4];
            h[i] = sign;
            let sd = dense.update(&mut xd, &h, 0.7, 0.25).unwrap();
            let ss = sparse
                .update_component(&mut xs, i, sign, 0.7, 0.25)
                .unwrap();
            assert_eq!(sd, ss);
            assert_eq!(xd, xs);
            assert_eq!(dense, sparse);
        }
        for ((i, hi), (j, hj)) in [((0, 0.4), (1, -0.9)), ((1, 1.0), (3, 0.5))] {
            let (mut dense, mut sparse) = (Covariance { p }, Covariance { p });
            let (mut xd, mut xs) = ([0.1, -0.2, 0.3, 0.05], [0.1, -0.2, 0.3, 0.05]);
            let mut h = [0.0; 4];
            h[i] = hi;
            h[j] = hj;
            let sd = dense.update(&mut xd, &h, 0.7, 0.25).unwrap();
            let ss = sparse
                .update_pair(&mut xs, (i, hi), (j, hj), 0.7, 0.25)
                .unwrap();
            assert_eq!(sd, ss);
            assert_eq!(xd, xs);
            assert_eq!(dense, sparse);
        }
    }
}
