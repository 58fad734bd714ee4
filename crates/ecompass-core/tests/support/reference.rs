//! Reference algebraic ellipsoid fits (f64, written here from their papers, independent of the
//! library's fits): the yardstick of the simulator's "within 1.05× of the best algebraic fit".
//!
//! - [`quadric10`]: the 10-parameter general quadric of Freescale AN4246, the unit-norm
//!   coefficient vector minimising `|D c|` (the eigenvector of the smallest eigenvalue of DᵀD);
//! - [`li_griffiths`]: the ellipsoid-specific fit of Li & Griffiths (2004) with k = 4, solved as
//!   a symmetric eigenproblem through the Cholesky factor of the reduced scatter matrix;
//! - [`length_fit`]: least squares on the corrected field's length, `|W (m − v)| − 1`
//!   (Levenberg–Marquardt from an algebraic fit), the residual of the real-recordings script's
//!   robust reference and of the spread of |B| that scores it.
use ecompass_core::calibration::{MagCalibration, MagModel};
use glam::{DVec3, Vec3};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3};

/// Centred and scaled samples (the fits are ill-conditioned in raw µT), with the centroid and
/// scale to undo it.
/// A nalgebra 3×3 as glam's (both column-major).
fn to_glam(m: &Matrix3<f64>) -> glam::DMat3 {
    glam::DMat3::from_cols_slice(m.as_slice())
}

fn normalised(samples: &[Vec3]) -> (Vec<DVec3>, DVec3, f64) {
    let n = samples.len() as f64;
    let centroid = samples.iter().map(|m| m.as_dvec3()).sum::<DVec3>() / n;
    let scale = (samples
        .iter()
        .map(|m| (m.as_dvec3() - centroid).length_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    let x = samples
        .iter()
        .map(|m| (m.as_dvec3() - centroid) / scale)
        .collect();
    (x, centroid, scale)
}

/// `DᵀD` of the rows `[x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]`.
fn scatter(x: &[DVec3]) -> SMatrix<f64, 10, 10> {
    let mut s = SMatrix::<f64, 10, 10>::zeros();
    for p in x {
        let row = SVector::<f64, 10>::from([
            p.x * p.x,
            p.y * p.y,
            p.z * p.z,
            2.0 * p.y * p.z,
            2.0 * p.x * p.z,
            2.0 * p.x * p.y,
            2.0 * p.x,
            2.0 * p.y,
            2.0 * p.z,
            1.0,
        ]);
        s += row * row.transpose();
    }
    s
}

/// The calibration of the quadric `coef` (normalised coordinates), `None` if not an ellipsoid.
fn calibration(coef: &SVector<f64, 10>, centroid: DVec3, scale: f64) -> Option<MagCalibration> {
    let (a, b, c, f, g, h) = (coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]);
    let am = Matrix3::new(a, h, g, h, b, f, g, f, c);
    let linear = Vector3::new(coef[6], coef[7], coef[8]);
    let centre = -(am.try_inverse()? * linear);
    let k = (centre.transpose() * am * centre)[0] - coef[9];
    let eigen = (am / k).symmetric_eigen();
    if !eigen.eigenvalues.iter().all(|&e| e > 0.0) {
        return None;
    }
    let roots = eigen.eigenvalues.map(f64::sqrt);
    let w = eigen.eigenvectors * Matrix3::from_diagonal(&roots) * eigen.eigenvectors.transpose();
    let cube_root = roots.product().cbrt();
    let w = w / cube_root;
    let soft = to_glam(&w);
    Some(MagCalibration {
        hard_iron: (centroid + DVec3::new(centre.x, centre.y, centre.z) * scale).as_vec3(),
        soft_iron: soft.as_mat3(),
        field_strength: (scale / cube_root) as f32,
        fit_error: 0.0,
        model: MagModel::Full,
    })
}

/// AN4246's 10-parameter quadric fit.
pub fn quadric10(samples: &[Vec3]) -> Option<MagCalibration> {
    let (x, centroid, scale) = normalised(samples);
    let eigen = scatter(&x).symmetric_eigen();
    let k = eigen.eigenvalues.imin();
    calibration(&eigen.eigenvectors.column(k).into_owned(), centroid, scale)
}

/// Li & Griffiths' ellipsoid-specific fit (k = 4).
pub fn li_griffiths(samples: &[Vec3]) -> Option<MagCalibration> {
    let (x, centroid, scale) = normalised(samples);
    let s = scatter(&x);
    let s11: Matrix6<f64> = s.fixed_view::<6, 6>(0, 0).into_owned();
    let s12: SMatrix<f64, 6, 4> = s.fixed_view::<6, 4>(0, 6).into_owned();
    let s22: SMatrix<f64, 4, 4> = s.fixed_view::<4, 4>(6, 6).into_owned();
    let s22_inv_s21 = s22.try_inverse()? * s12.transpose();
    let reduced = s11 - s12 * s22_inv_s21;
    // The constraint 4J − I² = 1 (k = 4) as vᵀ C v with C block-diagonal.
    let mut constraint = Matrix6::<f64>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            constraint[(i, j)] = if i == j { -1.0 } else { 1.0 };
        }
        constraint[(3 + i, 3 + i)] = -1.0;
    }
    // reduced · v = λ C v with reduced = L Lᵀ: (L⁻¹ C L⁻ᵀ) w = (1/λ) w, w = Lᵀ v. The one
    // positive λ is the largest eigenvalue of the symmetric L⁻¹ C L⁻ᵀ.
    let l = reduced.cholesky()?.l();
    let l_inv = l.try_inverse()?;
    let symmetric = l_inv * constraint * l_inv.transpose();
    let eigen = symmetric.symmetric_eigen();
    let k = eigen.eigenvalues.imax();
    let v1 = l_inv.transpose() * eigen.eigenvectors.column(k);
    let v2 = -(s22_inv_s21 * v1);
    let coef = SVector::<f64, 10>::from_iterator(v1.iter().chain(v2.iter()).copied());
    calibration(&coef, centroid, scale)
}

