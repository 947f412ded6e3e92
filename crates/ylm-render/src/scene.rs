//! Procedural meshes: planes, spheres, tori, boxes, and the demo scene built from them.
//!
//! Every shape comes with exact per-vertex normals (the surface's, not averaged from
//! triangles), counter-clockwise triangles seen from outside, and its own vertices (shapes
//! share none), so shadows and interreflections between them are resolved per vertex. The
//! frame is ylm's: $+z$ up, right-handed (docs/CONVENTIONS.md, row "frame").

use std::f64::consts::PI;
use ylm_io::mesh::Mesh;

/// A mesh under construction, with a diffuse albedo per vertex.
#[derive(Debug, Clone, Default)]
pub struct SceneBuilder {
    /// (V, 3)
    positions: Vec<[f64; 3]>,
    /// (V, 3), unit
    normals: Vec<[f64; 3]>,
    /// (F, 3)
    triangles: Vec<[u32; 3]>,
    /// (V,)
    albedo: Vec<f64>,
    /// (V, 3)
    colour: Vec<[f64; 3]>,
    /// (V, 2): each vertex's grid parameters (s, t) in its shape, in [0, 1]²
    st: Vec<[f64; 2]>,
    /// (V,): the texture-coordinate rectangle ((u0, v0), (u1, v1)) each vertex's (s, t) maps
    /// to, once [`SceneBuilder::chart`]ed
    rect: Vec<Option<[[f64; 2]; 2]>>,
}

/// A finished scene: the mesh (with normals) and the albedo of each vertex, grey and in
/// colour.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The triangles, with unit vertex normals.
    pub mesh: Mesh,
    /// Diffuse albedo per vertex, (V,): the shape's value, or the mean of a painted colour.
    pub albedo: Vec<f64>,
    /// Linear RGB albedo per vertex, (V, 3): `[a, a, a]` for a shape of albedo `a` unless
    /// [`SceneBuilder::paint`]ed (for `crate::Albedo::PerVertexChannels`).
    pub colour: Vec<[f64; 3]>,
}

impl Scene {
    /// The colour albedo as `crate::Albedo::PerVertexChannels` values, (V, 3) flattened.
    pub fn colour_flat(&self) -> Vec<f64> {
        self.colour.iter().flatten().copied().collect()
    }
}

fn normalise(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / l)
}

impl SceneBuilder {
    /// An empty scene.
    pub fn new() -> SceneBuilder {
        SceneBuilder::default()
    }

    /// A grid of `(nu+1) × (nv+1)` vertices `f(s, t)` with normals `g(s, t)`, `s, t ∈ [0, 1]`,
    /// two triangles per cell, wound so that `∂f/∂s × ∂f/∂t` faces out.
    fn grid(
        &mut self,
        nu: usize,
        nv: usize,
        albedo: f64,
        f: impl Fn(f64, f64) -> [f64; 3],
        g: impl Fn(f64, f64) -> [f64; 3],
    ) -> &mut Self {
        let base = self.positions.len() as u32;
        for j in 0..=nv {
            for i in 0..=nu {
                let (s, t) = (i as f64 / nu as f64, j as f64 / nv as f64);
                self.positions.push(f(s, t));
                self.normals.push(normalise(g(s, t)));
                self.albedo.push(albedo);
                self.colour.push([albedo; 3]);
                self.st.push([s, t]);
                self.rect.push(None);
            }
        }
        let row = nu as u32 + 1;
        for j in 0..nv as u32 {
            for i in 0..nu as u32 {
                let a = base + j * row + i;
                let (b, c, d) = (a + 1, a + row, a + row + 1);
                self.triangles.push([a, b, d]);
                self.triangles.push([a, d, c]);
            }
        }
        self
    }

    /// A horizontal square of side `size` centred at `center`, facing $+z$, with
    /// `cells × cells` cells.
    pub fn plane(&mut self, center: [f64; 3], size: f64, cells: usize, albedo: f64) -> &mut Self {
        let h = size / 2.0;
        self.grid(cells, cells, albedo, |s, t| [center[0] - h + size * s, center[1] - h + size * t, center[2]], |_, _| [0.0, 0.0, 1.0])
    }

