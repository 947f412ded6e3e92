//! Shading: under a constant light every visible diffuse point leaves ρ × the radiance and
//! the background shows the light; the SIMD kernel equals a plain f64 sum; results do not
//! depend on the thread count; the camera and the procedural scenes are what they claim.

use crate::common::{Rng, RNG_SEED};
use std::f64::consts::PI;
use ylm_core::Threads;
use ylm_render::scene::{demo_scene, SceneBuilder};
use ylm_render::shading::{self, Background, TraceOptions, TransferImage};
use ylm_render::{Albedo, BakeControl, Bvh, Camera, TransferKind, TransferOptions, TransferPlan};

fn small_scene() -> ylm_render::scene::Scene {
    let mut s = SceneBuilder::new();
    s.plane([0.0, 0.0, 0.0], 4.0, 16, 0.5).sphere([0.0, 0.0, 0.8], 0.7, 12, 24, 0.9);
    s.build().unwrap()
}

#[test]
fn constant_light_gives_the_albedo_and_the_background_the_light() {
    let scene = small_scene();
    let l_max = 3;
    let opts = TransferOptions { l_max, albedo: Albedo::PerVertex(scene.albedo.clone()), ..Default::default() };
    let plan = TransferPlan::new(&scene.mesh, &opts).unwrap();
    let t = plan.bake(TransferKind::Unshadowed, &BakeControl::default()).unwrap();
    let n = plan.n();
    // L = 2 everywhere: L_00 = 2 sqrt(4π), (n, 1)
    let mut light = vec![0.0f32; n];
    light[0] = (2.0 * (4.0 * PI).sqrt()) as f32;
    let bvh = Bvh::new(&scene.mesh.positions, &scene.mesh.triangles).unwrap();
    let cam = Camera::orbit(scene.mesh.bounds().unwrap(), [0.0, 0.0, 1.0], 20.0, 30.0, 50.0).unwrap();
    let opts = TraceOptions { width: 40, height: 30, supersample: 1, background: Background::Light, cs_phase: true, threads: Threads::Count(2) };
    let img = shading::trace(&bvh, &scene.mesh.triangles, &t, n, &cam, &opts).unwrap();
    let out = shading::shade(&img, &light, 1, Threads::Count(1)).unwrap();
    let (mut ground, mut sphere, mut sky) = (0, 0, 0);
    for (v, a) in out.iter().zip(&img.coverage) {
        if *a == 0.0 {
            // y_00 = 1/sqrt(4π): the background is the light's radiance, 2
            assert!((v - 2.0).abs() < 1e-6, "background {v}");
            sky += 1;
        } else if (v - 1.0).abs() < 1e-6 {
            ground += 1; // ρ = 0.5
        } else {
            assert!((v - 1.8).abs() < 1e-6, "surface {v}"); // ρ = 0.9, or an edge blend
            sphere += 1;
        }
    }
    assert!(ground > 50 && sphere > 20 && sky > 20, "{ground} {sphere} {sky}");
    // Background::Black leaves misses at zero
    let black = shading::trace(&bvh, &scene.mesh.triangles, &t, n, &cam, &TraceOptions { background: Background::Black, ..opts }).unwrap();
    let out = shading::shade(&black, &light, 1, Threads::Count(1)).unwrap();
    assert!(out.iter().zip(&black.coverage).all(|(v, a)| *a > 0.0 || *v == 0.0));
}

