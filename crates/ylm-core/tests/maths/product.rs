//! Products: the Gaunt tensor against brute-force quadrature of y_i y_j y_k with `eval_xyz`
//! on a Gauss–Legendre × uniform-φ grid (an independent path: Cartesian recurrences, no
//! separation of variables), known values and symmetries, the Gaunt product against the
//! grid product (synthesis · synthesis → analysis), the product matrix, and `dot`.

use crate::common::uniform as coeffs;
use crate::tolerance;

use std::f64::consts::PI;
use ylm_core::grid::RingGrid;
use ylm_core::product::{dot, product, product_grid, square, Gaunt};
use ylm_core::sht::ShtPlan;
use ylm_core::{count, eval_xyz, CoreError, Threads};

const T1: Threads = Threads::Count(1);
/// Gaunt vs brute force and vs the grid product: both are exact quadratures of O(1)
/// values, so they agree to a few ulps times the number of terms.
const EXACT: f64 = 1e-13;

fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den.max(1e-300)).sqrt()
}

/// y at the samples of an exact grid for polynomial degree `deg`, and the weights.
fn grid_values(l: usize, deg: usize, cs: bool) -> (Vec<f64>, Vec<f64>, usize) {
    let grid = RingGrid::gauss_legendre(deg / 2 + 2, deg + 3).unwrap();
    let y = eval_xyz(&grid.directions(), l, cs, Threads::All).unwrap();
    (y, grid.sample_weights(), count(l))
}

#[test]
fn gaunt_matches_brute_force_quadrature() {
    let l = 6;
    for cs in [true, false] {
        let (y, w, n) = grid_values(l, 3 * l, cs);
        let g = Gaunt::new(l, l, l, cs).unwrap();
        let mut worst: f64 = 0.0;
        let mut nonzero = 0;
        for k in 0..n {
            for i in 0..n {
                for j in 0..n {
                    let bf: f64 = w.iter().enumerate().map(|(p, w)| w * y[p * n + i] * y[p * n + j] * y[p * n + k]).sum();
                    worst = worst.max((bf - g.get(k, i, j)).abs());
                    nonzero += (bf.abs() > 1e-12) as usize;
                }
            }
        }
        assert!(worst < EXACT, "cs={cs}: max |Gaunt - brute force| = {worst:e}");
        // every stored entry is a true non-zero, and no true non-zero is missing
        assert_eq!(g.nnz(), nonzero, "cs={cs}");
    }
}

#[test]
fn gaunt_rectangular_matches_brute_force() {
    // l_a != l_b != l_out, including l_out > l_a + l_b (those rows are empty)
    for cs in [true, false] {
        let (la, lb, lo) = (3, 1, 5);
        let (y, w, n) = grid_values(5, la + lb + lo, cs);
        let g = Gaunt::new(la, lb, lo, cs).unwrap();
        for k in 0..count(lo) {
            for i in 0..count(la) {
                for j in 0..count(lb) {
                    let bf: f64 = w.iter().enumerate().map(|(p, w)| w * y[p * n + i] * y[p * n + j] * y[p * n + k]).sum();
                    assert!((bf - g.get(k, i, j)).abs() < EXACT, "cs={cs} k={k} i={i} j={j}");
                }
            }
        }
    }
}

#[test]
fn gaunt_known_values_and_symmetry() {
    let inv = 1.0 / (4.0 * PI).sqrt();
    for cs in [true, false] {
        let l = 5;
        let g = Gaunt::new(l, l, l, cs).unwrap();
        assert!((g.get(0, 0, 0) - inv).abs() < tolerance::F64_CLOSED_FORM);
        let n = count(l);
        for j in 0..n {
            for k in 0..n {
                let want = if j == k { inv } else { 0.0 };
                assert!((g.get(k, 0, j) - want).abs() < tolerance::F64_CLOSED_FORM, "k={k} j={j}");
            }
        }
        // y_1^0 = sqrt(3/4π) z and z² = 1/3 + (2/3) P_2 with P_2 = y_2^0 / sqrt(5/4π), so
        // G(6; 2, 2) = ∫ y_1^0 y_1^0 y_2^0 = (3/4π) (2/3) / sqrt(5/4π)
        let want = (3.0 / (4.0 * PI)) * (2.0 / 3.0) / (5.0 / (4.0 * PI)).sqrt();
        assert!((g.get(6, 2, 2) - want).abs() < tolerance::F64_CLOSED_FORM, "{} vs {want}", g.get(6, 2, 2));
        // full symmetry in (k, i, j)
        for (k, i, j, v) in g.entries() {
            for (a, b, c) in [(k, j, i), (i, k, j), (i, j, k), (j, i, k), (j, k, i)] {
                assert!((g.get(a, b, c) - v).abs() < EXACT, "({k},{i},{j})");
            }
        }
        assert_eq!(g.l_a(), l);
        assert_eq!(g.cs_phase(), cs);
    }
    // without the phase, entries differ by (-1)^(|m_i|+|m_j|+|m_k|)
    let (a, b) = (Gaunt::new(4, 4, 4, true).unwrap(), Gaunt::new(4, 4, 4, false).unwrap());
    assert_eq!(a.nnz(), b.nnz());
    for ((k, i, j, v), (k2, i2, j2, v2)) in a.entries().zip(b.entries()) {
        assert_eq!((k, i, j), (k2, i2, j2));
        let m = |x: usize| ylm_core::lm(x).1.unsigned_abs();
        let s = if (m(i) + m(j) + m(k)) % 2 == 1 { -1.0 } else { 1.0 };
        assert!((v - s * v2).abs() < 1e-15);
    }
}

