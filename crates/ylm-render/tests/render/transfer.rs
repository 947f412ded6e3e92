//! Transfer against closed forms.

use super::common::{dot, icosphere, max_abs_diff, merge, mesh, plane};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use ylm_core::convolution::{funk_hecke, ZonalKernel};
use ylm_core::{eval_xyz, Threads};
use ylm_io::mesh::Mesh;
use ylm_render::{Albedo, BakeControl, HitCache, HitRecord, Pass, RenderError, TransferKind, TransferOptions, TransferPlan};

/// Rounding of closed forms and exact quadratures of O(1) values.
const EXACT: f64 = 1e-13;

/// $\sqrt{4\pi}$: a constant environment of unit radiance has $L_{00} = \sqrt{4\pi}$, so the
/// exit radiance it produces is $B = \sqrt{4\pi}\,T_{00}$.
fn sqrt_4pi() -> f64 {
    (4.0 * PI).sqrt()
}

fn opts(l_max: usize, n_samples: usize, albedo: f64) -> TransferOptions {
    TransferOptions { l_max, n_samples, albedo: Albedo::Uniform(albedo), ..Default::default() }
}

fn ctl() -> BakeControl<'static> {
    BakeControl { threads: Threads::Count(2), ..Default::default() }
}

/// An orthonormal frame (t1, t2, n) around the unit vector n.
fn frame(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let a = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let c = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let t1 = c(a, n);
    let l = dot(t1, t1).sqrt();
    let t1 = t1.map(|x| x / l);
    (t1, c(n, t1))
}

/// $\frac{\rho}{\pi}\int_{S^2} \max(\mathbf n\cdot\omega, 0)\,y_i(\omega)\,d\omega$ by a product rule
/// on the hemisphere around n: Gauss–Legendre in $t = \cos\theta' \in [0, 1]$ and equal steps
/// in $\phi'$. In those coordinates $t\,y_i(\omega)$ is a polynomial of degree $l+1$ in t and
/// a trigonometric polynomial of degree $l$ in $\phi'$, so the rule is exact.
fn hemisphere_integral(n: [f64; 3], l_max: usize, cs_phase: bool, rho: f64) -> Vec<f64> {
    let (t1, t2) = frame(n);
    let (x, w) = ylm_core::quadrature::gauss_legendre(l_max + 2);
    let n_phi = 2 * l_max + 2;
    let mut dirs = Vec::new();
    let mut wts = Vec::new();
    for (xk, wk) in x.iter().zip(&w) {
        let t = 0.5 * (xk + 1.0); // [-1, 1] -> [0, 1]
        let s = (1.0 - t * t).sqrt();
        for j in 0..n_phi {
            let phi = 2.0 * PI * j as f64 / n_phi as f64;
            let (sp, cp) = phi.sin_cos();
            dirs.extend((0..3).map(|c| s * cp * t1[c] + s * sp * t2[c] + t * n[c]));
            wts.push(0.5 * wk * 2.0 * PI / n_phi as f64 * t);
        }
    }
    let y = eval_xyz(&dirs, l_max, cs_phase, Threads::Count(1)).unwrap();
    let nc = (l_max + 1) * (l_max + 1);
    let mut out = vec![0.0; nc];
    for (s, wt) in wts.iter().enumerate() {
        for i in 0..nc {
            out[i] += wt * y[s * nc + i];
        }
    }
    out.iter().map(|v| rho / PI * v).collect()
}

