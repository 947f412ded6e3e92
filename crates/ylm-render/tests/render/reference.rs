//! Rendered images against analytic reference images: the whole path (bake, primary rays
//! through the camera, barycentric interpolation of the transfer, the dot-product shading,
//! the background) compared pixel by pixel with a picture computed here in closed form from
//! the exact geometry, an exact sphere and an exact plane, which the meshes only approximate.
//!
//! Each comparison states its image-difference tolerances: a largest per-pixel error (from
//! the tessellation and sampling bounds named at each test) and a mean error, over the
//! pixels the reference classifies with a margin; pixels on silhouettes, where the polygon
//! and the exact outline disagree, are left out and counted.

use super::common::{dot, icosphere, merge, mesh, plane};
use std::f64::consts::PI;
use ylm_core::Threads;
use ylm_render::shading::{self, Background, TraceOptions};
use ylm_render::{Albedo, BakeControl, Bvh, Camera, TransferKind, TransferOptions, TransferPlan};

/// f32 storage of the transfer image and f32 shading of O(1) values.
const F32_SHADING: f64 = 2e-6;

/// The nearest ray parameter t > 0 where `eye + t d` meets the sphere (`c`, `r`), if any;
/// `d` is a unit vector.
fn ray_sphere(eye: [f64; 3], d: [f64; 3], c: [f64; 3], r: f64) -> Option<f64> {
    let oc = [eye[0] - c[0], eye[1] - c[1], eye[2] - c[2]];
    let b = dot(oc, d);
    let disc = b * b - (dot(oc, oc) - r * r);
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t > 0.0).then_some(t)
}

/// Distance from the point `c` to the ray `eye + t d` (t ≥ 0), `d` unit.
fn ray_distance(eye: [f64; 3], d: [f64; 3], c: [f64; 3]) -> f64 {
    let oc = [c[0] - eye[0], c[1] - eye[1], c[2] - eye[2]];
    let t = dot(oc, d).max(0.0);
    let p = [eye[0] + t * d[0] - c[0], eye[1] + t * d[1] - c[1], eye[2] + t * d[2] - c[2]];
    dot(p, p).sqrt()
}

/// Largest and mean absolute difference over the compared pixels, and their number.
struct Diff {
    max: f64,
    sum: f64,
    count: usize,
}

impl Diff {
    fn new() -> Diff {
        Diff { max: 0.0, sum: 0.0, count: 0 }
    }
    fn add(&mut self, got: f64, want: f64) {
        let e = (got - want).abs();
        self.max = self.max.max(e);
        self.sum += e;
        self.count += 1;
    }
    fn mean(&self) -> f64 {
        self.sum / self.count as f64
    }
}

