//! Products of functions given by their real SH coefficients: the real Gaunt tensor, the
//! exact grid route, the product matrix and the inner product.
//!
//! # The projected product
//!
//! For $F = \sum_i f_i y_i$ (degrees $\le l_a$) and $G = \sum_j g_j y_j$ (degrees $\le l_b$),
//! the projection of $H = F G$ onto degrees $\le l_{out}$ is
//!
//! $$ h_k = \int_{S^2} F\,G\,y_k\,d\omega = \sum_{i,j} \mathcal G(k; i, j)\,f_i\,g_j, \qquad
//!    \mathcal G(k; i, j) = \int_{S^2} y_i\,y_j\,y_k\,d\omega, $$
//!
//! the *real Gaunt coefficients* (\[2\]'s "tripling coefficients" in an SH basis; \[3\],
//! "SH products"). $H$ has degree $l_a + l_b$, so $h$ is the exact product whenever
//! $l_{out} \ge l_a + l_b$ and its best L2 approximation of degree $l_{out}$ otherwise.
//! Flat indices $i = l(l+1)+m$ and the sign convention (`cs_phase`) are those of
//! docs/CONVENTIONS.md; without the Condon–Shortley phase every coefficient is multiplied by
//! $(-1)^{|m_i|+|m_j|+|m_k|}$.
//!
//! # Separable computation of $\mathcal G$ (exact to rounding)
//!
//! With $y_l^m = \sigma_m \bar P_l^{|m|}(z)\,\Phi_m(\phi)$, $\Phi_m = \cos m\phi$ ($m>0$),
//! $\sin|m|\phi$ ($m<0$), $1$ ($m=0$), $\sigma_0 = 1$, $\sigma_m = \sqrt2\,(\pm1)^{m}$
//! (see [`crate::sh`]):
//!
//! $$ \mathcal G = \sigma_{m_i}\sigma_{m_j}\sigma_{m_k}\;
//!    \underbrace{\int_0^{2\pi}\Phi_{m_i}\Phi_{m_j}\Phi_{m_k}\,d\phi}_{\text{closed form}}\;
//!    \underbrace{\int_{-1}^{1}\bar P_{l_i}^{a}\bar P_{l_j}^{b}\bar P_{l_k}^{c}\,dz}_{T}. $$
//!
//! - The φ integral expands $\cos$ and $\sin$ into exponentials; it is non-zero only if
//!   $|m_k| = |m_i| + |m_j|$ or $||m_i| - |m_j||$ and an even number of the three are sine
//!   factors ($m < 0$); it is then $\pm\pi/2$, $\pm\pi$ or $2\pi$ (\[4\]).
//! - For those m, $a + b + c$ is even, so $T$ is the integral of a *polynomial* of degree
//!   $l_i + l_j + l_k$ in $z$ ($\bar P_l^m = \bar Q_l^m (1-z^2)^{m/2}$, see
//!   [`crate::legendre`]). One Gauss–Legendre rule with $\lfloor D/2\rfloor + 1$ nodes,
//!   $D = l_a + l_b + \min(l_{out}, l_a + l_b)$, integrates every such $T$ exactly; the
//!   $\bar P$ at its nodes come from [`crate::legendre::plm_column_z`].
//! - Selection rules (\[4\]): $|l_i - l_j| \le l_k \le l_i + l_j$ and $l_i+l_j+l_k$ even
//!   (T is odd in z otherwise). Only candidates passing all rules are integrated; a
//!   candidate whose computed $|T|$ is below the rounding level of its own quadrature sum,
//!   $N\epsilon \sum_n w_n |\bar P\bar P\bar P|$, is an (accidental) zero of the 3j
//!   symbols and is not stored.
//!
//! Entries are stored by output index k (CSR over k, each row sorted by (i, j)), so a
//! product costs one pass over the non-zeros, $O(L^5)$ of them for $l_a = l_b = l_{out} = L$.
//! At high degree, [`product_grid`] (synthesis, pointwise product, analysis on an exact
//! Gauss–Legendre grid, $O(L^3)$) is the faster route; [`product`] chooses between them.
//!
//! # References
//! 1. P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed radiance transfer for real-time
//!    rendering in dynamic, low-frequency lighting environments", SIGGRAPH 2002, §5
//!    (transfer matrices, the product with a fixed function as a matrix).
//! 2. R. Ng, R. Ramamoorthi, P. Hanrahan, "Triple product wavelet integrals for all-frequency
//!    relighting", SIGGRAPH 2004, §3 (triple product integrals, tripling coefficients).
//! 3. P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008, §"Products".
//! 4. H. H. H. Homeier, E. O. Steinborn, "Some properties of the coupling coefficients of
//!    real spherical harmonics and their relation to Gaunt coefficients", J. Mol. Struct.
//!    (Theochem) 368 (1996) 31–37.

