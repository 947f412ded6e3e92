//! Function approximation in a basis: $G(x) \approx \sum_i c_i B_i(x)$.
//!
//! # The maths (the lecture's first half)
//!
//! The coefficients that minimise the L2 error $\int (G - \sum_i c_i B_i)^2$ solve the
//! Gram system
//!
//! $$\mathbf B\,\mathbf c = \mathbf b, \qquad B_{ij} = \langle B_i | B_j \rangle,\quad
//!   b_i = \langle G | B_i \rangle .$$
//!
//! $\mathbf B$ depends only on the basis, so a [`Space`] computes and factors it once
//! (Cholesky, [`gram::Gram`]). For an orthonormal basis $\mathbf B = I$ and $c_i = b_i$
//! ([`Space::project`]). The integral of a product of two approximations is
//! $\int F G = \mathbf c_F^\top \mathbf B\, \mathbf c_G$ ([`Space::product_integral`]), a plain
//! dot product when the basis is orthonormal.
//!
//! # Structure
//!
//! - [`Basis`]: a trait (domain, size, evaluation, exact Gram band, quadrature rules);
//!   implemented by [`Tent`], [`BoxBasis`], [`Legendre`], [`AssocLegendre`], [`Chebyshev`],
//!   [`BSpline`] on intervals and [`ShBasis`] on the sphere $S^2$.
//! - [`Space`]: a basis with its cached factored Gram matrix, and the one code path for
//!   fitting, projecting, evaluating, errors and product integrals that serves 1D and the
//!   sphere alike.
//! - [`lstsq`]: weighted least squares from scattered samples, with Tikhonov regularisation.
//!
//! # Shapes
//! Points are (N, d) row-major with d = 1 on an interval and d = 3 (unit directions) on the
//! sphere; basis values (N, n); coefficients (n, C) and samples (N, C), row-major, for C
//! channels (C = 1 for a scalar function).

pub mod gram;
pub mod lstsq;
mod piecewise;
mod polynomial;
mod sphere;

pub use gram::Gram;
pub use lstsq::{LstsqFit, LstsqMethod};
pub use piecewise::{BSpline, BoxBasis, Tent};
pub use polynomial::{AssocLegendre, Chebyshev, Legendre};
pub use sphere::ShBasis;

use crate::error::{CoreError, Result};
use crate::parallel::{for_each_chunk, Threads};
use std::sync::OnceLock;

/// Where a basis lives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Domain {
    /// The interval \[a, b\], a < b; points have one coordinate.
    Interval { a: f64, b: f64 },
    /// The unit sphere; points are directions (x, y, z), normalised on evaluation.
    Sphere,
}

impl Domain {
    /// Coordinates per point: 1 or 3.
    pub fn dim(&self) -> usize {
        match self {
            Domain::Interval { .. } => 1,
            Domain::Sphere => 3,
        }
    }

    /// Length b - a, or the area 4π.
    pub fn measure(&self) -> f64 {
        match *self {
            Domain::Interval { a, b } => b - a,
            Domain::Sphere => 4.0 * std::f64::consts::PI,
        }
    }
}

/// A quadrature rule $\int f \approx \sum_q w_q f(x_q)$ on a domain.
///
/// # Shapes
/// `points`: (N, dim) row-major; `weights`: (N,).
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub dim: usize,
    pub points: Vec<f64>,
    pub weights: Vec<f64>,
}

impl Rule {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether the rule has no points.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// A rule from user-given points and weights, validated.
    pub fn new(dim: usize, points: Vec<f64>, weights: Vec<f64>) -> Result<Self> {
        if points.len() != weights.len() * dim {
            return Err(CoreError::ShapeMismatch {
                what: "quadrature weights",
                expected: format!("({},) to match {} points", points.len() / dim.max(1), points.len() / dim.max(1)),
                got: format!("({},)", weights.len()),
            });
        }
        if let Some(row) = weights.iter().position(|w| !w.is_finite()) {
            return Err(CoreError::NonFinite { what: "quadrature weight", row });
        }
        Ok(Rule { dim, points, weights })
    }

