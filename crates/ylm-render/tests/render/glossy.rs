//! Glossy transfer matrices and view-dependent glossy shading against closed forms,
//! orthonormality, the SH rotation of ylm-core, and brute-force ray casting.

use super::common::{dot, icosphere, max_abs_diff, merge, mesh, plane};
use std::f64::consts::PI;
use ylm_core::convolution::ZonalKernel;
use ylm_core::rotation::{matmul3, ry, rz, Rotation};
use ylm_core::{eval_xyz, Threads};
use ylm_io::mesh::Mesh;
use ylm_render::shading::glossy_view_transfer;
use ylm_render::{Albedo, BakeControl, Pass, TransferKind, TransferOptions, TransferPlan};

/// Rounding of exact quadratures and rotations of O(1) matrices (sums of ~50 products).
const EXACT: f64 = 1e-13;

fn opts(l_max: usize, n_samples: usize) -> TransferOptions {
    TransferOptions { l_max, n_samples, ..Default::default() }
}

fn ctl() -> BakeControl<'static> {
    BakeControl { threads: Threads::Count(2), ..Default::default() }
}

/// A single triangle whose normal is `n` (unit), at the origin.
fn facing(n: [f64; 3]) -> Mesh {
    let a = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let c = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let t1 = c(a, n);
    let t2 = c(n, t1);
    Mesh::new(vec![[0.0; 3], t1, t2], vec![[0, 1, 2]], None).unwrap()
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = dot(v, v).sqrt();
    v.map(|c| c / l)
}

/// Vertex 0's matrix (n, n) of a glossy bake.
fn matrix0(plan: &TransferPlan, pass: Pass<'_>) -> Vec<f64> {
    let mut out = vec![0.0; plan.n_vertices() * plan.glossy_row_len()];
    plan.bake_range(pass, 0..plan.n_vertices(), &mut out, &ctl()).unwrap();
    out[..plan.n() * plan.n()].to_vec()
}

fn transpose(m: &[f64], n: usize) -> Vec<f64> {
    (0..n * n).map(|k| m[(k % n) * n + k / n]).collect()
}

/// $M^U(\mathbf z)$: $\int_{z>0} y_i y_j = \frac12\delta_{ij}$ when $l + l'$ is even
/// ($y_i y_j$ is even in z) and 0 unless m = m' (the azimuthal integral); the other entries
/// are not checked here. Then for normals on the sphere: $M^U(\mathbf n) = D\,M^U(\mathbf z)\,D^T$
/// with D ylm-core's rotation taking z to n, and $M^U(\mathbf n) + M^U(-\mathbf n) = I$.
#[test]
fn glossy_unshadowed_is_the_hemisphere_turned_to_the_normal_and_complements_its_opposite() {
    let l_max = 4;
    let n = (l_max + 1) * (l_max + 1);
    let lm = |i: usize| {
        let l = (i as f64).sqrt() as usize;
        (l, i as i64 - (l * l + l) as i64)
    };
    let mz = matrix0(&TransferPlan::new(&facing([0.0, 0.0, 1.0]), &opts(l_max, 1)).unwrap(), Pass::GlossyUnshadowed);
    for i in 0..n {
        for j in 0..n {
            let ((l1, m1), (l2, m2)) = (lm(i), lm(j));
            let v = mz[i * n + j];
            if m1 != m2 {
                assert!(v.abs() < EXACT, "M_z[{i}, {j}] = {v:e}: different m");
            } else if (l1 + l2) % 2 == 0 {
                let want = if i == j { 0.5 } else { 0.0 };
                assert!((v - want).abs() < EXACT, "M_z[{i}, {j}] = {v}, expected {want}");
            }
        }
    }
    // An odd pair is not zero (the hemisphere is not symmetric): y_00 y_10 integrates to
    // sqrt(3)/4 · ... = 2π · (1/sqrt(4π)) · sqrt(3/(4π)) · 1/2.
    let want_01 = 2.0 * PI * (3.0f64).sqrt() / (4.0 * PI) * 0.5;
    assert!((mz[2] - want_01).abs() < EXACT, "{} vs {want_01}", mz[2]);
    for (theta, phi) in [(0.4f64, 1.1f64), (1.3, -2.0), (2.5, 0.3), (PI, 0.0)] {
        let nrm = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()];
        let m = matrix0(&TransferPlan::new(&facing(nrm), &opts(l_max, 1)).unwrap(), Pass::GlossyUnshadowed);
        let opposite = matrix0(&TransferPlan::new(&facing(nrm.map(|c| -c)), &opts(l_max, 1)).unwrap(), Pass::GlossyUnshadowed);
        let rot = Rotation::from_matrix(matmul3(&rz(phi), &ry(theta)), l_max, true).unwrap();
        // D M_z, then D (D M_z)^T = D M_z D^T (M_z symmetric)
        let dm = rot.apply(&mz, n, Threads::Count(1)).unwrap();
        let want = rot.apply(&transpose(&dm, n), n, Threads::Count(1)).unwrap();
        let err = max_abs_diff(&m, &want);
        assert!(err < EXACT, "n = {nrm:?}: M^U against D M_z D^T: {err:e}");
        assert_eq!(m, transpose(&m, n), "symmetric");
        let id: Vec<f64> = (0..n * n).map(|k| if k % (n + 1) == 0 { 1.0 } else { 0.0 }).collect();
        let sum: Vec<f64> = m.iter().zip(&opposite).map(|(a, b)| a + b).collect();
        let err = max_abs_diff(&sum, &id);
        assert!(err < EXACT, "n = {nrm:?}: M^U(n) + M^U(-n) - I: {err:e}");
    }
}

