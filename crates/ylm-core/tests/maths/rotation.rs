//! Rotation against its definition and identities.
//!
//! Oracles, strongest first: "rotating the coefficients = projecting the rotated function"
//! f'(x) = f(R⁻¹x) evaluated pointwise by `ShEval` (an independent code path) and projected on
//! an exact Gauss–Legendre grid; orthogonality R·Rᵀ = I per band; R(−β)·R(β) = I computed by
//! two separate recurrences at l = 1024; composition; the z-rotation closed form. Tolerances:
//! f64 rounding grows like √l·ε in Risbo's recurrence and like √(2l+1)·ε in each dot
//! product, so 1e-12 absolute per band entry holds with a wide margin to l = 1024 (measured
//! ~1e-14 at l = 256).

use ylm_core::grid::RingGrid;
use ylm_core::rotation::{euler_zyz_matrix, Rotation};
use ylm_core::sht::ShtPlan;
use crate::common::coeffs;
use ylm_core::{ShEval, Threads};

const T1: Threads = Threads::Count(1);

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Project f'(x) = f(R⁻¹x) on an exact GL grid: the definition of the active rotation.
fn rotated_by_projection(r: [[f64; 3]; 3], c: &[f64], l_max: usize, cs: bool) -> Vec<f64> {
    let grid = RingGrid::gauss_legendre(l_max + 1, 2 * l_max + 2).unwrap();
    let dirs = grid.directions();
    let n = (l_max + 1) * (l_max + 1);
    // R⁻¹x = Rᵀx
    let pulled: Vec<f64> = dirs
        .chunks_exact(3)
        .flat_map(|x| (0..3).map(move |i| (0..3).map(|k| r[k][i] * x[k]).sum::<f64>()))
        .collect();
    let eval = ShEval::<f64>::new(l_max, cs, false).unwrap();
    let mut y = vec![0.0; dirs.len() / 3 * n];
    eval.eval_xyz_into(&pulled, &mut y, None, T1).unwrap();
    let samples: Vec<f64> = y.chunks_exact(n).map(|row| row.iter().zip(c).map(|(a, b)| a * b).sum()).collect();
    let plan = ShtPlan::new(grid, l_max, cs).unwrap();
    let mut out = vec![0.0; n];
    plan.analysis(&samples, &mut out, 1, T1).unwrap();
    out
}

#[test]
fn rotating_coefficients_equals_projecting_the_rotated_function() {
    for &cs in &[true, false] {
        for &(a, b, g) in &[(0.3, 1.1, -0.7), (2.5, 2.9, 1.0), (-1.0, 0.05, 0.4), (0.0, std::f64::consts::PI, 0.0)] {
            let l_max = 12;
            let c = coeffs(l_max, 1, 7);
            let rot = Rotation::from_euler_zyz(a, b, g, l_max, cs).unwrap();
            let got = rot.apply(&c, 1, T1).unwrap();
            let want = rotated_by_projection(rot.matrix(), &c, l_max, cs);
            let err = max_abs_diff(&got, &want);
            assert!(err < 1e-13, "cs={cs} ({a},{b},{g}): max err {err:e}");
        }
    }
}

#[test]
fn from_matrix_and_quaternion_agree_with_euler() {
    let (a, b, g) = (0.9, 0.6, -2.2);
    let e = Rotation::from_euler_zyz(a, b, g, 6, true).unwrap();
    let m = Rotation::from_matrix(euler_zyz_matrix(a, b, g), 6, true).unwrap();
    let q = Rotation::from_quaternion(e.quaternion(), 6, true).unwrap();
    let c = coeffs(6, 2, 3);
    let ce = e.apply(&c, 2, T1).unwrap();
    assert!(max_abs_diff(&ce, &m.apply(&c, 2, T1).unwrap()) < 1e-14);
    assert!(max_abs_diff(&ce, &q.apply(&c, 2, T1).unwrap()) < 1e-14);
    // a quaternion about z by t: (cos t/2, 0, 0, sin t/2) is Rz(t)
    let t = 0.8f64;
    let qz = Rotation::from_quaternion([(t / 2.0).cos(), 0.0, 0.0, (t / 2.0).sin()], 3, true).unwrap();
    let rz = Rotation::from_euler_zyz(t, 0.0, 0.0, 3, true).unwrap();
    let c3 = coeffs(3, 1, 1);
    assert!(max_abs_diff(&qz.apply(&c3, 1, T1).unwrap(), &rz.apply(&c3, 1, T1).unwrap()) < 1e-14);
}

