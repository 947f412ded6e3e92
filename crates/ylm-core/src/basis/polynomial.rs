//! Polynomial bases on an interval, mapped from $t \in [-1, 1]$ by
//! $t = (2x - a - b)/(b - a)$.
//!
//! - **Legendre**, orthonormal on \[a, b\]: $B_k(x) = \sqrt{(2k+1)/(b-a)}\,P_k(t)$, from
//!   Bonnet's recurrence $k P_k = (2k-1)\,t\,P_{k-1} - (k-1) P_{k-2}$ (DLMF 18.9.1).
//! - **Chebyshev** (first kind) $T_k(t)$, $T_k = 2t T_{k-1} - T_{k-2}$ (DLMF 18.9.1). They are
//!   orthogonal only under the weight $(1-t^2)^{-1/2}$, so their plain L2 Gram matrix is
//!   dense; in closed form
//!   $\int_{-1}^{1} T_j T_k\,dt = \tfrac12[I_{j+k} + I_{|j-k|}]$ with $I_m = 2/(1-m^2)$ for even
//!   $m$ and 0 for odd $m$ (from $2T_jT_k = T_{j+k} + T_{|j-k|}$, i.e. $2\cos ju\cos ku = \cos(j+k)u + \cos(j-k)u$,
//!   and $\int_{-1}^1 T_m = 2/(1-m^2)$ for even m; Mason & Handscomb, *Chebyshev
//!   Polynomials*, 2003, §2.4).
//! - **Associated Legendre** for fixed m on \[-1, 1\]: $B_j(x) = \sqrt{2\pi}\,\bar P_{m+j}^m(x)$,
//!   $j < n$, where $\bar P$ is ylm's orthonormal function of `legendre.rs` (no Condon–Shortley
//!   phase). For fixed m they are orthonormal, $\int_{-1}^1 B_i B_j\,dx = \delta_{ij}$.
//!
//! Gram matrices of Legendre and associated Legendre are computed by Gauss–Legendre
//! quadrature exact for the polynomial degree (n, resp. n + m nodes), so the test that they
//! are the identity is a real check of the normalisation.

use super::{check_domain, composite_gauss, gram_by_quadrature, Basis, Domain, Rule};
use crate::error::{CoreError, Result};

/// Extra nodes beyond the basis degree in the adaptive rules.
const EXTRA: usize = 8;

fn check_n(n: i64, what: &str) -> Result<usize> {
    if n < 1 {
        return Err(CoreError::InvalidArgument { name: "n", message: format!("the {what} basis needs n >= 1 functions, got n = {n}") });
    }
    if n > 100_000 {
        return Err(CoreError::InvalidArgument { name: "n", message: format!("n = {n} polynomials is beyond what is useful (limit 100000)") });
    }
    Ok(n as usize)
}

#[inline]
fn to_t(x: f64, a: f64, b: f64) -> f64 {
    ((2.0 * x - a - b) / (b - a)).clamp(-1.0, 1.0)
}

fn interval_rule(a: f64, b: f64, p: usize, level: u32) -> Rule {
    composite_gauss(&[a, b], p, level)
}

/// Legendre polynomials orthonormalised on \[a, b\].
#[derive(Debug, Clone)]
pub struct Legendre {
    n: usize,
    a: f64,
    b: f64,
}

impl Legendre {
    /// Degrees 0..n-1 on \[a, b\].
    pub fn new(n: i64, a: f64, b: f64) -> Result<Self> {
        check_domain(a, b)?;
        Ok(Legendre { n: check_n(n, "Legendre")?, a, b })
    }
}

impl Basis for Legendre {
    fn name(&self) -> &'static str {
        "legendre"
    }
    fn len(&self) -> usize {
        self.n
    }
    fn domain(&self) -> Domain {
        Domain::Interval { a: self.a, b: self.b }
    }
    fn is_orthonormal(&self) -> bool {
        true
    }
    fn gram_bandwidth(&self) -> usize {
        self.n - 1
    }
    fn gram_dense(&self) -> Vec<f64> {
        gram_by_quadrature(self, &interval_rule(self.a, self.b, self.n, 0))
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        let n = self.n;
        let s = 1.0 / (self.b - self.a).sqrt();
        for (&x, row) in points.iter().zip(out.chunks_exact_mut(n)) {
            let t = to_t(x, self.a, self.b);
            let (mut p0, mut p1) = (1.0, t);
            row[0] = s;
            if n > 1 {
                row[1] = s * 3f64.sqrt() * t;
            }
            for k in 2..n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * t * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
                row[k] = s * (2.0 * kf + 1.0).sqrt() * p2;
            }
        }
    }
    fn quadrature(&self, level: u32) -> Rule {
        interval_rule(self.a, self.b, self.n + EXTRA, level)
    }
    fn roughness(&self) -> Option<Vec<f64>> {
        // Eigenvalues k(k+1) of the Legendre operator -d/dt (1-t²) d/dt, squared.
        Some((0..self.n).map(|k| ((k * (k + 1)) as f64).powi(2)).collect())
    }
}

