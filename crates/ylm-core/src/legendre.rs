//! Fully normalised associated Legendre functions and their recurrences.
//!
//! # Definitions
//!
//! Without the Condon–Shortley phase, $\tilde P_l^m(z) = (1-z^2)^{m/2}\,\frac{d^m}{dz^m}P_l(z)$
//! for $0 \le m \le l$. ylm works with the *orthonormal* functions
//!
//! $$\bar P_l^m(z) = \sqrt{\frac{2l+1}{4\pi}\frac{(l-m)!}{(l+m)!}}\;\tilde P_l^m(z),$$
//!
//! and with their polynomial part $\bar Q_l^m(z) = \bar P_l^m(z)/(1-z^2)^{m/2}$, a polynomial
//! of degree $l-m$ in $z = \cos\theta$.
//!
//! # Recurrences (all in \[1\], eqs. 11–13, written for $\bar Q$; the same hold for $\bar P$)
//!
//! - seed: $\bar Q_0^0 = 1/\sqrt{4\pi}$, $\bar Q_m^m = \sqrt{(2m+1)/(2m)}\,\bar Q_{m-1}^{m-1}$;
//! - first step: $\bar Q_{m+1}^m = \sqrt{2m+3}\; z\,\bar Q_m^m$;
//! - three-term: $\bar Q_l^m = a_l^m\,(z\,\bar Q_{l-1}^m - b_l^m\,\bar Q_{l-2}^m)$ with
//!   $a_l^m = \sqrt{\frac{4l^2-1}{l^2-m^2}}$, $b_l^m = \sqrt{\frac{(l-1)^2-m^2}{4(l-1)^2-1}}$;
//! - derivative: $\frac{d}{dz}\bar Q_l^m = \sqrt{(l+m+1)(l-m)}\;\bar Q_l^{m+1}$
//!   (because $\frac{d}{dz}\tilde Q_l^m = \tilde Q_l^{m+1}$).
//!
//! # Stable range
//!
//! $\max_z |\bar Q_l^m(z)| = \bar Q_l^m(1) = \sqrt{\tfrac{2l+1}{4\pi}}\sqrt{\tfrac{(l+m)!}{(l-m)!}}\,/\,(2^m m!)$
//! grows with $l$: about $10^{13}$ at $l = 64$, $10^{106}$ at $l = 512$ and $10^{213}$ at
//! $l = 1024$. The unscaled polynomial form is therefore used only up to
//! [`crate::real::Real::NATIVE_MAX`] (1024 in f64, 16 in f32). Above, the
//! [`scaled_column`] recurrence carries an extra binary exponent (a power of
//! $2^{300}$), in the manner of \[2\] and \[3\], so that $\bar P_l^m = \bar Q_l^m \sin^m\theta$
//! neither overflows nor underflows before it becomes significant. That path is tested to
//! $l_{max} = 4096$ (see `python/tests/test_sh_high_degree.py`).
//!
//! # References
//! 1. S. A. Holmes, W. E. Featherstone, "A unified approach to the Clenshaw summation and the
//!    recursive computation of very high degree and order normalised associated Legendre
//!    functions", J. Geodesy 76 (2002) 279–299.
//! 2. M. Reinecke, D. S. Seljebotn, "Libsharp – spherical harmonic transforms revisited",
//!    A&A 554 (2013) A112, §3 (scaled recurrence with exponent tracking).
//! 3. T. Fukushima, "Numerical computation of spherical harmonics of arbitrary degree and
//!    order by extending exponent of floating point numbers", J. Geodesy 86 (2012) 271–285.

use crate::real::Real;

/// Position of $(l, m)$, $0 \le m \le l$, in a triangular table: $l(l+1)/2 + m$.
#[inline(always)]
pub(crate) const fn tri(l: usize, m: usize) -> usize {
    l * (l + 1) / 2 + m
}

/// $1/\sqrt{4\pi}$.
pub const INV_SQRT_4PI: f64 = 0.282_094_791_773_878_14;

/// Recurrence coefficients for the unscaled polynomial form, degree `0..=l_max`.
///
/// # Shapes
/// `a`, `b`, `k`: triangular tables of `(l_max+1)(l_max+2)/2` entries indexed by
/// [`tri`]`(l, m)`; `qmm`: `l_max + 1` seeds $\bar Q_m^m$.
#[derive(Debug, Clone)]
pub struct QTables<T> {
    pub l_max: usize,
    /// $a_l^m$ (zero for $m = l$).
    pub a: Vec<T>,
    /// $a_l^m b_l^m$ (zero for $m \ge l-1$).
    pub b: Vec<T>,
    /// $\sqrt{(l+m+1)(l-m)}$, the derivative factor (empty unless built with gradients).
    pub k: Vec<T>,
    /// $\bar Q_m^m$.
    pub qmm: Vec<T>,
}

