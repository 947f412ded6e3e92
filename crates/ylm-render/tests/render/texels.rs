//! Per-texel transfer: the atlas's texels against the closed-form positions of a UV layout,
//! points baked at vertices against the vertex bake (every mode), bilinear lookups against
//! linear functions (reproduced exactly), and rendering from texels against rendering from
//! vertices.

use super::common::{icosphere, merge, mesh, plane, Rng, RNG_SEED};
use ylm_core::Threads;
use ylm_io::mesh::{Mesh, UvLayer};
use ylm_render::shading::{trace, trace_texels, Background, TraceOptions};
use ylm_render::texels::Coverage;
use ylm_render::{Albedo, BakeControl, Camera, RenderError, SurfacePoint, TexelAtlas, TexelTransfer, TransferKind, TransferOptions, TransferPlan};

/// Rounding of a few operations on O(1) values.
const EXACT: f64 = 1e-13;

fn ctl(threads: usize) -> BakeControl<'static> {
    BakeControl { threads: Threads::Count(threads), ..Default::default() }
}

/// The unit square [0, 1]² in z = 0 as two triangles, with (u, v) = (s x, y).
fn square(s: f64) -> Mesh {
    let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let tris = vec![[0, 1, 2], [0, 2, 3]];
    let uv = pos.iter().map(|p| [s * p[0], p[1]]).collect();
    let mut m = Mesh::new(pos, tris.clone(), None).unwrap().with_uvs(UvLayer::per_vertex(uv, &tris)).unwrap();
    m.clean().unwrap();
    m
}

/// The surface point's position, interpolated from the triangle's corners.
fn position(m: &Mesh, p: &SurfacePoint) -> [f64; 3] {
    let t = m.triangles[p.triangle as usize];
    [0, 1, 2].map(|a| (0..3).map(|c| p.bary[c] * m.positions[t[c] as usize][a]).sum())
}

/// Texel (x, y) of a W × H atlas has its centre at u = (x + ½)/W, v = 1 − (y + ½)/H (row 0
/// at the top): on the square with (u, v) = (x, y) each texel's point is that (u, v), and a
/// non-square atlas tells the axes apart.
#[test]
fn texel_centres_land_where_the_uv_layout_puts_them() {
    let m = square(1.0);
    let (w, h) = (8, 4);
    let atlas = TexelAtlas::new(&m, w, h, 2).unwrap();
    assert_eq!(atlas.points().len(), w * h);
    assert!(atlas.coverage().iter().all(|&c| c == Coverage::Inside as u8));
    for (p, &t) in atlas.points().iter().zip(atlas.texels()) {
        let (x, y) = (t as usize % w, t as usize / w);
        let want = [(x as f64 + 0.5) / w as f64, 1.0 - (y as f64 + 0.5) / h as f64, 0.0];
        let got = position(&m, p);
        assert!((0..3).all(|a| (got[a] - want[a]).abs() < EXACT), "texel ({x}, {y}): {got:?} vs {want:?}");
        assert!(p.bary.iter().all(|b| *b >= 0.0) && (p.bary.iter().sum::<f64>() - 1.0).abs() < EXACT);
    }
    assert_eq!((atlas.overlapping(), atlas.degenerate_uv()), (0, 0));
}

