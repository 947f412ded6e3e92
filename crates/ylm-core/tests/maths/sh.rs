//! Tests of real SH evaluation against oracles: closed forms, quadrature orthonormality,
//! the addition theorem, finite differences, the scaled recurrence, and thread invariance.

use proptest::prelude::*;
use std::f64::consts::PI;
use crate::tolerance::*;
use ylm_core::legendre::plm_column;
use ylm_core::quadrature::gauss_legendre;
use ylm_core::{count, index, CoreError, ShEval, Threads};

/// Deterministic pseudo-random unit vectors (splitmix64), including both poles.
fn directions(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut v = vec![0.0, 0.0, 1.0, 0.0, 0.0, -1.0];
    while v.len() < 3 * n {
        let z = 2.0 * next() - 1.0;
        let phi = 2.0 * PI * next();
        let r = (1.0 - z * z).sqrt();
        v.extend([r * phi.cos(), r * phi.sin(), z]);
    }
    v.truncate(3 * n);
    v
}

/// The real SH of degree l <= 4 without the Condon–Shortley phase, from the standard table
/// (e.g. Wikipedia, "Table of spherical harmonics", real harmonics), index i = l(l+1)+m.
fn closed_form(x: f64, y: f64, z: f64) -> [f64; 25] {
    let s = |v: f64| v.sqrt();
    [
        0.5 * s(1.0 / PI),
        s(3.0 / (4.0 * PI)) * y,
        s(3.0 / (4.0 * PI)) * z,
        s(3.0 / (4.0 * PI)) * x,
        0.5 * s(15.0 / PI) * x * y,
        0.5 * s(15.0 / PI) * y * z,
        0.25 * s(5.0 / PI) * (3.0 * z * z - 1.0),
        0.5 * s(15.0 / PI) * x * z,
        0.25 * s(15.0 / PI) * (x * x - y * y),
        0.25 * s(35.0 / (2.0 * PI)) * y * (3.0 * x * x - y * y),
        0.5 * s(105.0 / PI) * x * y * z,
        0.25 * s(21.0 / (2.0 * PI)) * y * (5.0 * z * z - 1.0),
        0.25 * s(7.0 / PI) * (5.0 * z * z * z - 3.0 * z),
        0.25 * s(21.0 / (2.0 * PI)) * x * (5.0 * z * z - 1.0),
        0.25 * s(105.0 / PI) * (x * x - y * y) * z,
        0.25 * s(35.0 / (2.0 * PI)) * x * (x * x - 3.0 * y * y),
        0.75 * s(35.0 / PI) * x * y * (x * x - y * y),
        0.75 * s(35.0 / (2.0 * PI)) * y * (3.0 * x * x - y * y) * z,
        0.75 * s(5.0 / PI) * x * y * (7.0 * z * z - 1.0),
        0.75 * s(5.0 / (2.0 * PI)) * y * z * (7.0 * z * z - 3.0),
        3.0 / 16.0 * s(1.0 / PI) * (35.0 * z.powi(4) - 30.0 * z * z + 3.0),
        0.75 * s(5.0 / (2.0 * PI)) * x * z * (7.0 * z * z - 3.0),
        0.375 * s(5.0 / PI) * (x * x - y * y) * (7.0 * z * z - 1.0),
        0.75 * s(35.0 / (2.0 * PI)) * x * (x * x - 3.0 * y * y) * z,
        3.0 / 16.0
            * s(35.0 / PI)
            * (x * x * (x * x - 3.0 * y * y) - y * y * (3.0 * x * x - y * y)),
    ]
}

fn eval(xyz: &[f64], l_max: usize, cs: bool) -> Vec<f64> {
    ylm_core::eval_xyz(xyz, l_max, cs, Threads::Count(1)).unwrap()
}

#[test]
fn closed_forms_both_phases() {
    let d = directions(200, 1);
    for cs in [false, true] {
        let y = eval(&d, 4, cs);
        for (p, row) in d.chunks(3).zip(y.chunks(25)) {
            let want = closed_form(p[0], p[1], p[2]);
            for i in 0..25 {
                let (_, m) = ylm_core::lm(i);
                let sign = if cs && m % 2 != 0 { -1.0 } else { 1.0 };
                let err = (row[i] - sign * want[i]).abs();
                assert!(err < F64_CLOSED_FORM, "cs={cs} i={i} at {p:?}: {} vs {}", row[i], sign * want[i]);
            }
        }
    }
}