#[test]
fn unshadowed_is_the_rotated_clamped_cosine() {
    let (l_max, rho) = (6, 0.7);
    for cs_phase in [true, false] {
        let m = mesh(icosphere(1, 1.5, [0.3, -0.2, 0.1]));
        let o = TransferOptions { cs_phase, ..opts(l_max, 16, rho) };
        let plan = TransferPlan::new(&m, &o).unwrap();
        let t = plan.bake(TransferKind::Unshadowed, &ctl()).unwrap();
        let nc = plan.n();
        assert_eq!(t.len(), m.n_vertices() * nc);
        // Addition theorem with the zonal coefficients k_l of max(cos, 0):
        // c_lm = sqrt(4 pi / (2l + 1)) k_l y_lm(n).
        let k = ZonalKernel::clamped_cosine(l_max).zonal_coefficients();
        for (v, n) in m.normals.as_ref().unwrap().iter().enumerate() {
            let y = eval_xyz(n, l_max, cs_phase, Threads::Count(1)).unwrap();
            let row = &t[v * nc..(v + 1) * nc];
            for (l, kl) in k.iter().enumerate() {
                for i in l * l..(l + 1) * (l + 1) {
                    let want = rho / PI * funk_hecke(l) * kl * y[i];
                    assert!((row[i] - want).abs() < EXACT, "v {v} i {i}: {} vs {want}", row[i]);
                }
            }
            // Exact hemisphere quadrature of the defining integral.
            let q = hemisphere_integral(*n, l_max, cs_phase, rho);
            assert!(max_abs_diff(row, &q) < EXACT, "v {v}: quadrature differs by {:e}", max_abs_diff(row, &q));
            // Odd l >= 3 vanish; l = 0 is rho / sqrt(4 pi) (white furnace: B = rho).
            assert!(row[9..16].iter().all(|x| x.abs() < EXACT));
            assert!((row[0] * sqrt_4pi() - rho).abs() < EXACT);
        }
    }
}

/// A fine global grid (not aligned with n) converges only algebraically across the kink of
/// max(n·ω, 0): measured max error 8.2e-8 at 400 x 800 Gauss–Legendre; bound with margin.
const FINE_GRID_ERR: f64 = 3e-7;

#[test]
fn unshadowed_matches_a_fine_numerical_integral() {
    let (l_max, rho) = (4, 1.0);
    let n = {
        let v = [0.3f64, -0.5, 0.8];
        let l = dot(v, v).sqrt();
        v.map(|x| x / l)
    };
    let m = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], Some(vec![n; 3])).unwrap();
    let plan = TransferPlan::new(&m, &opts(l_max, 16, rho)).unwrap();
    let t = plan.bake(TransferKind::Unshadowed, &ctl()).unwrap();
    let g = ylm_core::grid::RingGrid::gauss_legendre(400, 800).unwrap();
    let dirs = g.directions();
    let w = g.sample_weights();
    let y = eval_xyz(&dirs, l_max, true, Threads::Count(2)).unwrap();
    let nc = plan.n();
    let mut q = vec![0.0; nc];
    for (s, ws) in w.iter().enumerate() {
        let h = dot(n, [dirs[3 * s], dirs[3 * s + 1], dirs[3 * s + 2]]).max(0.0);
        for i in 0..nc {
            q[i] += ws * h * y[s * nc + i] / PI;
        }
    }
    let err = max_abs_diff(&t[..nc], &q);
    assert!(err < FINE_GRID_ERR, "{err:e}");
}

/// Shadowed transfer of an unoccluded vertex minus the unshadowed closed form, at l_max 4:
/// the sampling error of N Fibonacci points on max(n·ω, 0)·y_i, kinked along the great
/// circle n·ω = 0. For n = ±z the kink falls between two Fibonacci rings and the error is
/// small (measured 9.5e-4 at N = 256, 1.4e-5 at N = 4096); for a generic n it cuts through
/// the points, measured max 9.7e-4 and 1.8e-5 over the tilted normals below: the error falls
/// about like N^-1.4. The bounds are those values with a 1.5x margin.
const SAMPLING_ERR_256: f64 = 1.5e-3;
const SAMPLING_ERR_4096: f64 = 3e-5;

#[test]
fn shadowed_equals_unshadowed_where_nothing_occludes() {
    // A single triangle and a flat grid: upward rays from their vertices hit nothing.
    let tri = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
    let grid = mesh(plane(1.0, 4));
    // Tilted triangles (normals (a, b, c)/|.|), so the kink is not aligned with the rings.
    let tilted = |a: f64, b: f64| {
        Mesh::new(vec![[0.0; 3], [1.0, 0.0, -a], [0.0, 1.0, -b]], vec![[0, 1, 2]], None).unwrap()
    };
    for (name, m) in [("triangle", tri), ("plane", grid), ("tilted 1", tilted(0.3, -0.7)), ("tilted 2", tilted(-1.9, 0.4)), ("tilted 3", tilted(0.05, 0.11))] {
        for (n_samples, tol) in [(256, SAMPLING_ERR_256), (4096, SAMPLING_ERR_4096)] {
            let plan = TransferPlan::new(&m, &opts(4, n_samples, 1.0)).unwrap();
            let u = plan.bake(TransferKind::Unshadowed, &ctl()).unwrap();
            let s = plan.bake(TransferKind::Shadowed, &ctl()).unwrap();
            let err = max_abs_diff(&u, &s);
            assert!(err < tol, "{name}, N = {n_samples}: {err:e}");
            // One bounce off nothing is zero.
            let b = plan.bake_passes(TransferKind::Interreflected { bounces: 1 }, &ctl()).unwrap();
            assert!(b[1].iter().all(|&x| x == 0.0));
        }
    }
}

