//! Function approximation in a basis: Gram matrices, reproduction of the span, fit vs
//! project, errors, product integrals, least squares and bad input.
//!
//! Oracles: closed forms (tent Gram, polynomial integrals), identities (fit = project on
//! orthonormal bases, span reproduced, partition of unity), a brute-force composite
//! quadrature written here independently of the library's rules.

use ylm_core::basis::{
    AssocLegendre, BSpline, Basis, BoxBasis, Chebyshev, Legendre, LstsqMethod, Rule, ShBasis, Space, Tent, Tolerance,
};
use ylm_core::{CoreError, Threads};

/// Rounding of an O(n)-term sum of O(1) products: 1e-13 leaves ~500 ulps of room.
const GRAM_TOL: f64 = 1e-13;
const T1: Threads = Threads::Count(1);

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Brute-force ∫ f between breakpoints: composite 5-point Gauss–Legendre (nodes written out
/// here, not the library's) on 2000 panels per piece. An open rule, so discontinuities at
/// the breakpoints are never sampled; error ~ (h/2)^10 f^(10) — far below 1e-14 here.
fn simpson(breaks: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    const X: [f64; 5] = [0.0, 0.538_469_310_105_683_1, -0.538_469_310_105_683_1, 0.906_179_845_938_664, -0.906_179_845_938_664];
    const W: [f64; 5] = [0.568_888_888_888_888_9, 0.478_628_670_499_366_5, 0.478_628_670_499_366_5, 0.236_926_885_056_189_1, 0.236_926_885_056_189_1];
    let mut s = 0.0;
    for w in breaks.windows(2) {
        let m = 2000;
        let h = (w[1] - w[0]) / m as f64;
        for i in 0..m {
            let c = w[0] + (i as f64 + 0.5) * h;
            for k in 0..5 {
                s += 0.5 * h * W[k] * f(c + 0.5 * h * X[k]);
            }
        }
    }
    s
}

fn bases_1d() -> Vec<Space> {
    vec![
        Space::new(Tent::uniform(9, 0.0, 2.0).unwrap()),
        Space::new(Tent::with_knots(vec![-1.0, -0.2, 0.1, 0.15, 0.9, 2.0]).unwrap()),
        Space::new(BoxBasis::uniform(7, -1.0, 3.0).unwrap()),
        Space::new(Legendre::new(9, 0.0, 2.0).unwrap()),
        Space::new(Chebyshev::new(8, -2.0, 1.0).unwrap()),
        Space::new(AssocLegendre::new(6, 3).unwrap()),
        Space::new(BSpline::uniform(10, 0.0, 2.0).unwrap()),
        Space::new(BSpline::with_breaks(vec![0.0, 0.3, 0.35, 1.0, 2.5]).unwrap()),
    ]
}

#[test]
fn legendre_gram_is_identity() {
    for (n, a, b) in [(1, -1.0, 1.0), (5, 0.0, 2.0), (40, -3.0, 7.5), (200, 0.0, 1.0)] {
        let s = Space::new(Legendre::new(n, a, b).unwrap());
        let g = s.gram().unwrap().to_dense();
        let n = n as usize;
        let id: Vec<f64> = (0..n * n).map(|k| if k / n == k % n { 1.0 } else { 0.0 }).collect();
        assert!(max_abs_diff(&g, &id) < GRAM_TOL, "n={n}: {}", max_abs_diff(&g, &id));
    }
    for (n, m) in [(1, 0), (10, 0), (10, 5), (30, 40)] {
        let s = Space::new(AssocLegendre::new(n, m).unwrap());
        let g = s.gram().unwrap().to_dense();
        let n = n as usize;
        let id: Vec<f64> = (0..n * n).map(|k| if k / n == k % n { 1.0 } else { 0.0 }).collect();
        assert!(max_abs_diff(&g, &id) < GRAM_TOL, "assoc n={n} m={m}");
    }
}

#[test]
fn sh_gram_is_identity() {
    let s = Space::new(ShBasis::new(8, true).unwrap());
    let g = s.gram().unwrap().to_dense();
    let n = 81;
    let id: Vec<f64> = (0..n * n).map(|k| if k / n == k % n { 1.0 } else { 0.0 }).collect();
    assert!(max_abs_diff(&g, &id) < GRAM_TOL);
}

#[test]
fn tent_gram_is_h_tridiag() {
    let (n, a, b) = (6usize, 0.0, 2.5);
    let h = (b - a) / (n - 1) as f64;
    let g = Space::new(Tent::uniform(n as i64, a, b).unwrap()).gram().unwrap().to_dense();
    for i in 0..n {
        for j in 0..n {
            let want = match i.abs_diff(j) {
                0 if i == 0 || i == n - 1 => h / 3.0,
                0 => 2.0 * h / 3.0,
                1 => h / 6.0,
                _ => 0.0,
            };
            assert!((g[i * n + j] - want).abs() < 1e-15, "({i},{j})");
        }
    }
}

/// Every Gram matrix against a brute-force integral of B_i B_j.
#[test]
fn gram_matches_brute_force_integrals() {
    for s in bases_1d() {
        let basis = s.basis();
        let n = basis.len();
        let (a, b) = match basis.domain() {
            ylm_core::basis::Domain::Interval { a, b } => (a, b),
            _ => unreachable!(),
        };
        let knots: Vec<f64> = if let Some(t) = knots_of(basis) { t } else { vec![a, b] };
        let g = s.gram().unwrap().to_dense();
        for i in 0..n {
            for j in i..(i + 4).min(n) {
                let f = |x: f64| {
                    let v = s.eval(&[x], T1).unwrap();
                    v[i] * v[j]
                };
                let q = simpson(&knots, f);
                assert!((q - g[i * n + j]).abs() < 1e-11, "{} ({i},{j}): {q} vs {}", basis.name(), g[i * n + j]);
            }
        }
    }
}

fn knots_of(b: &dyn Basis) -> Option<Vec<f64>> {
    // The piecewise bases change formula at the points where their level-0 rule's spans
    // meet; recover them by probing the rule: consecutive 8-point spans.
    match b.name() {
        "tent" | "box" | "bspline" => {
            let r = b.quadrature(0);
            let pts = &r.points;
            let spans = pts.len() / 8;
            let (a, z) = match b.domain() {
                ylm_core::basis::Domain::Interval { a, b } => (a, b),
                _ => unreachable!(),
            };
            let mut k = vec![a];
            for s in 1..spans {
                // midpoint between last node of span s-1 and first node of span s
                let (l, r) = (pts[s * 8 - 1], pts[s * 8]);
                // the true knot lies between; Gauss nodes are symmetric in each span, so the
                // knot is where the spans meet: solve from span widths
                let left_lo = k[s - 1];
                let width = 2.0 * ((pts[(s - 1) * 8] + pts[s * 8 - 1]) / 2.0 - left_lo);
                let knot = left_lo + width;
                assert!(knot > l && knot < r);
                k.push(knot);
            }
            k.push(z);
            Some(k)
        }
        _ => None,
    }
}

#[test]
fn chebyshev_closed_form_gram_matches_gauss() {
    let n = 12;
    let s = Space::new(Chebyshev::new(n, -1.0, 2.0).unwrap());
    let g = s.gram().unwrap().to_dense();
    let rule = ylm_core::basis::composite_gauss(&[-1.0, 2.0], n as usize + 1, 0);
    let v = s.eval(&rule.points, T1).unwrap();
    let n = n as usize;
    for i in 0..n {
        for j in 0..n {
            let q: f64 = (0..rule.len()).map(|k| rule.weights[k] * v[k * n + i] * v[k * n + j]).sum();
            assert!((q - g[i * n + j]).abs() < 1e-13);
        }
    }
}

#[test]
fn bspline_partition_of_unity_and_cubic_reproduction() {
    let s = Space::new(BSpline::with_breaks(vec![0.0, 0.2, 0.7, 0.75, 1.4, 2.0]).unwrap());
    let xs: Vec<f64> = (0..=200).map(|i| 2.0 * i as f64 / 200.0).collect();
    let v = s.eval(&xs, T1).unwrap();
    let n = s.n();
    for row in v.chunks_exact(n) {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(row.iter().all(|&b| b >= -1e-16));
    }
    let g = |x: f64| 1.0 - 2.0 * x + 0.5 * x * x * x;
    let c = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| g(x)).collect()), Tolerance::default(), T1).unwrap();
    let approx = s.synthesis(&c.values, 1, &xs, T1).unwrap();
    for (x, a) in xs.iter().zip(&approx) {
        assert!((g(*x) - a).abs() < 1e-12);
    }
}