    /// The trapezoid rule on sorted 1D sample positions (exact for piecewise-linear data).
    pub fn trapezoid(x: &[f64]) -> Result<Self> {
        check_increasing(x, "x", false)?;
        let n = x.len();
        let mut w = vec![0.0; n];
        for i in 0..n.saturating_sub(1) {
            let h = 0.5 * (x[i + 1] - x[i]);
            w[i] += h;
            w[i + 1] += h;
        }
        Ok(Rule { dim: 1, points: x.to_vec(), weights: w })
    }
}

/// Composite Gauss–Legendre rule: `p` nodes on each of the `2^level` equal parts of every
/// interval between consecutive `breaks`. Exact for piecewise polynomials of degree
/// `2p - 1` whose pieces join at the breaks.
pub fn composite_gauss(breaks: &[f64], p: usize, level: u32) -> Rule {
    let (x, w) = crate::quadrature::gauss_legendre(p);
    let parts = 1usize << level;
    let mut points = Vec::with_capacity((breaks.len().saturating_sub(1)) * parts * p);
    let mut weights = Vec::with_capacity(points.capacity());
    for span in breaks.windows(2) {
        let h = (span[1] - span[0]) / parts as f64;
        for k in 0..parts {
            let lo = span[0] + k as f64 * h;
            // nodes ascending in x
            for q in (0..p).rev() {
                points.push(lo + 0.5 * h * (x[q] + 1.0));
                weights.push(0.5 * h * w[q]);
            }
        }
    }
    Rule { dim: 1, points, weights }
}

/// Check that `v` is strictly increasing and finite (or non-decreasing, if `allow_equal`).
pub(crate) fn check_increasing(v: &[f64], what: &'static str, allow_equal: bool) -> Result<()> {
    if let Some(row) = v.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::NonFinite { what, row });
    }
    for (i, w) in v.windows(2).enumerate() {
        if w[1] < w[0] || (!allow_equal && w[1] == w[0]) {
            return Err(CoreError::InvalidArgument {
                name: what,
                message: format!(
                    "must be strictly increasing, but entry {} = {} is not greater than entry {} = {}",
                    i + 1,
                    w[1],
                    i,
                    w[0]
                ),
            });
        }
    }
    Ok(())
}

/// Check a domain \[a, b\].
pub(crate) fn check_domain(a: f64, b: f64) -> Result<()> {
    if !(a.is_finite() && b.is_finite()) {
        return Err(CoreError::InvalidArgument { name: "domain", message: format!("({a}, {b}) must be finite") });
    }
    if !(a < b) {
        return Err(CoreError::InvalidArgument {
            name: "domain",
            message: format!("(a, b) = ({a}, {b}) is empty or reversed; expected a < b"),
        });
    }
    Ok(())
}

/// A basis $\{B_i\}_{i<n}$ of functions on a [`Domain`].
///
/// Implementations evaluate at already-validated points (finite, inside the domain; unit
/// vectors on the sphere are normalised by the implementation) and give their Gram matrix
/// exactly.
pub trait Basis: Send + Sync + std::fmt::Debug {
    /// A short name ("tent", "legendre", ...).
    fn name(&self) -> &'static str;
    /// Number of basis functions n.
    fn len(&self) -> usize;
    /// Whether n = 0 (never, for the bases here).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The domain.
    fn domain(&self) -> Domain;
    /// Whether $\langle B_i|B_j\rangle = \delta_{ij}$ exactly (in exact arithmetic).
    fn is_orthonormal(&self) -> bool;
    /// Half-bandwidth k of the Gram matrix ($B_{ij} = 0$ for $|i-j| > k$).
    fn gram_bandwidth(&self) -> usize;
    /// The Gram matrix, exact (closed form, or a quadrature exact for the integrand), as a
    /// full (n, n) row-major matrix (entries outside the band zero).
    fn gram_dense(&self) -> Vec<f64>;
    /// Evaluate all n functions at `points` (N, dim) into `out` (N, n), row-major.
    fn eval_into(&self, points: &[f64], out: &mut [f64]);
    /// A quadrature rule for integrals $\langle G | B_i \rangle$ of a general function:
    /// level 0 integrates $B_i \cdot$ (polynomial of degree ≥ 7 on each piece) exactly,
    /// and each further level doubles the resolution.
    fn quadrature(&self, level: u32) -> Rule;
    /// Largest level [`Space`] may refine to when integrating a callable adaptively.
    fn max_level(&self) -> u32 {
        10
    }
    /// Diagonal roughness penalty for Tikhonov regularisation, if the basis has a natural
    /// one (eigenvalues of a second-order operator, squared), e.g. $l^2(l+1)^2$.
    fn roughness(&self) -> Option<Vec<f64>> {
        None
    }
}