/// The point at the origin of a large plane z = 0 (normal +z) under a sphere of radius r at
/// height d: the sphere blocks the cone of half-angle α = asin(r/d) around +z, so
/// $\int V\max(\cos\theta, 0)\,d\omega = \pi - \pi\sin^2\alpha = \pi\cos^2\alpha$ and the
/// transfer is zonal, $T_{l0} = \frac{\rho}{\pi}\,2\pi\int_0^{\cos\alpha} t\,\bar P_l(t)\,dt$.
#[test]
fn plane_under_a_sphere_matches_the_spherical_cap() {
    let (r, d) = (1.0, 2.0);
    let (sp, sphere_tris) = icosphere(4, r, [0.0, 0.0, d]);
    // The polyhedron lies between its inscribed and circumscribed spheres: every direction
    // within asin(r_in/d) of +z must be blocked and every one beyond asin(r/d) free.
    let r_in = sphere_tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| sp[i as usize]);
            let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let nn = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            let l = dot(nn, nn).sqrt();
            (dot(nn, [a[0], a[1], a[2] - d]) / l).abs()
        })
        .fold(f64::INFINITY, f64::min);
    let k = 8;
    let m = mesh(merge(&[plane(50.0, k), (sp, sphere_tris)]));
    let v0 = (k / 2) * (k + 1) + k / 2;
    assert_eq!(m.positions[v0], [0.0; 3]);
    let (l_max, n_samples, rho) = (4, 4096, 0.8);
    let plan = TransferPlan::new(&m, &opts(l_max, n_samples, rho)).unwrap();
    // Rays start ε above the plane (ε = 1e-4 of the 141-unit diagonal here): the sphere's
    // centre is d - ε above the ray origin.
    let d = d - plan.epsilon();

    // Ray by ray against the cap test.
    let (cos_in, cos_out) = ((1.0 - (r_in / d).powi(2)).sqrt(), (1.0 - (r / d).powi(2)).sqrt());
    let o = [0.0, 0.0, plan.epsilon()];
    let (mut blocked, mut free, mut between) = (0, 0, 0);
    for w in plan.samples() {
        if w[2] <= 0.0 {
            continue;
        }
        let occluded = plan.bvh().occluded(o, *w, f64::INFINITY);
        if w[2] > cos_in {
            assert!(occluded, "{w:?} is inside the inscribed cone but not blocked");
            blocked += 1;
        } else if w[2] < cos_out {
            assert!(!occluded, "{w:?} is outside the cap but blocked");
            free += 1;
        } else {
            between += 1;
        }
    }
    assert!(blocked > 100 && free > 1000 && between < blocked / 10, "{blocked} {free} {between}");

    // The projected integral and the zonal coefficients against the closed form.
    let t = plan.bake(TransferKind::Shadowed, &ctl()).unwrap();
    let nc = plan.n();
    let row = &t[v0 * nc..(v0 + 1) * nc];
    let cos_a = cos_out;
    let want_00 = rho * cos_a * cos_a / sqrt_4pi();
    // Closed form of T_l0 by Gauss–Legendre on [0, cos α] (polynomial integrand: exact).
    let (x, w) = ylm_core::quadrature::gauss_legendre(l_max + 2);
    let mut want = vec![0.0; nc];
    for l in 0..=l_max {
        let mut acc = 0.0;
        for (xk, wk) in x.iter().zip(&w) {
            let tt = 0.5 * cos_a * (xk + 1.0);
            let ylz = eval_xyz(&[(1.0 - tt * tt).sqrt(), 0.0, tt], l_max, true, Threads::Count(1)).unwrap()[l * l + l];
            acc += 0.5 * cos_a * wk * tt * ylz;
        }
        want[l * l + l] = rho / PI * 2.0 * PI * acc;
    }
    assert!((want[0] - want_00).abs() < EXACT);
    // Geometry: the polyhedral cap is smaller than the sphere's by 1 - (r_in/r)^2 in sin^2 α;
    // sampling: as SAMPLING_ERR_4096 (the cap edge is one more discontinuity).
    let geometry = rho * (r * r - r_in * r_in) / (d * d);
    let err = max_abs_diff(row, &want);
    assert!(err < SAMPLING_ERR_4096 + geometry, "{err:e}: {row:?} vs {want:?}");
}

