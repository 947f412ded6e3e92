//! Fast transforms against the direct O(N L²) sums by `ShEval` (an independent code path:
//! Cartesian recurrences, no FFT), and identities: analysis∘synthesis = id on exact grids,
//! adjointness, channels, threads.

use ylm_core::grid::{GridKind, RingGrid};
use ylm_core::sht::ShtPlan;
use crate::common::coeffs;
use ylm_core::{ShEval, Threads};

const T1: Threads = Threads::Count(1);

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den.max(1e-300)).sqrt()
}

/// Direct synthesis Σ c y(dir) at the grid's directions, by ShEval.
fn direct_synthesis(grid: &RingGrid, l_max: usize, c: &[f64], cs: bool) -> Vec<f64> {
    let dirs = grid.directions();
    let n = (l_max + 1) * (l_max + 1);
    let plan = ShEval::<f64>::new(l_max, cs, false).unwrap();
    let mut y = vec![0.0; dirs.len() / 3 * n];
    plan.eval_xyz_into(&dirs, &mut y, None, Threads::All).unwrap();
    y.chunks_exact(n).map(|row| row.iter().zip(c).map(|(a, b)| a * b).sum()).collect()
}

fn grids(l: usize) -> Vec<RingGrid> {
    vec![
        RingGrid::gauss_legendre(l + 1, 2 * l + 2).unwrap(),
        RingGrid::gauss_legendre(l + 1, 2 * l + 1).unwrap(),
        RingGrid::equiangular(GridKind::DriscollHealy, 2 * l + 2, 2 * l + 2).unwrap(),
        RingGrid::equiangular(GridKind::ClenshawCurtis, (2 * l + 1).max(2), 2 * l + 1).unwrap(),
        RingGrid::equiangular(GridKind::Fejer, 2 * l + 1, 2 * l + 3).unwrap(),
    ]
}

#[test]
fn synthesis_matches_direct_sums_on_every_grid() {
    let l = 20;
    let c = coeffs(l, 1, 1);
    let mut gs = grids(l);
    gs.push(RingGrid::equirect(13, 30).unwrap()); // fewer samples than 2L+1: aliasing is folded
    gs.push(RingGrid::healpix(4).unwrap()); // rings of 4..16 samples, shifted φ0
    for g in gs {
        for cs in [true, false] {
            let plan = ShtPlan::new(g.clone(), l, cs).unwrap();
            let mut f = vec![0.0; g.n_samples()];
            plan.synthesis(&c, &mut f, 1, T1).unwrap();
            let d = direct_synthesis(&g, l, &c, cs);
            assert!(rel(&f, &d) < 1e-13, "{:?} cs={cs}: {}", g.kind, rel(&f, &d));
        }
    }
}

#[test]
fn analysis_inverts_synthesis_on_exact_grids() {
    for l in [0usize, 1, 5, 64] {
        let c = coeffs(l, 1, 7);
        for g in grids(l) {
            assert!(g.exact_l_max().unwrap() >= l, "{:?}", g.kind);
            let plan = ShtPlan::new(g.clone(), l, true).unwrap();
            let mut f = vec![0.0; g.n_samples()];
            plan.synthesis(&c, &mut f, 1, T1).unwrap();
            let mut back = vec![0.0; c.len()];
            plan.analysis(&f, &mut back, 1, T1).unwrap();
            assert!(rel(&back, &c) < 1e-13, "{:?} l={l}: {}", g.kind, rel(&back, &c));
        }
    }
}

#[test]
fn analysis_is_the_weighted_direct_projection_on_pixel_grids() {
    let l = 6;
    for g in [RingGrid::equirect(16, 32).unwrap(), RingGrid::healpix(4).unwrap()] {
        let n = (l + 1) * (l + 1);
        let f: Vec<f64> = g.directions().chunks(3).map(|d| (2.0 * d[0]).exp() + d[2] * d[1]).collect();
        let plan = ShtPlan::new(g.clone(), l, true).unwrap();
        let mut c = vec![0.0; n];
        plan.analysis(&f, &mut c, 1, T1).unwrap();
        let dirs = g.directions();
        let w = g.sample_weights();
        let y = ylm_core::eval_xyz(&dirs, l, true, T1).unwrap();
        let mut want = vec![0.0; n];
        for (q, row) in y.chunks_exact(n).enumerate() {
            for i in 0..n {
                want[i] += w[q] * f[q] * row[i];
            }
        }
        assert!(rel(&c, &want) < 1e-13, "{:?}", g.kind);
    }
}

#[test]
fn adjointness() {
    let l = 17;
    for g in [RingGrid::gauss_legendre(12, 30).unwrap(), RingGrid::healpix(2).unwrap(), RingGrid::equirect(9, 21).unwrap()] {
        let plan = ShtPlan::new(g.clone(), l, true).unwrap();
        let x = coeffs(l, 1, 3);
        let y: Vec<f64> = coeffs(2 * g.n_samples(), 1, 5)[..g.n_samples()].to_vec();
        let mut sx = vec![0.0; g.n_samples()];
        plan.synthesis(&x, &mut sx, 1, T1).unwrap();
        let mut sty = vec![0.0; x.len()];
        plan.adjoint_synthesis(&y, &mut sty, 1, T1).unwrap();
        let lhs: f64 = sx.iter().zip(&y).map(|(a, b)| a * b).sum();
        let rhs: f64 = x.iter().zip(&sty).map(|(a, b)| a * b).sum();
        assert!((lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0), "{:?}: {lhs} {rhs}", g.kind);
    }
}

