//! The Gram matrix $B_{ij} = \langle B_i | B_j \rangle$ of a basis, stored as a symmetric band
//! and factored once by Cholesky, $B = L L^\top$.
//!
//! Piecewise bases have banded Gram matrices (box: diagonal; tent: tridiagonal; cubic
//! B-spline: 7 diagonals), so the band storage makes a fit with $10^5$ knots cost
//! $O(n\,k^2)$ for half-bandwidth $k$. Polynomial bases are dense ($k = n-1$) and use the same
//! code. The banded Cholesky is the textbook column algorithm (Golub & Van Loan, *Matrix
//! Computations*, 4th ed., Alg. 4.3.5).
//!
//! The condition number $\kappa_2 = \lambda_{max}/\lambda_{min}$ is exact (symmetric
//! eigenvalues by faer) for $n \le$ [`DENSE_EIGEN_MAX`]; above, it is estimated by power
//! iteration on $B$ and on $B^{-1}$ (through the factor), which converges from below, and
//! [`Gram::condition_is_estimate`] says so.

use crate::error::{CoreError, Result};

/// Largest n for which the condition number is computed from all eigenvalues.
pub const DENSE_EIGEN_MAX: usize = 1500;

/// A symmetric positive-definite matrix in lower band storage, with its Cholesky factor.
#[derive(Debug, Clone)]
pub struct Gram {
    n: usize,
    kd: usize,
    /// `band[j * (kd+1) + d] = B[j+d, j]` for `d = 0..=kd` (zero past the end).
    band: Vec<f64>,
    /// The Cholesky factor L in the same storage.
    chol: Vec<f64>,
    condition: f64,
    estimate: bool,
}

impl Gram {
    /// Build from a full symmetric (n, n) row-major matrix, keeping the band `kd` (entries
    /// outside the band must be zero; they are ignored).
    pub fn from_dense(n: usize, kd: usize, full: &[f64], what: &'static str) -> Result<Self> {
        let kd = kd.min(n.saturating_sub(1));
        let mut band = vec![0.0; n * (kd + 1)];
        for j in 0..n {
            for d in 0..=kd.min(n - 1 - j) {
                // symmetrise: average the two triangles so rounding in either does not matter
                band[j * (kd + 1) + d] = 0.5 * (full[(j + d) * n + j] + full[j * n + j + d]);
            }
        }
        Self::from_band(n, kd, band, what)
    }