/// The inside of a sphere of radius R with a polar cap of half-angle β removed, normals
/// inward, under a constant environment of unit radiance. From any point of a sphere, any
/// region of it has the form factor area/(4πR²): the opening (f = (1 - cos β)/2 of the
/// sphere) lights every point alike, $B_0 = \rho f$, and every bounce gathers from the
/// remaining wall, $B_{b+1} = \rho(1-f)B_b$: bounces fall geometrically and the total tends
/// to $\rho f / (1 - \rho(1 - f))$, which is 1 for ρ = 1 (white furnace).
fn open_sphere(level: usize, beta: f64) -> Mesh {
    let (pos, tris) = icosphere(level, 1.0, [0.0; 3]);
    let cz = beta.cos();
    let kept: Vec<[u32; 3]> = tris
        .into_iter()
        .filter(|t| t.iter().map(|&i| pos[i as usize][2]).sum::<f64>() / 3.0 < cz)
        .map(|t| [t[0], t[2], t[1]]) // inward
        .collect();
    mesh((pos, kept))
}

fn mean_b(pass: &[f64], m: &Mesh, nc: usize) -> f64 {
    // Mean over vertices still used by a triangle.
    let used: Vec<usize> = (0..m.n_vertices()).filter(|&v| m.normals.as_ref().unwrap()[v] != [0.0; 3]).collect();
    used.iter().map(|&v| pass[v * nc] * sqrt_4pi()).sum::<f64>() / used.len() as f64
}

/// Tolerances of the open-sphere test, from the measured values (level-3 icosphere,
/// 1024 samples) with ~2-3x margin:
/// - the jagged polyhedral rim makes the opening 0.9 % larger than the cap's f: 2.5 %;
/// - bounce ratios B_{b+1}/B_b against ρ(1 - f̂) (f̂ = B_0/ρ measured): off by 0.5 % at the
///   first bounce (B_0 is not uniform near the rim) and 0.17 % after: 1.5 % and 0.5 %;
/// - totals against the geometric sum with f̂: 0.15 %: 0.5 %.
const OPENING_REL: f64 = 0.025;
const FIRST_RATIO_REL: f64 = 0.015;
const RATIO_REL: f64 = 0.005;
const TOTAL_REL: f64 = 0.005;

#[test]
fn interreflection_inside_an_open_sphere_converges_and_conserves_energy() {
    let beta = PI / 3.0;
    let f = (1.0 - beta.cos()) / 2.0;
    let m = open_sphere(3, beta);
    let (n_samples, bounces) = (1024, 8);
    for rho in [0.5, 1.0] {
        let plan = TransferPlan::new(&m, &opts(2, n_samples, rho)).unwrap();
        let nc = plan.n();
        let passes = plan.bake_passes(TransferKind::Interreflected { bounces }, &ctl()).unwrap();
        assert_eq!(passes.len(), bounces + 1);
        let b: Vec<f64> = passes.iter().map(|p| mean_b(p, &m, nc)).collect();
        let f_hat = b[0] / rho;
        assert!((f_hat - f).abs() < OPENING_REL * f, "direct light: f̂ = {f_hat}, cap f = {f}");
        let ratio = rho * (1.0 - f_hat);
        for k in 1..b.len() {
            let tol = if k == 1 { FIRST_RATIO_REL } else { RATIO_REL };
            let got = b[k] / b[k - 1];
            assert!((got / ratio - 1.0).abs() < tol, "rho {rho}: bounce {k} ratio {got}, expected {ratio}; {b:?}");
        }
        // Every bounce of every vertex is non-negative (ρ ≥ 0, light only adds).
        assert!(passes.iter().all(|p| (0..m.n_vertices()).all(|v| p[v * nc] >= 0.0)));
        let total = plan.bake(TransferKind::Interreflected { bounces }, &ctl()).unwrap();
        // Energy: the exit radiance never exceeds ρ times the unit incident radiance.
        let max_total = (0..m.n_vertices()).map(|v| total[v * nc] * sqrt_4pi()).fold(0.0, f64::max);
        assert!(max_total <= rho, "rho {rho}: max exit radiance {max_total} exceeds the albedo bound");
        let got = mean_b(&total, &m, nc);
        let want = rho * f_hat * (1.0 - ratio.powi(bounces as i32 + 1)) / (1.0 - ratio);
        assert!((got / want - 1.0).abs() < TOTAL_REL, "rho {rho}: total {got}, expected {want}");
        // All bounces (the geometric tail added): ρ f / (1 - ρ(1 - f)), i.e. 1 for ρ = 1.
        let limit = got + b[bounces] * ratio / (1.0 - ratio);
        let analytic = rho * f / (1.0 - rho * (1.0 - f));
        assert!((limit / analytic - 1.0).abs() < OPENING_REL, "rho {rho}: limit {limit}, analytic {analytic}");
    }
}

