//! Quadrature rules on \[-1, 1\].
//!
//! Gauss–Legendre: the `n` nodes are the roots of $P_n$, and the rule integrates
//! polynomials of degree $\le 2n-1$ exactly. Nodes come from Newton's method on the
//! three-term recurrence, started from Tricomi's asymptotic estimate
//! $x_k \approx (1 - \frac{1}{8n^2} + \frac{1}{8n^3})\cos\frac{\pi(4k-1)}{4n+2}$ \[1\];
//! weights are $w_k = 2/((1-x_k^2) P_n'(x_k)^2)$.
//!
//! 1. F. G. Tricomi, "Sugli zeri dei polinomi sferici ed ultrasferici", Ann. Mat. Pura Appl.
//!    31 (1950) 93–97; see also Hale & Townsend, SIAM J. Sci. Comput. 35 (2013) A652.

/// $P_n(x)$ and $P_n'(x)$ by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

/// Gauss–Legendre nodes (descending, i.e. ascending $\theta = \arccos x$) and weights on
/// \[-1, 1\]. Weights sum to 2.
///
/// # Shapes
/// Returns `(x, w)`, each (n,).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for k in 0..n.div_ceil(2) {
        let kf = (k + 1) as f64;
        let mut r = (1.0 - 1.0 / (8.0 * nf * nf) + 1.0 / (8.0 * nf * nf * nf))
            * (std::f64::consts::PI * (4.0 * kf - 1.0) / (4.0 * nf + 2.0)).cos();
        for _ in 0..100 {
            let (p, dp) = legendre_and_derivative(n, r);
            let dx = p / dp;
            r -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre_and_derivative(n, r);
        let wk = 2.0 / ((1.0 - r * r) * dp * dp);
        x[k] = r;
        w[k] = wk;
        x[n - 1 - k] = -r;
        w[n - 1 - k] = wk;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_polynomials_exactly() {
        for n in [1usize, 2, 3, 7, 32, 101] {
            let (x, w) = gauss_legendre(n);
            for d in 0..2 * n {
                let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(d as i32)).sum();
                let exact = if d % 2 == 1 { 0.0 } else { 2.0 / (d as f64 + 1.0) };
                assert!((q - exact).abs() < 1e-13, "n={n} d={d} q={q} exact={exact}");
            }
        }
    }
}