#[test]
fn non_unit_vectors_are_normalised() {
    let d = directions(50, 2);
    let scaled: Vec<f64> = d.chunks(3).flat_map(|p| [p[0] * 7.5, p[1] * 7.5, p[2] * 7.5]).collect();
    let tiny: Vec<f64> = d.iter().map(|v| v * 1e-300).collect();
    let (a, b, c) = (eval(&d, 6, true), eval(&scaled, 6, true), eval(&tiny, 6, true));
    for i in 0..a.len() {
        assert!((a[i] - b[i]).abs() < 1e-14 && (a[i] - c[i]).abs() < 1e-14);
    }
}

/// Full Gram matrix of the basis under a product rule exact for degree 2 l_max:
/// Gauss–Legendre in cos θ (l_max+1 nodes) times 2 l_max + 1 uniform φ.
#[test]
fn orthonormal_full_basis_l16() {
    let l_max = 16;
    let n = count(l_max);
    let (x, w) = gauss_legendre(l_max + 1);
    let nphi = 2 * l_max + 1;
    let mut dirs = Vec::new();
    let mut wts = Vec::new();
    for (xi, wi) in x.iter().zip(&w) {
        for k in 0..nphi {
            let phi = 2.0 * PI * k as f64 / nphi as f64;
            let r = (1.0 - xi * xi).sqrt();
            dirs.extend([r * phi.cos(), r * phi.sin(), *xi]);
            wts.push(wi * 2.0 * PI / nphi as f64);
        }
    }
    for cs in [true, false] {
        let y = eval(&dirs, l_max, cs);
        let mut worst = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let g: f64 = y.chunks(n).zip(&wts).map(|(r, w)| w * r[i] * r[j]).sum();
                let e = if i == j { 1.0 } else { 0.0 };
                worst = worst.max((g - e).abs());
            }
        }
        assert!(worst < F64_GRAM, "max |G - I| = {worst:e}");
    }
}

/// Orthonormality of the Legendre factor at high degree: for fixed m,
/// 2π ∫ P̄_l^m P̄_l'^m dz = δ_ll' (times 2 for m > 0 with the φ factor ∫cos² = π).
fn legendre_gram(l_max: usize, m: usize) -> f64 {
    let (x, w) = gauss_legendre(l_max + 1);
    let theta: Vec<f64> = x.iter().map(|v| v.acos()).collect();
    let p = plm_column(m, l_max, &theta);
    let width = l_max + 1 - m;
    let mut worst = 0.0f64;
    for a in 0..width {
        for b in a..width {
            let g: f64 = (0..x.len()).map(|k| w[k] * p[k * width + a] * p[k * width + b]).sum::<f64>() * 2.0 * PI;
            let e = if a == b { 1.0 } else { 0.0 };
            worst = worst.max((g - e).abs());
        }
    }
    worst
}

#[test]
fn orthonormal_legendre_factor_l512() {
    let l_max = 512;
    for m in [0, 1, l_max / 2, l_max - 1, l_max] {
        let e = legendre_gram(l_max, m);
        assert!(e < F64_GRAM, "m={m}: max |G - I| = {e:e}");
    }
}