fn scene() -> Mesh {
    mesh(merge(&[plane(3.0, 6), icosphere(2, 1.0, [0.2, -0.1, 1.5])]))
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let m = scene();
    let plan = TransferPlan::new(&m, &opts(3, 128, 0.7)).unwrap();
    let kind = TransferKind::Interreflected { bounces: 2 };
    let one = plan.bake(kind, &BakeControl { threads: Threads::Count(1), ..Default::default() }).unwrap();
    for n in [2, 3, 7] {
        let other = plan.bake(kind, &BakeControl { threads: Threads::Count(n), ..Default::default() }).unwrap();
        assert!(one.iter().zip(&other).all(|(a, b)| a.to_bits() == b.to_bits()), "{n} threads differ");
    }
    assert!(one.iter().all(|x| x.is_finite()));
}

#[test]
fn ranges_resume_a_bake_and_progress_and_cancel_work() {
    let m = scene();
    let plan = TransferPlan::new(&m, &opts(2, 64, 0.9)).unwrap();
    let (nv, nc) = (plan.n_vertices(), plan.n());
    let full = plan.bake_passes(TransferKind::Interreflected { bounces: 1 }, &ctl()).unwrap();
    // Chunked, out of order, as a resumed bake would run: same bits.
    for (k, pass) in [Pass::Shadowed, Pass::Bounce { previous: &full[0] }].into_iter().enumerate() {
        let mut out = vec![f64::NAN; nv * nc];
        let cuts = [0, 37, 38, 100, nv];
        for w in cuts.windows(2).rev() {
            plan.bake_range(pass, w[0]..w[1], &mut out[w[0] * nc..w[1] * nc], &ctl()).unwrap();
        }
        assert!(out.iter().zip(&full[k]).all(|(a, b)| a.to_bits() == b.to_bits()), "pass {k}");
    }
    // Progress reaches (total, total), counting every pass.
    let last = AtomicUsize::new(0);
    let report = |done: usize, total: usize| {
        assert_eq!(total, 2 * nv);
        last.fetch_max(done, Ordering::Relaxed);
    };
    let c = BakeControl { threads: Threads::Count(2), progress: Some(&report), cancel: None, hits: None };
    plan.bake(TransferKind::Interreflected { bounces: 1 }, &c).unwrap();
    assert_eq!(last.load(Ordering::Relaxed), 2 * nv);
    // A raised flag stops the bake.
    let stop = AtomicBool::new(true);
    let c = BakeControl { threads: Threads::Count(2), progress: None, cancel: Some(&stop), hits: None };
    assert!(matches!(plan.bake(TransferKind::Shadowed, &c), Err(RenderError::Cancelled)));
    // Bad ranges and shapes are errors.
    let mut out = vec![0.0; nc];
    assert!(matches!(plan.bake_range(Pass::Shadowed, nv..nv + 1, &mut out, &ctl()), Err(RenderError::InvalidArgument { .. })));
    assert!(matches!(plan.bake_range(Pass::Shadowed, 0..2, &mut out, &ctl()), Err(RenderError::ShapeMismatch { .. })));
    assert!(matches!(
        plan.bake_range(Pass::Bounce { previous: &out }, 0..1, &mut out.clone(), &ctl()),
        Err(RenderError::ShapeMismatch { .. })
    ));
}