use crate::error::{CoreError, Result};
use crate::grid::RingGrid;
use crate::index::count;
use crate::legendre::plm_column_z;
use crate::parallel::{install, Threads};
use crate::sh::sigma;
use crate::sht::ShtPlan;
use std::f64::consts::PI;

/// Largest degree accepted by [`Gaunt::new`] for each of `l_a`, `l_b`, `l_out`. The tensor
/// has $O(L^5)$ non-zeros: 1.7·10⁷ (270 MB, built in about a second on two cores) at L = 32
/// for all three, and about 30 times that at 64; above, use [`product_grid`].
pub const GAUNT_MAX_L: usize = 64;

/// At most this degree (of `l_a`, `l_b` and `l_out`) [`product`] builds a Gaunt tensor;
/// above, it uses the grid.
pub const PRODUCT_GAUNT_MAX_L: usize = 8;

/// `channels` must be at least 1.
pub(crate) fn check_channels(channels: usize) -> Result<()> {
    if channels == 0 {
        return Err(CoreError::InvalidArgument { name: "channels", message: "need at least one channel (C >= 1)".into() });
    }
    Ok(())
}

/// `data` must be (count(l_max), channels) row-major.
pub(crate) fn check_coeffs(what: &'static str, data: &[f64], l_max: usize, channels: usize) -> Result<()> {
    let n = count(l_max);
    if data.len() != n * channels {
        return Err(CoreError::ShapeMismatch {
            what,
            expected: format!("({n}, {channels}) = {} values for l_max = {l_max} and {channels} channel(s)", n * channels),
            got: format!("{} values", data.len()),
        });
    }
    Ok(())
}

/// The first non-finite value of `data` (n, C), as an error naming its row.
pub(crate) fn check_finite(what: &'static str, data: &[f64], channels: usize) -> Result<()> {
    match crate::error::first_non_finite(data) {
        Some(p) => Err(CoreError::NonFinite { what, row: p / channels.max(1) }),
        None => Ok(()),
    }
}

/// The `l_max` of an (n, C) coefficient array, if `n` is a perfect square.
pub(crate) fn l_max_of(len: usize, channels: usize) -> Option<usize> {
    if channels == 0 || len % channels != 0 || len == 0 {
        return None;
    }
    let n = len / channels;
    let mut l = (n as f64).sqrt() as usize;
    while l * l > n {
        l -= 1;
    }
    while (l + 1) * (l + 1) <= n {
        l += 1;
    }
    (l * l == n).then(|| l - 1)
}

/// Describe an array length as "l_max = L" or "not (l_max+1)² rows".
fn describe(len: usize, channels: usize) -> String {
    match l_max_of(len, channels) {
        Some(l) => format!("({}, {channels}), l_max = {l}", count(l)),
        None => format!("{len} values, not ((l_max+1)^2, {channels}) for any l_max"),
    }
}

/// $\int_0^{2\pi}\Phi_{m_1}\Phi_{m_2}\Phi_{m_3}\,d\phi$ in closed form: $\cos a\phi$ and
/// $\sin a\phi$ are written as $\tfrac12(e^{ia\phi} + e^{-ia\phi})$ and
/// $\tfrac1{2i}(e^{ia\phi} - e^{-ia\phi})$, and only the terms whose frequencies cancel
/// survive, each contributing $2\pi$ times its coefficient.
fn phi_integral(m: [i64; 3]) -> f64 {
    // per factor: up to two (frequency, coefficient re, coefficient im) terms
    let terms = |m: i64| -> [(i64, f64, f64); 2] {
        let a = m.abs();
        if m == 0 {
            [(0, 1.0, 0.0), (0, 0.0, 0.0)]
        } else if m > 0 {
            [(a, 0.5, 0.0), (-a, 0.5, 0.0)]
        } else {
            [(a, 0.0, -0.5), (-a, 0.0, 0.5)]
        }
    };
    let (t1, t2, t3) = (terms(m[0]), terms(m[1]), terms(m[2]));
    let mut re = 0.0;
    for &(f1, r1, i1) in &t1 {
        for &(f2, r2, i2) in &t2 {
            for &(f3, r3, i3) in &t3 {
                if f1 + f2 + f3 != 0 {
                    continue;
                }
                // real part of (r1 + i i1)(r2 + i i2)(r3 + i i3)
                let (pr, pi) = (r1 * r2 - i1 * i2, r1 * i2 + i1 * r2);
                re += pr * r3 - pi * i3;
            }
        }
    }
    2.0 * PI * re
}