/// A function in the span of the basis is reproduced exactly (to rounding).
#[test]
fn span_is_reproduced() {
    let cases: Vec<(Space, Box<dyn Fn(f64) -> f64>)> = vec![
        (Space::new(Tent::with_knots(vec![0.0, 0.5, 0.6, 2.0]).unwrap()), Box::new(|x: f64| {
            // piecewise linear through (0,1) (0.5,-1) (0.6,2) (2,0)
            let k = [0.0, 0.5, 0.6, 2.0];
            let y = [1.0, -1.0, 2.0, 0.0];
            let j = if x < 0.5 { 0 } else if x < 0.6 { 1 } else { 2 };
            y[j] + (y[j + 1] - y[j]) * (x - k[j]) / (k[j + 1] - k[j])
        })),
        (Space::new(BoxBasis::uniform(4, 0.0, 2.0).unwrap()), Box::new(|x: f64| [3.0, -1.0, 0.5, 2.0][((x / 0.5) as usize).min(3)])),
        (Space::new(Legendre::new(6, -1.0, 3.0).unwrap()), Box::new(|x: f64| x.powi(5) - 2.0 * x * x + 1.0)),
        (Space::new(Chebyshev::new(6, -1.0, 3.0).unwrap()), Box::new(|x: f64| x.powi(5) - 2.0 * x * x + 1.0)),
        (Space::new(AssocLegendre::new(5, 2).unwrap()), Box::new(|x: f64| (1.0 - x * x) * (x.powi(3) + 0.5))),
    ];
    for (s, g) in cases {
        let c = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| g(x)).collect()), Tolerance::default(), T1).unwrap();
        let e = s.l2_error_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| g(x)).collect()), &c.values, 1, Tolerance::default(), T1).unwrap();
        assert!(e.relative[0] < 1e-13, "{}: {:?}", s.basis().name(), e);
    }
}