#[test]
fn the_kernel_equals_a_plain_sum_and_threads_do_not_change_bits() {
    let mut rng = Rng::new(RNG_SEED);
    let (w, h, n, c) = (131, 7, 25, 3); // a width that is not a multiple of the block
    let planes: Vec<f32> = (0..w * h * n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let light: Vec<f32> = (0..n * c).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let img = TransferImage { width: w, height: h, n, channels: 1, planes, coverage: vec![1.0; w * h] };
    let one = shading::shade(&img, &light, c, Threads::Count(1)).unwrap();
    let two = shading::shade(&img, &light, c, Threads::Count(2)).unwrap();
    let seven = shading::shade(&img, &light, c, Threads::Count(7)).unwrap();
    assert_eq!(one, two);
    assert_eq!(one, seven);
    for y in 0..h {
        for x in 0..w {
            for ch in 0..c {
                let want: f64 = (0..n).map(|i| img.planes[(y * n + i) * w + x] as f64 * light[i * c + ch] as f64).sum();
                let got = one[(y * w + x) * c + ch] as f64;
                // 25 f32 products and sums of magnitude <= 1: error <= 25 * 2^-24 * 25
                assert!((got - want).abs() < 5e-5, "({x}, {y}, {ch}): {got} vs {want}");
            }
        }
    }
    // shapes are checked
    assert!(shading::shade(&img, &light[..n * 2], c, Threads::Count(1)).is_err());
    assert!(shading::shade(&img, &light, 5, Threads::Count(1)).is_err());
}

#[test]
fn tracing_is_independent_of_threads_and_matches_vertex_shading() {
    let scene = small_scene();
    let opts = TransferOptions { l_max: 2, n_samples: 64, albedo: Albedo::PerVertex(scene.albedo.clone()), ..Default::default() };
    let plan = TransferPlan::new(&scene.mesh, &opts).unwrap();
    let t = plan.bake(TransferKind::Shadowed, &BakeControl::default()).unwrap();
    let n = plan.n();
    let bvh = Bvh::new(&scene.mesh.positions, &scene.mesh.triangles).unwrap();
    let cam = Camera::orbit(scene.mesh.bounds().unwrap(), [0.0, 0.0, 1.0], 200.0, 25.0, 45.0).unwrap();
    let base = TraceOptions { width: 23, height: 17, supersample: 2, background: Background::Light, cs_phase: true, threads: Threads::Count(1) };
    let a = shading::trace(&bvh, &scene.mesh.triangles, &t, n, &cam, &base).unwrap();
    let b = shading::trace(&bvh, &scene.mesh.triangles, &t, n, &cam, &TraceOptions { threads: Threads::Count(3), ..base }).unwrap();
    assert_eq!(a.planes, b.planes);
    // A pixel centre (supersample 1) on the mesh: the interpolated transfer · light equals
    // the barycentric blend of the per-vertex radiance (both linear).
    let mut rng = Rng::new(RNG_SEED ^ 3);
    let light: Vec<f64> = (0..n * 3).map(|_| rng.range(-1.0, 1.0)).collect();
    let one = TraceOptions { supersample: 1, ..base };
    let img = shading::trace(&bvh, &scene.mesh.triangles, &t, n, &cam, &one).unwrap();
    let l32: Vec<f32> = light.iter().map(|&v| v as f32).collect();
    let shaded = shading::shade(&img, &l32, 3, Threads::Count(1)).unwrap();
    let bv = shading::shade_vertices(&t, n, &light, 3).unwrap();
    let mut checked = 0;
    for y in 0..one.height {
        for x in 0..one.width {
            let d = cam.direction(x as f64 + 0.5, y as f64 + 0.5, one.width, one.height);
            let Some(hit) = bvh.intersect(cam.eye, d, f64::INFINITY) else { continue };
            let tri = scene.mesh.triangles[hit.triangle as usize];
            let w = [1.0 - hit.u - hit.v, hit.u, hit.v];
            for ch in 0..3 {
                let want: f64 = (0..3).map(|k| w[k] * bv[tri[k] as usize * 3 + ch]).sum();
                let got = shaded[(y * one.width + x) * 3 + ch] as f64;
                assert!((got - want).abs() < 1e-5 * (1.0 + want.abs()), "({x}, {y}): {got} vs {want}");
            }
            checked += 1;
        }
    }
    assert!(checked > 40, "{checked}");
}

#[test]
fn the_camera_looks_where_it_says() {
    let cam = Camera::look_at([0.0, -5.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 60.0).unwrap();
    let d = cam.direction(50.0, 25.0, 100, 50);
    assert!((d[1] - 1.0).abs() < 1e-15 && d[0].abs() < 1e-15 && d[2].abs() < 1e-15, "{d:?}");
    // the top edge of the image is fov/2 above the axis, the right edge to +x
    let top = cam.direction(50.0, 0.0, 100, 50);
    assert!((top[2].atan2(top[1]) - 30f64.to_radians()).abs() < 1e-12, "{top:?}");
    assert!(cam.direction(100.0, 25.0, 100, 50)[0] > 0.0);
    // orbit: the eye is in the asked direction and the bounding sphere fits
    let bounds = ([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]);
    let o = Camera::orbit(bounds, [0.0, 0.0, 1.0], 90.0, 0.0, 40.0).unwrap();
    assert!(o.eye[0].abs() < 1e-12 && o.eye[1] > 0.0 && o.eye[2].abs() < 1e-12, "{:?}", o.eye);
    let r = 3f64.sqrt();
    let dist = (o.eye[1]).abs();
    assert!((r / dist).asin() < 20f64.to_radians(), "sphere half-angle {} deg", (r / dist).asin().to_degrees());
    // bad cameras are errors
    assert!(Camera::look_at([0.0; 3], [0.0; 3], [0.0, 0.0, 1.0], 40.0).is_err());
    assert!(Camera::look_at([0.0, 0.0, 5.0], [0.0; 3], [0.0, 0.0, 1.0], 40.0).is_err());
    assert!(Camera::look_at([0.0, 5.0, 0.0], [0.0; 3], [0.0, 0.0, 1.0], 180.0).is_err());
    assert!(Camera::orbit(bounds, [0.0, 0.0, 1.0], 0.0, 90.0, 40.0).is_err());
}

#[test]
fn procedural_shapes_face_out_with_unit_normals() {
    let scene = demo_scene();
    let m = &scene.mesh;
    assert!(m.n_vertices() > 10_000 && scene.albedo.len() == m.n_vertices() && scene.colour.len() == m.n_vertices());
    // a red sphere and a blue torus among greys; the grey albedo is each colour's mean
    assert!(scene.colour.iter().any(|c| c[0] > 4.0 * c[1]) && scene.colour.iter().any(|c| c[2] > 2.0 * c[0]));
    assert!(scene.colour.iter().zip(&scene.albedo).all(|(c, a)| ((c[0] + c[1] + c[2]) / 3.0 - a).abs() < 1e-15));
    let normals = m.normals.as_ref().unwrap();
    for n in normals {
        assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-12);
    }
    // each non-degenerate triangle's winding normal agrees with its vertex normals
    let mut checked = 0;
    for t in &m.triangles {
        let Some(g) = ylm_io::mesh::triangle_normal(&m.positions, *t) else { continue };
        for &i in t {
            let n = normals[i as usize];
            assert!(g[0] * n[0] + g[1] * n[1] + g[2] * n[2] > 0.0, "triangle {t:?}");
        }
        checked += 1;
    }
    assert!(checked > 20_000, "{checked}");
    // a closed sphere alone: every vertex sees the whole sky above its tangent plane, so its
    // shadowed transfer is the unshadowed one up to sampling error (about 1e-3 at 256 rays)
    let mut s = SceneBuilder::new();
    s.sphere([0.0; 3], 1.0, 16, 32, 1.0);
    let sphere = s.build().unwrap();
    let plan = TransferPlan::new(&sphere.mesh, &TransferOptions { l_max: 2, n_samples: 4096, ..Default::default() }).unwrap();
    let u = plan.bake(TransferKind::Unshadowed, &BakeControl::default()).unwrap();
    let sh = plan.bake(TransferKind::Shadowed, &BakeControl::default()).unwrap();
    let worst = u.iter().zip(&sh).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst < 2e-4, "{worst}");
}