/// The sparse real Gaunt tensor $\mathcal G(k; i, j) = \int y_i y_j y_k\,d\omega$ for
/// $i < (l_a+1)^2$, $j < (l_b+1)^2$, $k < (l_{out}+1)^2$ (see the module docs for the
/// maths). Built once, `Send + Sync`; caching it is the caller's job.
///
/// # Example
/// ```
/// use ylm_core::product::Gaunt;
/// let g = Gaunt::new(2, 2, 4, true).unwrap();
/// // the constant y_0 = 1/√(4π) times y_j is y_j / √(4π)
/// assert!((g.get(5, 0, 5) - 0.5 / std::f64::consts::PI.sqrt()).abs() < 1e-15);
/// ```
#[derive(Debug, Clone)]
pub struct Gaunt {
    l_a: usize,
    l_b: usize,
    l_out: usize,
    cs_phase: bool,
    /// (n_out + 1,): row k holds entries `row_ptr[k]..row_ptr[k+1]`.
    row_ptr: Vec<usize>,
    /// (nnz,): (i, j) of each entry, sorted within a row.
    ij: Vec<[u32; 2]>,
    /// (nnz,): the values.
    val: Vec<f64>,
}

impl Gaunt {
    /// Build the tensor on all cores ([`Self::with_threads`] with [`Threads::All`]).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if any degree exceeds [`GAUNT_MAX_L`].
    pub fn new(l_a: usize, l_b: usize, l_out: usize, cs_phase: bool) -> Result<Self> {
        Self::with_threads(l_a, l_b, l_out, cs_phase, Threads::All)
    }