/// Fibonacci sampling of $[\mathbf n\cdot\omega > 0]\,y_i y_j$, measured against the exact
/// $M^U$ at l_max 4 over the normals below: max 2.2e-2 at N = 256 and 3.0e-3 at N = 4096.
/// The integrand steps at the horizon (the diffuse transfer's clamped cosine only kinks
/// there), so the error falls only like N^-0.7, against N^-1.4 for the diffuse transfer.
/// Bounds: those values with a 1.5x margin.
const GLOSSY_SAMPLING_256: f64 = 3.5e-2;
const GLOSSY_SAMPLING_4096: f64 = 4.5e-3;

#[test]
fn glossy_shadowed_equals_unshadowed_where_nothing_occludes() {
    for nrm in [[0.0, 0.0, 1.0], unit([0.3, -0.7, 1.0]), unit([-1.9, 0.4, 1.0]), unit([0.05, 0.11, -1.0])] {
        for (n_samples, tol) in [(256, GLOSSY_SAMPLING_256), (4096, GLOSSY_SAMPLING_4096)] {
            let plan = TransferPlan::new(&facing(nrm), &opts(4, n_samples)).unwrap();
            let u = plan.bake_glossy(TransferKind::Unshadowed, &ctl()).unwrap();
            let s = plan.bake_glossy(TransferKind::Shadowed, &ctl()).unwrap();
            let err = max_abs_diff(&u, &s);
            assert!(err < tol, "n = {nrm:?}, N = {n_samples}: {err:e}");
            // nothing to gather: the interreflected matrix is the shadowed one
            let i = plan.bake_glossy(TransferKind::Interreflected { bounces: 1 }, &ctl()).unwrap();
            assert_eq!(i, s);
        }
    }
}