/// Gram matrix $A^\top W A$ of a dense basis from a quadrature rule exact for its products.
pub(crate) fn gram_by_quadrature(basis: &dyn Basis, rule: &Rule) -> Vec<f64> {
    let (n, nq) = (basis.len(), rule.len());
    let mut a = vec![0.0; nq * n];
    basis.eval_into(&rule.points, &mut a);
    let am = faer::MatRef::from_row_major_slice(&a, nq, n);
    let wa = faer::Mat::<f64>::from_fn(nq, n, |q, i| rule.weights[q] * a[q * n + i]);
    let g = am.transpose() * &wa;
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = g[(i, j)];
        }
    }
    out
}

/// How accurately a callable is integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Relative tolerance on the result vector's 2-norm.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance { rtol: 1e-10, atol: 1e-300 }
    }
}

/// The inner products $b_i = \langle G|B_i \rangle$ of a callable, with their accuracy.
#[derive(Debug, Clone, PartialEq)]
pub struct Integrated {
    /// (n, C) row-major.
    pub values: Vec<f64>,
    pub channels: usize,
    /// Estimated absolute error in the 2-norm (difference of the last two levels).
    pub error_estimate: f64,
    /// Whether the estimate met the tolerance before [`Basis::max_level`].
    pub converged: bool,
    /// The level used (see [`Basis::quadrature`]) and the number of function samples.
    pub level: u32,
    pub evaluations: usize,
}

/// The L2 error of an approximation, per channel.
#[derive(Debug, Clone, PartialEq)]
pub struct L2Error {
    /// $\|G - \sum c_i B_i\|_2$, (C,).
    pub absolute: Vec<f64>,
    /// absolute / $\|G\|_2$ (infinite when G = 0 but the error is not), (C,).
    pub relative: Vec<f64>,
    /// $\|G\|_2$, (C,).
    pub norm: Vec<f64>,
    /// Whether an adaptive quadrature converged (always true for sample-based errors).
    pub converged: bool,
}

/// A user function evaluated at quadrature points: given (N, dim) points, returns (N, C)
/// values row-major (C fixed across calls).
pub type Function<'a> = dyn FnMut(&[f64]) -> Result<Vec<f64>> + 'a;

/// A basis with its cached, factored Gram matrix: the one code path for fitting,
/// projecting, evaluating and measuring errors in 1D and on the sphere.
///
/// `Space` is `Send + Sync`; the Gram matrix is computed on first use and cached.
#[derive(Debug)]
pub struct Space {
    basis: Box<dyn Basis>,
    gram: OnceLock<Result<Gram>>,
}

impl Space {
    /// Wrap a basis.
    pub fn new(basis: impl Basis + 'static) -> Self {
        Space { basis: Box::new(basis), gram: OnceLock::new() }
    }

    /// The basis.
    pub fn basis(&self) -> &dyn Basis {
        self.basis.as_ref()
    }

    /// Number of basis functions.
    pub fn n(&self) -> usize {
        self.basis.len()
    }

    /// The Gram matrix, computed exactly and factored on first use.
    ///
    /// # Errors
    /// [`CoreError::NotPositiveDefinite`] when the basis is numerically dependent.
    pub fn gram(&self) -> Result<&Gram> {
        self.gram
            .get_or_init(|| {
                let n = self.basis.len();
                Gram::from_dense(n, self.basis.gram_bandwidth(), &self.basis.gram_dense(), "Gram matrix")
            })
            .as_ref()
            .map_err(|e| e.clone())
    }