    /// Build the tensor, rows (output indices k) in parallel on `threads`; the values do not
    /// depend on the thread count.
    ///
    /// Cost: $O(\text{nnz}\cdot N)$ with $N \approx (l_a + l_b + l_{out})/2$ quadrature nodes.
    pub fn with_threads(l_a: usize, l_b: usize, l_out: usize, cs_phase: bool, threads: Threads) -> Result<Self> {
        for (name, l) in [("l_a", l_a), ("l_b", l_b), ("l_out", l_out)] {
            if l > GAUNT_MAX_L {
                return Err(CoreError::InvalidArgument {
                    name,
                    message: format!(
                        "{name} = {l} exceeds the Gaunt tensor's limit {GAUNT_MAX_L} (it has O(L^5) entries); \
                         use product_grid for high degrees"
                    ),
                });
            }
        }
        let l_top = l_a.max(l_b).max(l_out);
        // the largest l_i + l_j + l_k that passes the triangle rule
        let degree = l_a + l_b + l_out.min(l_a + l_b);
        let n_nodes = degree / 2 + 1;
        let (z, w) = crate::quadrature::gauss_legendre(n_nodes);
        // P̄_l^m at the nodes: ptab[off[m] + (l - m) * N + node]
        let mut off = Vec::with_capacity(l_top + 2);
        let mut ptab = Vec::new();
        for m in 0..=l_top {
            off.push(ptab.len());
            let col = plm_column_z(m, l_top, &z); // (N, l_top - m + 1)
            let width = l_top - m + 1;
            for j in 0..width {
                ptab.extend((0..n_nodes).map(|n| col[n * width + j]));
            }
        }
        let p = |l: usize, m: usize| -> &[f64] {
            let s = off[m] + (l - m) * n_nodes;
            &ptab[s..s + n_nodes]
        };
        let tol = n_nodes as f64 * f64::EPSILON;
        let row = |k: usize| -> Vec<([u32; 2], f64)> {
            let (l3, m3) = crate::index::lm(k);
            let (l3, c) = (l3 as usize, m3.unsigned_abs() as usize);
            let wp3: Vec<f64> = p(l3, c).iter().zip(&w).map(|(a, b)| a * b).collect();
            let mut out = Vec::new();
            for l1 in 0..=l_a {
                for a in 0..=l1 {
                    let cands = [a + c, a.abs_diff(c)];
                    let n_cands = if cands[0] == cands[1] { 1 } else { 2 };
                    for &b in &cands[..n_cands] {
                        if b > l_b {
                            continue;
                        }
                        // triangle, |m2| <= l2, and parity of l1 + l2 + l3
                        let mut l2 = l1.abs_diff(l3).max(b);
                        if (l1 + l2 + l3) & 1 == 1 {
                            l2 += 1;
                        }
                        let l2_hi = (l1 + l3).min(l_b);
                        while l2 <= l2_hi {
                            let (p1, p2) = (p(l1, a), p(l2, b));
                            let (mut t, mut abs) = (0.0, 0.0);
                            for n in 0..n_nodes {
                                let v = p1[n] * p2[n] * wp3[n];
                                t += v;
                                abs += v.abs();
                            }
                            if t.abs() > tol * abs {
                                for m1 in [a as i64, -(a as i64)].into_iter().take(if a == 0 { 1 } else { 2 }) {
                                    let odd = ((m1 < 0) as u8 + (m3 < 0) as u8) % 2 == 1;
                                    if odd && b == 0 {
                                        continue; // sin(0 φ) = 0
                                    }
                                    let m2 = if odd { -(b as i64) } else { b as i64 };
                                    let phi = phi_integral([m1, m2, m3]);
                                    if phi == 0.0 {
                                        continue;
                                    }
                                    let s = sigma(a, cs_phase) * sigma(b, cs_phase) * sigma(c, cs_phase);
                                    let i = (l1 * (l1 + 1)) as i64 + m1;
                                    let j = (l2 * (l2 + 1)) as i64 + m2;
                                    out.push(([i as u32, j as u32], s * phi * t));
                                }
                            }
                            l2 += 2;
                        }
                    }
                }
            }
            out.sort_by_key(|e| e.0);
            out
        };
        let n_out = count(l_out);
        let rows: Vec<Vec<([u32; 2], f64)>> = install(threads, || {
            use rayon::prelude::*;
            (0..n_out).into_par_iter().map(row).collect()
        });
        let nnz: usize = rows.iter().map(Vec::len).sum();
        let mut row_ptr = Vec::with_capacity(n_out + 1);
        let mut ij = Vec::with_capacity(nnz);
        let mut val = Vec::with_capacity(nnz);
        row_ptr.push(0);
        for r in rows {
            for (e, v) in r {
                ij.push(e);
                val.push(v);
            }
            row_ptr.push(ij.len());
        }
        Ok(Gaunt { l_a, l_b, l_out, cs_phase, row_ptr, ij, val })
    }

    /// Largest degree of the first factor.
    pub fn l_a(&self) -> usize {
        self.l_a
    }
    /// Largest degree of the second factor.
    pub fn l_b(&self) -> usize {
        self.l_b
    }
    /// Largest degree of the projected product.
    pub fn l_out(&self) -> usize {
        self.l_out
    }
    /// Whether the Condon–Shortley phase is included (docs/CONVENTIONS.md).
    pub fn cs_phase(&self) -> bool {
        self.cs_phase
    }
    /// Number of stored (non-zero) entries.
    pub fn nnz(&self) -> usize {
        self.val.len()
    }

    /// $\mathcal G(k; i, j)$; zero for entries that are not stored, including any index
    /// outside $k < (l_{out}+1)^2$, $i < (l_a+1)^2$, $j < (l_b+1)^2$.
    pub fn get(&self, k: usize, i: usize, j: usize) -> f64 {
        if k >= count(self.l_out) || i >= count(self.l_a) || j >= count(self.l_b) {
            return 0.0;
        }
        let (s, e) = (self.row_ptr[k], self.row_ptr[k + 1]);
        match self.ij[s..e].binary_search(&[i as u32, j as u32]) {
            Ok(p) => self.val[s + p],
            Err(_) => 0.0,
        }
    }

