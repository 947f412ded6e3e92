//! Real spherical harmonics as a [`Basis`] on $S^2$: $n = (l_{max}+1)^2$ functions
//! $y_l^m$, index $i = l(l+1)+m$, orthonormal, Gram = I (conventions: docs/CONVENTIONS.md).
//!
//! The quadrature rule is the Gauss–Legendre product grid: $n_\theta$ rings at the
//! Gauss–Legendre nodes in $\cos\theta$ and $n_\phi = 2 n_\theta$ equally spaced azimuths,
//! weight $w_j\,2\pi/n_\phi$. It integrates every spherical polynomial of degree
//! $\le 2n_\theta - 1$ exactly, so level 0 ($n_\theta = l_{max} + 5$) makes the Gram matrix
//! exact, and each further level doubles $n_\theta$.

use super::{Basis, Domain, Rule};
use crate::error::Result;
use crate::parallel::Threads;
use crate::sh::ShEval;

/// Real SH up to `l_max` as a basis on the sphere.
#[derive(Debug)]
pub struct ShBasis {
    plan: ShEval<f64>,
}

impl ShBasis {
    /// Degrees 0..=l_max, with or without the Condon–Shortley phase.
    pub fn new(l_max: i64, cs_phase: bool) -> Result<Self> {
        let l = crate::sh::check_l_max(l_max)?;
        Ok(ShBasis { plan: ShEval::new(l, cs_phase, false)? })
    }

    /// The band limit.
    pub fn l_max(&self) -> usize {
        self.plan.l_max()
    }

    /// Whether the Condon–Shortley phase is included.
    pub fn cs_phase(&self) -> bool {
        self.plan.cs_phase()
    }
}

/// The Gauss–Legendre product rule with `n_theta` rings and `2 n_theta` azimuths, as
/// directions (N, 3) and weights (N,), ring by ring.
pub fn gauss_product_rule(n_theta: usize) -> Rule {
    let (z, w) = crate::quadrature::gauss_legendre(n_theta);
    let n_phi = 2 * n_theta;
    let dphi = 2.0 * std::f64::consts::PI / n_phi as f64;
    let mut points = Vec::with_capacity(n_theta * n_phi * 3);
    let mut weights = Vec::with_capacity(n_theta * n_phi);
    for (&z, &wz) in z.iter().zip(&w) {
        let rho = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
        for k in 0..n_phi {
            let (s, c) = (k as f64 * dphi).sin_cos();
            points.extend_from_slice(&[rho * c, rho * s, z]);
            weights.push(wz * dphi);
        }
    }
    Rule { dim: 3, points, weights }
}

impl Basis for ShBasis {
    fn name(&self) -> &'static str {
        "spherical_harmonics"
    }
    fn len(&self) -> usize {
        self.plan.n()
    }
    fn domain(&self) -> Domain {
        Domain::Sphere
    }
    fn is_orthonormal(&self) -> bool {
        true
    }
    fn gram_bandwidth(&self) -> usize {
        self.len() - 1
    }
    fn gram_dense(&self) -> Vec<f64> {
        super::gram_by_quadrature(self, &gauss_product_rule(self.l_max() + 1))
    }
    fn eval_into(&self, points: &[f64], out: &mut [f64]) {
        // Points were validated by Space; evaluation cannot fail on them.
        self.plan
            .eval_xyz_into(points, out, None, Threads::Count(1))
            .expect("validated directions");
    }
    fn quadrature(&self, level: u32) -> Rule {
        gauss_product_rule((self.l_max() + 5) << level)
    }
    fn max_level(&self) -> u32 {
        // (l_max + 5)·2^level rings: stop before the grid passes ~10⁷ points.
        let mut level = 0;
        while level < 6 && 2 * ((self.l_max() + 5) << (level + 1)).pow(2) <= 16_000_000 {
            level += 1;
        }
        level
    }
    fn roughness(&self) -> Option<Vec<f64>> {
        // l²(l+1)²: the squared eigenvalue of the Laplace–Beltrami operator (Sloan's windowing).
        Some(
            (0..=self.l_max())
                .flat_map(|l| std::iter::repeat_n(((l * (l + 1)) as f64).powi(2), 2 * l + 1))
                .collect(),
        )
    }
}
