//! Piecewise-polynomial bases on knots $t_0 < t_1 < \dots$: box (degree 0), tent (degree 1)
//! and cubic B-splines (degree 3). Their Gram matrices are banded and exact.
//!
//! - **Box**: $B_i = \mathbf 1_{[t_i, t_{i+1})}$ (the last cell closed), $i < n$ for $n+1$
//!   edges; $\mathbf B = \mathrm{diag}(h_i)$ with $h_i = t_{i+1}-t_i$.
//! - **Tent** (hat): $B_i(t_j) = \delta_{ij}$, linear between knots, $n$ knots; the best
//!   approximation is piecewise-linear. Exact tridiagonal Gram
//!   $B_{ii} = (h_{i-1} + h_i)/3$, $B_{i,i+1} = h_i/6$ (with $h_{-1} = h_{n-1} = 0$): on
//!   uniform knots $h\,\mathrm{tridiag}(1/6, 2/3, 1/6)$ with halved corner entries $h/3$.
//! - **Cubic B-spline**: clamped knot vector (the end knots repeated four times), $n$ =
//!   breakpoints + 2 functions; values by the Cox–de Boor recurrence in the triangular form
//!   of Piegl & Tiller, *The NURBS Book*, 2nd ed., Algorithm A2.2. The Gram matrix has
//!   half-bandwidth 3 and is integrated exactly by 4-point Gauss–Legendre on every knot span
//!   (the products are of degree 6).

use super::{check_domain, check_increasing, composite_gauss, Basis, Domain, Rule};
use crate::error::{CoreError, Result};

/// Points per span in the adaptive rules (degree 15 exact per piece).
const RULE_POINTS: usize = 8;

fn uniform(a: f64, b: f64, count: usize) -> Vec<f64> {
    let last = count - 1;
    (0..count)
        .map(|i| if i == last { b } else { a + (b - a) * (i as f64 / last as f64) })
        .collect()
}

fn check_n(n: i64, min: i64, what: &str) -> Result<usize> {
    if n < min {
        return Err(CoreError::InvalidArgument {
            name: "n",
            message: format!("the {what} basis needs n >= {min} functions, got n = {n}"),
        });
    }
    Ok(n as usize)
}

/// Index j of the span [t_j, t_{j+1}] holding x (x at the right end → the last span).
#[inline]
fn span(t: &[f64], x: f64) -> usize {
    let j = t.partition_point(|&k| k <= x);
    j.saturating_sub(1).min(t.len() - 2)
}

/// The tent (hat) basis: piecewise-linear interpolation on knots.
#[derive(Debug, Clone)]
pub struct Tent {
    knots: Vec<f64>,
}

impl Tent {
    /// `n` uniform knots over \[a, b\] (n ≥ 2).
    pub fn uniform(n: i64, a: f64, b: f64) -> Result<Self> {
        check_domain(a, b)?;
        let n = check_n(n, 2, "tent")?;
        Ok(Tent { knots: uniform(a, b, n) })
    }

    /// Given knots, strictly increasing (at least 2).
    pub fn with_knots(knots: Vec<f64>) -> Result<Self> {
        check_increasing(&knots, "knots", false)?;
        check_n(knots.len() as i64, 2, "tent")?;
        Ok(Tent { knots })
    }

    /// The knots.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }
}

impl Basis for Tent {
    fn name(&self) -> &'static str {
        "tent"
    }
    fn len(&self) -> usize {
        self.knots.len()
    }
    fn domain(&self) -> Domain {
        Domain::Interval { a: self.knots[0], b: *self.knots.last().unwrap() }
    }
    fn is_orthonormal(&self) -> bool {
        false
    }
    fn gram_bandwidth(&self) -> usize {
        1
    }
    fn gram_dense(&self) -> Vec<f64> {
        let n = self.len();
        let t = &self.knots;
        let mut g = vec![0.0; n * n];
        for i in 0..n {
            let hl = if i > 0 { t[i] - t[i - 1] } else { 0.0 };
            let hr = if i + 1 < n { t[i + 1] - t[i] } else { 0.0 };
            g[i * n + i] = (hl + hr) / 3.0;
            if i + 1 < n {
                g[i * n + i + 1] = hr / 6.0;
                g[(i + 1) * n + i] = hr / 6.0;
            }
        }
        g
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        let (n, t) = (self.len(), &self.knots);
        for (&x, row) in points.iter().zip(out.chunks_exact_mut(n)) {
            row.fill(0.0);
            let j = span(t, x);
            let x = x.clamp(t[0], t[n - 1]);
            let u = (x - t[j]) / (t[j + 1] - t[j]);
            row[j] = 1.0 - u;
            row[j + 1] = u;
        }
    }
    fn quadrature(&self, level: u32) -> Rule {
        composite_gauss(&self.knots, RULE_POINTS, level)
    }
}

/// The box basis: indicator functions of the cells between edges.
#[derive(Debug, Clone)]
pub struct BoxBasis {
    edges: Vec<f64>,
}

impl BoxBasis {
    /// `n` equal cells over \[a, b\] (n ≥ 1).
    pub fn uniform(n: i64, a: f64, b: f64) -> Result<Self> {
        check_domain(a, b)?;
        let n = check_n(n, 1, "box")?;
        Ok(BoxBasis { edges: uniform(a, b, n + 1) })
    }