    /// All stored entries `(k, i, j, value)`, by k, then i, then j.
    pub fn entries(&self) -> impl Iterator<Item = (usize, usize, usize, f64)> + '_ {
        (0..count(self.l_out)).flat_map(move |k| {
            (self.row_ptr[k]..self.row_ptr[k + 1]).map(move |e| {
                let [i, j] = self.ij[e];
                (k, i as usize, j as usize, self.val[e])
            })
        })
    }

    /// The projected product $h_k = \sum_{ij}\mathcal G(k;i,j)\,f_i\,g_j$, channel by channel.
    ///
    /// # Shapes
    /// `f`: $((l_a+1)^2, C)$, `g`: $((l_b+1)^2, C)$, `out`: $((l_{out}+1)^2, C)$, row-major
    /// (coefficient index major, channel minor).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for `channels = 0`, [`CoreError::ShapeMismatch`] for
    /// wrong lengths, [`CoreError::NonFinite`] naming the first bad row of `f` or `g`.
    pub fn product_into(&self, f: &[f64], g: &[f64], channels: usize, out: &mut [f64]) -> Result<()> {
        check_channels(channels)?;
        check_coeffs("f", f, self.l_a, channels)?;
        check_coeffs("g", g, self.l_b, channels)?;
        check_coeffs("out", out, self.l_out, channels)?;
        check_finite("f coefficient", f, channels)?;
        check_finite("g coefficient", g, channels)?;
        let c = channels;
        for (k, h) in out.chunks_exact_mut(c).enumerate() {
            h.fill(0.0);
            for e in self.row_ptr[k]..self.row_ptr[k + 1] {
                let [i, j] = self.ij[e];
                let v = self.val[e];
                let (fi, gj) = (&f[i as usize * c..][..c], &g[j as usize * c..][..c]);
                for ((h, a), b) in h.iter_mut().zip(fi).zip(gj) {
                    *h += v * a * b;
                }
            }
        }
        Ok(())
    }

    /// Allocating form of [`Self::product_into`]: returns $((l_{out}+1)^2, C)$.
    pub fn product(&self, f: &[f64], g: &[f64], channels: usize) -> Result<Vec<f64>> {
        check_channels(channels)?;
        let mut out = vec![0.0; count(self.l_out) * channels];
        self.product_into(f, g, channels, &mut out)?;
        Ok(out)
    }

    /// The product matrix of a fixed single-channel $f$: $M_{kj} = \sum_i \mathcal G(k;i,j) f_i$,
    /// so that $(M g)_k = h_k$ for every $g$ (multiplying lighting by visibility, \[1\] §5,
    /// \[2\] §3).
    ///
    /// # Shapes
    /// `f`: $((l_a+1)^2,)$; returns $M$, $((l_{out}+1)^2, (l_b+1)^2)$ row-major.
    ///
    /// # Errors
    /// [`CoreError::ShapeMismatch`] for a wrong length, [`CoreError::NonFinite`].
    pub fn product_matrix(&self, f: &[f64]) -> Result<Vec<f64>> {
        check_coeffs("f", f, self.l_a, 1)?;
        check_finite("f coefficient", f, 1)?;
        let nb = count(self.l_b);
        let mut m = vec![0.0; count(self.l_out) * nb];
        for (k, row) in m.chunks_exact_mut(nb).enumerate() {
            for e in self.row_ptr[k]..self.row_ptr[k + 1] {
                let [i, j] = self.ij[e];
                row[j as usize] += self.val[e] * f[i as usize];
            }
        }
        Ok(m)
    }
}