/// The square mapped to the left half (u = x / 2) of an 8 × 4 atlas with a gutter of 1
/// texel: columns 0..4 are inside; column 4 (centre 0.5 texel from the edge u = ½) is gutter,
/// baked at the closest point of the edge x = 1; columns 5.. (1.5 texels away) are empty.
#[test]
fn the_gutter_holds_the_closest_point_of_the_chart_and_the_rest_is_empty() {
    let m = square(0.5);
    let (w, h) = (8, 4);
    let atlas = TexelAtlas::new(&m, w, h, 1).unwrap();
    for y in 0..h {
        for x in 0..w {
            let want = match x {
                0..=3 => Coverage::Inside,
                4 => Coverage::Gutter,
                _ => Coverage::Empty,
            };
            assert_eq!(atlas.coverage()[y * w + x], want as u8, "texel ({x}, {y})");
        }
    }
    for (p, &t) in atlas.points().iter().zip(atlas.texels()) {
        let (x, y) = (t as usize % w, t as usize / w);
        let got = position(&m, p);
        let want_x = if x == 4 { 1.0 } else { 2.0 * (x as f64 + 0.5) / w as f64 };
        let want = [want_x, 1.0 - (y as f64 + 0.5) / h as f64, 0.0];
        assert!((0..3).all(|a| (got[a] - want[a]).abs() < EXACT), "texel ({x}, {y}): {got:?} vs {want:?}");
    }
    // padding 0: no gutter
    let tight = TexelAtlas::new(&m, w, h, 0).unwrap();
    assert!(tight.coverage().iter().all(|&c| c != Coverage::Gutter as u8));
    assert_eq!(tight.points().len(), 4 * h);
    // values scatter to their texels, zeros elsewhere
    let vals: Vec<f64> = (0..atlas.points().len() * 2).map(|i| i as f64).collect();
    let img = atlas.image(&vals, 2).unwrap();
    for (k, &t) in atlas.texels().iter().enumerate() {
        assert_eq!(img[t as usize * 2 + 1], (2 * k + 1) as f32);
    }
    assert_eq!(img[(w - 1) * 2], 0.0);
    assert!(matches!(atlas.image(&vals[1..], 2), Err(RenderError::ShapeMismatch { .. })));
}

/// Two triangles sharing one UV triangle: the centres strictly inside both are counted and
/// the first triangle holds them; a triangle with no UV area is counted as degenerate.
#[test]
fn overlapping_charts_and_degenerate_uv_triangles_are_counted() {
    let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [2.0, 0.0, 0.0]];
    let tris = vec![[0, 1, 2], [3, 4, 5], [1, 6, 2]];
    let uv = UvLayer { coords: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.5]], triangles: vec![[0, 1, 2], [0, 1, 2], [3, 3, 3]] };
    let m = Mesh::new(pos, tris, None).unwrap().with_uvs(uv).unwrap();
    let atlas = TexelAtlas::new(&m, 16, 16, 0).unwrap();
    assert_eq!(atlas.degenerate_uv(), 1);
    // centres strictly below the diagonal u + v = 1 (none lies on it: 16 is even)
    assert_eq!(atlas.overlapping(), 16 * 15 / 2 + 8 - 8, "{}", atlas.overlapping());
    assert!(atlas.points().iter().all(|p| p.triangle == 0));
}