/// The point at the origin of a plane under a sphere (as the diffuse cap test): the sphere
/// hides the cone of half-angle α = asin(r/d) around +z, so
/// $M^S_{ij} = \int_{0 < \cos\theta < \cos\alpha} y_i y_j\,d\omega$, exact by Gauss–Legendre
/// in $\cos\theta \in (0, \cos\alpha)$ times equal azimuth steps.
#[test]
fn glossy_shadowed_under_a_sphere_matches_the_band_below_the_cap() {
    let (r, d) = (1.0, 2.0);
    let k = 8;
    let (sp, sphere_tris) = icosphere(4, r, [0.0, 0.0, d]);
    // the polyhedron's inscribed radius: its shadow lies between the cones of r_in and r
    let r_in = sphere_tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| sp[i as usize]);
            let (e1, e2) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
            let nn = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            (dot(nn, [a[0], a[1], a[2] - d]) / dot(nn, nn).sqrt()).abs()
        })
        .fold(f64::INFINITY, f64::min);
    let m = mesh(merge(&[plane(50.0, k), (sp, sphere_tris)]));
    let v0 = (k / 2) * (k + 1) + k / 2;
    assert_eq!(m.positions[v0], [0.0; 3]);
    let l_max = 3;
    let plan = TransferPlan::new(&m, &opts(l_max, 4096)).unwrap();
    let n = plan.n();
    let mut out = vec![0.0; plan.glossy_row_len()];
    plan.bake_range(Pass::GlossyShadowed, v0..v0 + 1, &mut out, &ctl()).unwrap();
    let cos_a = (1.0 - (r / (d - plan.epsilon())).powi(2)).sqrt();
    let (x, w) = ylm_core::quadrature::gauss_legendre(l_max + 1);
    let n_phi = 2 * l_max + 1;
    let (mut dirs, mut wts) = (Vec::new(), Vec::new());
    for (xk, wk) in x.iter().zip(&w) {
        let t = 0.5 * cos_a * (xk + 1.0);
        let s = (1.0 - t * t).sqrt();
        for j in 0..n_phi {
            let phi = 2.0 * PI * j as f64 / n_phi as f64;
            dirs.extend([s * phi.cos(), s * phi.sin(), t]);
            wts.push(0.5 * cos_a * wk * 2.0 * PI / n_phi as f64);
        }
    }
    let y = eval_xyz(&dirs, l_max, true, Threads::Count(1)).unwrap();
    let mut want = vec![0.0; n * n];
    for (s, wt) in wts.iter().enumerate() {
        for i in 0..n {
            for j in 0..n {
                want[i * n + j] += wt * y[s * n + i] * y[s * n + j];
            }
        }
    }
    // Sampling (GLOSSY_SAMPLING_4096: the cap edge is one more discontinuity) plus the
    // polyhedral sphere's smaller shadow: the ring between the cones of r_in and r, of solid
    // angle 2π(cos α_in − cos α), times the largest |y_i y_j| there, ≤ 7/(4π) at l ≤ 3.
    let de = d - plan.epsilon();
    let cos_in = (1.0 - (r_in / de).powi(2)).sqrt();
    let geometry = 2.0 * PI * (cos_in - cos_a) * 7.0 / (4.0 * PI);
    let err = max_abs_diff(&out, &want);
    assert!(err < GLOSSY_SAMPLING_4096 + geometry, "{err:e} (geometry {geometry:e})");
}