/// The projected product through an exact Gauss–Legendre grid: synthesise $F$ and $G$,
/// multiply pointwise, analyse to $l_{out}$. Equal to the Gaunt product to rounding, in
/// $O(L^3)$ (the high-degree route).
///
/// The integrand $F G y_k$ has degree $D = l_a + l_b + l_{out}$, so the grid has
/// $\lfloor D/2\rfloor + 1$ rings (Gauss–Legendre in $z$ is exact for degree $2n-1 \ge D$)
/// and $D + 1$ samples per ring (a uniform rule integrates trigonometric polynomials of
/// degree $< n_\phi$ exactly) — fewer than the $2L+2$ of a round trip when the degrees
/// differ, which is fine: synthesis samples exactly at any $n_\phi$ and analysis is the
/// quadrature sum (docs/CONVENTIONS.md, rows "Transforms", "FFT").
///
/// # Shapes
/// `f`: $((l_a+1)^2, C)$, `g`: $((l_b+1)^2, C)$; returns $((l_{out}+1)^2, C)$, row-major.
///
/// # Errors
/// As [`Gaunt::product_into`], and [`CoreError::LMaxOutOfRange`] above [`crate::MAX_L_MAX`].
#[allow(clippy::too_many_arguments)]
pub fn product_grid(
    f: &[f64],
    l_a: usize,
    g: &[f64],
    l_b: usize,
    l_out: usize,
    channels: usize,
    cs_phase: bool,
    threads: Threads,
) -> Result<Vec<f64>> {
    check_channels(channels)?;
    for l in [l_a, l_b, l_out] {
        crate::sh::check_l_max(l as i64)?;
    }
    check_coeffs("f", f, l_a, channels)?;
    check_coeffs("g", g, l_b, channels)?;
    check_finite("f coefficient", f, channels)?;
    check_finite("g coefficient", g, channels)?;
    let c = channels;
    let d = l_a + l_b + l_out;
    let l_top = l_a.max(l_b).max(l_out);
    let grid = RingGrid::gauss_legendre(d / 2 + 1, d + 1)?;
    let n_s = grid.n_samples();
    let plan = ShtPlan::one_shot(grid, l_top, cs_phase)?;
    let n_top = count(l_top);
    // zero-padded copies at the plan's l_max (the (n, C) layout puts degree l_a's rows first)
    let pad = |x: &[f64]| {
        let mut p = vec![0.0; n_top * c];
        p[..x.len()].copy_from_slice(x);
        p
    };
    let mut sf = vec![0.0; n_s * c];
    let mut sg = vec![0.0; n_s * c];
    plan.synthesis(&pad(f), &mut sf, c, threads)?;
    plan.synthesis(&pad(g), &mut sg, c, threads)?;
    for (a, b) in sf.iter_mut().zip(&sg) {
        *a *= b;
    }
    let mut h = vec![0.0; n_top * c];
    plan.analysis(&sf, &mut h, c, threads)?;
    h.truncate(count(l_out) * c);
    Ok(h)
}

/// The Gaunt tensor of degrees ≤ [`PRODUCT_GAUNT_MAX_L`], built on first use and kept for
/// the life of the process (all such tensors together are under a few MB).
pub fn cached_gaunt(l_a: usize, l_b: usize, l_out: usize, cs_phase: bool) -> Result<std::sync::Arc<Gaunt>> {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    type Key = (usize, usize, usize, bool);
    static CACHE: OnceLock<Mutex<HashMap<Key, Arc<Gaunt>>>> = OnceLock::new();
    if l_a.max(l_b).max(l_out) > PRODUCT_GAUNT_MAX_L {
        return Err(CoreError::InvalidArgument {
            name: "l_max",
            message: format!("only tensors with every degree <= {PRODUCT_GAUNT_MAX_L} are cached; build a Gaunt for ({l_a}, {l_b}, {l_out})"),
        });
    }
    let key = (l_a, l_b, l_out, cs_phase);
    let map = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(g) = map.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
        return Ok(g.clone());
    }
    let g = Arc::new(Gaunt::with_threads(l_a, l_b, l_out, cs_phase, Threads::Count(1))?);
    map.lock().unwrap_or_else(|e| e.into_inner()).insert(key, g.clone());
    Ok(g)
}

/// The projected product $h = \mathrm{proj}_{l_{out}}(F G)$ by the faster route: the cached
/// Gaunt tensor ([`cached_gaunt`]) when every degree is at most [`PRODUCT_GAUNT_MAX_L`] (the
/// tensor is small there and its sparse product beats two transforms), else
/// [`product_grid`]. Both are exact to rounding.
///
/// # Shapes
/// `f`: $((l_a+1)^2, C)$, `g`: $((l_b+1)^2, C)$; returns $((l_{out}+1)^2, C)$, row-major.
///
/// # Errors
/// As [`product_grid`].
#[allow(clippy::too_many_arguments)]
pub fn product(
    f: &[f64],
    l_a: usize,
    g: &[f64],
    l_b: usize,
    l_out: usize,
    channels: usize,
    cs_phase: bool,
    threads: Threads,
) -> Result<Vec<f64>> {
    if l_a.max(l_b).max(l_out) <= PRODUCT_GAUNT_MAX_L {
        check_channels(channels)?;
        check_coeffs("f", f, l_a, channels)?;
        check_coeffs("g", g, l_b, channels)?;
        cached_gaunt(l_a, l_b, l_out, cs_phase)?.product(f, g, channels)
    } else {
        product_grid(f, l_a, g, l_b, l_out, channels, cs_phase, threads)
    }
}