    /// Build from lower band storage (see the field docs) and factor.
    pub fn from_band(n: usize, kd: usize, band: Vec<f64>, what: &'static str) -> Result<Self> {
        debug_assert_eq!(band.len(), n * (kd + 1));
        if let Some(i) = band.iter().position(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite { what, row: i / (kd + 1) });
        }
        let chol = if n > 96 && kd + 1 == n { cholesky_dense(n, &band, what)? } else { cholesky_band(n, kd, &band, what)? };
        let mut g = Gram { n, kd, band, chol, condition: f64::NAN, estimate: false };
        g.condition_number_init();
        Ok(g)
    }

    /// Number of basis functions.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth k (entries with |i-j| > k are zero).
    pub fn bandwidth(&self) -> usize {
        self.kd
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.kd {
            0.0
        } else {
            self.band[j * (self.kd + 1) + (i - j)]
        }
    }

    /// The full (n, n) matrix, row-major.
    pub fn to_dense(&self) -> Vec<f64> {
        let n = self.n;
        let mut m = vec![0.0; n * n];
        for j in 0..n {
            for d in 0..=self.kd.min(n - 1 - j) {
                let v = self.band[j * (self.kd + 1) + d];
                m[(j + d) * n + j] = v;
                m[j * n + j + d] = v;
            }
        }
        m
    }

    /// 2-norm condition number $\lambda_{max}/\lambda_{min}$.
    pub fn condition_number(&self) -> f64 {
        self.condition
    }

    /// Whether [`Self::condition_number`] is an estimate (n > [`DENSE_EIGEN_MAX`]).
    pub fn condition_is_estimate(&self) -> bool {
        self.estimate
    }

    /// `y = B x` for `x` of shape (n, C), row-major.
    pub fn mul(&self, x: &[f64], channels: usize) -> Vec<f64> {
        let (n, kd, c) = (self.n, self.kd, channels);
        let mut y = vec![0.0; n * c];
        for j in 0..n {
            for d in 0..=kd.min(n - 1 - j) {
                let v = self.band[j * (kd + 1) + d];
                let i = j + d;
                for k in 0..c {
                    y[i * c + k] += v * x[j * c + k];
                    if d > 0 {
                        y[j * c + k] += v * x[i * c + k];
                    }
                }
            }
        }
        y
    }

    /// Solve $B X = R$ in place for `rhs` of shape (n, C), row-major, with the stored factor.
    pub fn solve_in_place(&self, rhs: &mut [f64], channels: usize) {
        let (n, kd, c) = (self.n, self.kd, channels);
        let l = &self.chol;
        // forward: L z = r
        for j in 0..n {
            let ljj = l[j * (kd + 1)];
            for k in 0..c {
                rhs[j * c + k] /= ljj;
            }
            for d in 1..=kd.min(n - 1 - j) {
                let v = l[j * (kd + 1) + d];
                for k in 0..c {
                    rhs[(j + d) * c + k] -= v * rhs[j * c + k];
                }
            }
        }
        // backward: Lᵀ x = z
        for j in (0..n).rev() {
            for d in 1..=kd.min(n - 1 - j) {
                let v = l[j * (kd + 1) + d];
                for k in 0..c {
                    rhs[j * c + k] -= v * rhs[(j + d) * c + k];
                }
            }
            let ljj = l[j * (kd + 1)];
            for k in 0..c {
                rhs[j * c + k] /= ljj;
            }
        }
    }

    /// The explicit inverse $B^{-1}$, (n, n) row-major (dense even when B is banded).
    pub fn inverse(&self) -> Vec<f64> {
        let n = self.n;
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            m[i * n + i] = 1.0;
        }
        self.solve_in_place(&mut m, n);
        // symmetrise the rounding
        for i in 0..n {
            for j in 0..i {
                let v = 0.5 * (m[i * n + j] + m[j * n + i]);
                m[i * n + j] = v;
                m[j * n + i] = v;
            }
        }
        m
    }

    fn condition_number_init(&mut self) {
        let n = self.n;
        if n == 0 {
            self.condition = 1.0;
            return;
        }
        if n <= DENSE_EIGEN_MAX {
            let full = self.to_dense();
            let m = faer::Mat::<f64>::from_fn(n, n, |i, j| full[i * n + j]);
            if let Ok(ev) = m.self_adjoint_eigenvalues(faer::Side::Lower) {
                let (lo, hi) = (ev[0], ev[n - 1]);
                self.condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
                return;
            }
        }
        self.condition = self.estimate_condition();
        self.estimate = true;
    }

    /// Power iteration on B and on B⁻¹ from fixed, deterministic start vectors. Each
    /// factor converges from below, so this never overstates the condition number.
    pub(crate) fn estimate_condition(&self) -> f64 {
        let n = self.n;
        let mut v: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * ((i as f64) * 0.618_033_988_75).fract()).collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut hi = 0.0;
        for _ in 0..300 {
            let w = self.mul(&v, 1);
            let nw = norm(&w);
            let nv = norm(&v);
            hi = nw / nv;
            v = w.iter().map(|x| x / nw).collect();
        }
        let mut v: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * ((i as f64) * 0.414_213_562_37).fract()).collect();
        let mut inv_hi = 0.0;
        for _ in 0..300 {
            let mut w = v.clone();
            self.solve_in_place(&mut w, 1);
            let nw = norm(&w);
            inv_hi = nw / norm(&v);
            v = w.iter().map(|x| x / nw).collect();
        }
        hi * inv_hi
    }
}

