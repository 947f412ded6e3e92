//! Sphere grids with their quadrature weights: iso-latitude *ring grids* (the fast
//! transforms' input) and scattered *point sets*.
//!
//! A ring grid has rings at colatitudes $\theta_r$, each with $n_{\phi,r}$ equally spaced
//! samples $\phi_{r,j} = \phi_{0,r} + 2\pi j/n_{\phi,r}$ and one weight $w_r$ per sample, so
//! that $\int_{S^2} f\,d\omega \approx \sum_r w_r \sum_j f(\theta_r, \phi_{r,j})$. The weights
//! include $\Delta\phi = 2\pi/n_{\phi,r}$, so $\sum_r w_r n_{\phi,r} = 4\pi$.
//!
//! | grid | rings $\theta_r$ | weights | exact for band limit $L$ |
//! |---|---|---|---|
//! | Gauss–Legendre | roots of $P_{n}(\cos\theta)$ | Gauss | $L \le n - 1$ |
//! | Driscoll–Healy | $\pi r/n$, $n$ even (north pole, no south pole) | \[1\] | $L \le n/2 - 1$ |
//! | Clenshaw–Curtis | $\pi r/(n-1)$ (both poles) | \[2\] | $L \le (n-1)/2$ |
//! | Fejér (first rule) | $\pi (r+\tfrac12)/n$ | \[2\] | $L \le (n-1)/2$ |
//! | equirectangular | pixel centres $\pi(r+\tfrac12)/H$ | exact solid angle of the row band | none (a pixel rule) |
//! | HEALPix (ring) | \[3\] | $4\pi/N_{pix}$ (equal area) | none |
//!
//! and in every case $n_\phi \ge 2L + 1$ for exactness. The weights in $z = \cos\theta$:
//!
//! - Clenshaw–Curtis, $N = n - 1$, $\theta_j = \pi j / N$:
//!   $w_j = \frac{c_j}{N}\big[1 - \sum_{k=1}^{\lfloor N/2\rfloor} \frac{b_k}{4k^2-1}\cos\frac{2\pi jk}{N}\big]$,
//!   $c_0 = c_N = 1$, else 2; $b_k = 1$ for $k = N/2$, else 2 \[2, eq. 2.2\].
//! - Fejér's first rule, $\theta_j = \pi(j+\frac12)/n$:
//!   $w_j = \frac2n\big[1 - 2\sum_{k=1}^{\lfloor n/2\rfloor}\frac{\cos 2k\theta_j}{4k^2-1}\big]$ \[2, eq. 2.4\].
//! - Driscoll–Healy, $\theta_j = \pi j/n$, $n = 2B$:
//!   $w_j = \frac{4}{n}\sin\theta_j \sum_{k=0}^{B-1}\frac{\sin((2k+1)\theta_j)}{2k+1}$ \[1, Thm. 3\].
//!
//! 1. J. R. Driscoll, D. M. Healy, "Computing Fourier transforms and convolutions on the
//!    2-sphere", Adv. Appl. Math. 15 (1994) 202–250.
//! 2. J. Waldvogel, "Fast construction of the Fejér and Clenshaw–Curtis quadrature rules",
//!    BIT 46 (2006) 195–202.
//! 3. K. M. Górski et al., "HEALPix: a framework for high-resolution discretization and fast
//!    analysis of data distributed on the sphere", ApJ 622 (2005) 759, §4 (ring scheme).

use crate::error::{CoreError, Result};
use std::f64::consts::PI;

/// Which ring grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridKind {
    GaussLegendre,
    DriscollHealy,
    ClenshawCurtis,
    Fejer,
    Equirect,
    Healpix,
}

impl GridKind {
    pub fn name(self) -> &'static str {
        match self {
            GridKind::GaussLegendre => "gauss_legendre",
            GridKind::DriscollHealy => "dh",
            GridKind::ClenshawCurtis => "cc",
            GridKind::Fejer => "fejer",
            GridKind::Equirect => "equirect",
            GridKind::Healpix => "healpix",
        }
    }
}

