//! Weighted, regularised least squares from scattered samples:
//!
//! $$\min_{\mathbf c}\ \sum_q w_q \Big(g_q - \sum_i c_i B_i(x_q)\Big)^2 + \lambda \sum_i d_i c_i^2$$
//!
//! with weights $w_q \ge 0$ (default 1), Tikhonov parameter $\lambda \ge 0$ and a diagonal
//! penalty $d_i$ (default 1; or a roughness such as $l^2(l+1)^2$, Sloan's windowing).
//!
//! Two routes (the lecture's normal equations, and QR for when they are ill-conditioned):
//! - **normal equations** $(A^\top W A + \lambda D)\,\mathbf c = A^\top W \mathbf g$, the
//!   discrete Gram system, accumulated in blocks of rows (memory $O(n^2)$) and factored by
//!   Cholesky. Relative error about $\kappa(A)^2\varepsilon$.
//! - **QR with column pivoting** of the stacked matrix $[W^{1/2}A;\ (\lambda D)^{1/2}]$ (memory
//!   $O(Nn)$). Relative error about $\kappa(A)\varepsilon$; the pivoted R reveals the
//!   numerical rank, so a rank-deficient problem with λ = 0 is an error, never noise.
//!
//! [`LstsqMethod::Auto`] takes the normal route when $\kappa(A^\top W A + \lambda D) \le 10^6$
//! (error below ~$10^{-10}$) and QR otherwise.

use super::Space;
use crate::error::{CoreError, Result};
use crate::parallel::Threads;

/// Which solver to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LstsqMethod {
    Auto,
    Normal,
    Qr,
}

/// Threshold on the normal matrix's condition number for [`LstsqMethod::Auto`].
pub const NORMAL_MAX_CONDITION: f64 = 1e6;

/// The result of a least-squares fit, with its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct LstsqFit {
    /// (n, C) row-major.
    pub coeffs: Vec<f64>,
    /// Weighted residual norm $\big(\sum_q w_q r_q^2\big)^{1/2}$ per channel, (C,).
    pub residual: Vec<f64>,
    /// 2-norm condition number of the weighted, regularised design matrix
    /// $[W^{1/2}A;\ (\lambda D)^{1/2}]$.
    pub condition: f64,
    /// Numerical rank (n when full rank).
    pub rank: usize,
    /// The route taken.
    pub method: LstsqMethod,
}

const BLOCK: usize = 2048;