/// Banded Cholesky $B = L L^\top$ in lower band storage.
///
/// # Errors
/// [`CoreError::NotPositiveDefinite`] when a pivot is not positive, or is below
/// $n\,\varepsilon$ times the largest diagonal entry (the matrix is then singular to
/// working precision and the solve would return noise).
pub fn cholesky_band(n: usize, kd: usize, band: &[f64], what: &'static str) -> Result<Vec<f64>> {
    let w = kd + 1;
    let mut l = band.to_vec();
    let max_diag = (0..n).map(|j| band[j * w]).fold(0.0f64, f64::max);
    let floor = max_diag * f64::EPSILON * (n.max(1) as f64);
    for j in 0..n {
        // L[j][j]
        let mut s = l[j * w];
        for k in j.saturating_sub(kd)..j {
            let ljk = l[k * w + (j - k)];
            s -= ljk * ljk;
        }
        if !(s > floor) {
            return Err(CoreError::NotPositiveDefinite {
                what,
                pivot: j,
                n,
                value: s,
                hint: "the basis functions are linearly dependent to working precision \
                       (e.g. knots too close together); remove near-duplicate knots or use fewer functions",
            });
        }
        let ljj = s.sqrt();
        l[j * w] = ljj;
        for i in j + 1..(j + w).min(n) {
            let mut s = l[j * w + (i - j)];
            for k in i.saturating_sub(kd)..j {
                s -= l[k * w + (i - k)] * l[k * w + (j - k)];
            }
            l[j * w + (i - j)] = s / ljj;
        }
    }
    Ok(l)
}

/// Dense Cholesky by faer (blocked, fast for large n), returned in the same band storage
/// (kd = n - 1) and held to the same pivot floor as [`cholesky_band`].
fn cholesky_dense(n: usize, band: &[f64], what: &'static str) -> Result<Vec<f64>> {
    let a = faer::Mat::<f64>::from_fn(n, n, |i, j| if i >= j { band[j * n + (i - j)] } else { band[i * n + (j - i)] });
    let max_diag = (0..n).map(|j| band[j * n]).fold(0.0f64, f64::max);
    let floor = max_diag * f64::EPSILON * (n as f64);
    let err = |pivot: usize, value: f64| CoreError::NotPositiveDefinite {
        what,
        pivot,
        n,
        value,
        hint: "the basis functions are linearly dependent to working precision; use fewer functions",
    };
    let llt = a.llt(faer::Side::Lower).map_err(|e| match e {
        faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => err(index, f64::NAN),
    })?;
    let l = llt.L();
    let mut out = vec![0.0; n * n];
    for j in 0..n {
        let d = l[(j, j)];
        if !(d * d > floor) {
            return Err(err(j, d * d));
        }
        for i in j..n {
            out[j * n + (i - j)] = l[(i, j)];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize, kd: usize) -> Vec<f64> {
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let d = i.abs_diff(j);
                if d <= kd {
                    m[i * n + j] = if d == 0 { 4.0 + i as f64 * 0.1 } else { 1.0 / (1.0 + d as f64) };
                }
            }
        }
        m
    }

    #[test]
    fn solve_and_inverse_agree_with_the_matrix() {
        for (n, kd) in [(1, 0), (5, 0), (7, 1), (20, 3), (12, 11)] {
            let m = spd(n, kd);
            let g = Gram::from_dense(n, kd, &m, "test").unwrap();
            let x: Vec<f64> = (0..2 * n).map(|i| (i as f64).sin()).collect();
            let b = g.mul(&x, 2);
            let mut y = b.clone();
            g.solve_in_place(&mut y, 2);
            for (a, b) in x.iter().zip(&y) {
                assert!((a - b).abs() < 1e-13, "{n} {kd}");
            }
            let inv = g.inverse();
            for i in 0..n {
                for j in 0..n {
                    let s: f64 = (0..n).map(|k| m[i * n + k] * inv[k * n + j]).sum();
                    assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-13);
                }
            }
        }
    }

    #[test]
    fn singular_matrix_is_an_error() {
        let m = vec![1.0, 1.0, 1.0, 1.0];
        assert!(matches!(Gram::from_dense(2, 1, &m, "g"), Err(CoreError::NotPositiveDefinite { pivot: 1, .. })));
    }

    #[test]
    fn condition_estimate_is_close_to_exact() {
        for (n, kd) in [(40, 2), (200, 1)] {
            let g = Gram::from_dense(n, kd, &spd(n, kd), "t").unwrap();
            assert!(!g.condition_is_estimate());
            let (exact, est) = (g.condition_number(), g.estimate_condition());
            assert!(est <= exact * (1.0 + 1e-12) && est > 0.9 * exact, "{exact} {est}");
        }
    }
}