/// A unit sphere (icosphere, level 4) under the light $L(\omega) = a + b\,\omega_z + c\,\omega_x$,
/// unshadowed diffuse transfer with albedo ρ. In closed form the exit radiance at a point of
/// normal n is $\frac{\rho}{\pi}(\hat A_0 a + \hat A_1 (b n_z + c n_x)) = \rho(a + \tfrac23(b n_z + c n_x))$,
/// and a pixel whose ray misses shows $L(\mathbf d)$ itself (l ≤ 1: the SH reconstruction is
/// exact). The x term tells left from right and the z term top from bottom: a mirrored image
/// or a flipped phase misses by up to $\tfrac43\rho\,|c|$.
#[test]
fn a_lit_sphere_matches_its_analytic_image() {
    let (a, b, c, rho) = (1.0, 0.5, -0.3, 0.8);
    let level = 4;
    let m = mesh(icosphere(level, 1.0, [0.0; 3]));
    let opts = TransferOptions { l_max: 2, albedo: Albedo::Uniform(rho), ..Default::default() };
    let plan = TransferPlan::new(&m, &opts).unwrap();
    let t = plan.bake(TransferKind::Unshadowed, &BakeControl::default()).unwrap();
    let n = plan.n();
    // L = a + b z + c x with cs_phase: y_00 = 1/√(4π), y_10 = √(3/4π) z, y_11 = −√(3/4π) x.
    let mut light = vec![0.0f32; n];
    light[0] = (a * (4.0 * PI).sqrt()) as f32;
    light[2] = (b * (4.0 * PI / 3.0).sqrt()) as f32;
    light[3] = (-c * (4.0 * PI / 3.0).sqrt()) as f32;

    let cam = Camera::look_at([0.0, -4.0, 1.0], [0.0; 3], [0.0, 0.0, 1.0], 40.0).unwrap();
    let (w, h) = (64, 48);
    let bvh = Bvh::new(&m.positions, &m.triangles).unwrap();
    let topts = TraceOptions { width: w, height: h, supersample: 1, background: Background::Light, cs_phase: true, threads: Threads::Count(2) };
    let img = shading::trace(&bvh, &m.triangles, &t, n, &cam, &topts).unwrap();
    let out = shading::shade(&img, &light, 1, Threads::Count(1)).unwrap();

    // Tessellation bound: level 4 edges span h ≈ 1.107 / 2⁴ rad; the interpolated normal is off
    // by at most ~h²/8 and the flat facet moves the hit point by its sagitta h²/8, which at a
    // view cosine ≥ 0.3 shifts the normal by ≤ h²/8 / 0.3. Times ρ·⅔·|(b, c)|, with a factor 2.
    let edge = 1.107 / (1u32 << level) as f64;
    let dn = edge * edge / 8.0 * (1.0 + 1.0 / 0.3);
    let tol = 2.0 * rho * 2.0 / 3.0 * (b * b + c * c).sqrt() * dn;
    let (mut surface, mut sky, mut skipped) = (Diff::new(), Diff::new(), 0);
    let (mut left, mut right) = (0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let d = cam.direction(x as f64 + 0.5, y as f64 + 0.5, w, h);
            let got = out[y * w + x] as f64;
            let miss_margin = ray_distance(cam.eye, d, [0.0; 3]) > 1.02;
            match ray_sphere(cam.eye, d, [0.0; 3], 1.0) {
                Some(s) => {
                    let p = [0, 1, 2].map(|k| cam.eye[k] + s * d[k]); // = the normal
                    if -dot(p, d) < 0.3 {
                        skipped += 1;
                        continue;
                    }
                    assert_eq!(img.coverage[y * w + x], 1.0, "({x}, {y}) should see the sphere");
                    surface.add(got, rho * (a + 2.0 / 3.0 * (b * p[2] + c * p[0])));
                    if x < w / 2 { left += got } else { right += got }
                }
                None if miss_margin => {
                    assert_eq!(img.coverage[y * w + x], 0.0, "({x}, {y}) should see the sky");
                    sky.add(got, a + b * d[2] + c * d[0]);
                }
                None => skipped += 1,
            }
        }
    }
    eprintln!("lit sphere: max {:.2e} mean {:.2e} (bound {tol:.2e}), sky max {:.2e}, {} + {} pixels, {skipped} skipped", surface.max, surface.mean(), sky.max, surface.count, sky.count);
    assert!(surface.count > 400 && sky.count > 1000 && skipped < 300, "{} {} {skipped}", surface.count, sky.count);
    assert!(sky.max < F32_SHADING * 4.0, "background: max error {:e}", sky.max);
    assert!(surface.max < tol + F32_SHADING, "sphere: max error {:e} (bound {tol:e})", surface.max);
    assert!(surface.mean() < tol / 4.0, "sphere: mean error {:e} (bound {:e})", surface.mean(), tol / 4.0);
    // c < 0: the light is brighter towards −x, the image's left half (the camera looks along +y).
    assert!(left > right, "left {left} right {right}");
}