/// An iso-latitude ring grid (see the module docs).
///
/// # Shapes
/// `theta`, `n_phi`, `phi0`, `weights`: (n_rings,). Samples are stored ring after ring:
/// ring r occupies `offset(r) .. offset(r) + n_phi[r]` of a flat (n_samples,) array (for a
/// uniform `n_phi` that is the row-major (n_rings, n_phi) image).
#[derive(Debug, Clone, PartialEq)]
pub struct RingGrid {
    pub kind: GridKind,
    pub theta: Vec<f64>,
    pub n_phi: Vec<usize>,
    pub phi0: Vec<f64>,
    pub weights: Vec<f64>,
    offsets: Vec<usize>,
}

fn arg(name: &'static str, message: String) -> CoreError {
    CoreError::InvalidArgument { name, message }
}

const MAX_RINGS: usize = 1 << 20;

impl RingGrid {
    /// A grid from its parts (validated).
    pub fn new(kind: GridKind, theta: Vec<f64>, n_phi: Vec<usize>, phi0: Vec<f64>, weights: Vec<f64>) -> Result<Self> {
        let n = theta.len();
        if n_phi.len() != n || phi0.len() != n || weights.len() != n {
            return Err(CoreError::ShapeMismatch {
                what: "ring grid",
                expected: format!("theta, n_phi, phi0, weights all of length {n}"),
                got: format!("{}, {}, {}, {}", n, n_phi.len(), phi0.len(), weights.len()),
            });
        }
        for r in 0..n {
            if !(theta[r].is_finite() && (0.0..=PI).contains(&theta[r])) {
                return Err(arg("theta", format!("theta[{r}] = {} must lie in [0, pi]", theta[r])));
            }
            if n_phi[r] == 0 {
                return Err(arg("n_phi", format!("ring {r} has no samples")));
            }
            if !phi0[r].is_finite() || !weights[r].is_finite() {
                return Err(CoreError::NonFinite { what: "ring grid phi0/weight", row: r });
            }
        }
        let mut offsets = Vec::with_capacity(n + 1);
        let mut acc = 0usize;
        for &k in &n_phi {
            offsets.push(acc);
            acc = acc.checked_add(k).ok_or(CoreError::OutputTooLarge { what: "grid samples", elements: u128::MAX })?;
        }
        offsets.push(acc);
        Ok(RingGrid { kind, theta, n_phi, phi0, weights, offsets })
    }

    fn check_sizes(n_theta: usize, n_phi: usize) -> Result<()> {
        if n_theta == 0 || n_theta > MAX_RINGS {
            return Err(arg("n_theta", format!("{n_theta} rings; expected 1..={MAX_RINGS}")));
        }
        if n_phi == 0 || n_phi > MAX_RINGS {
            return Err(arg("n_phi", format!("{n_phi} samples per ring; expected 1..={MAX_RINGS}")));
        }
        Ok(())
    }

    fn uniform(kind: GridKind, theta: Vec<f64>, wz: Vec<f64>, n_phi: usize, phi0: f64) -> Result<Self> {
        let d = 2.0 * PI / n_phi as f64;
        let n = theta.len();
        Self::new(kind, theta, vec![n_phi; n], vec![phi0; n], wz.into_iter().map(|w| w * d).collect())
    }

    /// Gauss–Legendre: `n_theta` rings, `n_phi` samples each (exact for
    /// l_max ≤ min(n_theta − 1, (n_phi − 1)/2)).
    pub fn gauss_legendre(n_theta: usize, n_phi: usize) -> Result<Self> {
        Self::check_sizes(n_theta, n_phi)?;
        let (z, w) = crate::quadrature::gauss_legendre(n_theta);
        let theta = z.iter().map(|&z| z.clamp(-1.0, 1.0).acos()).collect();
        Self::uniform(GridKind::GaussLegendre, theta, w, n_phi, 0.0)
    }