/// The inside of an open white sphere (ρ = 1; the diffuse test's `open_sphere`): every wall
/// point leaves with nearly the same diffuse radiance B̄ (the form-factor property), so the
/// transferred radiance at p under constant unit light is 1 towards the opening and B̄
/// towards the walls: $M^I L = \bar B\,S + (1 - \bar B)\,M^S L$ with S the sampled hemisphere
/// $\frac{4\pi}{N}\sum_{\mathbf n\cdot\omega_s>0} y(\omega_s)$. Separately, the bounce part
/// of one vertex against brute-force ray casting of the same sample rays.
#[test]
fn glossy_interreflection_sees_the_walls_at_their_diffuse_radiance() {
    let beta = PI / 3.0;
    let (pos, tris) = icosphere(3, 1.0, [0.0; 3]);
    let cz = beta.cos();
    let kept: Vec<[u32; 3]> =
        tris.into_iter().filter(|t| t.iter().map(|&i| pos[i as usize][2]).sum::<f64>() / 3.0 < cz).map(|t| [t[0], t[2], t[1]]).collect();
    let m = mesh((pos, kept));
    let (l_max, n_samples, bounces) = (2, 1024, 6);
    let plan = TransferPlan::new(&m, &TransferOptions { albedo: Albedo::Uniform(1.0), ..opts(l_max, n_samples) }).unwrap();
    let n = plan.n();
    let diffuse = plan.bake(TransferKind::Interreflected { bounces }, &ctl()).unwrap();
    let used: Vec<usize> = (0..m.n_vertices()).filter(|&v| dot(plan.normals()[v], plan.normals()[v]) > 0.0).collect();
    let s4 = (4.0 * PI).sqrt();
    let b_bar = used.iter().map(|&v| s4 * diffuse[v * n]).sum::<f64>() / used.len() as f64;
    let spread = used.iter().map(|&v| (s4 * diffuse[v * n] - b_bar).abs()).fold(0.0, f64::max);
    let glossy = plan.bake_glossy(TransferKind::Interreflected { bounces }, &ctl()).unwrap();
    let shadowed = plan.bake_glossy(TransferKind::Shadowed, &ctl()).unwrap();
    let y = eval_xyz(&plan.samples().iter().flatten().copied().collect::<Vec<f64>>(), l_max, true, Threads::Count(1)).unwrap();
    let w = 4.0 * PI / n_samples as f64;
    let mut worst = 0.0f64;
    for &v in &used {
        let nrm = plan.normals()[v];
        let mut s_hemi = vec![0.0; n];
        for (s, dir) in plan.samples().iter().enumerate() {
            if dot(nrm, *dir) > 0.0 {
                s_hemi.iter_mut().zip(&y[s * n..(s + 1) * n]).for_each(|(a, y)| *a += w * y);
            }
        }
        let ml = |g: &[f64]| -> Vec<f64> { (0..n).map(|i| s4 * g[v * n * n + i * n]).collect() };
        let (got, vis) = (ml(&glossy), ml(&shadowed));
        let want: Vec<f64> = (0..n).map(|i| b_bar * s_hemi[i] + (1.0 - b_bar) * vis[i]).collect();
        worst = worst.max(max_abs_diff(&got, &want));
    }
    // B varies over the walls by `spread` (largest near the rim); the walls fill at most
    // the 2π of the hemisphere, and |y_i| ≤ sqrt(5/(4π)) at l ≤ 2: the bound is
    // spread · 2π · 0.64.
    let bound = spread * 2.0 * PI * 0.64;
    assert!(b_bar > 0.8 && spread < 0.05, "B̄ = {b_bar}, spread {spread}");
    assert!(worst < bound, "worst {worst:e}, bound {bound:e} (B̄ = {b_bar}, spread {spread:e})");

    // One vertex's bounce part, ray by ray with the brute-force caster.
    let v = used[used.len() / 2];
    let nrm = plan.normals()[v];
    let o = [0, 1, 2].map(|c| m.positions[v][c] + plan.epsilon() * nrm[c]);
    let mut want = vec![0.0; n * n];
    for (s, dir) in plan.samples().iter().enumerate() {
        if dot(nrm, *dir) <= 0.0 {
            continue;
        }
        let Some(hit) = ylm_render::bvh::brute_force_intersect(&m.positions, &m.triangles, o, *dir, f64::INFINITY) else { continue };
        let t = m.triangles[hit.triangle as usize];
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let g = {
            let (e1, e2) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
            [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
        };
        if dot(g, *dir) >= 0.0 {
            continue;
        }
        let bary = [1.0 - hit.u - hit.v, hit.u, hit.v];
        for i in 0..n {
            for j in 0..n {
                let tq: f64 = (0..3).map(|k| bary[k] * diffuse[t[k] as usize * n + j]).sum();
                want[i * n + j] += w * y[s * n + i] * tq;
            }
        }
    }
    let got: Vec<f64> = (0..n * n).map(|k| glossy[v * n * n + k] - shadowed[v * n * n + k]).collect();
    let err = max_abs_diff(&got, &want);
    assert!(err < 1e-12, "bounce part against brute force: {err:e}");
}

/// Legendre $P_l(t)$ by Bonnet's recurrence (independent of ylm-core's Legendre code).
fn legendre(l: usize, t: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, t);
    if l == 0 {
        return 1.0;
    }
    for k in 1..l {
        let kf = k as f64;
        (p0, p1) = (p1, ((2.0 * kf + 1.0) * t * p1 - kf * p0) / (kf + 1.0));
    }
    p1
}