/// Least squares on the relative length residual `|W (x − v)| − 1` (normalised coordinates, W
/// symmetric: 9 parameters), Levenberg–Marquardt with the exact Jacobian, started
/// from `start`. `None` if the result is not an ellipsoid.
pub fn length_fit(samples: &[Vec3], start: &MagCalibration) -> Option<MagCalibration> {
    const ENTRY: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];
    let (x, centroid, scale) = normalised(samples);
    // glam and plain arrays in the per-sample loops: nalgebra's generic code is slow in the
    // unoptimised test build.
    let unpack = |p: &SVector<f64, 9>| {
        let w = glam::DMat3::from_cols(
            DVec3::new(p[3], p[6], p[7]),
            DVec3::new(p[6], p[4], p[8]),
            DVec3::new(p[7], p[8], p[5]),
        );
        (DVec3::new(p[0], p[1], p[2]), w)
    };
    let cost = |p: &SVector<f64, 9>| {
        let (v, w) = unpack(p);
        x.iter()
            .map(|m| ((w * (*m - v)).length() - 1.0).powi(2))
            .sum::<f64>()
    };
    // |soft (m − h)| ≈ F with m − h = scale (x − v): W = soft · scale / F.
    let soft = start.soft_iron.as_dmat3();
    let v0 = (start.hard_iron.as_dvec3() - centroid) / scale;
    let gain = scale / start.field_strength as f64;
    let mut p = SVector::<f64, 9>::zeros();
    p[0] = v0.x;
    p[1] = v0.y;
    p[2] = v0.z;
    for (k, &(i, j)) in ENTRY.iter().enumerate() {
        p[3 + k] = soft.col(j)[i] * gain;
    }
    let mut lambda = 1e-3;
    let mut current = cost(&p);
    for _ in 0..100 {
        // Exact Jacobian: with d = x − v, u = W d and n = u / |u|, ∂r/∂v = −W n and
        // ∂r/∂w_ij = n_i d_j + n_j d_i (once on the diagonal).
        let (v, w) = unpack(&p);
        let mut ha = [[0.0f64; 9]; 9];
        let mut ga = [0.0f64; 9];
        for m in &x {
            let d = *m - v;
            let u = w * d;
            let len = u.length();
            let n = u / len;
            let wn = w * n;
            let mut row = [0.0f64; 9];
            for k in 0..3 {
                row[k] = -wn[k];
            }
            for (k, &(i, j)) in ENTRY.iter().enumerate() {
                row[3 + k] = if i == j {
                    n[i] * d[i]
                } else {
                    n[i] * d[j] + n[j] * d[i]
                };
            }
            for a in 0..9 {
                ga[a] += row[a] * (len - 1.0);
                for b in a..9 {
                    ha[a][b] += row[a] * row[b];
                }
            }
        }
        let h = SMatrix::<f64, 9, 9>::from_fn(|a, b| ha[a.min(b)][a.max(b)]);
        let g = SVector::<f64, 9>::from(ga);
        let mut improved = false;
        for _ in 0..10 {
            let damped = h + SMatrix::<f64, 9, 9>::from_diagonal(&h.diagonal()) * lambda;
            let step = -(damped.cholesky()?.solve(&g));
            let next = cost(&(p + step));
            if next < current {
                improved = current - next > 1e-12 * current;
                p += step;
                current = next;
                lambda = (lambda / 3.0).max(1e-12);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let (v, w) = unpack(&p);
    let w = Matrix3::from_fn(|i, j| w.col(j)[i]);
    let eigen = w.symmetric_eigen();
    if !eigen.eigenvalues.iter().all(|&e| e > 0.0) {
        return None;
    }
    let cube_root = eigen.eigenvalues.product().cbrt();
    let w = w / cube_root;
    Some(MagCalibration {
        hard_iron: (centroid + DVec3::new(v.x, v.y, v.z) * scale).as_vec3(),
        soft_iron: to_glam(&w).as_mat3(),
        field_strength: (scale / cube_root) as f32,
        fit_error: 0.0,
        model: MagModel::Full,
    })
}