fn check_band_orthogonal(rot: &Rotation, l: usize, tol: f64) {
    let d = rot.band_matrix(l).unwrap();
    let n = 2 * l + 1;
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let s: f64 = (0..n).map(|k| d[i * n + k] * d[j * n + k]).sum();
            worst = worst.max((s - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    assert!(worst < tol, "band {l}: max |R Rᵀ − I| = {worst:e}");
}

#[test]
fn bands_are_orthogonal_to_l256() {
    let rot = Rotation::from_euler_zyz(0.4, 1.3, -2.0, 256, true).unwrap();
    for l in [2usize, 32, 256] {
        check_band_orthogonal(&rot, l, 1e-12);
    }
}

#[test]
fn l1024_rotation_then_its_inverse_recomputed_is_identity() {
    // l_max = 1024 exceeds the storage limit, so both plans run Risbo's recurrence on the
    // fly, one at β and one at −β: R(−β)R(β) = I is an identity between two computations.
    let l_max = 1024;
    let fwd = Rotation::from_euler_zyz(0.3, 2.1, -1.1, l_max, true).unwrap();
    assert!(!fwd.is_stored());
    let back = Rotation::from_euler_zyz(1.1, -2.1, -0.3, l_max, true).unwrap();
    let c = coeffs(l_max, 1, 11);
    let r = fwd.apply(&c, 1, T1).unwrap();
    let back_c = back.apply(&r, 1, T1).unwrap();
    let err = max_abs_diff(&back_c, &c);
    assert!(err < 1e-12, "max |R⁻¹Rc − c| = {err:e}");
    // norm preserved band by band (orthogonality)
    for l in [1usize, 100, 1024] {
        let band = l * l..(l + 1) * (l + 1);
        let n0: f64 = c[band.clone()].iter().map(|v| v * v).sum::<f64>().sqrt();
        let n1: f64 = r[band].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n0 - n1).abs() < 1e-12 * n0, "band {l}: |c| = {n0}, |Rc| = {n1}");
    }
}

#[test]
fn composition_is_the_rotation_of_the_product() {
    let l_max = 10;
    let a = Rotation::from_euler_zyz(0.2, 0.9, 1.4, l_max, true).unwrap();
    let b = Rotation::from_euler_zyz(-1.3, 2.2, 0.5, l_max, true).unwrap();
    let ab = a.compose(&b).unwrap();
    let c = coeffs(l_max, 3, 5);
    let seq = a.apply(&b.apply(&c, 3, T1).unwrap(), 3, T1).unwrap();
    assert!(max_abs_diff(&seq, &ab.apply(&c, 3, T1).unwrap()) < 1e-13);
    // and the inverse undoes it
    let inv = ab.inverse();
    assert!(max_abs_diff(&inv.apply(&ab.apply(&c, 3, T1).unwrap(), 3, T1).unwrap(), &c) < 1e-13);
}

#[test]
fn z_rotation_closed_form() {
    let l_max = 20;
    let phi = 0.77f64;
    let c = coeffs(l_max, 1, 2);
    for rot in [
        Rotation::from_euler_zyz(phi, 0.0, 0.0, l_max, true).unwrap(),
        Rotation::from_euler_zyz(0.0, 0.0, phi, l_max, true).unwrap(),
    ] {
        let got = rot.apply(&c, 1, T1).unwrap();
        for l in 0..=l_max as i64 {
            let i = |m: i64| (l * (l + 1) + m) as usize;
            assert_eq!(got[i(0)], c[i(0)]);
            for m in 1..=l {
                let (s, co) = (m as f64 * phi).sin_cos();
                let want_p = c[i(m)] * co - c[i(-m)] * s;
                let want_n = c[i(m)] * s + c[i(-m)] * co;
                assert!((got[i(m)] - want_p).abs() < 1e-15 && (got[i(-m)] - want_n).abs() < 1e-15);
            }
        }
    }
}

#[test]
fn zonal_fast_path_matches_full_rotation() {
    let l_max = 16;
    let zonal = coeffs(l_max / 4, 1, 9); // reuse the generator, take l_max+1 values
    let zonal: Vec<f64> = zonal.into_iter().take(l_max + 1).collect();
    let mut full = vec![0.0; (l_max + 1) * (l_max + 1)];
    for l in 0..=l_max {
        full[l * (l + 1)] = zonal[l];
    }
    let rot = Rotation::from_euler_zyz(0.5, 1.2, 2.0, l_max, true).unwrap();
    let a = rot.apply(&full, 1, T1).unwrap();
    let b = rot.apply_zonal(&zonal, 1).unwrap();
    assert!(max_abs_diff(&a, &b) < 1e-14);
}

