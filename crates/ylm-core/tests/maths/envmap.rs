//! Environment-map projection against closed forms and across layouts.
//!
//! Oracles: a constant map projects to c₀₀ = √(4π)·value (the weights' total, exact for
//! lat-long and cube texels), and for lat-long (pixel-exact) every other coefficient to zero;
//! a single bright texel gives y_lm(d)·Ω (lat-long: the integral of y_lm over its cell,
//! checked against brute-force Gauss–Legendre sub-sampling by `ShEval`); a map synthesised
//! from known coefficients by `ShEval` at every texel centre projects back with an error
//! that only comes from pixelisation and shrinks with resolution (second order in the
//! texel size for the midpoint rule); the same analytic environment drawn in each layout
//! gives the same coefficients.

use ylm_core::envmap::{project, texels, Layout, NanPolicy};
use ylm_core::{ShEval, Threads};

const T: Threads = Threads::Count(2);

fn coeffs(l_max: usize, seed: u64) -> Vec<f64> {
    crate::common::coeffs(l_max, 1, seed)
}

/// Draw Σ c y at every texel centre of a layout (one channel).
fn draw(layout: Layout, w: usize, h: usize, c: &[f64], l_max: usize) -> Vec<f32> {
    let (dirs, _) = texels(layout, w, h).unwrap();
    let n = c.len();
    let e = ShEval::<f64>::new(l_max, true, false).unwrap();
    let mut y = vec![0.0; dirs.len() / 3 * n];
    e.eval_xyz_into(&dirs, &mut y, None, T).unwrap();
    y.chunks_exact(n).map(|r| r.iter().zip(c).map(|(a, b)| a * b).sum::<f64>() as f32).collect()
}

fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

const LAYOUTS: [(Layout, usize, usize); 7] = [
    (Layout::LatLong, 128, 64),
    (Layout::Angular, 96, 96),
    (Layout::VerticalCross, 96, 128),
    (Layout::HorizontalCross, 128, 96),
    (Layout::HorizontalStrip, 192, 32),
    (Layout::VerticalStrip, 32, 192),
    (Layout::MirrorBall, 96, 96),
];