    /// Equiangular grids: Driscoll–Healy, Clenshaw–Curtis or Fejér (first rule).
    pub fn equiangular(kind: GridKind, n_theta: usize, n_phi: usize) -> Result<Self> {
        Self::check_sizes(n_theta, n_phi)?;
        let n = n_theta;
        let (theta, w): (Vec<f64>, Vec<f64>) = match kind {
            GridKind::ClenshawCurtis => {
                if n < 2 {
                    return Err(arg("n_theta", "Clenshaw–Curtis needs at least 2 rings (both poles)".into()));
                }
                let nn = n - 1;
                let th: Vec<f64> = (0..n).map(|j| PI * j as f64 / nn as f64).collect();
                let w = (0..n)
                    .map(|j| {
                        let c = if j == 0 || j == nn { 1.0 } else { 2.0 };
                        let mut s = 1.0;
                        for k in 1..=nn / 2 {
                            let b = if 2 * k == nn { 1.0 } else { 2.0 };
                            let kf = k as f64;
                            s -= b / (4.0 * kf * kf - 1.0) * (2.0 * PI * (j * k % nn) as f64 / nn as f64).cos();
                        }
                        c / nn as f64 * s
                    })
                    .collect();
                (th, w)
            }
            GridKind::Fejer => {
                let th: Vec<f64> = (0..n).map(|j| PI * (j as f64 + 0.5) / n as f64).collect();
                let w = th
                    .iter()
                    .map(|&t| {
                        let mut s = 1.0;
                        for k in 1..=n / 2 {
                            let kf = k as f64;
                            s -= 2.0 * (2.0 * kf * t).cos() / (4.0 * kf * kf - 1.0);
                        }
                        2.0 / n as f64 * s
                    })
                    .collect();
                (th, w)
            }
            GridKind::DriscollHealy => {
                if n % 2 != 0 {
                    return Err(arg("n_theta", format!("Driscoll–Healy needs an even number of rings, got {n}")));
                }
                let th: Vec<f64> = (0..n).map(|j| PI * j as f64 / n as f64).collect();
                let w = th
                    .iter()
                    .map(|&t| {
                        let s: f64 = (0..n / 2).map(|k| ((2 * k + 1) as f64 * t).sin() / (2 * k + 1) as f64).sum();
                        4.0 / n as f64 * t.sin() * s
                    })
                    .collect();
                (th, w)
            }
            _ => return Err(arg("kind", format!("{} is not an equiangular grid", kind.name()))),
        };
        Self::uniform(kind, theta, w, n_phi, 0.0)
    }

    /// The pixel-centre grid of an equirectangular (lat-long) image of `height` rows and
    /// `width` columns: row r at $\theta = \pi(r+\frac12)/H$, column j at
    /// $\phi = 2\pi(j+\frac12)/W$; weight = the exact solid angle of the pixel,
    /// $(\cos\theta_{top} - \cos\theta_{bottom})\,2\pi/W = 2\sin\theta_r\sin\frac{\pi}{2H}\,\frac{2\pi}{W}$.
    pub fn equirect(height: usize, width: usize) -> Result<Self> {
        Self::check_sizes(height, width)?;
        let h = height as f64;
        let theta: Vec<f64> = (0..height).map(|r| PI * (r as f64 + 0.5) / h).collect();
        let s = (PI / (2.0 * h)).sin();
        let wz = theta.iter().map(|t| 2.0 * t.sin() * s).collect();
        Self::uniform(GridKind::Equirect, theta, wz, width, PI / width as f64)
    }