/// $a_l^m$ for $m < l$, computed in f64.
#[inline]
pub fn coeff_a(l: usize, m: usize) -> f64 {
    let (l, m) = (l as f64, m as f64);
    ((4.0 * l * l - 1.0) / ((l - m) * (l + m))).sqrt()
}

/// $b_l^m$ for $m < l - 1$, computed in f64 (zero otherwise).
#[inline]
pub fn coeff_b(l: usize, m: usize) -> f64 {
    if m + 1 >= l {
        return 0.0;
    }
    let (l1, m) = ((l - 1) as f64, m as f64);
    (((l1 - m) * (l1 + m)) / (4.0 * l1 * l1 - 1.0)).sqrt()
}

/// The seeds $\bar Q_m^m$, $m = 0..=l_{max}$, in f64.
pub fn qmm_seeds(l_max: usize) -> Vec<f64> {
    let mut q = Vec::with_capacity(l_max + 1);
    let mut v = INV_SQRT_4PI;
    q.push(v);
    for m in 1..=l_max {
        let mf = m as f64;
        v *= ((2.0 * mf + 1.0) / (2.0 * mf)).sqrt();
        q.push(v);
    }
    q
}

impl<T: Real> QTables<T> {
    /// Build the tables once (cost and memory O(l_max²)).
    pub fn new(l_max: usize, with_grad: bool) -> Self {
        let len = tri(l_max, l_max) + 1;
        let mut a = vec![T::zero(); len];
        let mut b = vec![T::zero(); len];
        let mut k = if with_grad { vec![T::zero(); len] } else { Vec::new() };
        for l in 0..=l_max {
            for m in 0..=l {
                let t = tri(l, m);
                if m < l {
                    let al = coeff_a(l, m);
                    a[t] = T::of(al);
                    b[t] = T::of(al * coeff_b(l, m));
                }
                if with_grad {
                    k[t] = T::of((((l + m + 1) * (l - m)) as f64).sqrt());
                }
            }
        }
        let qmm = qmm_seeds(l_max).into_iter().map(T::of).collect();
        QTables { l_max, a, b, k, qmm }
    }
}

/// Exponent step of the scaled recurrence: mantissas are rescaled by $2^{\pm 300}$.
const SCALE_EXP: i32 = 300;
/// A scaled value whose exponent is negative is below `2^-150` in magnitude: it is reported
/// as zero (an absolute error below 1e-45 on the orthonormal scale).
const THRESH: f64 = 1.427_247_692_705_959_9e45; // 2^150

#[inline(always)]
fn big() -> f64 {
    2f64.powi(SCALE_EXP)
}
#[inline(always)]
fn small() -> f64 {
    2f64.powi(-SCALE_EXP)
}

/// A number `mant * 2^(300 * exp)`, with `exp <= 0`, as carried by the scaled recurrence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaled {
    pub mant: f64,
    pub exp: i32,
}

impl Scaled {
    pub fn new(v: f64) -> Self {
        let mut s = Scaled { mant: v, exp: 0 };
        s.normalise();
        s
    }
    /// Multiply by a factor `f` with `|f| <= ~1`, keeping the mantissa away from underflow.
    #[inline]
    pub fn mul(&mut self, f: f64) {
        self.mant *= f;
        self.normalise();
    }
    #[inline]
    fn normalise(&mut self) {
        while self.mant != 0.0 && self.mant.abs() < 1.0 / THRESH {
            self.mant *= big();
            self.exp -= 1;
        }
    }
    /// The value as an f64, or zero if it is below `2^-150`.
    pub fn value(self) -> f64 {
        if self.exp == 0 {
            self.mant
        } else {
            0.0
        }
    }
}

/// Tables of $\sqrt{k}$ and $1/\sqrt{k}$, $k = 0..=2l_{max}+3$, from which the scaled
/// recurrence forms $a_l^m$ and $a_l^m b_l^m$ with three multiplications and no division.
#[derive(Debug, Clone)]
pub struct SqrtTables {
    pub sq: Vec<f64>,
    pub rsq: Vec<f64>,
}