#[test]
fn fit_equals_project_on_orthonormal_bases() {
    let f = |p: &[f64]| -> ylm_core::Result<Vec<f64>> { Ok(p.iter().map(|&x| (3.0 * x).sin() * (-x).exp()).collect()) };
    for s in [Space::new(Legendre::new(10, 0.0, 2.0).unwrap()), Space::new(AssocLegendre::new(8, 0).unwrap())] {
        let a = s.fit_fn(&mut f.clone(), Tolerance::default(), T1).unwrap();
        let b = s.project_fn(&mut f.clone(), Tolerance::default(), T1).unwrap();
        assert_eq!(a.values, b.values);
    }
    // and project refuses a non-orthonormal basis instead of returning b
    let s = Space::new(Tent::uniform(5, 0.0, 1.0).unwrap());
    assert!(matches!(s.project_fn(&mut f.clone(), Tolerance::default(), T1), Err(CoreError::InvalidArgument { .. })));
}

#[test]
fn error_falls_with_n_and_matches_brute_force() {
    let g = |x: f64| (3.0 * x).sin() * (-x).exp();
    // Nested spaces only (halved cells, growing degree): there the best error cannot rise.
    let mk: Vec<Box<dyn Fn(i64) -> Space>> = vec![
        Box::new(|k| Space::new(Tent::uniform((1 << k) + 1, 0.0, 2.0).unwrap())),
        Box::new(|k| Space::new(BoxBasis::uniform(1 << k, 0.0, 2.0).unwrap())),
        Box::new(|k| Space::new(Legendre::new(2 * k, 0.0, 2.0).unwrap())),
        Box::new(|k| Space::new(Chebyshev::new(2 * k, 0.0, 2.0).unwrap())),
        Box::new(|k| Space::new(BSpline::uniform((1 << k) + 3, 0.0, 2.0).unwrap())),
    ];
    for make in mk {
        let mut last = f64::INFINITY;
        for n in 1..=5 {
            let s = make(n);
            let c = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| g(x)).collect()), Tolerance::default(), T1).unwrap();
            let e = s.l2_error_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| g(x)).collect()), &c.values, 1, Tolerance::default(), T1).unwrap();
            assert!(e.absolute[0] < last, "{} n={n}", s.basis().name());
            last = e.absolute[0];
            // brute force, with the pieces' breakpoints
            let breaks = knots_of(s.basis()).unwrap_or(vec![0.0, 2.0]);
            let bf = simpson(&breaks, |x| {
                let a = s.synthesis(&c.values, 1, &[x], T1).unwrap()[0];
                (g(x) - a).powi(2)
            })
            .sqrt();
            // Both sides square g - approx, whose rounding is ~eps·‖G‖ per sample: an absolute
            // 1e-14·‖G‖ term covers that once the error itself is near 1e-11.
            assert!((bf - e.absolute[0]).abs() <= 1e-9 * bf + 1e-14 * e.norm[0], "{} n={n}: {bf} vs {}", s.basis().name(), e.absolute[0]);
            assert!(e.converged);
        }
    }
}