/// A plane z = 0 under a sphere of radius R at height H, shadowed transfer, constant light of
/// unit radiance. A point p of the plane sees the sphere as a cap of half-angle α,
/// $\sin\alpha = R/D$, $D = |\mathbf c - \mathbf p|$, whose axis makes the angle β with the
/// normal, $\cos\beta = H/D$; the cap lies above the horizon (H > R) and blocks
/// $\int_{cap}\cos\theta\,d\omega = \pi\sin^2\alpha\cos\beta$, so the exit radiance is
/// $\rho\,(1 - \sin^2\alpha\cos\beta)$: a soft shadow under the sphere, $\rho(1 - R^2/H^2)$ at its
/// centre.
#[test]
fn a_shadowed_plane_matches_the_analytic_soft_shadow() {
    let (r, hc, rho) = (0.5, 1.0, 0.6);
    let centre = [0.0, 0.0, hc];
    let (half, cells) = (2.0, 40);
    let (sp, st) = icosphere(3, r, centre);
    // The polyhedron lies inside the sphere, beyond its faces' smallest distance r_in.
    let r_in = st
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| sp[i as usize]);
            let (e1, e2) = ([0, 1, 2].map(|k| b[k] - a[k]), [0, 1, 2].map(|k| c[k] - a[k]));
            let g = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            dot(g, [a[0] - centre[0], a[1] - centre[1], a[2] - centre[2]]).abs() / dot(g, g).sqrt()
        })
        .fold(f64::INFINITY, f64::min);
    let m = mesh(merge(&[plane(half, cells), (sp, st)]));
    let n_samples = 4096;
    let opts = TransferOptions { l_max: 2, n_samples, albedo: Albedo::Uniform(rho), ..Default::default() };
    let plan = TransferPlan::new(&m, &opts).unwrap();
    let ctl = BakeControl { threads: Threads::Count(2), ..Default::default() };
    let t = plan.bake(TransferKind::Shadowed, &ctl).unwrap();
    let n = plan.n();
    let mut light = vec![0.0f32; n];
    light[0] = (4.0 * PI).sqrt() as f32;

    let cam = Camera::look_at([0.0, -3.0, 3.0], [0.0, 0.3, 0.0], [0.0, 0.0, 1.0], 50.0).unwrap();
    let (w, h) = (64, 48);
    let bvh = Bvh::new(&m.positions, &m.triangles).unwrap();
    let topts = TraceOptions { width: w, height: h, supersample: 1, background: Background::Black, cs_phase: true, threads: Threads::Count(2) };
    let img = shading::trace(&bvh, &m.triangles, &t, n, &cam, &topts).unwrap();
    let out = shading::shade(&img, &light, 1, Threads::Count(1)).unwrap();

    // Bounds on the per-pixel error, absolute, for ρ = 0.6:
    // - geometry: the polyhedron's cap lies between those of radii r_in and r, so sin²α·cos β
    //   is off by at most (r² − r_in²)/H²;
    // - interpolation over cells of 0.1: |B''| ≤ 3ρR²/H⁴ under the sphere, so ≤ 0.1²/8 · 0.45;
    // - sampling: 4096 Fibonacci directions, a cap edge as discontinuity: ~1e-4 (transfer.rs).
    let geometry = rho * (r * r - r_in * r_in) / (hc * hc);
    let interp = 0.1f64.powi(2) / 8.0 * 3.0 * rho * r * r / hc.powi(4);
    let tol = 2.0 * (geometry + interp + 1e-4);
    let (mut ground, mut skipped) = (Diff::new(), 0);
    let (mut darkest, mut want_darkest) = (f64::INFINITY, f64::INFINITY);
    for y in 0..h {
        for x in 0..w {
            let d = cam.direction(x as f64 + 0.5, y as f64 + 0.5, w, h);
            let got = out[y * w + x] as f64;
            if ray_distance(cam.eye, d, centre) < 1.02 * r {
                skipped += 1; // the sphere or its outline
                continue;
            }
            if d[2] >= 0.0 {
                assert_eq!(got, 0.0, "({x}, {y}) looks up past the plane: black");
                continue;
            }
            let s = -cam.eye[2] / d[2];
            let p = [cam.eye[0] + s * d[0], cam.eye[1] + s * d[1], 0.0];
            if p[0].abs() > half - 0.05 || p[1].abs() > half - 0.05 {
                if p[0].abs() > half + 0.05 || p[1].abs() > half + 0.05 {
                    assert_eq!(img.coverage[y * w + x], 0.0, "({x}, {y}) misses the plane");
                } else {
                    skipped += 1; // the plane's edge
                }
                continue;
            }
            let dd = ((centre[0] - p[0]).powi(2) + (centre[1] - p[1]).powi(2) + hc * hc).sqrt();
            let want = rho * (1.0 - (r / dd).powi(2) * (hc / dd));
            assert_eq!(img.coverage[y * w + x], 1.0, "({x}, {y}) should see the plane");
            ground.add(got, want);
            darkest = darkest.min(got);
            want_darkest = want_darkest.min(want);
        }
    }
    eprintln!("soft shadow: max {:.2e} mean {:.2e} (bound {tol:.2e}), {} pixels, {skipped} skipped, darkest {darkest:.4} vs {want_darkest:.4}", ground.max, ground.mean(), ground.count);
    assert!(ground.count > 1000 && skipped < 600, "{} {skipped}", ground.count);
    assert!(ground.max < tol, "ground: max error {:e} (bound {tol:e})", ground.max);
    assert!(ground.mean() < tol / 4.0, "ground: mean error {:e} (bound {:e})", ground.mean(), tol / 4.0);
    // The shadow is in the picture: its darkest visible pixel is well below ρ.
    assert!(want_darkest < rho * 0.85 && (darkest - want_darkest).abs() < tol, "{darkest} vs {want_darkest}");
}