    /// Given cell edges, strictly increasing (at least 2: n = edges - 1 cells).
    pub fn with_edges(edges: Vec<f64>) -> Result<Self> {
        check_increasing(&edges, "edges", false)?;
        if edges.len() < 2 {
            return Err(CoreError::InvalidArgument { name: "edges", message: format!("need at least 2 edges (one cell), got {}", edges.len()) });
        }
        Ok(BoxBasis { edges })
    }

    /// The cell edges.
    pub fn edges(&self) -> &[f64] {
        &self.edges
    }
}

impl Basis for BoxBasis {
    fn name(&self) -> &'static str {
        "box"
    }
    fn len(&self) -> usize {
        self.edges.len() - 1
    }
    fn domain(&self) -> Domain {
        Domain::Interval { a: self.edges[0], b: *self.edges.last().unwrap() }
    }
    fn is_orthonormal(&self) -> bool {
        false
    }
    fn gram_bandwidth(&self) -> usize {
        0
    }
    fn gram_dense(&self) -> Vec<f64> {
        let n = self.len();
        let mut g = vec![0.0; n * n];
        for i in 0..n {
            g[i * n + i] = self.edges[i + 1] - self.edges[i];
        }
        g
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        let n = self.len();
        for (&x, row) in points.iter().zip(out.chunks_exact_mut(n)) {
            row.fill(0.0);
            row[span(&self.edges, x)] = 1.0;
        }
    }
    fn quadrature(&self, level: u32) -> Rule {
        composite_gauss(&self.edges, RULE_POINTS, level)
    }
}

/// Cubic B-splines with a clamped knot vector.
#[derive(Debug, Clone)]
pub struct BSpline {
    /// Breakpoints (distinct knots), at least 2.
    breaks: Vec<f64>,
    /// Full knot vector: breaks with the ends repeated 4 times.
    t: Vec<f64>,
}

const DEGREE: usize = 3;

impl BSpline {
    /// `n` cubic B-splines over \[a, b\] on uniform breakpoints (n ≥ 4; n - 2 breakpoints).
    pub fn uniform(n: i64, a: f64, b: f64) -> Result<Self> {
        check_domain(a, b)?;
        let n = check_n(n, 4, "cubic B-spline")?;
        Self::with_breaks(uniform(a, b, n - 2))
    }

    /// Given breakpoints (strictly increasing, at least 2): n = breakpoints + 2 functions.
    pub fn with_breaks(breaks: Vec<f64>) -> Result<Self> {
        check_increasing(&breaks, "knots", false)?;
        if breaks.len() < 2 {
            return Err(CoreError::InvalidArgument { name: "knots", message: format!("need at least 2 breakpoints, got {}", breaks.len()) });
        }
        let (a, b) = (breaks[0], *breaks.last().unwrap());
        let mut t = vec![a; DEGREE];
        t.extend_from_slice(&breaks);
        t.extend(std::iter::repeat_n(b, DEGREE));
        Ok(BSpline { breaks, t })
    }

    /// The breakpoints.
    pub fn breaks(&self) -> &[f64] {
        &self.breaks
    }

    /// The full clamped knot vector (n + 4 entries).
    pub fn knot_vector(&self) -> &[f64] {
        &self.t
    }

    /// The 4 non-zero values $N_{j-3..=j}(x)$ and the span index j (Algorithm A2.2).
    #[inline]
    fn nonzero(&self, x: f64) -> (usize, [f64; 4]) {
        let t = &self.t;
        let j = DEGREE + span(&self.breaks, x);
        let mut nv = [0.0; 4];
        let mut left = [0.0; 4];
        let mut right = [0.0; 4];
        nv[0] = 1.0;
        for k in 1..=DEGREE {
            left[k] = x - t[j + 1 - k];
            right[k] = t[j + k] - x;
            let mut saved = 0.0;
            for r in 0..k {
                let tmp = nv[r] / (right[r + 1] + left[k - r]);
                nv[r] = saved + right[r + 1] * tmp;
                saved = left[k - r] * tmp;
            }
            nv[k] = saved;
        }
        (j, nv)
    }
}

impl Basis for BSpline {
    fn name(&self) -> &'static str {
        "bspline"
    }
    fn len(&self) -> usize {
        self.breaks.len() + 2
    }
    fn domain(&self) -> Domain {
        Domain::Interval { a: self.breaks[0], b: *self.breaks.last().unwrap() }
    }
    fn is_orthonormal(&self) -> bool {
        false
    }
    fn gram_bandwidth(&self) -> usize {
        DEGREE
    }
    fn gram_dense(&self) -> Vec<f64> {
        let n = self.len();
        let mut g = vec![0.0; n * n];
        let rule = composite_gauss(&self.breaks, DEGREE + 1, 0);
        for (&x, &w) in rule.points.iter().zip(&rule.weights) {
            let (j, v) = self.nonzero(x);
            for a in 0..4 {
                for b in 0..4 {
                    g[(j - 3 + a) * n + (j - 3 + b)] += w * v[a] * v[b];
                }
            }
        }
        g
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        let n = self.len();
        let (a, b) = (self.breaks[0], *self.breaks.last().unwrap());
        for (&x, row) in points.iter().zip(out.chunks_exact_mut(n)) {
            row.fill(0.0);
            let (j, v) = self.nonzero(x.clamp(a, b));
            row[j - 3..=j].copy_from_slice(&v);
        }
    }
    fn quadrature(&self, level: u32) -> Rule {
        composite_gauss(&self.breaks, RULE_POINTS, level)
    }
}