/// Chebyshev polynomials of the first kind on \[a, b\] (not orthonormal in L2).
#[derive(Debug, Clone)]
pub struct Chebyshev {
    n: usize,
    a: f64,
    b: f64,
}

impl Chebyshev {
    /// Degrees 0..n-1 on \[a, b\].
    pub fn new(n: i64, a: f64, b: f64) -> Result<Self> {
        check_domain(a, b)?;
        Ok(Chebyshev { n: check_n(n, "Chebyshev")?, a, b })
    }
}

impl Basis for Chebyshev {
    fn name(&self) -> &'static str {
        "chebyshev"
    }
    fn len(&self) -> usize {
        self.n
    }
    fn domain(&self) -> Domain {
        Domain::Interval { a: self.a, b: self.b }
    }
    fn is_orthonormal(&self) -> bool {
        false
    }
    fn gram_bandwidth(&self) -> usize {
        self.n - 1
    }
    fn gram_dense(&self) -> Vec<f64> {
        let n = self.n;
        let i_m = |m: usize| if m % 2 == 1 { 0.0 } else { 2.0 / (1.0 - (m as f64) * (m as f64)) };
        let half = 0.5 * (self.b - self.a);
        let mut g = vec![0.0; n * n];
        for j in 0..n {
            for k in 0..n {
                g[j * n + k] = half * 0.5 * (i_m(j + k) + i_m(j.abs_diff(k)));
            }
        }
        g
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        let n = self.n;
        for (&x, row) in points.iter().zip(out.chunks_exact_mut(n)) {
            let t = to_t(x, self.a, self.b);
            row[0] = 1.0;
            if n > 1 {
                row[1] = t;
            }
            for k in 2..n {
                row[k] = 2.0 * t * row[k - 1] - row[k - 2];
            }
        }
    }
    fn quadrature(&self, level: u32) -> Rule {
        interval_rule(self.a, self.b, self.n + EXTRA, level)
    }
}

/// Normalised associated Legendre functions $\sqrt{2\pi}\,\bar P_l^m$, l = m..m+n-1, on \[-1, 1\].
#[derive(Debug, Clone)]
pub struct AssocLegendre {
    n: usize,
    m: usize,
}

impl AssocLegendre {
    /// n functions of order m (degrees l = m .. m+n-1).
    pub fn new(n: i64, m: i64) -> Result<Self> {
        let n = check_n(n, "associated Legendre")?;
        if !(0..=crate::MAX_L_MAX as i64).contains(&m) {
            return Err(CoreError::InvalidArgument { name: "m", message: format!("m = {m} must be in 0..={}", crate::MAX_L_MAX) });
        }
        if m as usize + n - 1 > crate::MAX_L_MAX {
            return Err(CoreError::LMaxOutOfRange { l_max: m + n as i64 - 1, limit: crate::MAX_L_MAX, hint: "use fewer functions" });
        }
        Ok(AssocLegendre { n, m: m as usize })
    }

    /// The order m.
    pub fn m(&self) -> usize {
        self.m
    }
}

impl Basis for AssocLegendre {
    fn name(&self) -> &'static str {
        "assoc_legendre"
    }
    fn len(&self) -> usize {
        self.n
    }
    fn domain(&self) -> Domain {
        Domain::Interval { a: -1.0, b: 1.0 }
    }
    fn is_orthonormal(&self) -> bool {
        true
    }
    fn gram_bandwidth(&self) -> usize {
        self.n - 1
    }
    fn gram_dense(&self) -> Vec<f64> {
        // B_i B_j = (1-x²)^m · polynomial of degree 2(n-1): n + m nodes are exact.
        gram_by_quadrature(self, &interval_rule(-1.0, 1.0, self.n + self.m, 0))
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        let z: Vec<f64> = points.iter().map(|&x| x.clamp(-1.0, 1.0)).collect();
        let v = crate::legendre::plm_column_z(self.m, self.m + self.n - 1, &z);
        let s = (2.0 * std::f64::consts::PI).sqrt();
        for (o, v) in out.iter_mut().zip(&v) {
            *o = s * v;
        }
    }
    fn quadrature(&self, level: u32) -> Rule {
        interval_rule(-1.0, 1.0, self.n + self.m + EXTRA, level)
    }
    fn roughness(&self) -> Option<Vec<f64>> {
        Some((self.m..self.m + self.n).map(|l| ((l * (l + 1)) as f64).powi(2)).collect())
    }
}