/// The first bounce $T^1$ (V, n) from $T^0$, straight from the definition (module docs of
/// `ylm_render::transfer`): one closest-hit ray per sample direction above the tangent
/// plane, front hits only, $T^0$ interpolated at the hit, times $(\rho/\pi)(4\pi/N)$.
fn bounce_by_definition(plan: &TransferPlan, m: &Mesh, t0: &[f64], rho: f64) -> Vec<f64> {
    let n = plan.n();
    let samples = plan.samples();
    let mut out = vec![0.0; plan.n_vertices() * n];
    for (v, (p, nrm)) in m.positions.iter().zip(plan.normals()).enumerate() {
        if dot(*nrm, *nrm) == 0.0 {
            continue;
        }
        let o = [0, 1, 2].map(|c| p[c] + plan.epsilon() * nrm[c]);
        let row = &mut out[v * n..(v + 1) * n];
        for w in samples {
            let h = dot(*nrm, *w);
            let Some(hit) = (h > 0.0).then(|| plan.bvh().intersect(o, *w, f64::INFINITY)).flatten() else { continue };
            let t = m.triangles[hit.triangle as usize];
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let (e1, e2) = ([0, 1, 2].map(|k| b[k] - a[k]), [0, 1, 2].map(|k| c[k] - a[k]));
            let g = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            if dot(g, *w) >= 0.0 {
                continue; // a back face
            }
            for (k, bk) in [1.0 - hit.u - hit.v, hit.u, hit.v].into_iter().enumerate() {
                let q = &t0[t[k] as usize * n..(t[k] as usize + 1) * n];
                row.iter_mut().zip(q).for_each(|(r, q)| *r += h * bk * q);
            }
        }
        row.iter_mut().for_each(|r| *r *= 4.0 * rho / samples.len() as f64);
    }
    out
}

#[test]
fn a_hit_cache_casts_each_ray_once_and_changes_no_bit() {
    let m = scene();
    let rho = 0.8;
    let plan = TransferPlan::new(&m, &opts(3, 128, rho)).unwrap();
    let (nv, n) = (plan.n_vertices(), plan.n());
    let bits = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    let pass = |p: Pass<'_>, hits: Option<&HitCache>, threads: usize| {
        let mut out = vec![f64::NAN; nv * n];
        plan.bake_range(p, 0..nv, &mut out, &BakeControl { threads: Threads::Count(threads), hits, ..Default::default() }).unwrap();
        out
    };
    let t0 = pass(Pass::Shadowed, None, 1);
    let t1 = pass(Pass::Bounce { previous: &t0 }, None, 1);
    // the bounce against the definition, cast ray by ray in the test (the sums run in
    // another order: a few ulps of the largest value)
    let reference = bounce_by_definition(&plan, &m, &t0, rho);
    let scale = reference.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    assert!(scale > 1e-3, "the scene has interreflection");
    assert!(max_abs_diff(&t1, &reference) <= 1e-14 * scale, "{}", max_abs_diff(&t1, &reference));
    // Vertices with a normal cast rays (every vertex of this scene).
    let with_normal = plan.normals().iter().filter(|v| dot(**v, **v) > 0.0).count();
    assert_eq!(with_normal, nv);
    // A full cache, a partial one (a few vertices fit) and an empty one: the same bits, in
    // either pass, at any thread count; the bounce reads back what the shadowed pass cast.
    for (budget, threads) in [(usize::MAX, 2), (usize::MAX, 1), (20_000, 2), (0, 2)] {
        let cache = HitCache::for_vertices(&plan, HitRecord::Hits, budget);
        assert!(bits(&pass(Pass::Shadowed, Some(&cache), threads), &t0), "budget {budget}: shadowed");
        let recorded = cache.recorded();
        match budget {
            usize::MAX => assert_eq!(recorded, nv),
            0 => assert_eq!((recorded, cache.bytes()), (0, 0)),
            _ => assert!(recorded > 0 && recorded < nv && cache.bytes() <= budget, "{recorded} of {nv}, {} bytes", cache.bytes()),
        }
        assert!(bits(&pass(Pass::Bounce { previous: &t0 }, Some(&cache), threads), &t1), "budget {budget}: bounce");
    }
    // An occlusion-only cache serves the shadowed and glossy shadowed passes; a bounce
    // given one casts its own hits.
    let occlusion = HitCache::for_vertices(&plan, HitRecord::Occlusion, usize::MAX);
    assert!(bits(&pass(Pass::Shadowed, Some(&occlusion), 2), &t0));
    assert_eq!(occlusion.recorded(), nv);
    assert!(bits(&pass(Pass::Bounce { previous: &t0 }, Some(&occlusion), 2), &t1));
    let glossy = |hits: Option<&HitCache>| {
        let mut out = vec![f64::NAN; nv * n * n];
        plan.bake_range(Pass::GlossyShadowed, 0..nv, &mut out, &BakeControl { threads: Threads::Count(2), hits, ..Default::default() }).unwrap();
        out
    };
    assert!(bits(&glossy(Some(&occlusion)), &glossy(None)));
    // The whole bake (its own cache) is the passes summed.
    let total = plan.bake(TransferKind::Interreflected { bounces: 1 }, &ctl()).unwrap();
    let summed: Vec<f64> = t0.iter().zip(&t1).map(|(a, b)| a + b).collect();
    assert!(bits(&total, &summed));
    // A cache for other sites is refused, naming it.
    let other = HitCache::for_vertices(&TransferPlan::new(&mesh(plane(1.0, 2)), &opts(3, 128, rho)).unwrap(), HitRecord::Hits, 0);
    let mut out = vec![0.0; nv * n];
    let err = plan.bake_range(Pass::Shadowed, 0..nv, &mut out, &BakeControl { hits: Some(&other), ..Default::default() }).unwrap_err();
    assert!(matches!(err, RenderError::InvalidArgument { name: "hits", .. }), "{err}");
}