#[test]
fn phase_conventions_are_conjugate() {
    let l_max = 7;
    let c = coeffs(l_max, 1, 4);
    let flip = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(i, x)| {
                let (_, m) = ylm_core::lm(i);
                if m.abs() % 2 == 1 { -x } else { *x }
            })
            .collect()
    };
    let cs = Rotation::from_euler_zyz(0.1, 0.8, 2.0, l_max, true).unwrap();
    let nocs = Rotation::from_euler_zyz(0.1, 0.8, 2.0, l_max, false).unwrap();
    let a = nocs.apply(&c, 1, T1).unwrap();
    let b = flip(&cs.apply(&flip(&c), 1, T1).unwrap());
    assert!(max_abs_diff(&a, &b) < 1e-15);
}

#[test]
fn results_do_not_depend_on_threads() {
    let l_max = 120;
    let rot = Rotation::from_euler_zyz(0.3, 1.0, 0.2, l_max, true).unwrap();
    let c = coeffs(l_max, 3, 8);
    let a = rot.apply(&c, 3, T1).unwrap();
    let b = rot.apply(&c, 3, Threads::Count(2)).unwrap();
    let d = rot.apply(&c, 3, Threads::Count(7)).unwrap();
    assert_eq!(a, b);
    assert_eq!(a, d);
    // and a channel alone rotates to the same bits as inside a 3-channel array
    let one: Vec<f64> = c.iter().skip(1).step_by(3).copied().collect();
    let alone = rot.apply(&one, 1, T1).unwrap();
    let inside: Vec<f64> = a.iter().skip(1).step_by(3).copied().collect();
    assert_eq!(alone, inside);
}

#[test]
fn bad_input_is_a_clear_error() {
    let skew = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let e = Rotation::from_matrix(skew, 2, true).unwrap_err().to_string();
    assert!(e.contains("orthogonal"), "{e}");
    let mirror = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
    let e = Rotation::from_matrix(mirror, 2, true).unwrap_err().to_string();
    assert!(e.contains("det"), "{e}");
    let e = Rotation::from_quaternion([0.0; 4], 2, true).unwrap_err().to_string();
    assert!(e.contains("zero quaternion"), "{e}");
    assert!(Rotation::from_euler_zyz(f64::NAN, 0.0, 0.0, 2, true).is_err());
    let a = Rotation::from_euler_zyz(0.1, 0.2, 0.3, 2, true).unwrap();
    let b = Rotation::from_euler_zyz(0.1, 0.2, 0.3, 3, true).unwrap();
    let e = a.compose(&b).unwrap_err().to_string();
    assert!(e.contains("l_max = 2") && e.contains("l_max = 3"), "{e}");
    let e = a.apply(&[0.0; 16], 1, T1).unwrap_err().to_string();
    assert!(e.contains("(9,)"), "{e}");
}

#[test]
fn stored_and_on_the_fly_plans_agree() {
    use ylm_core::rotation::Storage;
    let l_max = 40;
    let c = coeffs(l_max, 3, 12);
    for cs in [true, false] {
        let a = Rotation::from_euler_zyz_with(0.7, 2.4, -0.3, l_max, cs, Storage::Stored).unwrap();
        let b = Rotation::from_euler_zyz_with(0.7, 2.4, -0.3, l_max, cs, Storage::OnTheFly).unwrap();
        assert!(a.is_stored() && !b.is_stored());
        let err = max_abs_diff(&a.apply(&c, 3, T1).unwrap(), &b.apply(&c, 3, T1).unwrap());
        assert!(err < 1e-13, "cs={cs}: {err:e}");
        // and the band matrices of both are the same orthogonal matrix
        assert!(max_abs_diff(&a.band_matrix(17).unwrap(), &b.band_matrix(17).unwrap()) < 1e-14);
        assert!(max_abs_diff(&a.inverse().apply(&a.apply(&c, 3, T1).unwrap(), 3, T1).unwrap(), &c) < 1e-13);
        assert!(max_abs_diff(&b.inverse().apply(&b.apply(&c, 3, T1).unwrap(), 3, T1).unwrap(), &c) < 1e-13);
    }
}

