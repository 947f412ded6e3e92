//! Convolution with a zonal (axially symmetric) kernel: $(k \star f)_{lm} = \hat a_l\,f_{lm}$.
//!
//! # Definitions
//!
//! A zonal kernel is a function $k(t)$ of $t = \omega\cdot\omega' \in [-1, 1]$; its
//! convolution with $f$ on the sphere is
//! $(k \star f)(\omega) = \int_{S^2} k(\omega\cdot\omega')\,f(\omega')\,d\omega'$. By the
//! Funk–Hecke theorem every $y_l^m$ is an eigenfunction, so in coefficients
//!
//! $$ (k \star f)_{lm} = \hat a_l\,f_{lm}, \qquad
//!    \hat a_l = 2\pi\int_{-1}^{1} k(t)\,P_l(t)\,dt = \sqrt{\frac{4\pi}{2l+1}}\;k_{l0}, $$
//!
//! with $P_l$ the Legendre polynomial and $k_{l0} = \int k(\cos\theta)\,y_l^0\,d\omega$ the
//! zonal SH coefficients of $k$ about $+z$ (\[1\] eqs. 7–9, \[2\] Theorem 1 — there with an
//! extra $2\pi$ from their measure on SO(3)). $\hat a_l$ does not depend on `cs_phase`.
//!
//! # Built-in kernels (closed forms, exact for every l)
//!
//! - **Phong lobe** $k(t) = \max(t, 0)^p$, real $p > -1$: $\hat a_l = 2\pi I_l(p)$ with
//!   $I_l(p) = \int_0^1 t^p P_l(t)\,dt$, $I_0 = \frac1{p+1}$, $I_1 = \frac1{p+2}$,
//!   $I_l = \frac{p-l+2}{p+l+1} I_{l-2}$ (from Bonnet's recursion and
//!   $(2l+1)P_l = P_{l+1}' - P_{l-1}'$, integrated by parts). The recurrence only multiplies
//!   by ratios, so it is stable at any l (relative error $O(l\,\epsilon)$). `normalized`
//!   scales by $(p+1)/(2\pi)$ so that $\int_{S^2} k = 1$ and $\hat a_0 = 1$.
//! - **Clamped cosine** $\max(\cos\theta, 0)$ (Lambert's irradiance kernel): Phong with
//!   $p = 1$, $\hat a = \pi, \frac{2\pi}3, \frac\pi4, 0, -\frac{\pi}{24}, 0, \frac{\pi}{64},
//!   \dots$ (\[1\] eq. 9; zero for odd $l \ge 3$).
//! - **Gaussian** (spherical heat kernel): $\hat a_l = e^{-l(l+1)\sigma^2/2}$, the convention
//!   of healpy's `gauss_beam` (\[3\]); $\hat a_0 = 1$ (integral-preserving), and for small
//!   $\sigma$ the kernel is close to $e^{-\theta^2/2\sigma^2}/(2\pi\sigma^2)$.
//!
//! # References
//! 1. R. Ramamoorthi, P. Hanrahan, "An efficient representation for irradiance environment
//!    maps", SIGGRAPH 2001, eqs. 7–9.
//! 2. J. R. Driscoll, D. M. Healy, "Computing Fourier transforms and convolutions on the
//!    2-sphere", Adv. Appl. Math. 15 (1994) 202–250, Theorem 1.
//! 3. healpy, `healpy.sphtfunc.gauss_beam` (K. M. Górski et al., ApJ 622 (2005) 759).

use crate::error::{CoreError, Result};
use crate::index::count;
use crate::product::{check_channels, check_coeffs, check_finite};
use std::f64::consts::PI;

/// $\sqrt{4\pi/(2l+1)}$: the Funk–Hecke factor between zonal coefficients $k_{l0}$ and the
/// convolution eigenvalue $\hat a_l$.
pub fn funk_hecke(l: usize) -> f64 {
    (4.0 * PI / (2 * l + 1) as f64).sqrt()
}