#[allow(clippy::too_many_arguments)]
pub(crate) fn fit(
    space: &Space,
    points: &[f64],
    values: &[f64],
    c: usize,
    weights: Option<&[f64]>,
    reg: f64,
    penalty: Option<&[f64]>,
    method: LstsqMethod,
    threads: Threads,
) -> Result<LstsqFit> {
    let n = space.n();
    let d = space.basis().domain().dim();
    let rows = points.len() / d;
    if let Some(w) = weights {
        if w.len() != rows {
            return Err(CoreError::ShapeMismatch { what: "weights", expected: format!("({rows},), one per sample"), got: format!("({},)", w.len()) });
        }
        if let Some(row) = w.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(CoreError::InvalidArgument { name: "weights", message: format!("weights[{row}] = {} must be finite and >= 0", w[row]) });
        }
    }
    if !(reg.is_finite() && reg >= 0.0) {
        return Err(CoreError::InvalidArgument { name: "reg", message: format!("the Tikhonov parameter must be finite and >= 0, got {reg}") });
    }
    let pen: Vec<f64> = match penalty {
        Some(p) => {
            if p.len() != n {
                return Err(CoreError::ShapeMismatch { what: "penalty", expected: format!("({n},), one per basis function"), got: format!("({},)", p.len()) });
            }
            if let Some(i) = p.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(CoreError::InvalidArgument { name: "penalty", message: format!("penalty[{i}] = {} must be finite and >= 0", p[i]) });
            }
            p.to_vec()
        }
        None => vec![1.0; n],
    };
    let w_at = |q: usize| weights.map_or(1.0, |w| w[q]);

    if method != LstsqMethod::Qr {
        // Normal equations, accumulated block by block in a fixed order.
        let mut m = faer::Mat::<f64>::zeros(n, n);
        let mut rhs = faer::Mat::<f64>::zeros(n, c);
        let mut r0 = 0;
        while r0 < rows {
            let nr = BLOCK.min(rows - r0);
            let a = space.eval(&points[r0 * d..(r0 + nr) * d], threads)?;
            let a = faer::MatRef::from_row_major_slice(&a, nr, n);
            let wa = faer::Mat::<f64>::from_fn(nr, n, |q, i| w_at(r0 + q) * a[(q, i)]);
            let g = faer::MatRef::from_row_major_slice(&values[r0 * c..(r0 + nr) * c], nr, c);
            m += wa.transpose() * a;
            rhs += wa.transpose() * g;
            r0 += nr;
        }
        for i in 0..n {
            m[(i, i)] += reg * pen[i];
        }
        let full: Vec<f64> = (0..n * n).map(|k| m[(k / n, k % n)]).collect();
        match super::Gram::from_dense(n, n.saturating_sub(1), &full, "normal matrix AᵀWA + λD") {
            Ok(g) if method == LstsqMethod::Normal || g.condition_number() <= NORMAL_MAX_CONDITION => {
                let mut coeffs: Vec<f64> = (0..n * c).map(|k| rhs[(k / c, k % c)]).collect();
                g.solve_in_place(&mut coeffs, c);
                let residual = residuals(space, points, values, c, weights, &coeffs, threads)?;
                return Ok(LstsqFit { coeffs, residual, condition: g.condition_number().sqrt(), rank: n, method: LstsqMethod::Normal });
            }
            Err(e) if method == LstsqMethod::Normal => return Err(e),
            _ => {}
        }
    }

    // QR with column pivoting on the stacked, weighted design matrix.
    let extra = if reg > 0.0 { n } else { 0 };
    let total = rows + extra;
    let a = space.eval(points, threads)?;
    let sw: Vec<f64> = (0..rows).map(|q| w_at(q).sqrt()).collect();
    let am = faer::Mat::<f64>::from_fn(total, n, |q, i| {
        if q < rows {
            sw[q] * a[q * n + i]
        } else if q - rows == i {
            (reg * pen[i]).sqrt()
        } else {
            0.0
        }
    });
    let gm = faer::Mat::<f64>::from_fn(total, c, |q, k| if q < rows { sw[q] * values[q * c + k] } else { 0.0 });
    if total < n {
        return Err(CoreError::RankDeficient {
            rank: total,
            n,
            threshold: 0.0,
            hint: "fewer samples than basis functions; add samples, use fewer functions, or set reg > 0",
        });
    }
    let qr = am.col_piv_qr();
    let r = qr.R();
    let r00 = r[(0, 0)].abs();
    let threshold = (total.max(n) as f64) * f64::EPSILON;
    let rank = (0..n).take_while(|&k| r[(k, k)].abs() > threshold * r00 && r00 > 0.0).count();
    if rank < n {
        return Err(CoreError::RankDeficient {
            rank,
            n,
            threshold,
            hint: "the samples do not determine every coefficient; add samples where the basis is unconstrained, \
                   use fewer functions, or set reg > 0",
        });
    }
    use faer::linalg::solvers::SolveLstsq;
    let x = qr.solve_lstsq(&gm);
    let coeffs: Vec<f64> = (0..n * c).map(|k| x[(k / c, k % c)]).collect();
    let rn = faer::Mat::<f64>::from_fn(n, n, |i, j| if j >= i { r[(i, j)] } else { 0.0 });
    let sv = rn.singular_values().map_err(|_| CoreError::InvalidArgument { name: "values", message: "the SVD of R did not converge".into() })?;
    let condition = sv[0] / sv[n - 1];
    let residual = residuals(space, points, values, c, weights, &coeffs, threads)?;
    Ok(LstsqFit { coeffs, residual, condition, rank, method: LstsqMethod::Qr })
}

fn residuals(space: &Space, points: &[f64], values: &[f64], c: usize, weights: Option<&[f64]>, coeffs: &[f64], threads: Threads) -> Result<Vec<f64>> {
    let approx = space.synthesis(coeffs, c, points, threads)?;
    let mut r = vec![0.0; c];
    for (q, (g, a)) in values.chunks_exact(c).zip(approx.chunks_exact(c)).enumerate() {
        let w = weights.map_or(1.0, |w| w[q]);
        for k in 0..c {
            r[k] += w * (g[k] - a[k]).powi(2);
        }
    }
    Ok(r.into_iter().map(f64::sqrt).collect())
}