    /// A sphere of `radius` at `center`: `rings` bands of latitude × `segments` of
    /// longitude (the poles are rings of coincident vertices, whose zero-area triangles a
    /// bake skips).
    pub fn sphere(&mut self, center: [f64; 3], radius: f64, rings: usize, segments: usize, albedo: f64) -> &mut Self {
        let dir = |s: f64, t: f64| {
            let (theta, phi) = (PI * (1.0 - t), 2.0 * PI * s);
            [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()]
        };
        self.grid(segments, rings, albedo, |s, t| {
            let d = dir(s, t);
            [0, 1, 2].map(|k| center[k] + radius * d[k])
        }, |s, t| {
            // at the poles the direction is exact; sin θ = 0 only there
            dir(s, t)
        })
    }

    /// A torus with tube radius `minor` around a circle of radius `major` at `center`,
    /// whose axis is the unit vector `axis`.
    #[allow(clippy::too_many_arguments)]
    pub fn torus(
        &mut self,
        center: [f64; 3],
        axis: [f64; 3],
        major: f64,
        minor: f64,
        segments: usize,
        sides: usize,
        albedo: f64,
    ) -> &mut Self {
        let w = normalise(axis);
        let a = if w[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let u = normalise(cross(a, w));
        let v = cross(w, u);
        let frame = move |s: f64, t: f64| {
            let (p, q) = (2.0 * PI * s, 2.0 * PI * t);
            let radial = [0, 1, 2].map(|k| p.cos() * u[k] + p.sin() * v[k]);
            let n = [0, 1, 2].map(|k| q.cos() * radial[k] + q.sin() * w[k]);
            (radial, n)
        };
        self.grid(segments, sides, albedo, move |s, t| {
            let (r, n) = frame(s, t);
            [0, 1, 2].map(|k| center[k] + major * r[k] + minor * n[k])
        }, move |s, t| frame(s, t).1)
    }

    /// An axis-aligned box from `min` to `max`, each face a grid of `cells × cells`.
    pub fn cuboid(&mut self, min: [f64; 3], max: [f64; 3], cells: usize, albedo: f64) -> &mut Self {
        for axis in 0..3 {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            for side in [0.0, 1.0] {
                let mut n = [0.0; 3];
                n[axis] = if side > 0.5 { 1.0 } else { -1.0 };
                let pos = move |s: f64, t: f64| {
                    // (s, t) along (a, b) on the +side; swapped on the −side to keep the winding outward
                    let (s, t) = if side > 0.5 { (s, t) } else { (t, s) };
                    let mut p = [0.0; 3];
                    p[axis] = if side > 0.5 { max[axis] } else { min[axis] };
                    p[a] = min[a] + (max[a] - min[a]) * s;
                    p[b] = min[b] + (max[b] - min[b]) * t;
                    p
                };
                self.grid(cells, cells, albedo, pos, move |_, _| n);
            }
        }
        self
    }

    /// Number of vertices so far.
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Give the vertices `vertices` (e.g. `start..self.n_vertices()` around adding a shape)
    /// the linear RGB albedo `rgb`; their grey albedo becomes its mean.
    ///
    /// # Panics
    /// If the range goes past the vertices added so far.
    pub fn paint(&mut self, vertices: std::ops::Range<usize>, rgb: [f64; 3]) -> &mut Self {
        let mean = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
        self.colour[vertices.clone()].fill(rgb);
        self.albedo[vertices].fill(mean);
        self
    }

    /// Give the vertices `vertices` (a whole shape, e.g. `start..self.n_vertices()` around
    /// adding it) texture coordinates: the shape's grid parameters (s, t) ∈ [0, 1]² mapped
    /// to the rectangle from `uv0` to `uv1` (s along u, t along v), one UV chart per shape.
    /// Charts must not overlap for a texel atlas ([`crate::texels::TexelAtlas`]). Once
    /// every vertex has a chart the mesh carries the layout ([`ylm_io::mesh::Mesh::uvs`]).
    ///
    /// # Panics
    /// If the range goes past the vertices added so far.
    pub fn chart(&mut self, vertices: std::ops::Range<usize>, uv0: [f64; 2], uv1: [f64; 2]) -> &mut Self {
        self.rect[vertices].fill(Some([uv0, uv1]));
        self
    }

    /// The finished scene, with texture coordinates when every vertex is
    /// [`SceneBuilder::chart`]ed.
    ///
    /// # Errors
    /// [`ylm_io::IoError`] if the scene is empty or has more than `u32::MAX` vertices.
    pub fn build(self) -> Result<Scene, ylm_io::IoError> {
        let uvs: Option<Vec<[f64; 2]>> = self
            .st
            .iter()
            .zip(&self.rect)
            .map(|(st, r)| r.map(|[a, b]| [0, 1].map(|k| a[k] + (b[k] - a[k]) * st[k])))
            .collect();
        let mut mesh = Mesh::new(self.positions, self.triangles, Some(self.normals))?;
        mesh.uvs = uvs.filter(|u| !u.is_empty()).map(|u| ylm_io::mesh::UvLayer::per_vertex(u, &mesh.triangles));
        mesh.validate()?;
        Ok(Scene { mesh, albedo: self.albedo, colour: self.colour })
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The demo scene: a sphere, an upright torus and a box on a ground plane, about 16k
/// vertices. `+z` up; the ground is the square $[-3, 3]^2$ at $z = 0$. A grey ground (0.7)
/// and box (0.8), a red sphere and a blue torus ([`Scene::colour`]; [`Scene::albedo`] holds
/// their means), so that interreflection shows as colour bleeding.
pub fn demo_scene() -> Scene {
    let mut s = SceneBuilder::new();
    s.plane([0.0, 0.0, 0.0], 6.0, 96, 0.7);
    let a = s.n_vertices();
    s.sphere([-1.1, 0.5, 0.75], 0.75, 32, 64, 0.8);
    let b = s.n_vertices();
    s.torus([1.0, -0.5, 0.8], [0.0, 1.0, 0.0], 0.55, 0.25, 64, 24, 0.8);
    let c = s.n_vertices();
    s.cuboid([0.2, 0.9, 0.0], [1.2, 1.9, 0.9], 10, 0.8);
    s.paint(a..b, [0.85, 0.12, 0.08]).paint(b..c, [0.1, 0.3, 0.85]);
    s.build().expect("the demo scene is a valid mesh")
}

/// The demo's per-texel scene: a ball hovering over a coarse ground, so the contact shadow
/// falls between the ground's vertices. The ground is the square $[-2, 2]^2$ at $z = 0$ in
/// 4 × 4 cells (25 vertices), albedo 0.8; the ball (radius 0.6, centre height 0.75) is red.
/// Texture coordinates: the ground fills $[0, 1] \times [0, 0.75]$, the ball's longitude ×
/// latitude the strip $[0, 1] \times [0.8, 1]$.
pub fn texel_demo_scene() -> Scene {
    let mut s = SceneBuilder::new();
    s.plane([0.0, 0.0, 0.0], 4.0, 4, 0.8);
    let a = s.n_vertices();
    s.chart(0..a, [0.0, 0.0], [1.0, 0.75]);
    s.sphere([0.3, -0.2, 0.75], 0.6, 16, 32, 0.8);
    let b = s.n_vertices();
    s.chart(a..b, [0.0, 0.8], [1.0, 1.0]).paint(a..b, [0.85, 0.12, 0.08]);
    s.build().expect("the texel demo scene is a valid mesh")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_map_each_shape_into_its_rectangle_and_only_a_fully_charted_scene_has_uvs() {
        let mut s = SceneBuilder::new();
        s.plane([0.0; 3], 2.0, 2, 1.0);
        assert!(s.clone().build().unwrap().mesh.uvs.is_none());
        s.chart(0..9, [0.5, 0.25], [1.0, 0.75]);
        let m = s.build().unwrap().mesh;
        let uv = m.uvs.as_ref().unwrap();
        // the plane's corner (-1, -1) is (s, t) = (0, 0), its corner (1, 1) is (1, 1)
        for (p, u) in m.positions.iter().zip(&uv.coords) {
            let want = [0.5 + 0.5 * (p[0] + 1.0) / 2.0, 0.25 + 0.5 * (p[1] + 1.0) / 2.0];
            assert!((u[0] - want[0]).abs() < 1e-15 && (u[1] - want[1]).abs() < 1e-15, "{p:?}: {u:?}");
        }
        assert_eq!(uv.triangles, m.triangles);
        let t = texel_demo_scene();
        let a = crate::TexelAtlas::new(&t.mesh, 64, 64, 1).unwrap();
        assert_eq!(a.overlapping(), 0);
        assert!(!a.points().is_empty());
    }
}