/// Legendre polynomials $P_0(t) \dots P_{l_{max}}(t)$ by Bonnet's recursion
/// $(l+1)P_{l+1} = (2l+1)tP_l - lP_{l-1}$ (stable for $|t| \le 1$).
pub(crate) fn legendre_p(l_max: usize, t: f64, out: &mut [f64]) {
    debug_assert!(out.len() > l_max);
    out[0] = 1.0;
    if l_max >= 1 {
        out[1] = t;
    }
    for l in 1..l_max {
        let lf = l as f64;
        out[l + 1] = ((2.0 * lf + 1.0) * t * out[l] - lf * out[l - 1]) / (lf + 1.0);
    }
}

/// Largest number of quadrature nodes [`ZonalKernel::from_function`] accepts.
pub const MAX_NODES: usize = 1 << 20;

/// A zonal kernel by its convolution eigenvalues $\hat a_l$, $l = 0..=l_{max}$ (see the
/// module docs).
///
/// # Example
/// ```
/// use ylm_core::convolution::ZonalKernel;
/// let k = ZonalKernel::clamped_cosine(2);
/// let pi = std::f64::consts::PI;
/// assert!((k.a_hat()[2] - pi / 4.0).abs() < 1e-15);
/// // irradiance from radiance coefficients (n,) = (9,)
/// let mut c = vec![1.0; 9];
/// k.apply(&mut c, 2, 1).unwrap();
/// assert!((c[0] - pi).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ZonalKernel {
    /// (l_max + 1,): $\hat a_l$.
    a_hat: Vec<f64>,
}

impl ZonalKernel {
    /// From the eigenvalues $\hat a_l$, (l_max + 1,).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if empty, [`CoreError::NonFinite`] naming the first bad l.
    pub fn from_a_hat(a_hat: Vec<f64>) -> Result<Self> {
        if a_hat.is_empty() {
            return Err(CoreError::InvalidArgument { name: "a_hat", message: "need at least one band (l = 0)".into() });
        }
        check_finite("a_hat", &a_hat, 1)?;
        Ok(ZonalKernel { a_hat })
    }

    /// From the zonal SH coefficients $k_{l0}$ of the kernel about $+z$, (l_max + 1,):
    /// $\hat a_l = \sqrt{4\pi/(2l+1)}\,k_{l0}$.
    ///
    /// # Errors
    /// As [`Self::from_a_hat`].
    pub fn from_zonal_coefficients(k_l0: &[f64]) -> Result<Self> {
        Self::from_a_hat(k_l0.iter().enumerate().map(|(l, k)| funk_hecke(l) * k).collect())
    }

    /// From the kernel $k(t)$, $t = \cos\theta \in [-1, 1]$, by Gauss–Legendre quadrature of
    /// $\hat a_l = 2\pi\int_{-1}^1 k(t)P_l(t)\,dt$ with `n_nodes` nodes (default
    /// $4(l_{max}+1) + 64$). That is exact for polynomial kernels of degree below
    /// $2n - l_{max}$ and converges exponentially for smooth ones; a kink (such as
    /// $\max(t, 0)$) converges only algebraically — prefer a built-in there.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for `n_nodes` outside `1..=`[`MAX_NODES`] or
    /// `l_max > crate::MAX_L_MAX`; [`CoreError::NonFinite`] if `k` returns NaN or
    /// infinity (the row is the node index, nodes in descending t).
    pub fn from_function(k: impl Fn(f64) -> f64, l_max: usize, n_nodes: Option<usize>) -> Result<Self> {
        if l_max > crate::MAX_L_MAX {
            return Err(CoreError::InvalidArgument {
                name: "l_max",
                message: format!("l_max = {l_max} exceeds {}", crate::MAX_L_MAX),
            });
        }
        let n = n_nodes.unwrap_or(4 * (l_max + 1) + 64);
        if n == 0 || n > MAX_NODES {
            return Err(CoreError::InvalidArgument {
                name: "n_nodes",
                message: format!("{n} quadrature nodes; expected 1..={MAX_NODES}"),
            });
        }
        let (t, w) = crate::quadrature::gauss_legendre(n);
        let mut a = vec![0.0; l_max + 1];
        let mut p = vec![0.0; l_max + 1];
        for (row, (&t, &w)) in t.iter().zip(&w).enumerate() {
            let v = k(t);
            if !v.is_finite() {
                return Err(CoreError::NonFinite { what: "kernel value k(t) at a quadrature node", row });
            }
            legendre_p(l_max, t, &mut p);
            for (a, p) in a.iter_mut().zip(&p) {
                *a += w * v * p;
            }
        }
        a.iter_mut().for_each(|a| *a *= 2.0 * PI);
        Ok(ZonalKernel { a_hat: a })
    }