#[test]
fn albedo_per_vertex_zero_normals_and_bad_options() {
    // Vertex 3 is used by no triangle: zero normal, zero rows, no NaN.
    let mut m = Mesh::new(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 5.0]],
        vec![[0, 1, 2]],
        None,
    )
    .unwrap();
    m.clean().unwrap();
    let o = TransferOptions { albedo: Albedo::PerVertex(vec![1.0, 0.5, 0.0, 1.0]), ..opts(2, 64, 1.0) };
    let plan = TransferPlan::new(&m, &o).unwrap();
    let nc = plan.n();
    for kind in [TransferKind::Unshadowed, TransferKind::Shadowed, TransferKind::Interreflected { bounces: 1 }] {
        let t = plan.bake(kind, &ctl()).unwrap();
        assert!(t.iter().all(|x| x.is_finite()));
        assert!(t[3 * nc..].iter().all(|&x| x == 0.0), "{kind:?}: unused vertex");
        assert!(t[2 * nc..3 * nc].iter().all(|&x| x == 0.0), "{kind:?}: black vertex");
        assert!((t[nc] / t[0] - 0.5).abs() < EXACT, "{kind:?}: albedo scales the row");
    }
    for bad in [
        TransferOptions { n_samples: 0, ..opts(2, 64, 1.0) },
        TransferOptions { offset: f64::NAN, ..opts(2, 64, 1.0) },
        TransferOptions { albedo: Albedo::Uniform(-1.0), ..opts(2, 64, 1.0) },
        TransferOptions { albedo: Albedo::PerVertex(vec![1.0; 3]), ..opts(2, 64, 1.0) },
        TransferOptions { l_max: ylm_core::MAX_L_MAX + 1, ..opts(2, 64, 1.0) },
    ] {
        assert!(TransferPlan::new(&m, &bad).is_err(), "{bad:?}");
    }
    let bad_mesh = Mesh { positions: vec![[0.0; 3]], triangles: vec![[0, 0, 5]], normals: None, colours: None, uvs: None };
    assert!(matches!(TransferPlan::new(&bad_mesh, &opts(2, 64, 1.0)), Err(RenderError::Mesh(_))));
}