/// The scaled recurrence (plm_column) against the unscaled Cartesian path at φ = 0:
/// y_l^m(θ, 0) = σ_m P̄_l^m(cos θ) — the fast path against the generic path.
#[test]
fn cartesian_path_matches_scaled_path() {
    for l_max in [10usize, 100, 700] {
        let thetas: Vec<f64> = (0..25).map(|k| 0.01 + k as f64 * (PI - 0.02) / 24.0).collect();
        let dirs: Vec<f64> = thetas.iter().flat_map(|t| [t.sin(), 0.0, t.cos()]).collect();
        let y = eval(&dirs, l_max, false);
        let n = count(l_max);
        for m in [0usize, 1, l_max / 3, l_max] {
            let p = plm_column(m, l_max, &thetas);
            let width = l_max + 1 - m;
            let sg = if m == 0 { 1.0 } else { 2f64.sqrt() };
            for k in 0..thetas.len() {
                for l in m..=l_max {
                    let a = y[k * n + index(l as i64, m as i64).unwrap()];
                    let b = sg * p[k * width + l - m];
                    // Both recurrences round differently; near the poles the rounding grows
                    // as O(l² eps) (the three-term recurrence's second solution).
                    let tol = 1e-13 + 4.0 * f64::EPSILON * (l * l) as f64;
                    assert!((a - b).abs() < tol, "l_max={l_max} l={l} m={m} θ={}: {a} vs {b}", thetas[k]);
                }
            }
        }
    }
}

/// Above f64's native range the plan switches to the scaled kernel; both kernels must
/// agree where both apply (at l_max = 1100, compare the l <= 1024 block).
#[test]
fn scaled_engine_matches_native_engine() {
    let d = directions(6, 9);
    let lo = 1024;
    let hi = 1100;
    let a = eval(&d, lo, true);
    let b = eval(&d, hi, true);
    let (na, nb) = (count(lo), count(hi));
    for k in 0..6 {
        for i in 0..na {
            let (x, y) = (a[k * na + i], b[k * nb + i]);
            assert!((x - y).abs() < 1e-11, "point {k} i={i}: {x} vs {y}");
        }
    }
    // gradients agree as well
    let pa = ShEval::<f64>::new(lo, true, true).unwrap();
    let pb = ShEval::<f64>::new(hi, true, true).unwrap();
    let d1 = &d[6..9];
    let (mut va, mut ga) = (vec![0.0; na], vec![0.0; 3 * na]);
    let (mut vb, mut gb) = (vec![0.0; nb], vec![0.0; 3 * nb]);
    pa.eval_xyz_into(d1, &mut va, Some(&mut ga), Threads::Count(1)).unwrap();
    pb.eval_xyz_into(d1, &mut vb, Some(&mut gb), Threads::Count(1)).unwrap();
    for c in 0..3 {
        for i in 0..na {
            let (x, y) = (ga[c * na + i], gb[c * nb + i]);
            assert!((x - y).abs() < 1e-8 * (1.0 + x.abs()), "grad c={c} i={i}: {x} vs {y}");
        }
    }
}

#[test]
fn poles_are_exact() {
    for l_max in [8usize, 1030] {
        let y = eval(&[0.0, 0.0, 2.0, 0.0, 0.0, -3.0], l_max, true);
        let n = count(l_max);
        for (k, sign) in [(0usize, 1.0f64), (1, -1.0)] {
            for l in 0..=l_max {
                for m in -(l as i64)..=(l as i64) {
                    let v = y[k * n + index(l as i64, m).unwrap()];
                    let want = if m == 0 {
                        sign.powi(l as i32) * ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
                    } else {
                        0.0
                    };
                    assert_eq!(v, want, "l={l} m={m} pole {k}");
                }
            }
        }
    }
}

fn grad_check(l_max: usize, d: &[f64]) {
    let n = count(l_max);
    let plan = ShEval::<f64>::new(l_max, true, true).unwrap();
    let np = d.len() / 3;
    let mut v = vec![0.0; np * n];
    let mut g = vec![0.0; np * 3 * n];
    plan.eval_xyz_into(d, &mut v, Some(&mut g), Threads::Count(1)).unwrap();
    let h = FD_STEP;
    for k in 0..np {
        // evaluate at a non-unit radius too: the gradient of y(r/|r|) scales as 1/|r|
        let p = [d[3 * k], d[3 * k + 1], d[3 * k + 2]];
        for c in 0..3 {
            let mut pp = p;
            let mut pm = p;
            pp[c] += h;
            pm[c] -= h;
            let yp = eval(&pp, l_max, true);
            let ym = eval(&pm, l_max, true);
            for i in 0..n {
                let fd = (yp[i] - ym[i]) / (2.0 * h);
                let an = g[k * 3 * n + c * n + i];
                assert!(
                    (fd - an).abs() < fd_tol(l_max) * (1.0 + an.abs()) * 50.0,
                    "l_max={l_max} point {k} comp {c} i={i}: fd {fd} vs {an}"
                );
            }
        }
    }
}