    /// Validate points (finite; inside an interval up to rounding) and return how many.
    pub fn check_points(&self, points: &[f64]) -> Result<usize> {
        let d = self.basis.domain().dim();
        if points.len() % d != 0 {
            return Err(CoreError::ShapeMismatch {
                what: "points",
                expected: "(N, 3) directions".into(),
                got: format!("length {}", points.len()),
            });
        }
        match self.basis.domain() {
            Domain::Interval { a, b } => {
                let slack = 8.0 * f64::EPSILON * a.abs().max(b.abs()).max(b - a);
                for (row, &x) in points.iter().enumerate() {
                    if !x.is_finite() {
                        return Err(CoreError::NonFinite { what: "x", row });
                    }
                    if x < a - slack || x > b + slack {
                        return Err(CoreError::InvalidArgument {
                            name: "x",
                            message: format!("x[{row}] = {x} lies outside the domain [{a}, {b}]"),
                        });
                    }
                }
            }
            Domain::Sphere => {
                for (row, p) in points.chunks_exact(3).enumerate() {
                    if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                        return Err(CoreError::NonFinite { what: "direction", row });
                    }
                    if p[0] == 0.0 && p[1] == 0.0 && p[2] == 0.0 {
                        return Err(CoreError::ZeroDirection { row });
                    }
                }
            }
        }
        Ok(points.len() / d)
    }

    /// Evaluate the basis: points (N, dim) → (N, n).
    pub fn eval(&self, points: &[f64], threads: Threads) -> Result<Vec<f64>> {
        let rows = self.check_points(points)?;
        let n = self.n();
        let len = crate::sh::checked_len(rows, n, "basis values")?;
        let mut out = vec![0.0; len];
        self.eval_unchecked(points, &mut out, threads);
        Ok(out)
    }

    fn eval_unchecked(&self, points: &[f64], out: &mut [f64], threads: Threads) {
        let (n, d) = (self.n(), self.basis.domain().dim());
        for_each_chunk(out, n, threads, |start, chunk| {
            let rows = chunk.len() / n;
            self.basis.eval_into(&points[start * d..(start + rows) * d], chunk);
        });
    }

    /// The dual basis $\tilde B_i = \sum_j (\mathbf B^{-1})_{ij} B_j$ at points: (N, n). It
    /// satisfies $\langle \tilde B_i | B_j\rangle = \delta_{ij}$, so $c_i = \langle G|\tilde B_i\rangle$.
    pub fn eval_dual(&self, points: &[f64], threads: Threads) -> Result<Vec<f64>> {
        let mut v = self.eval(points, threads)?;
        let g = self.gram()?;
        let n = self.n();
        // rows of v are Bᵀ(x); dual values are B⁻¹ B(x), i.e. solve per row (B symmetric).
        let rows = v.len() / n.max(1);
        let mut t = vec![0.0; n * rows];
        for r in 0..rows {
            for i in 0..n {
                t[i * rows + r] = v[r * n + i];
            }
        }
        g.solve_in_place(&mut t, rows);
        for r in 0..rows {
            for i in 0..n {
                v[r * n + i] = t[i * rows + r];
            }
        }
        Ok(v)
    }

    /// Evaluate an approximation $\sum_i c_i B_i$ at points: coefficients (n, C) → (N, C).
    pub fn synthesis(&self, coeffs: &[f64], channels: usize, points: &[f64], threads: Threads) -> Result<Vec<f64>> {
        self.check_coeffs(coeffs, channels)?;
        let rows = self.check_points(points)?;
        let (n, c, d) = (self.n(), channels, self.basis.domain().dim());
        let mut out = vec![0.0; crate::sh::checked_len(rows, c, "synthesis output")?];
        const BLOCK: usize = 256;
        for_each_chunk(&mut out, c, threads, |start, chunk| {
            let rows = chunk.len() / c.max(1);
            let mut vals = vec![0.0; BLOCK.min(rows.max(1)) * n];
            for (b, ob) in chunk.chunks_mut(BLOCK * c.max(1)).enumerate() {
                let r0 = start + b * BLOCK;
                let nr = ob.len() / c.max(1);
                let vb = &mut vals[..nr * n];
                self.basis.eval_into(&points[r0 * d..(r0 + nr) * d], vb);
                for (row, o) in vb.chunks_exact(n).zip(ob.chunks_exact_mut(c)) {
                    o.fill(0.0);
                    for (i, &bi) in row.iter().enumerate() {
                        if bi != 0.0 {
                            for k in 0..c {
                                o[k] += bi * coeffs[i * c + k];
                            }
                        }
                    }
                }
            }
        });
        Ok(out)
    }

    fn check_coeffs(&self, coeffs: &[f64], channels: usize) -> Result<()> {
        if channels == 0 || coeffs.len() != self.n() * channels {
            return Err(CoreError::ShapeMismatch {
                what: "coefficients",
                expected: format!("({},) or ({}, C) for this {} basis of n = {}", self.n(), self.n(), self.basis.name(), self.n()),
                got: format!("{} values in {} channel(s)", coeffs.len(), channels),
            });
        }
        if let Some(i) = coeffs.iter().position(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite { what: "coefficient", row: i / channels });
        }
        Ok(())
    }

    fn check_samples(&self, values: &[f64], channels: usize, rows: usize, what: &'static str) -> Result<()> {
        if channels == 0 || values.len() != rows * channels {
            return Err(CoreError::ShapeMismatch {
                what,
                expected: format!("({rows},) or ({rows}, C): one row per point"),
                got: format!("{} values in {} channel(s)", values.len(), channels),
            });
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite { what, row: i / channels });
        }
        Ok(())
    }

    /// $b_i = \sum_q w_q\,G(x_q)\,B_i(x_q)$ for samples `values` (N, C) on `rule`: (n, C).
    pub fn inner_products_samples(&self, rule: &Rule, values: &[f64], channels: usize, threads: Threads) -> Result<Vec<f64>> {
        if rule.dim != self.basis.domain().dim() {
            return Err(CoreError::InvalidArgument {
                name: "grid",
                message: format!("has {}-dimensional points but the {} basis needs {}", rule.dim, self.basis.name(), self.basis.domain().dim()),
            });
        }
        let rows = self.check_points(&rule.points)?;
        self.check_samples(values, channels, rows, "samples")?;
        Ok(self.weighted_transpose(&rule.points, &rule.weights, values, channels, threads))
    }

    /// $\sum_q w_q B_i(x_q) v_{qk}$, computed in blocks of points and summed in a fixed
    /// order, so the bits do not depend on the thread count.
    fn weighted_transpose(&self, points: &[f64], weights: &[f64], values: &[f64], c: usize, threads: Threads) -> Vec<f64> {
        let (n, d) = (self.n(), self.basis.domain().dim());
        let rows = weights.len();
        const BLOCK: usize = 512;
        let n_blocks = rows.div_ceil(BLOCK);
        let mut partial = vec![0.0; n_blocks * n * c];
        if n * c > 0 {
            for_each_chunk(&mut partial, n * c, threads, |b0, chunk| {
                let mut vals = vec![0.0; BLOCK * n];
                for (k, acc) in chunk.chunks_exact_mut(n * c).enumerate() {
                    let r0 = (b0 + k) * BLOCK;
                    let nr = BLOCK.min(rows - r0);
                    let vb = &mut vals[..nr * n];
                    self.basis.eval_into(&points[r0 * d..(r0 + nr) * d], vb);
                    for (q, row) in vb.chunks_exact(n).enumerate() {
                        let w = weights[r0 + q];
                        let g = &values[(r0 + q) * c..(r0 + q + 1) * c];
                        for (i, &bi) in row.iter().enumerate() {
                            if bi != 0.0 {
                                let wb = w * bi;
                                for k in 0..c {
                                    acc[i * c + k] += wb * g[k];
                                }
                            }
                        }
                    }
                }
            });
        }
        let mut b = vec![0.0; n * c];
        for blk in partial.chunks_exact(n * c.max(1)) {
            for (o, v) in b.iter_mut().zip(blk) {
                *o += v;
            }
        }
        b
    }

    /// Call `f` on `rule`'s points and check what it returns: (N, C).
    fn call(&self, f: &mut Function<'_>, rule: &Rule, channels: Option<usize>) -> Result<(Vec<f64>, usize)> {
        let rows = rule.len();
        let v = f(&rule.points)?;
        if rows == 0 || v.len() % rows != 0 || v.is_empty() {
            return Err(CoreError::FunctionFailed(format!(
                "returned {} values for {} points; expected (N,) or (N, C) with N = {}",
                v.len(),
                rows,
                rows
            )));
        }
        let c = v.len() / rows;
        if let Some(c0) = channels {
            if c != c0 {
                return Err(CoreError::FunctionFailed(format!("returned {c} channels, but {c0} before")));
            }
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            let p = &rule.points[(i / c) * rule.dim..(i / c + 1) * rule.dim];
            return Err(CoreError::FunctionFailed(format!("returned a non-finite value {} at point {:?}", v[i], p)));
        }
        Ok((v, c))
    }

    /// $b_i = \langle G | B_i\rangle$ for a callable, by the basis's quadrature refined until
    /// two successive levels agree to `tol` (or [`Basis::max_level`] is reached).
    pub fn inner_products_fn(&self, f: &mut Function<'_>, tol: Tolerance, threads: Threads) -> Result<Integrated> {
        let mut prev: Option<Vec<f64>> = None;
        let mut channels = None;
        let mut evaluations = 0;
        let max = self.basis.max_level();
        let mut level = 0;
        loop {
            let rule = self.basis.quadrature(level);
            let (v, c) = self.call(f, &rule, channels)?;
            evaluations += rule.len();
            channels = Some(c);
            let b = self.weighted_transpose(&rule.points, &rule.weights, &v, c, threads);
            if let Some(p) = &prev {
                let diff = p.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
                let norm = b.iter().map(|x| x * x).sum::<f64>().sqrt();
                let ok = diff <= tol.rtol * norm + tol.atol;
                if ok || level >= max {
                    return Ok(Integrated { values: b, channels: c, error_estimate: diff, converged: ok, level, evaluations });
                }
            }
            prev = Some(b);
            level += 1;
        }
    }

    /// Solve $\mathbf B \mathbf c = \mathbf b$ for (n, C) right-hand sides (returns `b`
    /// unchanged for an orthonormal basis).
    pub fn solve(&self, mut b: Vec<f64>, channels: usize) -> Result<Vec<f64>> {
        if self.basis.is_orthonormal() {
            return Ok(b);
        }
        self.gram()?.solve_in_place(&mut b, channels);
        Ok(b)
    }

    fn require_orthonormal(&self) -> Result<()> {
        if !self.basis.is_orthonormal() {
            return Err(CoreError::InvalidArgument {
                name: "basis",
                message: format!(
                    "the {} basis is not orthonormal, so <G|B_i> are not its coefficients; use fit (the Gram solve), \
                     or inner_products for the right-hand side b",
                    self.basis.name()
                ),
            });
        }
        Ok(())
    }

    /// Best L2 coefficients of a callable: $\mathbf c = \mathbf B^{-1}\mathbf b$.
    pub fn fit_fn(&self, f: &mut Function<'_>, tol: Tolerance, threads: Threads) -> Result<Integrated> {
        let mut r = self.inner_products_fn(f, tol, threads)?;
        r.values = self.solve(r.values, r.channels)?;
        Ok(r)
    }

    /// Coefficients $c_i = \langle G|B_i\rangle$ of a callable in an orthonormal basis.
    pub fn project_fn(&self, f: &mut Function<'_>, tol: Tolerance, threads: Threads) -> Result<Integrated> {
        self.require_orthonormal()?;
        self.inner_products_fn(f, tol, threads)
    }

    /// Best L2 coefficients from samples on a quadrature rule (grid): (N, C) → (n, C).
    pub fn fit_samples(&self, rule: &Rule, values: &[f64], channels: usize, threads: Threads) -> Result<Vec<f64>> {
        let b = self.inner_products_samples(rule, values, channels, threads)?;
        self.solve(b, channels)
    }

    /// $c_i = \sum_q w_q G(x_q) B_i(x_q)$ in an orthonormal basis: (N, C) → (n, C).
    pub fn project_samples(&self, rule: &Rule, values: &[f64], channels: usize, threads: Threads) -> Result<Vec<f64>> {
        self.require_orthonormal()?;
        self.inner_products_samples(rule, values, channels, threads)
    }

    /// $\int F G = \mathbf c_F^\top \mathbf B\,\mathbf c_G$ per channel: (n, C), (n, C) → (C,).
    pub fn product_integral(&self, cf: &[f64], cg: &[f64], channels: usize) -> Result<Vec<f64>> {
        self.check_coeffs(cf, channels)?;
        self.check_coeffs(cg, channels)?;
        let bg = if self.basis.is_orthonormal() { cg.to_vec() } else { self.gram()?.mul(cg, channels) };
        let mut out = vec![0.0; channels];
        for (i, (f, g)) in cf.chunks_exact(channels).zip(bg.chunks_exact(channels)).enumerate() {
            let _ = i;
            for k in 0..channels {
                out[k] += f[k] * g[k];
            }
        }
        Ok(out)
    }

    /// L2 error of coefficients (n, C) against samples (N, C) on a rule.
    pub fn l2_error_samples(&self, rule: &Rule, values: &[f64], coeffs: &[f64], channels: usize, threads: Threads) -> Result<L2Error> {
        let rows = self.check_points(&rule.points)?;
        self.check_samples(values, channels, rows, "samples")?;
        let approx = self.synthesis(coeffs, channels, &rule.points, threads)?;
        let (e2, g2) = squares(&rule.weights, values, &approx, channels);
        Ok(l2(e2, g2, true))
    }

    /// L2 error of coefficients (n, C) against a callable, by quadrature refined until the
    /// squared error changes by less than `tol.rtol` relative (and `tol.atol` absolute,
    /// taken relative to $\|G\|^2$) between levels.
    pub fn l2_error_fn(&self, f: &mut Function<'_>, coeffs: &[f64], channels: usize, tol: Tolerance, threads: Threads) -> Result<L2Error> {
        self.check_coeffs(coeffs, channels)?;
        let max = self.basis.max_level();
        let mut prev: Option<(Vec<f64>, Vec<f64>)> = None;
        let mut level = 0;
        loop {
            let rule = self.basis.quadrature(level);
            let (v, c) = self.call(f, &rule, Some(channels))?;
            let approx = self.synthesis(coeffs, c, &rule.points, threads)?;
            let (e2, g2) = squares(&rule.weights, &v, &approx, c);
            if let Some((pe, _)) = &prev {
                let ok = e2.iter().zip(pe).zip(&g2).all(|((e, p), g)| {
                    // rounding floor: g - approx carries ~eps·|G| per sample, so e² has
                    // noise ~ 2|e|·eps·|G|; below that two levels cannot agree better.
                    let floor = 100.0 * f64::EPSILON * (e.abs() * g.abs()).sqrt() + 1e-28 * g.abs();
                    (e - p).abs() <= tol.rtol * e.abs() + floor + tol.atol
                });
                if ok || level >= max {
                    return Ok(l2(e2, g2, ok));
                }
            }
            prev = Some((e2, g2));
            level += 1;
        }
    }

    /// Weighted least squares from scattered samples (see [`lstsq::fit`]).
    #[allow(clippy::too_many_arguments)]
    pub fn fit_scattered(
        &self,
        points: &[f64],
        values: &[f64],
        channels: usize,
        weights: Option<&[f64]>,
        reg: f64,
        penalty: Option<&[f64]>,
        method: LstsqMethod,
        threads: Threads,
    ) -> Result<LstsqFit> {
        let rows = self.check_points(points)?;
        self.check_samples(values, channels, rows, "values")?;
        lstsq::fit(self, points, values, channels, weights, reg, penalty, method, threads)
    }
}

fn squares(w: &[f64], v: &[f64], approx: &[f64], c: usize) -> (Vec<f64>, Vec<f64>) {
    let mut e2 = vec![0.0; c];
    let mut g2 = vec![0.0; c];
    for (q, &wq) in w.iter().enumerate() {
        for k in 0..c {
            let g = v[q * c + k];
            let e = g - approx[q * c + k];
            e2[k] += wq * e * e;
            g2[k] += wq * g * g;
        }
    }
    (e2, g2)
}

fn l2(e2: Vec<f64>, g2: Vec<f64>, converged: bool) -> L2Error {
    let absolute: Vec<f64> = e2.iter().map(|e| e.max(0.0).sqrt()).collect();
    let norm: Vec<f64> = g2.iter().map(|g| g.max(0.0).sqrt()).collect();
    let relative = absolute
        .iter()
        .zip(&norm)
        .map(|(&a, &g)| if g > 0.0 { a / g } else if a == 0.0 { 0.0 } else { f64::INFINITY })
        .collect();
    L2Error { absolute, relative, norm, converged }
}