#[test]
fn channels_and_threads() {
    let l = 40;
    let g = RingGrid::gauss_legendre(l + 1, 2 * l + 2).unwrap();
    let plan = ShtPlan::new(g.clone(), l, true).unwrap();
    let c3 = coeffs(l, 3, 11);
    let mut f3 = vec![0.0; g.n_samples() * 3];
    plan.synthesis(&c3, &mut f3, 3, T1).unwrap();
    for k in 0..3 {
        let ck: Vec<f64> = c3.iter().skip(k).step_by(3).copied().collect();
        let mut fk = vec![0.0; g.n_samples()];
        plan.synthesis(&ck, &mut fk, 1, T1).unwrap();
        let f3k: Vec<f64> = f3.iter().skip(k).step_by(3).copied().collect();
        // one channel takes the vectorised (fused multiply-add) kernel, several the generic
        // one (separate roundings): equal to a few ulps per term, ~L·eps overall
        assert!(rel(&f3k, &fk) < 1e-13);
    }
    let mut f3b = vec![0.0; f3.len()];
    plan.synthesis(&c3, &mut f3b, 3, Threads::Count(3)).unwrap();
    assert_eq!(f3, f3b);
    let mut a1 = vec![0.0; c3.len()];
    let mut a2 = vec![0.0; c3.len()];
    plan.analysis(&f3, &mut a1, 3, T1).unwrap();
    plan.analysis(&f3, &mut a2, 3, Threads::Count(4)).unwrap();
    assert_eq!(a1, a2);
}

/// Rings close to the poles at a high band limit: the seeds sinᵐθ underflow and go through
/// the scaled recurrence. Compared with ShEval (its own scaled kernel above l = 1024) at a
/// few directions per ring.
#[test]
fn high_degree_near_the_poles() {
    let l = 1300;
    let theta = vec![1e-5, 0.004, 0.3, std::f64::consts::PI - 0.004];
    let n_phi = vec![2 * l + 2; 4];
    let g = RingGrid::new(GridKind::GaussLegendre, theta.clone(), n_phi, vec![0.0; 4], vec![1.0; 4]).unwrap();
    let plan = ShtPlan::new(g.clone(), l, true).unwrap();
    let c = coeffs(l, 1, 13);
    let mut f = vec![0.0; g.n_samples()];
    plan.synthesis(&c, &mut f, 1, Threads::All).unwrap();
    let n = (l + 1) * (l + 1);
    let ev = ShEval::<f64>::new(l, true, false).unwrap();
    for (r, &t) in theta.iter().enumerate() {
        for j in [0usize, 7, 1000] {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / (2 * l + 2) as f64;
            let d = [t.sin() * phi.cos(), t.sin() * phi.sin(), t.cos()];
            let mut y = vec![0.0; n];
            ev.eval_xyz_into(&d, &mut y, None, T1).unwrap();
            let want: f64 = y.iter().zip(&c).map(|(a, b)| a * b).sum();
            let got = f[g.offset(r) + j];
            let scale: f64 = (c.iter().map(|v| v * v).sum::<f64>() / (4.0 * std::f64::consts::PI)).sqrt();
            assert!((got - want).abs() < 1e-11 * scale, "ring {r} j {j}: {got} vs {want}");
        }
    }
}

#[test]
fn bad_shapes_and_values() {
    let g = RingGrid::gauss_legendre(5, 9).unwrap();
    let plan = ShtPlan::new(g.clone(), 4, true).unwrap();
    let mut f = vec![0.0; g.n_samples()];
    assert!(plan.synthesis(&[0.0; 24], &mut f, 1, T1).is_err());
    let mut c = vec![0.0; 25];
    let mut bad = vec![0.0; g.n_samples()];
    bad[3] = f64::NAN;
    assert!(matches!(plan.analysis(&bad, &mut c, 1, T1), Err(ylm_core::CoreError::NonFinite { row: 3, .. })));
    assert!(plan.analysis(&f[1..], &mut c, 1, T1).is_err());
    // the rings' samples are checked by the tasks that transform them: the first bad sample
    // is named whichever task finds one, and no coefficient is written
    let g = RingGrid::gauss_legendre(41, 82).unwrap();
    let plan = ShtPlan::new(g.clone(), 40, true).unwrap();
    let mut bad = vec![0.5; g.n_samples() * 3];
    bad[(g.offset(30) + 7) * 3 + 2] = f64::INFINITY;
    bad[(g.offset(17) + 2) * 3 + 1] = f64::NAN;
    for threads in [T1, Threads::Count(2), Threads::Count(4)] {
        let mut c = vec![7.0; 41 * 41 * 3];
        let e = plan.analysis(&bad, &mut c, 3, threads);
        assert!(matches!(e, Err(ylm_core::CoreError::NonFinite { row, .. }) if row == g.offset(17) + 2), "{e:?}");
        assert!(c.iter().all(|&v| v == 7.0), "coefficients written");
        assert!(plan.adjoint_synthesis(&bad, &mut c, 3, threads).is_err());
    }
}