#[test]
fn gradients_match_finite_differences() {
    let mut d = directions(20, 3);
    // a non-unit point, a near-pole point, and exactly the poles (first two rows)
    d.extend([0.3, -1.2, 0.7, 1e-7, 2e-7, 1.0]);
    grad_check(12, &d);
    grad_check(40, &d[..24]);
    // the scaled kernel
    grad_check(1030, &d[6..12]);
}

#[test]
fn threads_give_identical_bits() {
    let d = directions(1001, 4);
    for l_max in [3usize, 20] {
        let plan = ShEval::<f64>::new(l_max, true, true).unwrap();
        let n = plan.n();
        let mut out = Vec::new();
        for t in [1usize, 2, 3] {
            let mut v = vec![0.0; 1001 * n];
            let mut g = vec![0.0; 1001 * 3 * n];
            plan.eval_xyz_into(&d, &mut v, Some(&mut g), Threads::Count(t)).unwrap();
            out.push((v, g));
        }
        for o in &out[1..] {
            assert!(o.0.iter().zip(&out[0].0).all(|(a, b)| a.to_bits() == b.to_bits()));
            assert!(o.1.iter().zip(&out[0].1).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}

#[test]
fn f32_matches_f64() {
    let d = directions(300, 5);
    let d32: Vec<f32> = d.iter().map(|v| *v as f32).collect();
    // compare at the f32-rounded directions so that only evaluation error is measured
    let d64: Vec<f64> = d32.iter().map(|v| *v as f64).collect();
    for l_max in [4usize, 8, 16, 17, 64, 256] {
        let a = ylm_core::eval_xyz(&d32, l_max, true, Threads::Count(2)).unwrap();
        let b = ylm_core::eval_xyz(&d64, l_max, true, Threads::Count(2)).unwrap();
        let mut worst = 0.0f64;
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            let l = ylm_core::lm(i % count(l_max)).0 as f64;
            let scale = ((2.0 * l + 1.0) / (4.0 * PI)).sqrt();
            worst = worst.max((*x as f64 - y).abs() / scale);
        }
        assert!(worst < F32_VS_F64, "l_max={l_max}: worst {worst:e}");
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let plan = ShEval::<f64>::new(2, true, false).unwrap();
    let mut out = vec![0.0; 18];
    let e = plan.eval_xyz_into(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &mut out, None, Threads::All);
    assert_eq!(e, Err(CoreError::ZeroDirection { row: 1 }));
    let e = plan.eval_xyz_into(&[f64::NAN, 0.0, 0.0, 1.0, 0.0, 0.0], &mut out, None, Threads::All);
    assert_eq!(e, Err(CoreError::NonFinite { what: "direction", row: 0 }));
    let e = plan.eval_xyz_into(&[1.0, 0.0], &mut out, None, Threads::All);
    assert!(matches!(e, Err(CoreError::ShapeMismatch { .. })));
    let e = plan.eval_xyz_into(&[1.0, 0.0, 0.0], &mut out, None, Threads::All);
    assert!(matches!(e, Err(CoreError::ShapeMismatch { .. })));
    let mut g = vec![0.0; 27];
    let e = plan.eval_xyz_into(&[1.0, 0.0, 0.0], &mut out[..9], Some(&mut g), Threads::All);
    assert!(matches!(e, Err(CoreError::InvalidArgument { .. })));
    assert!(matches!(ShEval::<f64>::new(1_000_000, true, false), Err(CoreError::LMaxOutOfRange { .. })));
    // N = 0 is valid
    let mut empty: Vec<f64> = vec![];
    plan.eval_xyz_into(&[], &mut empty, None, Threads::All).unwrap();
}

#[test]
fn angles_match_cartesian() {
    let plan = ShEval::<f64>::new(9, true, false).unwrap();
    let theta = [0.0, 0.3, 1.2, PI / 2.0, 2.9, PI];
    let phi = [0.0, 2.0 * PI, -0.4, 1.0, 6.0, 3.0];
    let dirs: Vec<f64> = theta
        .iter()
        .zip(&phi)
        .flat_map(|(t, p)| [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()])
        .collect();
    let n = plan.n();
    let mut a = vec![0.0; 6 * n];
    plan.eval_angles_into(&theta, &phi, &mut a, None, Threads::Count(1)).unwrap();
    let b = eval(&dirs, 9, true);
    for i in 0..a.len() {
        assert!((a[i] - b[i]).abs() < 1e-13, "i={i}: {} vs {}", a[i], b[i]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Unsöld's addition theorem: Σ_m y_lm(r)^2 = (2l+1)/4π for every unit r and l.
    #[test]
    fn addition_theorem(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0, l_max in 0usize..200) {
        prop_assume!(x * x + y * y + z * z > 1e-6);
        let v = eval(&[x, y, z], l_max, true);
        for l in 0..=l_max {
            let s: f64 = v[l * l..(l + 1) * (l + 1)].iter().map(|a| a * a).sum();
            let want = (2 * l + 1) as f64 / (4.0 * PI);
            // Rounding of the three-term recurrence accumulates roughly as l²·ε in the worst
            // direction (seen: 4500 ε at l = 130, which a flat 1e-12 missed by 1 %).
            let tol = (1e-13 + (l * l) as f64 * f64::EPSILON) * want.max(1.0);
            prop_assert!((s - want).abs() < tol, "l={} sum={} want={}", l, s, want);
        }
    }

    /// Rotation about z by α mixes (m, -m) as a 2-D rotation by mα (rotation about z is O(L²)).
    #[test]
    fn z_rotation_mixes_m_pairs(t in 0.0f64..PI, p in 0.0f64..(2.0 * PI), a in -3.0f64..3.0, l_max in 1usize..40) {
        let d0 = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
        let d1 = [t.sin() * (p + a).cos(), t.sin() * (p + a).sin(), t.cos()];
        let (y0, y1) = (eval(&d0, l_max, true), eval(&d1, l_max, true));
        for l in 1..=l_max as i64 {
            for m in 1..=l {
                let (c, s) = ((m as f64 * a).cos(), (m as f64 * a).sin());
                let (ip, im) = (index(l, m).unwrap(), index(l, -m).unwrap());
                let want_p = c * y0[ip] - s * y0[im];
                let want_m = s * y0[ip] + c * y0[im];
                prop_assert!((y1[ip] - want_p).abs() < 1e-11 && (y1[im] - want_m).abs() < 1e-11);
            }
        }
    }
}

/// Every kernel (small, lanes, rows; streamed or not) forms each value by the same
/// operations: values alone, values with gradients, and a large (streamed) call agree bit
/// for bit.
#[test]
fn kernels_agree_bitwise() {
    for l_max in [0usize, 2, 5, 8, 12, 16, 17, 40] {
        let n = count(l_max);
        // enough points that the output exceeds the streaming threshold (16 MiB)
        let np = (17usize << 20) / (8 * n) + 3;
        let d = directions(np, 11);
        let plan = ShEval::<f64>::new(l_max, true, true).unwrap();
        let mut big = vec![0.0; np * n];
        plan.eval_xyz_into(&d, &mut big, None, Threads::Count(2)).unwrap();
        let k = 37.min(np);
        let mut v = vec![0.0; k * n];
        let mut g = vec![0.0; 3 * k * n];
        plan.eval_xyz_into(&d[..3 * k], &mut v, None, Threads::Count(1)).unwrap();
        let mut vg = vec![0.0; k * n];
        plan.eval_xyz_into(&d[..3 * k], &mut vg, Some(&mut g), Threads::Count(1)).unwrap();
        for i in 0..k * n {
            assert_eq!(v[i].to_bits(), vg[i].to_bits(), "l_max={l_max} i={i}: values vs values+grad");
            assert_eq!(v[i].to_bits(), big[i].to_bits(), "l_max={l_max} i={i}: small vs streamed call");
        }
    }
}