#[test]
fn product_integral_matches_quadrature() {
    let f = |x: f64| (2.0 * x).cos() + x;
    let g = |x: f64| (x - 0.3).powi(2);
    for s in bases_1d() {
        let (a, b) = match s.basis().domain() {
            ylm_core::basis::Domain::Interval { a, b } => (a, b),
            _ => unreachable!(),
        };
        let cf = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| f(x)).collect()), Tolerance::default(), T1).unwrap().values;
        let cg = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| g(x)).collect()), Tolerance::default(), T1).unwrap().values;
        let pi = s.product_integral(&cf, &cg, 1).unwrap()[0];
        // ∫ F̃ G̃ of the two approximations, by brute force
        let breaks = knots_of(s.basis()).unwrap_or(vec![a, b]);
        let q = simpson(&breaks, |x| s.synthesis(&cf, 1, &[x], T1).unwrap()[0] * s.synthesis(&cg, 1, &[x], T1).unwrap()[0]);
        assert!((pi - q).abs() < 1e-10 * q.abs().max(1.0), "{}: {pi} vs {q}", s.basis().name());
    }
}

#[test]
fn sphere_fit_from_function_and_samples() {
    let s = Space::new(ShBasis::new(6, true).unwrap());
    // G = y_2^1 + 0.5 y_5^-3 is in the span: recovered exactly
    let n = s.n();
    let mut c_true = vec![0.0; n];
    c_true[ylm_core::index(2, 1).unwrap()] = 1.0;
    c_true[ylm_core::index(5, -3).unwrap()] = 0.5;
    let sref = &s;
    let ct = c_true.clone();
    let mut f = move |p: &[f64]| sref.synthesis(&ct, 1, p, T1);
    let c = s.project_fn(&mut f, Tolerance::default(), T1).unwrap();
    assert!(max_abs_diff(&c.values, &c_true) < 1e-14);
    // scattered samples (Fibonacci points) by least squares
    let m = 400;
    let pts: Vec<f64> = (0..m)
        .flat_map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / m as f64;
            let r = (1.0 - z * z).sqrt();
            let ph = k as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            [r * ph.cos(), r * ph.sin(), z]
        })
        .collect();
    let vals = s.synthesis(&c_true, 1, &pts, T1).unwrap();
    for method in [LstsqMethod::Auto, LstsqMethod::Normal, LstsqMethod::Qr] {
        let fit = s.fit_scattered(&pts, &vals, 1, None, 0.0, None, method, T1).unwrap();
        assert!(max_abs_diff(&fit.coeffs, &c_true) < 1e-12, "{method:?}");
        assert!(fit.residual[0] < 1e-11 && fit.condition >= 1.0 && fit.rank == n);
    }
}

