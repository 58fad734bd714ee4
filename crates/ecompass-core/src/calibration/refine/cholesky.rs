//! The Cholesky solve of the refinement's damped normal equations.

/// Solves `A x = b` in place for the symmetric positive definite leading `n`×`n` block of `a`
/// (its lower triangle is read and overwritten by the Cholesky factor), `None` if it is not
/// positive definite. Out of line with a run-time size (the shape's parameter count): one
/// small copy instead of nalgebra's `Cholesky` on the 9×9 system with unit rows for the unused
/// slots. `slots[k]` is the slot (0..9) of row `k`; the arithmetic is nalgebra's to the bit:
/// the same left-looking factorisation and substitutions (the unused slots only added exact
/// zeros), and the first row's back-substitution dot product in its eight partial sums over
/// slots 1–8.
// Indices, not iterators: the factor is read by rows and by columns.
#[allow(clippy::needless_range_loop)]
#[inline(never)]
pub(super) fn cholesky_solve(
    a: &mut [[f32; 9]; 9],
    b: &mut [f32; 9],
    slots: &[usize; 9],
    n: usize,
) -> Option<()> {
    let n = n.min(9);
    for j in 0..n {
        for k in 0..j {
            let f = a[j][k];
            for i in j..n {
                a[i][j] -= f * a[i][k];
            }
        }
        let d = a[j][j];
        if !(d > 0.0) {
            return None;
        }
        let d = crate::fpu::sqrt(d);
        a[j][j] = d;
        for i in j + 1..n {
            a[i][j] /= d;
        }
    }
    // L y = b, then Lᵀ x = y.
    for i in 0..n {
        let c = b[i] / a[i][i];
        b[i] = c;
        for r in i + 1..n {
            b[r] -= c * a[r][i];
        }
    }
    for i in (0..n).rev() {
        let mut dot = 0.0f32;
        if slots[i] == 0 {
            let mut partial = [0.0f32; 8];
            for r in i + 1..n {
                if let Some(p) = partial.get_mut(slots[r].wrapping_sub(1)) {
                    *p = a[r][i] * b[r];
                }
            }
            for k in 0..4 {
                dot += partial[k] + partial[k + 4];
            }
        } else {
            for r in i + 1..n {
                dot += a[r][i] * b[r];
            }
        }
        b[i] = (b[i] - dot) / a[i][i];
    }
    Some(())
}