#[test]
fn gaunt_product_equals_grid_product() {
    for (la, lb, lo) in [(3, 3, 3), (5, 5, 5), (8, 8, 8), (3, 3, 6), (2, 1, 8), (8, 6, 2), (0, 4, 4)] {
        for cs in [true, false] {
            let c = 3;
            let f = coeffs(count(la) * c, 1 + la as u64);
            let h = coeffs(count(lb) * c, 7 + lb as u64);
            let g = Gaunt::new(la, lb, lo, cs).unwrap();
            let mut out = vec![0.0; count(lo) * c];
            g.product_into(&f, &h, c, &mut out).unwrap();
            let grid = product_grid(&f, la, &h, lb, lo, c, cs, Threads::All).unwrap();
            let e = rel(&out, &grid);
            assert!(e < EXACT, "({la},{lb},{lo}) cs={cs}: {e:e}");
            // and the dispatcher (Gaunt below 9, grid above) gives the same
            let p = product(&f, la, &h, lb, lo, c, cs, T1).unwrap();
            assert!(rel(&p, &grid) < EXACT);
        }
    }
}

#[test]
fn grid_product_high_degree_and_closed_form() {
    // F = z, G = z: z² = 1/3 + (2/3) P_2(z), at any l_out ≥ 2 and through the grid route.
    let l = 20;
    for cs in [true, false] {
        let mut f = vec![0.0; count(l)];
        f[2] = (4.0 * PI / 3.0).sqrt();
        let h = square(&f, l, l, 1, cs, T1).unwrap();
        let mut want = vec![0.0; count(l)];
        want[0] = (4.0 * PI).sqrt() / 3.0;
        want[6] = (2.0 / 3.0) * (4.0 * PI / 5.0).sqrt();
        let e = h.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(e < tolerance::F64_CLOSED_FORM * 10.0, "cs={cs}: {e:e}");
    }
    // product with the constant 1 (c_00 = √4π) is the identity
    let f = coeffs(count(l) * 2, 3);
    let mut one = vec![0.0; 2];
    one[0] = (4.0 * PI).sqrt();
    one[1] = (4.0 * PI).sqrt();
    let h = product_grid(&one, 0, &f, l, l, 2, true, Threads::All).unwrap();
    assert!(rel(&h, &f) < EXACT);
}

#[test]
fn product_matrix_times_g_is_the_product() {
    for cs in [true, false] {
        let (la, lb, lo) = (4, 3, 5);
        let g = Gaunt::new(la, lb, lo, cs).unwrap();
        let f = coeffs(count(la), 11);
        let h = coeffs(count(lb), 12);
        let m = g.product_matrix(&f).unwrap();
        let nb = count(lb);
        let mg: Vec<f64> = m.chunks_exact(nb).map(|row| row.iter().zip(&h).map(|(a, b)| a * b).sum()).collect();
        let p = g.product(&f, &h, 1).unwrap();
        assert!(rel(&mg, &p) < EXACT);
    }
}

#[test]
fn dot_is_the_integral_of_the_product() {
    let (l, c) = (7, 2);
    let f = coeffs(count(l) * c, 21);
    let g = coeffs(count(l) * c, 22);
    let d = dot(&f, &g, c).unwrap();
    let grid = RingGrid::gauss_legendre(l + 1, 2 * l + 2).unwrap();
    let w = grid.sample_weights();
    let plan = ShtPlan::new(grid, l, true).unwrap();
    let (mut sf, mut sg) = (vec![0.0; w.len() * c], vec![0.0; w.len() * c]);
    plan.synthesis(&f, &mut sf, c, T1).unwrap();
    plan.synthesis(&g, &mut sg, c, T1).unwrap();
    for ch in 0..c {
        let q: f64 = (0..w.len()).map(|p| w[p] * sf[p * c + ch] * sg[p * c + ch]).sum();
        assert!((q - d[ch]).abs() < EXACT * q.abs().max(1.0), "channel {ch}: {q} vs {}", d[ch]);
    }
    match dot(&f, &g[..count(l - 1) * c], c) {
        Err(CoreError::ShapeMismatch { expected, got, .. }) => {
            assert!(expected.contains("l_max = 7") && got.contains("l_max = 6"), "{expected} / {got}");
        }
        other => panic!("expected a shape mismatch, got {other:?}"),
    }
}

#[test]
fn gaunt_builds_at_l32() {
    // the documented support: every degree 32 (spot-check one product against the grid)
    let l = 32;
    let g = Gaunt::new(l, l, l, true).unwrap();
    let f = coeffs(count(l), 5);
    let h = coeffs(count(l), 6);
    let p = g.product(&f, &h, 1).unwrap();
    let q = product_grid(&f, l, &h, l, l, 1, true, Threads::All).unwrap();
    assert!(rel(&p, &q) < EXACT, "{:e}", rel(&p, &q));
    eprintln!("Gaunt(32, 32, 32): {} non-zeros", g.nnz());
}

#[test]
fn cached_tensor_is_shared_and_limited() {
    use ylm_core::product::cached_gaunt;
    let a = cached_gaunt(3, 2, 4, true).unwrap();
    let b = cached_gaunt(3, 2, 4, true).unwrap();
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    let fresh = ylm_core::product::Gaunt::new(3, 2, 4, true).unwrap();
    assert_eq!(a.nnz(), fresh.nnz());
    assert!(cached_gaunt(9, 2, 4, true).is_err());
}