    /// HEALPix in the ring scheme: $12 N_{side}^2$ equal-area pixels on $4N_{side} - 1$ rings.
    pub fn healpix(nside: usize) -> Result<Self> {
        if nside == 0 || nside > 1 << 16 {
            return Err(arg("nside", format!("nside = {nside}; expected 1..=65536")));
        }
        let ns = nside as f64;
        let npix = 12.0 * ns * ns;
        let (mut theta, mut n_phi, mut phi0) = (Vec::new(), Vec::new(), Vec::new());
        for i in 1..4 * nside {
            let (z, np, p0) = if i < nside {
                let fi = i as f64;
                (1.0 - fi * fi / (3.0 * ns * ns), 4 * i, PI / (4.0 * fi))
            } else if i <= 3 * nside {
                let s = (i - nside + 1) % 2;
                (4.0 / 3.0 - 2.0 * i as f64 / (3.0 * ns), 4 * nside, PI / (2.0 * ns) * 0.5 * s as f64)
            } else {
                let k = 4 * nside - i;
                let fk = k as f64;
                (-(1.0 - fk * fk / (3.0 * ns * ns)), 4 * k, PI / (4.0 * fk))
            };
            theta.push(z.clamp(-1.0, 1.0).acos());
            n_phi.push(np);
            phi0.push(p0);
        }
        let n = theta.len();
        Self::new(GridKind::Healpix, theta, n_phi, phi0, vec![4.0 * PI / npix; n])
    }

    /// Number of rings.
    pub fn n_rings(&self) -> usize {
        self.theta.len()
    }

    /// Total number of samples.
    pub fn n_samples(&self) -> usize {
        *self.offsets.last().unwrap_or(&0)
    }

    /// First sample of ring r in the flat sample array.
    pub fn offset(&self, r: usize) -> usize {
        self.offsets[r]
    }

    /// Whether every ring has the same number of samples (an image layout).
    pub fn uniform_n_phi(&self) -> Option<usize> {
        let first = *self.n_phi.first()?;
        self.n_phi.iter().all(|&k| k == first).then_some(first)
    }

    /// The largest band limit that analysis integrates exactly on this grid, or None for
    /// pixel grids (equirect, HEALPix), which are quadrature rules but not exact.
    pub fn exact_l_max(&self) -> Option<usize> {
        let n = self.n_rings();
        let n_phi_min = *self.n_phi.iter().min()?;
        let l_theta = match self.kind {
            GridKind::GaussLegendre => n.checked_sub(1)?,
            GridKind::DriscollHealy => (n / 2).checked_sub(1)?,
            GridKind::ClenshawCurtis | GridKind::Fejer => n.checked_sub(1)? / 2,
            GridKind::Equirect | GridKind::Healpix => return None,
        };
        Some(l_theta.min(n_phi_min.checked_sub(1)? / 2))
    }

    /// The largest l_max that analysis accepts on this grid: the exact limit, or for pixel
    /// grids the limit the sampling can resolve (rings ≥ l_max + 1 and n_phi ≥ 2 l_max + 1
    /// on equirect; l_max ≤ 3 nside − 1 on HEALPix, healpy's default).
    pub fn analysis_l_max(&self) -> usize {
        match self.kind {
            GridKind::Equirect => {
                let n_phi = self.n_phi[0];
                (self.n_rings().saturating_sub(1)).min(n_phi.saturating_sub(1) / 2)
            }
            GridKind::Healpix => 3 * (self.n_rings() + 1) / 4 - 1,
            _ => self.exact_l_max().unwrap_or(0),
        }
    }

    /// All sample directions, (n_samples, 3), ring after ring.
    pub fn directions(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(3 * self.n_samples());
        for r in 0..self.n_rings() {
            let (s, c) = self.theta[r].sin_cos();
            let d = 2.0 * PI / self.n_phi[r] as f64;
            for j in 0..self.n_phi[r] {
                let (sp, cp) = (self.phi0[r] + d * j as f64).sin_cos();
                out.extend_from_slice(&[s * cp, s * sp, c]);
            }
        }
        out
    }

    /// Per-sample weights (n_samples,).
    pub fn sample_weights(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.n_samples());
        for r in 0..self.n_rings() {
            out.extend(std::iter::repeat_n(self.weights[r], self.n_phi[r]));
        }
        out
    }
}