/// Plane under a sphere (the scene of `transfer::plane_under_a_sphere_matches_the_spherical_cap`):
/// a point placed exactly at a vertex bakes that vertex's row, for the unshadowed,
/// shadowed and interreflected transfer. The interreflected point row is one shadowed pass
/// plus one bounce gathering Σ_{b<N_b} T^b; the vertex row is T^S + T^1 + T^2, so they agree
/// to rounding (the bounce is linear in what it gathers). The texel over the origin of a
/// 65 × 65 atlas is that vertex, and the bits do not depend on the thread count.
#[test]
fn points_at_vertices_bake_the_vertex_rows_in_every_mode() {
    let k = 8;
    let (sp, st) = icosphere(2, 1.0, [0.0, 0.0, 2.0]);
    let nsp = sp.len();
    let mut m = mesh(merge(&[plane(50.0, k), (sp, st)]));
    // UV: the plane's (x, y) mapped onto [0, 1]²; the sphere's corners all at (2, 2), no area
    let uv: Vec<[f64; 2]> = m.positions.iter().enumerate().map(|(i, p)| if i < m.n_vertices() - nsp { [(p[0] + 50.0) / 100.0, (p[1] + 50.0) / 100.0] } else { [2.0, 2.0] }).collect();
    let tris = m.triangles.clone();
    m = m.with_uvs(UvLayer::per_vertex(uv, &tris)).unwrap();
    let opts = TransferOptions { l_max: 3, n_samples: 512, albedo: Albedo::PerVertex((0..m.n_vertices()).map(|v| 0.5 + 0.4 * (v % 3) as f64 / 2.0).collect()), ..Default::default() };
    let plan = TransferPlan::new(&m, &opts).unwrap();
    let v0 = (k / 2) * (k + 1) + k / 2;
    assert_eq!(m.positions[v0], [0.0; 3]);
    // one-hot points at a few plane and sphere vertices
    let mut points = Vec::new();
    let mut verts = Vec::new();
    for v in [v0, 0, 13, m.n_vertices() - 1, m.n_vertices() - nsp + 7] {
        let (f, t) = m.triangles.iter().enumerate().find(|(_, t)| t.contains(&(v as u32))).unwrap();
        let mut bary = [0.0; 3];
        bary[t.iter().position(|&i| i as usize == v).unwrap()] = 1.0;
        points.push(SurfacePoint { triangle: f as u32, bary });
        verts.push(v);
    }
    let n = plan.row_len();
    for kind in [TransferKind::Unshadowed, TransferKind::Shadowed, TransferKind::Interreflected { bounces: 2 }] {
        let vt = plan.bake(kind, &ctl(2)).unwrap();
        let pt = plan.bake_points(&points, kind, &ctl(2)).unwrap();
        for (j, &v) in verts.iter().enumerate() {
            let (a, b) = (&pt[j * n..(j + 1) * n], &vt[v * n..(v + 1) * n]);
            let err = a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(err < 1e-12, "{kind:?} vertex {v}: {err:e}");
            assert!(b.iter().any(|x| x.abs() > 1e-3), "{kind:?} vertex {v}: zero row");
        }
        if kind == TransferKind::Shadowed {
            // the atlas texel over the origin
            let atlas = TexelAtlas::new(&m, 65, 65, 2).unwrap();
            assert_eq!(atlas.degenerate_uv(), m.n_triangles() - 2 * k * k);
            let i = atlas.texels().iter().position(|&t| t == 32 * 65 + 32).unwrap();
            let p = atlas.points()[i];
            let tx = plan.bake_points(&[p], kind, &ctl(1)).unwrap();
            let err = tx.iter().zip(&vt[v0 * n..(v0 + 1) * n]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(err < 1e-12, "texel over the origin: {err:e}");
            let all1 = plan.bake_points(atlas.points(), kind, &ctl(1)).unwrap();
            let all2 = plan.bake_points(atlas.points(), kind, &ctl(2)).unwrap();
            assert!(all1.iter().zip(&all2).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}

/// Bilinear lookups reproduce a function linear in the texel coordinates exactly (to f32
/// rounding of the stored values) between the outermost texel centres, and clamp outside.
#[test]
fn bilinear_lookups_reproduce_linear_functions() {
    let (w, h, n, c) = (7, 5, 4, 2);
    let f = |x: f64, y: f64, i: usize| 0.25 + 0.5 * x - 0.125 * y + i as f64;
    let mut vals = vec![0.0f32; w * h * n * c];
    for y in 0..h {
        for x in 0..w {
            for i in 0..n * c {
                vals[(y * w + x) * n * c + i] = f(x as f64, y as f64, i) as f32;
            }
        }
    }
    let tt = TexelTransfer::new(w, h, n, c, vals).unwrap();
    let mut rng = Rng::new(RNG_SEED);
    for _ in 0..200 {
        let (u, v) = (rng.range(0.5 / w as f64, 1.0 - 0.5 / w as f64), rng.range(0.5 / h as f64, 1.0 - 0.5 / h as f64));
        let (x, y) = (u * w as f64 - 0.5, (1.0 - v) * h as f64 - 0.5);
        let mut acc = vec![0.0; n * c];
        tt.sample([u, v], 2.0, &mut acc);
        for i in 0..n * c {
            assert!((acc[i] - 2.0 * f(x, y, i)).abs() < 1e-5, "({u}, {v}) [{i}]: {} vs {}", acc[i], 2.0 * f(x, y, i));
        }
    }
    // outside: clamped to the corner texel (x = 0, y = h − 1 is the lower left)
    let mut acc = vec![0.0; n * c];
    tt.sample([-3.0, -3.0], 1.0, &mut acc);
    assert!((acc[1] - f(0.0, (h - 1) as f64, 1)).abs() < 1e-6);
    assert!(TexelTransfer::new(w, h, 3, c, vec![0.0; w * h * 3 * c]).is_err());
    assert!(matches!(TexelTransfer::new(w, h, n, c, vec![0.0; 5]), Err(RenderError::ShapeMismatch { .. })));
}

/// A plane seen from above, with a transfer linear in position (T_i = a_i + b_i x + c_i y)
/// given per vertex and per texel (the same function at the texel centres): barycentric and
/// bilinear interpolation are both exact for it, so the two renders agree to f32 rounding
/// wherever the view stays half a texel inside the chart.
#[test]
fn rendering_from_texels_matches_rendering_from_vertices_for_linear_transfer() {
    let (pp, pt) = plane(1.0, 6);
    let tris = pt.clone();
    let uv: Vec<[f64; 2]> = pp.iter().map(|p| [(p[0] + 1.0) / 2.0, (p[1] + 1.0) / 2.0]).collect();
    let m = Mesh::new(pp.clone(), pt, None).unwrap().with_uvs(UvLayer::per_vertex(uv, &tris)).unwrap();
    let n = 4;
    let t = |x: f64, y: f64, i: usize| 0.5 + 0.1 * i as f64 + (0.2 + 0.05 * i as f64) * x - 0.3 * y;
    let vt: Vec<f64> = pp.iter().flat_map(|p| (0..n).map(move |i| t(p[0], p[1], i))).collect();
    let (w, h) = (32, 32);
    let mut tv = vec![0.0f32; w * h * n];
    for y in 0..h {
        for x in 0..w {
            let (u, v) = ((x as f64 + 0.5) / w as f64, 1.0 - (y as f64 + 0.5) / h as f64);
            for i in 0..n {
                tv[(y * w + x) * n + i] = t(2.0 * u - 1.0, 2.0 * v - 1.0, i) as f32;
            }
        }
    }
    let texels = TexelTransfer::new(w, h, n, 1, tv).unwrap();
    let bvh = ylm_render::Bvh::new(&m.positions, &m.triangles).unwrap();
    // looking down at the middle: the view spans about ±0.55 of the ±1 plane
    let cam = Camera::look_at([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 20.0).unwrap();
    let opts = TraceOptions { width: 40, height: 30, supersample: 2, background: Background::Black, cs_phase: true, threads: Threads::Count(2) };
    let a = trace(&bvh, &m.triangles, &vt, n, &cam, &opts).unwrap();
    let b = trace_texels(&bvh, m.uvs.as_ref().unwrap(), &texels, None, &cam, &opts).unwrap();
    assert!(a.coverage.iter().all(|&c| c == 1.0) && a.coverage == b.coverage);
    let err = a.planes.iter().zip(&b.planes).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    assert!(err < 1e-5, "{err:e}");
}

#[test]
fn bad_atlases_and_points_are_errors() {
    let m = square(1.0);
    let bare = Mesh::new(m.positions.clone(), m.triangles.clone(), None).unwrap();
    let e = TexelAtlas::new(&bare, 8, 8, 1).unwrap_err();
    assert!(matches!(e, RenderError::InvalidArgument { name: "uvs", .. }) && e.to_string().contains("texture coordinates"), "{e}");
    assert!(matches!(TexelAtlas::new(&m, 0, 8, 1), Err(RenderError::InvalidArgument { name: "size", .. })));
    assert!(matches!(TexelAtlas::new(&m, 1 << 14, 1 << 14, 1), Err(RenderError::InvalidArgument { name: "size", .. })));
    assert!(matches!(TexelAtlas::new(&m, 8, 8, 65), Err(RenderError::InvalidArgument { name: "padding", .. })));
    let plan = TransferPlan::new(&m, &TransferOptions::default()).unwrap();
    for (p, what) in [
        (SurfacePoint { triangle: 2, bary: [1.0, 0.0, 0.0] }, "triangle 2"),
        (SurfacePoint { triangle: 0, bary: [0.5, 0.6, 0.0] }, "[0.5, 0.6, 0.0]"),
        (SurfacePoint { triangle: 0, bary: [f64::NAN, 0.5, 0.5] }, "NaN"),
        (SurfacePoint { triangle: 0, bary: [1.5, -0.5, 0.0] }, "-0.5"),
    ] {
        let good = SurfacePoint { triangle: 1, bary: [0.2, 0.3, 0.5] };
        let e = plan.bake_points(&[good, p], TransferKind::Shadowed, &ctl(1)).unwrap_err();
        assert!(matches!(e, RenderError::InvalidArgument { name: "points", .. }) && e.to_string().contains("point 1") && e.to_string().contains(what), "{e}");
    }
}

/// The demo's texel scene (`ylm_render::scene::texel_demo_scene`): at the texels of the
/// ground under the ball, the shadowed transfer is the closed form of a point on a plane
/// under a sphere, which the ground's few vertices cannot interpolate. A cap of half-angle α
/// whose axis is β from the normal, wholly above the horizon, hides $\int \cos\theta\,d\omega
/// = \pi \sin^2\alpha \cos\beta$ of the cosine lobe, so under a unit constant light
/// ($L_{00} = \sqrt{4\pi}$) the exit radiance is $B = \rho\,(1 - \sin^2\alpha\cos\beta)$, with
/// $\sin\alpha = r/d$ at distance d from the centre.
#[test]
fn texels_hold_the_demo_contact_shadow_that_the_vertices_cannot() {
    let scene = ylm_render::scene::texel_demo_scene();
    let m = &scene.mesh;
    let rho = 0.8;
    let plan = TransferPlan::new(m, &TransferOptions { l_max: 2, n_samples: 4096, albedo: Albedo::Uniform(rho), ..Default::default() }).unwrap();
    let n = plan.n();
    let atlas = TexelAtlas::new(m, 96, 96, 1).unwrap();
    let texels = plan.bake_points(atlas.points(), TransferKind::Shadowed, &ctl(2)).unwrap();
    let vertex = plan.bake(TransferKind::Shadowed, &ctl(2)).unwrap();
    let s4pi = (4.0 * std::f64::consts::PI).sqrt();
    // the ball: centre and radius of `texel_demo_scene`
    let (c, r) = ([0.3, -0.2, 0.75], 0.6);
    let mut checked = 0;
    let mut worst_vertex = 0.0f64;
    for (k, p) in atlas.points().iter().enumerate() {
        let x = position(m, p);
        let d = ((c[0] - x[0]).powi(2) + (c[1] - x[1]).powi(2) + (c[2] - x[2]).powi(2)).sqrt();
        // ground points within 0.25 of the foot of the ball (the shadow's core)
        if x[2].abs() > 1e-12 || ((x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2)).sqrt() > 0.25 {
            continue;
        }
        let cosb = (c[2] - x[2]) / d;
        let b = |radius: f64| rho * (1.0 - (radius / d).powi(2) * cosb);
        // The ball is faceted (16 rings × 32 segments, vertices on the sphere): its shadow
        // lies between those of the sphere and of the sphere inscribed in the facets, of
        // radius ≥ r cos²(π/32). 4096 Fibonacci directions then err by about 1e-3 of ρ.
        let (lo, hi) = (b(r), b(r * (std::f64::consts::PI / 32.0).cos().powi(2)));
        let want = 0.5 * (lo + hi);
        let got = s4pi * texels[k * n];
        assert!(got > lo - 2e-3 && got < hi + 2e-3, "texel {k} at {x:?}: {got}; expected {lo}..{hi}");
        let t = m.triangles[p.triangle as usize];
        let interpolated: f64 = (0..3).map(|j| p.bary[j] * s4pi * vertex[t[j] as usize * n]).sum();
        worst_vertex = worst_vertex.max((interpolated - want).abs());
        checked += 1;
    }
    assert!(checked > 20, "{checked} texels under the ball");
    assert!(worst_vertex > 0.1, "the vertices interpolate the shadow to within {worst_vertex}");
}