    /// $\max(\cos\theta, 0)$: $\hat a_l = \pi, 2\pi/3, \pi/4, 0, -\pi/24, 0, \pi/64, \dots$
    /// (irradiance $E_{lm} = \hat a_l L_{lm}$ from radiance, \[1\] eq. 9).
    pub fn clamped_cosine(l_max: usize) -> Self {
        Self::phong_unchecked(1.0, l_max, false)
    }

    /// The Phong lobe $\max(\cos\theta, 0)^p$ for real $p > -1$, or with `normalized` the
    /// unit-integral lobe $\frac{p+1}{2\pi}\max(\cos\theta, 0)^p$ ($\hat a_0 = 1$). Closed
    /// form by the recurrence of the module docs.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] unless $p > -1$ and finite.
    pub fn phong(p: f64, l_max: usize, normalized: bool) -> Result<Self> {
        if !(p.is_finite() && p > -1.0) {
            return Err(CoreError::InvalidArgument {
                name: "p",
                message: format!("Phong exponent p = {p}; expected a finite p > -1 (the lobe is not integrable otherwise)"),
            });
        }
        Ok(Self::phong_unchecked(p, l_max, normalized))
    }

    fn phong_unchecked(p: f64, l_max: usize, normalized: bool) -> Self {
        let mut i = vec![0.0; l_max + 1];
        i[0] = 1.0 / (p + 1.0);
        if l_max >= 1 {
            i[1] = 1.0 / (p + 2.0);
        }
        for l in 2..=l_max {
            let lf = l as f64;
            i[l] = (p - lf + 2.0) / (p + lf + 1.0) * i[l - 2];
        }
        let scale = if normalized { p + 1.0 } else { 2.0 * PI };
        ZonalKernel { a_hat: i.into_iter().map(|v| scale * v).collect() }
    }