/// Channel `c` of (V, C) values as (V,).
fn channel(values: &[f64], channels: usize, c: usize) -> Vec<f64> {
    values.iter().skip(c).step_by(channels).copied().collect()
}

#[test]
fn colour_albedo_bakes_each_channel_as_its_scalar_albedo_and_bleeds_colour() {
    let n_plane = plane(3.0, 6).0.len();
    let m = scene();
    let nv = m.n_vertices();
    // A grey-ish plane under a red-magenta sphere whose green albedo is zero.
    let (rho_plane, rho_sphere) = ([0.9, 0.8, 0.7], [0.8, 0.0, 0.3]);
    let rgb: Vec<f64> = (0..nv).flat_map(|v| if v < n_plane { rho_plane } else { rho_sphere }).collect();
    let colour = |albedo| TransferPlan::new(&m, &TransferOptions { albedo, ..opts(3, 128, 1.0) }).unwrap();
    let plan = colour(Albedo::PerVertexChannels { channels: 3, values: rgb.clone() });
    assert_eq!((plan.channels(), plan.row_len()), (3, 3 * plan.n()));
    let n = plan.n();
    for kind in [TransferKind::Unshadowed, TransferKind::Shadowed, TransferKind::Interreflected { bounces: 2 }] {
        let t = plan.bake(kind, &ctl()).unwrap();
        assert_eq!(t.len(), nv * n * 3);
        for c in 0..3 {
            // The oracle: a scalar bake with that channel's albedo. Same arithmetic, same bits.
            let scalar = colour(Albedo::PerVertex(channel(&rgb, 3, c))).bake(kind, &ctl()).unwrap();
            let got = channel(&t, 3, c);
            assert!(got.iter().zip(&scalar).all(|(a, b)| a.to_bits() == b.to_bits()), "{kind:?} channel {c}");
        }
    }
    // Uniform channels are the per-vertex channels repeated.
    let kind = TransferKind::Interreflected { bounces: 1 };
    let uniform = colour(Albedo::UniformChannels(vec![0.5, 0.25])).bake(kind, &ctl()).unwrap();
    let repeated = colour(Albedo::PerVertexChannels { channels: 2, values: [0.5, 0.25].repeat(nv) }).bake(kind, &ctl()).unwrap();
    assert!(uniform.iter().zip(&repeated).all(|(a, b)| a.to_bits() == b.to_bits()));
    // Colour bleeding. The plane cannot see itself, so its first bounce is gathered from the
    // sphere's shadowed transfer, ρ_sphere,c × (the same visibility integral for every c), then
    // scaled by ρ_plane,c: channel by channel T¹_p ∝ ρ_plane,c ρ_sphere,c. Green is exactly zero
    // (the sphere reflects no green), and red / blue is (0.9·0.8) / (0.7·0.3).
    let passes = plan.bake_passes(kind, &ctl()).unwrap();
    let (mut lit, ratio) = (0, (rho_plane[0] * rho_sphere[0]) / (rho_plane[2] * rho_sphere[2]));
    for v in 0..n_plane {
        let row = &passes[1][v * n * 3..(v + 1) * n * 3];
        assert!(row.iter().skip(1).step_by(3).all(|&g| g == 0.0), "plane vertex {v}: green bounce light");
        let (r, b) = (row[0], row[2]);
        if r > 1e-6 {
            lit += 1;
            assert!((r / b / ratio - 1.0).abs() < 1e-12, "plane vertex {v}: red/blue {}, expected {ratio}", r / b);
        }
    }
    assert!(lit > 5, "only {lit} plane vertices receive light from the sphere");
    // Bad colour albedos: no channels, too many, a wrong (V, C) length, a negative channel.
    for (bad, says) in [
        (Albedo::UniformChannels(vec![]), "0 channels"),
        (Albedo::UniformChannels(vec![1.0; 5]), "5 channels"),
        (Albedo::PerVertexChannels { channels: 3, values: vec![1.0; 3 * nv - 1] }, "albedo (V, 3)"),
        (Albedo::UniformChannels(vec![1.0, -0.5, 1.0]), "channel 1"),
    ] {
        let err = TransferPlan::new(&m, &TransferOptions { albedo: bad.clone(), ..opts(2, 64, 1.0) }).unwrap_err();
        assert!(err.to_string().contains(says), "{bad:?}: {err}");
    }
}