/// Fibonacci (golden-spiral) points: $z_k = 1 - (2k+1)/N$, $\phi_k = 2\pi k/\varphi^2$;
/// nearly uniform, deterministic. Returns directions (N, 3).
pub fn fibonacci(n: usize) -> Vec<f64> {
    let golden = PI * (3.0 - 5f64.sqrt());
    let mut out = Vec::with_capacity(3 * n);
    for k in 0..n {
        let z = 1.0 - (2.0 * k as f64 + 1.0) / n as f64;
        let r = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
        let (s, c) = ((k as f64 * golden) % (2.0 * PI)).sin_cos();
        out.extend_from_slice(&[r * c, r * s, z]);
    }
    out
}

/// Stratified Monte Carlo directions: the sphere cut into `n_z × n_phi` equal-area cells
/// (equal steps in z and φ), one uniformly random point in each, from a fixed-seed
/// SplitMix64 generator, so results are reproducible. Returns (n_z·n_phi, 3).
pub fn stratified(n_z: usize, n_phi: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    let mut next = || {
        // SplitMix64 (Steele, Lea & Flood, OOPSLA 2014)
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = Vec::with_capacity(3 * n_z * n_phi);
    for i in 0..n_z {
        for j in 0..n_phi {
            let z = 1.0 - 2.0 * (i as f64 + next()) / n_z as f64;
            let phi = 2.0 * PI * (j as f64 + next()) / n_phi as f64;
            let r = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
            out.extend_from_slice(&[r * phi.cos(), r * phi.sin(), z]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ z^d over the sphere = 4π/(d+1) for even d, 0 for odd.
    fn moments_ok(g: &RingGrid, max_degree: usize) {
        for d in 0..=max_degree {
            let q: f64 = (0..g.n_rings()).map(|r| g.weights[r] * g.n_phi[r] as f64 * g.theta[r].cos().powi(d as i32)).sum();
            let exact = if d % 2 == 1 { 0.0 } else { 4.0 * PI / (d as f64 + 1.0) };
            assert!((q - exact).abs() < 1e-13, "{:?} n={} d={d}: {q} vs {exact}", g.kind, g.n_rings());
        }
    }

    #[test]
    fn equiangular_rules_are_exact_to_their_degree() {
        for n in [2usize, 3, 8, 17, 64] {
            let g = RingGrid::equiangular(GridKind::ClenshawCurtis, n, 4).unwrap();
            moments_ok(&g, n - 1);
            let g = RingGrid::equiangular(GridKind::Fejer, n, 4).unwrap();
            moments_ok(&g, n - 1);
        }
        for n in [2usize, 4, 8, 16, 64] {
            let g = RingGrid::equiangular(GridKind::DriscollHealy, n, 4).unwrap();
            moments_ok(&g, n - 2);
        }
        moments_ok(&RingGrid::gauss_legendre(12, 4).unwrap(), 23);
    }

    #[test]
    fn weights_total_4pi() {
        for g in [
            RingGrid::equirect(17, 40).unwrap(),
            RingGrid::healpix(4).unwrap(),
            RingGrid::gauss_legendre(9, 18).unwrap(),
            RingGrid::equiangular(GridKind::DriscollHealy, 10, 20).unwrap(),
        ] {
            let s: f64 = g.weights.iter().zip(&g.n_phi).map(|(w, &k)| w * k as f64).sum();
            assert!((s - 4.0 * PI).abs() < 1e-13, "{:?}", g.kind);
        }
    }

    #[test]
    fn healpix_geometry() {
        let g = RingGrid::healpix(8).unwrap();
        assert_eq!(g.n_rings(), 31);
        assert_eq!(g.n_samples(), 12 * 64);
        // ring z is symmetric about the equator
        for r in 0..g.n_rings() {
            assert!((g.theta[r] + g.theta[g.n_rings() - 1 - r] - PI).abs() < 1e-14);
        }
    }

    #[test]
    fn bad_grids_are_errors() {
        assert!(RingGrid::equiangular(GridKind::DriscollHealy, 5, 10).is_err());
        assert!(RingGrid::equirect(0, 10).is_err());
        assert!(RingGrid::healpix(0).is_err());
        assert!(RingGrid::gauss_legendre(4, 0).is_err());
    }
}