/// Band l of Z(α)·Y(β)·Z(γ) as a dense matrix, from Wigner d by Risbo's recurrence and the
/// block formulas of the module docs: an oracle for the J route (another recurrence, another
/// factorisation, no fixed 90° turns).
fn dense_band_from_risbo(l: usize, a: f64, b: f64, g: f64, cs: bool) -> Vec<f64> {
    use ylm_core::rotation::WignerD;
    let n = 2 * l + 1;
    let mut d = WignerD::new(b, l);
    for _ in 0..=l {
        d.advance();
    }
    let li = l as i64;
    let idx = |m: i64| (m + li) as usize;
    let r2 = std::f64::consts::SQRT_2;
    let mut y = vec![0.0; n * n];
    for mp in 0..=li {
        for m in 0..=li {
            let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
            let (p, q) = (d.get(mp, m), sign * d.get(mp, -m));
            let c = match (mp, m) {
                (0, 0) => p,
                (_, 0) => r2 * p,
                (0, _) => (p + q) / r2,
                _ => p + q,
            };
            let flip = if !cs && (mp + m) % 2 == 1 { -1.0 } else { 1.0 };
            y[idx(mp) * n + idx(m)] = c * flip;
            if mp > 0 && m > 0 {
                y[idx(-mp) * n + idx(-m)] = (p - q) * flip;
            }
        }
    }
    let z = |phi: f64| {
        let mut zm = vec![0.0; n * n];
        zm[idx(0) * n + idx(0)] = 1.0;
        for m in 1..=li {
            let (s, c) = (m as f64 * phi).sin_cos();
            zm[idx(m) * n + idx(m)] = c;
            zm[idx(m) * n + idx(-m)] = -s;
            zm[idx(-m) * n + idx(m)] = s;
            zm[idx(-m) * n + idx(-m)] = c;
        }
        zm
    };
    let mul = |x: &[f64], w: &[f64]| {
        let mut o = vec![0.0; n * n];
        for i in 0..n {
            for k in 0..n {
                let v = x[i * n + k];
                if v != 0.0 {
                    for j in 0..n {
                        o[i * n + j] += v * w[k * n + j];
                    }
                }
            }
        }
        o
    };
    mul(&mul(&z(a), &y), &z(g))
}

#[test]
fn band_matrices_match_wigner_d_by_risbo() {
    for &cs in &[true, false] {
        for &(a, b, g) in &[(0.3, 1.1, -0.7), (2.5, 2.9, 1.0), (-1.0, 0.05, 0.4), (0.2, -1.3, 0.9)] {
            let rot = Rotation::from_euler_zyz(a, b, g, 40, cs).unwrap();
            for l in 0..=40 {
                let err = max_abs_diff(&rot.band_matrix(l).unwrap(), &dense_band_from_risbo(l, a, b, g, cs));
                assert!(err < 1e-13, "cs={cs} ({a},{b},{g}) l={l}: {err:e}");
            }
        }
    }
    // and at high degree, on the fly (above the table): l = 300 and 1024
    use ylm_core::rotation::Storage;
    for l in [300usize, 1024] {
        let rot = Rotation::from_euler_zyz_with(0.4, 2.2, -1.7, l, true, Storage::OnTheFly).unwrap();
        let err = max_abs_diff(&rot.band_matrix(l).unwrap(), &dense_band_from_risbo(l, 0.4, 2.2, -1.7, true));
        assert!(err < 1e-12, "l={l}: {err:e}");
    }
}

#[test]
fn l2048_stays_orthogonal() {
    // the J recurrence at l = 2048, on the fly: the band keeps the norm of random input
    // and R⁻¹R = I (rounding grows like √l·ε per entry: 1e-12 leaves a wide margin)
    let l_max = 2048;
    let rot = Rotation::from_euler_zyz(0.3, 0.7, -1.1, l_max, true).unwrap();
    let c = coeffs(l_max, 1, 21);
    let r = rot.apply(&c, 1, Threads::All).unwrap();
    let back = rot.inverse().apply(&r, 1, Threads::All).unwrap();
    let err = max_abs_diff(&back, &c);
    assert!(err < 1e-11, "max |R⁻¹Rc − c| = {err:e}");
    for l in [1usize, 1000, 2048] {
        let band = l * l..(l + 1) * (l + 1);
        let n0: f64 = c[band.clone()].iter().map(|v| v * v).sum::<f64>().sqrt();
        let n1: f64 = r[band].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n0 - n1).abs() < 1e-12 * n0, "band {l}: |c| = {n0}, |Rc| = {n1}");
    }
}

#[test]
fn a_stored_table_too_large_is_refused() {
    use ylm_core::rotation::{Storage, J_TABLE_STORED_L_MAX};
    let e = Rotation::from_euler_zyz_with(0.1, 0.2, 0.3, J_TABLE_STORED_L_MAX + 1, true, Storage::Stored).unwrap_err().to_string();
    assert!(e.contains("Storage::Stored"), "{e}");
}