#[test]
fn least_squares_rank_deficiency_is_an_error_and_reg_fixes_it() {
    let s = Space::new(Tent::uniform(6, 0.0, 1.0).unwrap());
    // all samples in the first half: the last tents are unconstrained
    let x: Vec<f64> = (0..50).map(|i| 0.4 * i as f64 / 49.0).collect();
    let v: Vec<f64> = x.iter().map(|x| x * x).collect();
    let e = s.fit_scattered(&x, &v, 1, None, 0.0, None, LstsqMethod::Auto, T1).unwrap_err();
    assert!(matches!(e, CoreError::RankDeficient { rank: 3, n: 6, .. }), "{e}");
    let ok = s.fit_scattered(&x, &v, 1, None, 1e-6, None, LstsqMethod::Auto, T1).unwrap();
    assert!(ok.coeffs.iter().all(|c| c.is_finite()));
}

#[test]
fn samples_on_a_grid_and_trapezoid() {
    let s = Space::new(Tent::uniform(5, 0.0, 1.0).unwrap());
    // the tent interpolant of x² sampled at 0.001 spacing, integrated by the trapezoid rule
    // (exact for piecewise-linear data when the sample grid contains the knots)
    let x: Vec<f64> = (0..=1000).map(|i| i as f64 / 1000.0).collect();
    let rule = Rule::trapezoid(&x).unwrap();
    let pl = |x: f64| 2.0 * x - 1.0; // a line: in the span
    let v: Vec<f64> = x.iter().map(|&x| pl(x)).collect();
    let c = s.fit_samples(&rule, &v, 1, T1).unwrap();
    // The trapezoid rule integrates B_i·line (piecewise quadratic) with error ~ h_s² ∫|f''|/12
    // for sample spacing h_s = 1e-3, amplified by the Gram solve: about 5e-6 here.
    assert!(max_abs_diff(&c, &[-1.0, -0.5, 0.0, 0.5, 1.0]) < 1e-5, "{c:?}");
    let grid = s.basis().quadrature(0);
    let v: Vec<f64> = grid.points.iter().map(|&x| pl(x)).collect();
    let c = s.fit_samples(&grid, &v, 1, T1).unwrap();
    assert!(max_abs_diff(&c, &[-1.0, -0.5, 0.0, 0.5, 1.0]) < 1e-14, "{c:?}");
}