#[test]
fn a_colour_transfer_shades_each_channel_as_its_own_scalar_transfer() {
    let scene = small_scene();
    let (nv, n, c) = (scene.mesh.n_vertices(), 16, 3);
    let mut rng = Rng::new(RNG_SEED + 7);
    let transfer: Vec<f64> = (0..nv * n * c).map(|_| rng.range(-1.0, 1.0)).collect(); // (V, n, C)
    let light: Vec<f64> = (0..n * c).map(|_| rng.range(-1.0, 1.0)).collect(); // (n, C)
    let light32: Vec<f32> = light.iter().map(|&x| x as f32).collect();
    let column = |a: &[f64], k: usize| -> Vec<f64> { a.iter().skip(k).step_by(c).copied().collect() };
    let bvh = Bvh::new(&scene.mesh.positions, &scene.mesh.triangles).unwrap();
    let cam = Camera::orbit(scene.mesh.bounds().unwrap(), [0.0, 0.0, 1.0], 20.0, 30.0, 50.0).unwrap();
    let opts = TraceOptions { width: 37, height: 23, supersample: 2, background: Background::Light, cs_phase: true, threads: Threads::Count(2) };
    let img = shading::trace_channels(&bvh, &scene.mesh.triangles, &transfer, n, c, &cam, &opts).unwrap();
    assert_eq!((img.n, img.channels, img.planes.len()), (n, c, 23 * n * c * 37));
    let out = shading::shade(&img, &light32, c, Threads::Count(2)).unwrap();
    let per_vertex = shading::shade_vertices_channels(&transfer, n, &light, c).unwrap();
    for k in 0..c {
        // The oracle: channel k alone, traced and shaded as a one-channel transfer.
        let t_k = column(&transfer, k);
        let l_k: Vec<f32> = column(&light, k).iter().map(|&x| x as f32).collect();
        let one = shading::trace(&bvh, &scene.mesh.triangles, &t_k, n, &cam, &opts).unwrap();
        let want = shading::shade(&one, &l_k, 1, Threads::Count(1)).unwrap();
        let got: Vec<f32> = out.iter().skip(k).step_by(c).copied().collect();
        assert!(got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "image channel {k}");
        let want = shading::shade_vertices(&t_k, n, &column(&light, k), 1).unwrap();
        assert!(column(&per_vertex, k).iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "vertex channel {k}");
    }
    assert!(out.iter().any(|&v| v != 0.0));
    // A 3-channel image takes a 3-channel light (or none other than 1 channel in the image).
    assert!(shading::shade(&img, &light32[..2 * n], 2, Threads::Count(1)).is_err());
    assert!(shading::trace_channels(&bvh, &scene.mesh.triangles, &transfer, n, 5, &cam, &opts).is_err());
    assert!(shading::shade_vertices_channels(&transfer[1..], n, &light, c).is_err());
}