/// An unoccluded vertex with normal n, seen from eye e, under constant unit light: $M^U L$
/// is the hemisphere indicator (exactly, to l_max), whose Funk–Hecke factors are
/// $\lambda_l = 2\pi\int_0^1 P_l$; convolved with the lobe and evaluated at the reflected
/// view r (addition theorem, $\mathbf n\cdot\mathbf r = \mathbf n\cdot\mathbf e$):
/// $B = \sum_l \hat g_l\,\frac{2l+1}{2}\int_0^1 P_l\;P_l(\mathbf n\cdot\mathbf e)$ with
/// $\hat g_l = (p+1)\int_0^1 t^p P_l(t)\,dt$ for the normalised Phong lobe. All integrals are
/// of polynomials, by Gauss–Legendre here.
#[test]
fn glossy_shading_under_constant_light_is_the_lobe_over_the_hemisphere() {
    let l_max = 4;
    let (x, w) = ylm_core::quadrature::gauss_legendre(16);
    let int01 = |f: &dyn Fn(f64) -> f64| -> f64 { x.iter().zip(&w).map(|(xk, wk)| 0.5 * wk * f(0.5 * (xk + 1.0))).sum() };
    let nrm = unit([0.2, -0.5, 1.0]);
    for channels in [1, 3] {
        let albedo = if channels == 1 { Albedo::Uniform(1.0) } else { Albedo::UniformChannels(vec![0.2, 0.5, 0.9]) };
        let plan = TransferPlan::new(&facing(nrm), &TransferOptions { albedo, ..opts(l_max, 64) }).unwrap();
        let glossy = plan.bake_glossy(TransferKind::Unshadowed, &ctl()).unwrap();
        let n = plan.n();
        let mut light = vec![0.0; n * channels];
        light[..channels].fill((4.0 * PI).sqrt());
        for p in [0.0, 3.0, 8.0] {
            let lobe = ZonalKernel::phong(p, l_max, true).unwrap();
            for eye in [[0.0, 0.0, 5.0], [3.0, 1.0, 0.5], [-2.0, 2.0, 4.0]] {
                let g = glossy_view_transfer(&glossy, channels, &plan_positions(&plan, &facing(nrm)), plan.normals(), eye, lobe.a_hat(), true, Threads::Count(2)).unwrap();
                assert_eq!(g.len(), plan.n_vertices() * n * channels);
                let e = unit(eye); // vertex 0 is at the origin
                let want: f64 = (0..=l_max)
                    .map(|l| {
                        let g_l = (p + 1.0) * int01(&|t| t.powf(p) * legendre(l, t));
                        g_l * (2 * l + 1) as f64 / 2.0 * int01(&|t| legendre(l, t)) * legendre(l, dot(nrm, e))
                    })
                    .sum();
                for c in 0..channels {
                    let b: f64 = (0..n).map(|j| g[j * channels + c] * light[j * channels + c]).sum();
                    assert!((b - want).abs() < EXACT, "p {p}, eye {eye:?}, channel {c}: {b} vs {want}");
                }
            }
        }
    }
}

fn plan_positions(plan: &TransferPlan, m: &Mesh) -> Vec<[f64; 3]> {
    assert_eq!(plan.n_vertices(), m.n_vertices());
    m.positions.clone()
}

#[test]
fn glossy_results_do_not_depend_on_the_thread_count_and_bad_shapes_are_refused() {
    let m = mesh(merge(&[plane(3.0, 4), icosphere(1, 1.0, [0.2, -0.1, 1.5])]));
    let plan = TransferPlan::new(&m, &TransferOptions { albedo: Albedo::UniformChannels(vec![0.9, 0.4]), ..opts(2, 64) }).unwrap();
    let kind = TransferKind::Interreflected { bounces: 1 };
    let one = plan.bake_glossy(kind, &BakeControl { threads: Threads::Count(1), ..Default::default() }).unwrap();
    assert_eq!(one.len(), m.n_vertices() * 9 * 9 * 2);
    for t in [2, 5] {
        let other = plan.bake_glossy(kind, &BakeControl { threads: Threads::Count(t), ..Default::default() }).unwrap();
        assert!(one.iter().zip(&other).all(|(a, b)| a.to_bits() == b.to_bits()), "{t} threads differ");
    }
    assert!(one.iter().all(|x| x.is_finite()));
    // colour bleeds through the bounce: the channels differ on the floor, not on the sphere's top
    assert!((0..m.n_vertices()).any(|v| (one[v * 162] - one[v * 162 + 1]).abs() > 1e-6));
    let mut out = vec![0.0; 3];
    let e = plan.bake_range(Pass::GlossyShadowed, 0..1, &mut out, &ctl()).unwrap_err().to_string();
    assert!(e.contains("(1, 9, 9, 2)") && e.contains("162"), "{e}");
    let short = vec![0.0; 5];
    let e = plan.bake_range(Pass::GlossyInterreflected { diffuse: &short }, 0..1, &mut vec![0.0; 162], &ctl()).unwrap_err().to_string();
    assert!(e.contains("diffuse transfer"), "{e}");
    let e = glossy_view_transfer(&one[1..], 2, &m.positions, plan.normals(), [0.0, 0.0, 9.0], &[1.0, 0.5, 0.2], true, Threads::Count(1)).unwrap_err().to_string();
    assert!(e.contains("glossy") && e.contains("9, 9, 2"), "{e}");
    let e = glossy_view_transfer(&one, 2, &m.positions, plan.normals(), [f64::NAN, 0.0, 9.0], &[1.0, 0.5, 0.2], true, Threads::Count(1)).unwrap_err().to_string();
    assert!(e.contains("eye"), "{e}");
    let e = glossy_view_transfer(&one, 2, &m.positions, plan.normals(), [0.0, 0.0, 9.0], &[1.0, f64::NAN, 0.2], true, Threads::Count(1)).unwrap_err().to_string();
    assert!(e.contains("lobe") && e.contains("l = 1"), "{e}");
}