#[test]
fn threads_do_not_change_bits() {
    let s = Space::new(Legendre::new(30, 0.0, 2.0).unwrap());
    let x: Vec<f64> = (0..5000).map(|i| 2.0 * (i as f64 * 0.618).fract()).collect();
    let v: Vec<f64> = x.iter().map(|x| (5.0 * x).sin()).collect();
    let a = s.fit_scattered(&x, &v, 1, None, 0.0, None, LstsqMethod::Auto, T1).unwrap();
    let b = s.fit_scattered(&x, &v, 1, None, 0.0, None, LstsqMethod::Auto, Threads::Count(3)).unwrap();
    assert_eq!(a, b);
    let f = |p: &[f64]| -> ylm_core::Result<Vec<f64>> { Ok(p.iter().map(|&x| x.exp()).collect()) };
    let a = s.fit_fn(&mut f.clone(), Tolerance::default(), T1).unwrap();
    let b = s.fit_fn(&mut f.clone(), Tolerance::default(), Threads::Count(4)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn bad_input_gives_typed_errors() {
    use CoreError::*;
    assert!(matches!(Tent::uniform(5, 1.0, 1.0), Err(InvalidArgument { name: "domain", .. })));
    assert!(matches!(Legendre::new(5, 2.0, 1.0), Err(InvalidArgument { name: "domain", .. })));
    assert!(matches!(Legendre::new(0, 0.0, 1.0), Err(InvalidArgument { name: "n", .. })));
    assert!(matches!(BoxBasis::uniform(-3, 0.0, 1.0), Err(InvalidArgument { name: "n", .. })));
    assert!(matches!(Tent::with_knots(vec![0.0, 0.5, 0.5, 1.0]), Err(InvalidArgument { name: "knots", .. })));
    assert!(matches!(Tent::with_knots(vec![0.0, f64::NAN]), Err(NonFinite { .. })));
    assert!(matches!(Legendre::new(3, 0.0, f64::INFINITY), Err(InvalidArgument { .. })));
    let s = Space::new(Legendre::new(4, 0.0, 1.0).unwrap());
    assert!(matches!(s.eval(&[0.5, 1.5], T1), Err(InvalidArgument { name: "x", .. })));
    assert!(matches!(s.eval(&[f64::NAN], T1), Err(NonFinite { row: 0, .. })));
    let e = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|&x| 1.0 / (x - 0.5)).collect()), Tolerance::default(), T1);
    assert!(e.is_ok() || matches!(e, Err(FunctionFailed(_))));
    let e = s.fit_fn(&mut |p: &[f64]| Ok(p.iter().map(|_| f64::NAN).collect()), Tolerance::default(), T1).unwrap_err();
    assert!(matches!(e, FunctionFailed(_)), "{e}");
    let e = s.fit_fn(&mut |_p: &[f64]| Err(FunctionFailed("raised ValueError".into())), Tolerance::default(), T1).unwrap_err();
    assert_eq!(e.to_string(), "the function raised ValueError");
    let x = [0.1, 0.2, 0.3, 0.4, 0.5];
    assert!(matches!(s.fit_scattered(&x, &[1.0, 2.0, f64::NAN, 0.0, 1.0], 1, None, 0.0, None, LstsqMethod::Auto, T1), Err(NonFinite { row: 2, .. })));
    assert!(matches!(s.fit_scattered(&x, &[1.0; 5], 1, Some(&[1.0; 3]), 0.0, None, LstsqMethod::Auto, T1), Err(ShapeMismatch { what: "weights", .. })));
    assert!(matches!(s.fit_scattered(&x, &[1.0; 4], 1, None, 0.0, None, LstsqMethod::Auto, T1), Err(ShapeMismatch { .. })));
    assert!(matches!(s.synthesis(&[1.0; 3], 1, &x, T1), Err(ShapeMismatch { what: "coefficients", .. })));
    // Near-duplicate knots: tents stay independent (the Gram condition number is 3, as
    // numpy.linalg.cond gives for this matrix), so the fit is accurate, not garbage.
    let s = Space::new(Tent::with_knots(vec![0.0, 0.5, 0.5 + 1e-14, 1.0]).unwrap());
    let g = s.gram().unwrap();
    assert!((g.condition_number() - 3.0).abs() < 1e-9, "{}", g.condition_number());
    let line = |p: &[f64]| -> ylm_core::Result<Vec<f64>> { Ok(p.iter().map(|&x| 1.0 - x).collect()) };
    let c = s.fit_fn(&mut line.clone(), Tolerance::default(), T1).unwrap();
    assert!(max_abs_diff(&c.values, &[1.0, 0.5, 0.5 - 1e-14, 0.0]) < 1e-13, "{:?}", c.values);
    // A Gram matrix that is singular to working precision is an error, not noise.
    let e = ylm_core::basis::Gram::from_dense(2, 1, &[1.0, 1.0, 1.0, 1.0 + 1e-17], "Gram matrix").unwrap_err();
    assert!(matches!(e, NotPositiveDefinite { pivot: 1, .. }));
}