#[test]
fn constant_map_projects_to_c00() {
    // c₀₀ is exact (the solid angles total 4π); the others are the midpoint rule's O(h²)
    // error of ∫ y_lm over each texel (pixel-exact integration is a later step) and shrink
    // about 4× when the resolution doubles
    for (layout, w, h) in LAYOUTS {
        let rest = |s: usize| {
            let px = vec![2.5f32; w * h * 3 * s * s];
            let c = project(&px, w * s, h * s, 3, layout, 4, true, NanPolicy::Error, T).unwrap();
            let want = 2.5 * (4.0 * std::f64::consts::PI).sqrt();
            // angular: the Jacobian's quadrature; mirror ball: closed-form disc areas
            // summed over ~10⁵ texels (relative 1e-12)
            let tol = match layout {
                Layout::Angular => 1e-6,
                Layout::MirrorBall => 1e-11,
                _ => 1e-12,
            };
            for ch in 0..3 {
                assert!((c[ch] - want).abs() < tol, "{layout:?}: c00 = {} vs {want}", c[ch]);
            }
            c[3..].iter().fold(0.0f64, |m, v| m.max(v.abs()))
        };
        let (r1, r2) = (rest(1), rest(2));
        if layout == Layout::LatLong {
            // pixel-exact: the cells tile the sphere, so l > 0 vanishes to rounding
            assert!(r1 < 1e-13 && r2 < 1e-13, "{layout:?}: other coefficients {r1:e}, {r2:e}");
        } else if layout == Layout::MirrorBall {
            // O(h^{3/2}) from the rim ring (see band_limited_maps_project_back_and_converge)
            assert!(r1 < 2e-2 && r2 < r1 / 2.5, "{layout:?}: other coefficients {r1:e} → {r2:e}");
        } else {
            assert!(r1 < 1e-2 && r2 < r1 / 3.0, "{layout:?}: other coefficients {r1:e} → {r2:e}");
        }
    }
    // lat-long at widths that do and do not fold (W % 4), odd sizes, and high degree
    for (w, h, l_max) in [(63usize, 32usize, 9usize), (30, 17, 12), (8, 4, 3), (1, 1, 2), (256, 128, 64)] {
        let px = vec![2.5f32; w * h];
        let c = project(&px, w, h, 1, Layout::LatLong, l_max, true, NanPolicy::Error, T).unwrap();
        let want = 2.5 * (4.0 * std::f64::consts::PI).sqrt();
        assert!((c[0] - want).abs() < 1e-13, "{w}x{h}: c00 = {}", c[0]);
        let rest = c[1..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(rest < 1e-13, "{w}x{h} l_max {l_max}: max |c_l>0| = {rest:e}");
    }
}

/// The exact projection of a piecewise-constant lat-long map by brute force: every cell
/// sub-sampled by a k×k Gauss–Legendre product rule in (θ, φ) (weights sin θ dθ dφ), y_lm by
/// `ShEval` at each node; the rule converges like x^{2k}/(2k)!, x = (l_max+1)·h/2 (k = 12
/// leaves it below 1e-15 on the cells used here).
fn latlong_by_subsampling(px: &[f32], w: usize, h: usize, l_max: usize, k: usize) -> Vec<f64> {
    use std::f64::consts::PI;
    let (x, wx) = ylm_core::quadrature::gauss_legendre(k);
    let n = (l_max + 1) * (l_max + 1);
    let e = ShEval::<f64>::new(l_max, true, false).unwrap();
    let (dt, dp) = (PI / h as f64, 2.0 * PI / w as f64);
    let mut out = vec![0.0; n];
    let mut y = vec![0.0; n];
    for r in 0..h {
        for j in 0..w {
            let v = px[r * w + j] as f64;
            if v == 0.0 {
                continue;
            }
            for a in 0..k {
                let t = (r as f64 + 0.5 + 0.5 * x[a]) * dt;
                for b in 0..k {
                    let p = (j as f64 + 0.5 + 0.5 * x[b]) * dp;
                    let d = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
                    e.eval_xyz_into(&d, &mut y, None, Threads::Count(1)).unwrap();
                    let wt = v * 0.25 * dt * dp * wx[a] * wx[b] * t.sin();
                    for i in 0..n {
                        out[i] += wt * y[i];
                    }
                }
            }
        }
    }
    out
}

#[test]
fn latlong_is_pixel_exact() {
    for (w, h) in [(24usize, 12usize), (21, 10), (30, 16)] {
        let l_max = 7;
        let px: Vec<f32> = (0..w * h).map(|i| ((i * 37 % 101) as f32) / 10.0 - 2.0).collect();
        let got = project(&px, w, h, 1, Layout::LatLong, l_max, true, NanPolicy::Error, T).unwrap();
        let want = latlong_by_subsampling(&px, w, h, l_max, 12);
        let err = max_abs(&got, &want);
        assert!(err < 1e-12, "{w}x{h}: {err:e}");
        // the same bits for any thread count
        let one = project(&px, w, h, 1, Layout::LatLong, l_max, true, NanPolicy::Error, Threads::Count(1)).unwrap();
        assert_eq!(one, got);
        // and without the Condon–Shortley phase only odd m change sign
        let nocs = project(&px, w, h, 1, Layout::LatLong, l_max, false, NanPolicy::Error, T).unwrap();
        for l in 0..=l_max as i64 {
            for m in -l..=l {
                let i = (l * (l + 1) + m) as usize;
                let s = if m.abs() % 2 == 1 { -1.0 } else { 1.0 };
                assert!((nocs[i] - s * got[i]).abs() < 1e-15, "l={l} m={m}");
            }
        }
    }
}

#[test]
fn a_single_bright_texel_gives_y_times_solid_angle() {
    for (layout, w, h) in LAYOUTS {
        let (dirs, wt) = texels(layout, w, h).unwrap();
        let i = (0..w * h).filter(|&i| wt[i] > 0.0).nth(w * h / 3).unwrap();
        let mut px = vec![0.0f32; w * h];
        px[i] = 1000.0;
        let c = project(&px, w, h, 1, layout, 3, true, NanPolicy::Error, T).unwrap();
        let e = ShEval::<f64>::new(3, true, false).unwrap();
        let mut y = vec![0.0; 16];
        e.eval_xyz_into(&dirs[3 * i..3 * i + 3], &mut y, None, T).unwrap();
        let want: Vec<f64> = y.iter().map(|v| v * 1000.0 * wt[i]).collect();
        if layout == Layout::LatLong {
            // the integral over the cell: exactly the brute-force sub-sampled one, and
            // y(d)·Ω up to the cell's O(h²) variation of y
            let exact = latlong_by_subsampling(&px, w, h, 3, 4);
            assert!(max_abs(&c, &exact) < 1e-12 * 1000.0, "{layout:?}: vs sub-sampling");
            assert!(max_abs(&c, &want) < 1e-3 * 1000.0 * wt[i], "{layout:?}: vs y·Ω");
        } else {
            assert!(max_abs(&c, &want) < 1e-12 * 1000.0, "{layout:?}");
        }
    }
}

#[test]
fn band_limited_maps_project_back_and_converge() {
    let l_max = 6;
    let c = coeffs(l_max, 3);
    for (layout, w, h) in LAYOUTS {
        let err = |scale: usize| {
            let px = draw(layout, w * scale, h * scale, &c, l_max);
            let got = project(&px, w * scale, h * scale, 1, layout, l_max, true, NanPolicy::Error, T).unwrap();
            max_abs(&got, &c)
        };
        let (e1, e2) = (err(1), err(2));
        if layout == Layout::MirrorBall {
            // the rim ring r > 1 − h holds solid angle ≈ 8πh over a θ band of width
            // ≈ 2√(2h): the midpoint error there is O(h^{3/2}) (2.8× per doubling)
            assert!(e2 < 2e-2 && e2 < e1 / 2.5, "{layout:?}: {e1:e} → {e2:e}");
            continue;
        }
        assert!(e2 < 2e-3, "{layout:?}: error {e2:e} at double resolution");
        // the f32 pixels floor the error near 1e-6; above that the midpoint rule is O(h²)
        assert!(e2 < e1 / 3.0 || e2 < 5e-6, "{layout:?}: {e1:e} → {e2:e} does not converge");
    }
}

#[test]
fn every_layout_agrees_on_an_analytic_environment() {
    // a smooth sky: a broad lobe towards (0.3, 0.5, 0.8) plus a constant
    let sky = |d: &[f64]| -> f32 { (1.0 + 3.0 * (2.0 * (0.3 * d[0] + 0.5 * d[1] + 0.81 * d[2]) - 2.0).exp()) as f32 };
    let mut results = Vec::new();
    for (layout, w, h) in LAYOUTS {
        let (w, h) = (2 * w, 2 * h);
        let (dirs, _) = texels(layout, w, h).unwrap();
        let px: Vec<f32> = dirs.chunks_exact(3).map(sky).collect();
        results.push((layout, project(&px, w, h, 1, layout, 4, true, NanPolicy::Error, T).unwrap()));
    }
    for (layout, c) in &results[1..] {
        let d = max_abs(c, &results[0].1);
        assert!(d < 2e-3, "{layout:?} vs lat-long: {d:e}");
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let e = project(&[0.0; 10], 4, 2, 1, Layout::LatLong, 2, true, NanPolicy::Error, T).unwrap_err().to_string();
    assert!(e.contains("8 values"), "{e}");
    let mut px = vec![1.0f32; 8];
    px[5] = f32::NAN;
    let e = project(&px, 4, 2, 1, Layout::LatLong, 2, true, NanPolicy::Error, T).unwrap_err().to_string();
    assert!(e.contains("row 5"), "{e}");
    assert!(project(&px, 4, 2, 1, Layout::LatLong, 2, true, NanPolicy::Zero, T).is_ok());
    let e = project(&[0.0; 12], 4, 3, 1, Layout::Angular, 2, true, NanPolicy::Error, T).unwrap_err().to_string();
    assert!(e.contains("square"), "{e}");
}

#[test]
fn a_sky_and_ground_map_projects_to_the_hemisphere_light() {
    // rows meet the equator when H is even, so the pixel-exact projection of a lat-long
    // step is the closed-form hemisphere light of `lights` (an independent formula: the cap
    // integral of Legendre polynomials), to rounding
    let (w, h, l_max) = (40usize, 20usize, 12usize);
    let px: Vec<f32> = (0..w * h).map(|i| if i / w < h / 2 { 3.0 } else { 0.5 }).collect();
    let got = project(&px, w, h, 1, Layout::LatLong, l_max, true, NanPolicy::Error, T).unwrap();
    let want = ylm_core::lights::hemisphere([0.0, 0.0, 1.0], 3.0, 0.5, l_max, true).unwrap();
    assert!(max_abs(&got, &want) < 1e-13, "{:e}", max_abs(&got, &want));
    // the report's errors: ‖f‖² = 2π(3² + 0.5²) exactly, and the truncation error at every
    // degree is √(1 − Σ_{l ≤ L'} E_l / ‖f‖²) with E_l of the closed form
    use ylm_core::envmap::report::{image_energy, report};
    let e = image_energy(&px, w, h, 1, Layout::LatLong).unwrap();
    let f2 = 2.0 * std::f64::consts::PI * (9.0 + 0.25);
    assert!((e[0] - f2).abs() < 1e-12 * f2);
    let r = report(&got, &got, &e, l_max, true).unwrap();
    let mut acc = 0.0;
    for l in 0..=l_max {
        acc += (l * l..(l + 1) * (l + 1)).map(|i| want[i] * want[i]).sum::<f64>();
        assert!((r.band_energy[l] - (l * l..(l + 1) * (l + 1)).map(|i| want[i] * want[i]).sum::<f64>()).abs() < 1e-12);
        let rel = ((f2 - acc) / f2).max(0.0).sqrt();
        assert!((r.relative_error[l] - rel).abs() < 1e-9, "l={l}: {} vs {rel}", r.relative_error[l]);
    }
    // a step rings: the reconstruction overshoots both levels and goes below 0.5, and its
    // irradiance (smooth) stays within [0.5π, 3π]
    assert!(r.radiance.max[0] > 3.0 && r.radiance.min[0] < 0.5);
    assert!(r.irradiance.min[0] > 0.5 * std::f64::consts::PI * 0.99 && r.irradiance.max[0] < 3.0 * std::f64::consts::PI * 1.01);
}

#[test]
fn report_flags_the_negative_lobes_of_a_bright_texel() {
    use ylm_core::envmap::report::{image_energy, report};
    let (w, h, l_max) = (64usize, 32usize, 6usize);
    let mut px = vec![0.0f32; w * h];
    px[5 * w + 9] = 1e4;
    let c = project(&px, w, h, 1, Layout::LatLong, l_max, true, NanPolicy::Error, T).unwrap();
    let e = image_energy(&px, w, h, 1, Layout::LatLong).unwrap();
    let r = report(&c, &c, &e, l_max, true).unwrap();
    assert!(r.radiance.has_negative_lobes() && r.radiance.negative_area[0] > 0.1);
    // almost all of a delta's energy lies above any low degree: the error stays near 1
    assert!(r.relative_error[l_max] > 0.9 && r.relative_error[l_max] <= r.relative_error[0]);
    // a deringing window removes the irradiance's negative lobes
    let mut irr = c.clone();
    ylm_core::convolution::ZonalKernel::clamped_cosine(l_max).apply(&mut irr, l_max, 1).unwrap();
    let lambda = ylm_core::window::deringing_lambda(&irr, l_max, 1, true).unwrap();
    let mut g = c.clone();
    ylm_core::window::Window::Sloan(lambda).apply(&mut g, l_max, 1).unwrap();
    let rw = report(&c, &g, &e, l_max, true).unwrap();
    assert!(!rw.irradiance.has_negative_lobes(), "{:?}", rw.irradiance);
    assert!(report(&c, &g[1..], &e, l_max, true).is_err());
}