impl SqrtTables {
    pub fn new(l_max: usize) -> Self {
        let n = 2 * l_max + 4;
        let sq: Vec<f64> = (0..n).map(|k| (k as f64).sqrt()).collect();
        let rsq = (0..n)
            .map(|k| if k == 0 { 0.0 } else { 1.0 / (k as f64).sqrt() })
            .collect();
        SqrtTables { sq, rsq }
    }
}

/// One column $m$ of the scaled recurrence.
///
/// Given the seed $s = \bar Q_m^m \rho^k$ in scaled form (any fixed power $k$ of
/// $\rho = \sin\theta$), writes $\bar Q_l^m(z)\,\rho^k$ into `out[l]` for `l = m..=l_max`,
/// as plain f64 where it is at least $2^{-150}$ and zero below.
///
/// # Shapes
/// `out`: at least `l_max + 1` entries; entries below `m` are not touched.
pub fn scaled_column(m: usize, l_max: usize, z: f64, seed: Scaled, t: &SqrtTables, out: &mut [f64]) {
    debug_assert!(out.len() > l_max && m <= l_max);
    let (sq, rs) = (&t.sq, &t.rsq);
    let mut exp = seed.exp;
    let mut p1 = seed.mant;
    let mut p2 = 0.0;
    out[m] = if exp == 0 { p1 } else { 0.0 };
    let (up, down) = (THRESH, small());
    for l in m + 1..=l_max {
        let p = if l == m + 1 {
            // Q̄_{m+1}^m = sqrt(2m+3) z Q̄_m^m  ([1] eq. 12)
            sq[2 * m + 3] * z * p1
        } else {
            // [1] eq. 11, with a, ab from sqrt tables.
            let a = sq[2 * l - 1] * sq[2 * l + 1] * rs[l - m] * rs[l + m];
            let ab = a * sq[l - 1 - m] * sq[l - 1 + m] * rs[2 * l - 3] * rs[2 * l - 1];
            a * z * p1 - ab * p2
        };
        p2 = p1;
        p1 = p;
        if exp < 0 && p1.abs() > up {
            p1 *= down;
            p2 *= down;
            exp += 1;
        }
        out[l] = if exp == 0 { p1 } else { 0.0 };
    }
}

/// Fully normalised $\bar P_l^m(\cos\theta)$ for one fixed `m` and `l = m..=l_max`, for many
/// angles, by the scaled recurrence (accurate to $l_{max} \ge 4096$ in f64).
///
/// Without the Condon–Shortley phase and without the $\sqrt2$ of the real harmonics:
/// $y_l^{\pm m} = (-1)^m\sqrt2\,\bar P_l^m(\cos\theta)\,\{\cos,\sin\}(m\phi)$ with the phase.
///
/// # Shapes
/// `theta`: (N,); returns (N, l_max - m + 1), row-major, column `j` is `l = m + j`.
pub fn plm_column(m: usize, l_max: usize, theta: &[f64]) -> Vec<f64> {
    column_from(m, l_max, theta.iter().map(|t| {
        let (rho, z) = t.sin_cos();
        (rho.abs(), z)
    }), theta.len())
}

/// The column for points given as (ρ = sin θ ≥ 0, z = cos θ).
fn column_from(m: usize, l_max: usize, points: impl Iterator<Item = (f64, f64)>, n: usize) -> Vec<f64> {
    let width = l_max + 1 - m;
    let t = SqrtTables::new(l_max);
    let qmm = qmm_seeds(m);
    let mut out = vec![0.0; n * width];
    let mut col = vec![0.0; l_max + 1];
    for (row, (rho, z)) in out.chunks_mut(width).zip(points) {
        // seed Q̄_m^m ρ^m, built by repeated multiplication so it cannot underflow
        let mut s = Scaled::new(qmm[0]);
        for k in 1..=m {
            s.mul(rho * qmm[k] / qmm[k - 1]);
        }
        scaled_column(m, l_max, z, s, &t, &mut col);
        row.copy_from_slice(&col[m..=l_max]);
    }
    out
}

/// As [`plm_column`], at $z = \cos\theta$ given directly (so $\sin\theta = \sqrt{(1-z)(1+z)}$
/// keeps full relative accuracy near the poles).
///
/// # Shapes
/// `z`: (N,), each in \[-1, 1\]; returns (N, l_max - m + 1), row-major, column `j` is `l = m + j`.
pub fn plm_column_z(m: usize, l_max: usize, z: &[f64]) -> Vec<f64> {
    column_from(m, l_max, z.iter().map(|&z| (((1.0 - z) * (1.0 + z)).max(0.0).sqrt(), z)), z.len())
}