/// The square $F^2$ projected to $l_{out}$: [`product`]`(f, l, f, l, …)`.
///
/// # Shapes
/// `f`: $((l+1)^2, C)$; returns $((l_{out}+1)^2, C)$.
pub fn square(f: &[f64], l: usize, l_out: usize, channels: usize, cs_phase: bool, threads: Threads) -> Result<Vec<f64>> {
    product(f, l, f, l, l_out, channels, cs_phase, threads)
}

/// The inner product $\int_{S^2} F\,G\,d\omega = \sum_i f_i g_i$ per channel (orthonormality;
/// independent of `cs_phase` as long as both use the same one).
///
/// # Shapes
/// `f`, `g`: $((l_{max}+1)^2, C)$ with the same $l_{max}$; returns $(C,)$.
///
/// # Errors
/// [`CoreError::InvalidArgument`] for `channels = 0`; [`CoreError::ShapeMismatch`] if a
/// length is not $(l+1)^2 C$ or the two $l_{max}$ differ (the message names both);
/// [`CoreError::NonFinite`].
pub fn dot(f: &[f64], g: &[f64], channels: usize) -> Result<Vec<f64>> {
    check_channels(channels)?;
    let (lf, lg) = (l_max_of(f.len(), channels), l_max_of(g.len(), channels));
    if lf.is_none() || f.len() != g.len() {
        return Err(CoreError::ShapeMismatch {
            what: "dot(f, g)",
            expected: format!(
                "f and g both ((l_max+1)^2, {channels}) with the same l_max; f is {}",
                describe(f.len(), channels)
            ),
            got: format!("g is {}", describe(g.len(), channels)),
        });
    }
    debug_assert_eq!(lf, lg);
    check_finite("f coefficient", f, channels)?;
    check_finite("g coefficient", g, channels)?;
    let mut out = vec![0.0; channels];
    for (a, b) in f.chunks_exact(channels).zip(g.chunks_exact(channels)) {
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o += x * y;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phi_integrals_closed_forms() {
        // ∫ cos² = π, ∫ 1 = 2π, ∫ sin a sin c cos(a+c) = -π/2, ∫ cos a cos c cos(a+c) = π/2
        assert!((phi_integral([2, 2, 0]) - PI).abs() < 1e-15);
        assert!((phi_integral([0, 0, 0]) - 2.0 * PI).abs() < 1e-15);
        assert!((phi_integral([-1, -2, 3]) + PI / 2.0).abs() < 1e-15);
        assert!((phi_integral([1, 2, 3]) - PI / 2.0).abs() < 1e-15);
        assert_eq!(phi_integral([-1, 2, 3]), 0.0);
        assert_eq!(phi_integral([1, 1, 1]), 0.0);
    }

    #[test]
    fn l_max_of_lengths() {
        assert_eq!(l_max_of(9, 1), Some(2));
        assert_eq!(l_max_of(27, 3), Some(2));
        assert_eq!(l_max_of(10, 1), None);
        assert_eq!(l_max_of(0, 1), None);
    }

    #[test]
    fn limits_are_errors() {
        assert!(matches!(Gaunt::new(65, 1, 1, true), Err(CoreError::InvalidArgument { name: "l_a", .. })));
        let g = Gaunt::new(1, 1, 2, true).unwrap();
        let mut out = vec![0.0; 9];
        assert!(matches!(g.product_into(&[0.0; 4], &[0.0; 3], 1, &mut out), Err(CoreError::ShapeMismatch { .. })));
        assert!(matches!(g.product_into(&[0.0; 4], &[0.0; 4], 0, &mut out), Err(CoreError::InvalidArgument { .. })));
        let mut f = [0.0; 4];
        f[2] = f64::NAN;
        assert!(matches!(g.product_into(&f, &[0.0; 4], 1, &mut out), Err(CoreError::NonFinite { row: 2, .. })));
        let e = dot(&[0.0; 4], &[0.0; 9], 1).unwrap_err().to_string();
        assert!(e.contains("l_max = 1") && e.contains("l_max = 2"), "{e}");
        assert_eq!(g.get(100, 0, 0), 0.0);
    }
}