    /// The spherical Gaussian (heat kernel) $\hat a_l = e^{-l(l+1)\sigma^2/2}$, `sigma` in
    /// radians (healpy's `gauss_beam` with $\sigma = \mathrm{FWHM}/\sqrt{8\ln 2}$).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] unless `sigma` is finite and $\ge 0$.
    pub fn gaussian(sigma: f64, l_max: usize) -> Result<Self> {
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(CoreError::InvalidArgument {
                name: "sigma",
                message: format!("sigma = {sigma}; expected a finite width >= 0 (radians)"),
            });
        }
        let s2 = sigma * sigma;
        Ok(ZonalKernel { a_hat: (0..=l_max).map(|l| (-((l * (l + 1)) as f64) * s2 / 2.0).exp()).collect() })
    }

    /// The largest degree the kernel has a factor for.
    pub fn l_max(&self) -> usize {
        self.a_hat.len() - 1
    }

    /// $\hat a_l$, (l_max + 1,).
    pub fn a_hat(&self) -> &[f64] {
        &self.a_hat
    }

    /// The zonal SH coefficients $k_{l0} = \sqrt{(2l+1)/4\pi}\,\hat a_l$, (l_max + 1,).
    pub fn zonal_coefficients(&self) -> Vec<f64> {
        self.a_hat.iter().enumerate().map(|(l, a)| a / funk_hecke(l)).collect()
    }

    /// Convolve in place: $c_{lm} \leftarrow \hat a_l c_{lm}$ for every channel.
    ///
    /// # Shapes
    /// `coeffs`: $((l_{max}+1)^2, C)$ row-major.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if the kernel has fewer than `l_max + 1` bands or
    /// `channels = 0`; [`CoreError::ShapeMismatch`]; [`CoreError::NonFinite`].
    pub fn apply(&self, coeffs: &mut [f64], l_max: usize, channels: usize) -> Result<()> {
        check_channels(channels)?;
        if self.a_hat.len() <= l_max {
            return Err(CoreError::InvalidArgument {
                name: "l_max",
                message: format!(
                    "the kernel has bands l = 0..={} but coefficients of l_max = {l_max} need {} bands; build it with l_max >= {l_max}",
                    self.l_max(),
                    l_max + 1
                ),
            });
        }
        check_coeffs("coefficients", coeffs, l_max, channels)?;
        check_finite("coefficient", coeffs, channels)?;
        for l in 0..=l_max {
            // band l is rows l^2 .. (l+1)^2
            let rows = &mut coeffs[l * l * channels..count(l) * channels];
            let a = self.a_hat[l];
            rows.iter_mut().for_each(|v| *v *= a);
        }
        Ok(())
    }

    /// Allocating form of [`Self::apply`]: returns the convolved $((l_{max}+1)^2, C)$.
    pub fn apply_to(&self, coeffs: &[f64], l_max: usize, channels: usize) -> Result<Vec<f64>> {
        let mut out = coeffs.to_vec();
        self.apply(&mut out, l_max, channels)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::RingGrid;
    use crate::{eval_xyz, Threads};

    /// Rounding of closed forms and of exact quadratures of O(1) values.
    const EXACT: f64 = 1e-14;

    /// $2\pi\int_0^1 g(t) P_l(t)\,dt$, $l = 0..=l_{max}$, by `n`-node Gauss–Legendre on [0, 1].
    fn half_range(g: impl Fn(f64) -> f64, l_max: usize, n: usize) -> Vec<f64> {
        let (x, w) = crate::quadrature::gauss_legendre(n);
        let mut a = vec![0.0; l_max + 1];
        let mut p = vec![0.0; l_max + 1];
        for (x, w) in x.iter().zip(&w) {
            let t = 0.5 * (x + 1.0);
            legendre_p(l_max, t, &mut p);
            for l in 0..=l_max {
                a[l] += 0.5 * w * g(t) * p[l];
            }
        }
        a.iter().map(|v| 2.0 * PI * v).collect()
    }

    /// As [`half_range`] for $g = t^p$ through $t = s^2$: $\int_0^1 s^{2p} P_l(s^2)\,2s\,ds$, a
    /// polynomial in s when 2p is an integer (so the rule is exact for half-integer p too).
    fn phong_by_substitution(p: f64, l_max: usize, n: usize) -> Vec<f64> {
        let (x, w) = crate::quadrature::gauss_legendre(n);
        let mut a = vec![0.0; l_max + 1];
        let mut pl = vec![0.0; l_max + 1];
        for (x, w) in x.iter().zip(&w) {
            let s: f64 = 0.5 * (x + 1.0);
            legendre_p(l_max, s * s, &mut pl);
            for l in 0..=l_max {
                a[l] += 0.5 * w * s.powf(2.0 * p) * 2.0 * s * pl[l];
            }
        }
        a.iter().map(|v| 2.0 * PI * v).collect()
    }

    fn max_abs(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn clamped_cosine_closed_forms() {
        let k = ZonalKernel::clamped_cosine(8);
        let want = [PI, 2.0 * PI / 3.0, PI / 4.0, 0.0, -PI / 24.0, 0.0, PI / 64.0, 0.0, -PI / 128.0];
        assert!(max_abs(k.a_hat(), &want) < EXACT, "{:?}", k.a_hat());
        assert_eq!(k.l_max(), 8);
        // odd l >= 3 are exactly zero
        let k = ZonalKernel::clamped_cosine(200);
        assert!(k.a_hat().iter().skip(3).step_by(2).all(|&v| v == 0.0));
    }

    #[test]
    fn clamped_cosine_against_quadrature() {
        let l_max = 40;
        let k = ZonalKernel::clamped_cosine(l_max);
        // exact: the integrand is a polynomial on [0, 1]
        let q = half_range(|t| t, l_max, l_max / 2 + 2);
        assert!(max_abs(k.a_hat(), &q) < EXACT);
        // split-free rule over [-1, 1]: the kink at t = 0 limits convergence to O(n^-2)
        let f = ZonalKernel::from_function(|t| t.max(0.0), 16, Some(2001)).unwrap();
        let e = max_abs(&k.a_hat()[..17], f.a_hat());
        assert!(e < 1e-5, "{e:e}");
    }

    #[test]
    fn phong_against_quadrature() {
        let l_max = 40;
        assert_eq!(ZonalKernel::phong(1.0, l_max, false).unwrap(), ZonalKernel::clamped_cosine(l_max));
        for p in [0.0, 2.0, 5.0, 30.0] {
            let k = ZonalKernel::phong(p, l_max, false).unwrap();
            let q = half_range(|t| t.powf(p), l_max, (p as usize + l_max) / 2 + 2);
            assert!(max_abs(k.a_hat(), &q) < EXACT, "p={p}: {:e}", max_abs(k.a_hat(), &q));
        }
        for p in [-0.5, 0.5, 2.5, 30.5] {
            let k = ZonalKernel::phong(p, l_max, false).unwrap();
            let q = phong_by_substitution(p, l_max, (2.0 * p) as usize / 2 + l_max + 4);
            assert!(max_abs(k.a_hat(), &q) < EXACT, "p={p}: {:e}", max_abs(k.a_hat(), &q));
        }
        // normalised: unit integral, a_hat_0 = 1, proportional to the plain lobe
        for p in [0.5, 3.0, 100.0] {
            let (n, k) = (ZonalKernel::phong(p, 10, true).unwrap(), ZonalKernel::phong(p, 10, false).unwrap());
            assert!((n.a_hat()[0] - 1.0).abs() < EXACT);
            for l in 0..=10 {
                assert!((n.a_hat()[l] - k.a_hat()[l] * (p + 1.0) / (2.0 * PI)).abs() < EXACT);
            }
        }
        // high degree: stays finite and decays
        let k = ZonalKernel::phong(7.3, 5000, true).unwrap();
        assert!(k.a_hat().iter().all(|v| v.is_finite() && v.abs() <= 1.0 + EXACT));
        for p in [-1.0, -2.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(ZonalKernel::phong(p, 3, false), Err(CoreError::InvalidArgument { name: "p", .. })));
        }
    }

    #[test]
    fn gaussian_kernel() {
        let k = ZonalKernel::gaussian(0.1, 64).unwrap();
        assert_eq!(k.a_hat()[0], 1.0);
        assert!(k.a_hat().windows(2).all(|w| w[1] < w[0] && w[1] > 0.0));
        assert!((k.a_hat()[10] - (-110.0f64 * 0.01 / 2.0).exp()).abs() < EXACT);
        assert!(ZonalKernel::gaussian(0.0, 5).unwrap().a_hat().iter().all(|&v| v == 1.0));
        for s in [-0.1, f64::NAN] {
            assert!(matches!(ZonalKernel::gaussian(s, 3), Err(CoreError::InvalidArgument { name: "sigma", .. })));
        }
    }

    #[test]
    fn zonal_coefficients_round_trip() {
        let k = ZonalKernel::phong(4.0, 12, false).unwrap();
        let z = k.zonal_coefficients();
        let back = ZonalKernel::from_zonal_coefficients(&z).unwrap();
        assert!(max_abs(back.a_hat(), k.a_hat()) < EXACT);
        assert!((funk_hecke(0) - (4.0 * PI).sqrt()).abs() < EXACT);
        assert!(ZonalKernel::from_a_hat(vec![]).is_err());
        assert!(matches!(ZonalKernel::from_a_hat(vec![1.0, f64::NAN]), Err(CoreError::NonFinite { row: 1, .. })));
    }

    /// $(k \star y_i)(\omega) = \int k(\omega\cdot\omega') y_i(\omega') d\omega'$ by brute force
    /// on a Gauss–Legendre grid, against $\hat a_l y_i(\omega)$ through `apply_to`.
    fn check_convolution(k: impl Fn(f64) -> f64 + Copy, kernel: &ZonalKernel, grid: RingGrid, tol: f64) {
        let l_max = 6;
        let n = count(l_max);
        let dirs = grid.directions();
        let w = grid.sample_weights();
        for cs in [true, false] {
            let y = eval_xyz(&dirs, l_max, cs, Threads::All).unwrap();
            let points: [[f64; 3]; 4] = [[0.3, -0.5, 0.81], [0.0, 0.0, 1.0], [-0.7, 0.1, -0.2], [1.0, 2.0, -3.0]];
            for p in points {
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let u = [p[0] / r, p[1] / r, p[2] / r];
                let yp = eval_xyz(&u, l_max, cs, Threads::Count(1)).unwrap();
                for i in [0, 2, 3, 5, 8, 11, 19, 24, 36, 48] {
                    let direct: f64 = (0..w.len())
                        .map(|q| {
                            let t = u[0] * dirs[3 * q] + u[1] * dirs[3 * q + 1] + u[2] * dirs[3 * q + 2];
                            w[q] * k(t.clamp(-1.0, 1.0)) * y[q * n + i]
                        })
                        .sum();
                    let mut e = vec![0.0; n];
                    e[i] = 1.0;
                    let c = kernel.apply_to(&e, l_max, 1).unwrap();
                    let via: f64 = c.iter().zip(&yp).map(|(a, b)| a * b).sum();
                    assert!((direct - via).abs() < tol, "cs={cs} i={i} p={p:?}: {direct} vs {via}");
                }
            }
        }
    }

    #[test]
    fn convolution_equals_direct_quadrature() {
        // a polynomial kernel: from_function and the grid are both exact
        let poly = |t: f64| 0.3 + t - 2.0 * t * t * t + t.powi(4);
        let kp = ZonalKernel::from_function(poly, 6, None).unwrap();
        check_convolution(poly, &kp, RingGrid::gauss_legendre(8, 16).unwrap(), 1e-13);
        // a smooth kernel (von Mises–Fisher): both converge exponentially
        let vmf = |t: f64| (3.0 * (t - 1.0)).exp();
        let kv = ZonalKernel::from_function(vmf, 6, None).unwrap();
        check_convolution(vmf, &kv, RingGrid::gauss_legendre(40, 80).unwrap(), 1e-13);
    }

    #[test]
    fn apply_channels_and_errors() {
        let k = ZonalKernel::clamped_cosine(3);
        let c = 3;
        let x: Vec<f64> = (0..count(2) * c).map(|v| v as f64 * 0.25 - 1.0).collect();
        let y = k.apply_to(&x, 2, c).unwrap();
        for i in 0..count(2) {
            let l = crate::index::lm(i).0 as usize;
            for ch in 0..c {
                assert_eq!(y[i * c + ch], k.a_hat()[l] * x[i * c + ch]);
            }
        }
        let mut big = vec![0.0; count(4)];
        assert!(matches!(k.apply(&mut big, 4, 1), Err(CoreError::InvalidArgument { name: "l_max", .. })));
        assert!(matches!(k.apply(&mut big, 2, 1), Err(CoreError::ShapeMismatch { .. })));
        assert!(matches!(k.apply(&mut big[..9], 2, 0), Err(CoreError::InvalidArgument { name: "channels", .. })));
        let nan = ZonalKernel::from_function(|t| if t > 0.5 { f64::NAN } else { 1.0 }, 3, Some(10));
        assert!(matches!(nan, Err(CoreError::NonFinite { .. })));
        assert!(ZonalKernel::from_function(|t| t, 3, Some(0)).is_err());
    }
}
