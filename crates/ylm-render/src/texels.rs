//! Per-texel transfer over a UV atlas: transfer vectors baked at the texels of a texture,
//! as a light-map baker does, so shadows and bounce light keep detail finer than the mesh.
//!
//! Sloan et al. 2002 (§4, §8) store transfer per vertex or per texel; per-texel transfer
//! shades with the same dot product, $B = T(u, v)\cdot L$, the transfer looked up in a
//! texture instead of interpolated from the vertices.
//!
//! # The atlas ([`TexelAtlas`])
//!
//! A W × H texture over the mesh's texture coordinates ([`ylm_io::mesh::UvLayer`], (0, 0)
//! the lower-left corner, v up). Texel (x, y), row y = 0 at the **top** as images are
//! stored, has its centre at $u = (x + ½)/W$, $v = 1 - (y + ½)/H$. Each triangle is
//! rasterised in texel units:
//!
//! - a texel whose centre lies inside (or on the edge of) a triangle's UV image is
//!   **inside** ([`Coverage::Inside`]); its surface point has the barycentrics of the
//!   centre. Where several triangles cover a centre (overlapping UV charts), the first in
//!   mesh order wins, and [`TexelAtlas::overlapping`] counts the centres strictly inside
//!   more than one;
//! - a texel within `padding` texels (Euclidean, centre to triangle) of a triangle but inside
//!   none is **gutter** ([`Coverage::Gutter`]): it is baked at the triangle's closest point,
//!   so bilinear lookups at a chart's border read real transfer, not the black outside the
//!   chart (the dilation of light-map bakers, done by baking rather than copying);
//! - other texels are **empty** and hold zeros.
//!
//! Triangles whose UV image has no area (all corners on a line) cover no texel and are
//! counted ([`TexelAtlas::degenerate_uv`]).
//!
//! The texels' points go to [`crate::TransferPlan::bake_points`]: position, normal and
//! albedo interpolated from the triangle's vertices, so an atlas of a mesh with a uniform
//! albedo and vertex normals gives, at each texel, what a vertex at that point would get.
//!
//! # Lookups ([`TexelTransfer::sample`])
//!
//! Bilinear between the four nearest texel centres, addresses clamped to the edge. A
//! renderer looks up the (u, v) of its hit point, interpolated from the hit triangle's
//! corners ([`crate::shading::trace_texels`]).

use crate::error::RenderError;
use crate::transfer::SurfacePoint;
use ylm_io::mesh::Mesh;

/// Most texels an atlas may have, W·H.
pub const MAX_TEXELS: usize = 1 << 26;
/// The widest gutter, in texels.
pub const MAX_PADDING: usize = 64;

/// What a texel of a [`TexelAtlas`] holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Coverage {
    /// No triangle within `padding`: zeros.
    Empty = 0,
    /// Within `padding` texels of a triangle, inside none: baked at its closest point.
    Gutter = 1,
    /// The centre is inside a triangle.
    Inside = 2,
}

/// The texels of a W × H texture over a mesh's UV layout, and the surface point each
/// covered one is baked at (module docs).
#[derive(Debug, Clone)]
pub struct TexelAtlas {
    width: usize,
    height: usize,
    padding: usize,
    /// (P,): the covered texels' points, in texel order (row-major, row 0 at the top)
    points: Vec<SurfacePoint>,
    /// (P,): the texel index y·W + x of each point
    texels: Vec<u32>,
    /// (H, W): [`Coverage`] as u8
    coverage: Vec<u8>,
    overlapping: usize,
    degenerate_uv: usize,
}

fn cross2(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn sub2(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

impl TexelAtlas {
    /// Rasterise the UV layout of `mesh` into a `width` × `height` atlas with a gutter of
    /// `padding` texels.
    ///
    /// # Errors
    /// [`RenderError::InvalidArgument`] for a mesh without texture coordinates, a size of
    /// zero or above [`MAX_TEXELS`] texels, or a padding above [`MAX_PADDING`];
    /// [`RenderError::Mesh`] for an invalid mesh.
    pub fn new(mesh: &Mesh, width: usize, height: usize, padding: usize) -> Result<TexelAtlas, RenderError> {
        let bad = |name: &'static str, message: String| Err(RenderError::InvalidArgument { name, message });
        mesh.validate()?;
        let Some(uv) = &mesh.uvs else {
            return bad(
                "uvs",
                "the mesh has no texture coordinates; a texel atlas needs them (OBJ vt on every face, PLY u v, glTF TEXCOORD_0)".into(),
            );
        };
        if width == 0 || height == 0 || width.saturating_mul(height) > MAX_TEXELS {
            return bad("size", format!("{width} × {height} texels; expected 1..={MAX_TEXELS} texels in all"));
        }
        if padding > MAX_PADDING {
            return bad("padding", format!("{padding} texels; expected 0..={MAX_PADDING}"));
        }
        let (w, h) = (width, height);
        // per texel: the best (distance, triangle, barycentrics), and whether its centre is
        // strictly inside the triangle that holds it
        let mut best_d = vec![f32::INFINITY; w * h];
        let mut owner: Vec<SurfacePoint> = vec![SurfacePoint { triangle: u32::MAX, bary: [0.0; 3] }; w * h];
        let mut strict = vec![false; w * h];
        let (mut overlapping, mut degenerate_uv) = (0, 0);
        let pad = padding as f64;
        for f in 0..mesh.n_triangles() {
            let c = uv.corners(f).map(|[u, v]| [u * w as f64, (1.0 - v) * h as f64]);
            let (e1, e2) = (sub2(c[1], c[0]), sub2(c[2], c[0]));
            let d = cross2(e1, e2);
            let scale = [e1, e2, sub2(c[2], c[1])].iter().map(|e| e[0] * e[0] + e[1] * e[1]).fold(0.0, f64::max);
            if !(d.abs() > 1e-12 * scale) {
                degenerate_uv += 1;
                continue;
            }
            let lo = |k: usize| c.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) - pad - 0.5;
            let hi = |k: usize| c.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) + pad - 0.5;
            let (x0, x1) = (lo(0).floor().max(0.0), hi(0).ceil().min(w as f64 - 1.0));
            let (y0, y1) = (lo(1).floor().max(0.0), hi(1).ceil().min(h as f64 - 1.0));
            if x0 > x1 || y0 > y1 {
                continue;
            }
            for y in y0 as usize..=y1 as usize {
                for x in x0 as usize..=x1 as usize {
                    let q = [x as f64 + 0.5, y as f64 + 0.5];
                    let r = sub2(q, c[0]);
                    let (l1, l2) = (cross2(r, e2) / d, cross2(e1, r) / d);
                    let l0 = 1.0 - l1 - l2;
                    let (dist, bary, inside_strictly) = if l0 >= 0.0 && l1 >= 0.0 && l2 >= 0.0 {
                        (0.0, [l0, l1, l2], l0.min(l1).min(l2) > 1e-9)
                    } else {
                        let (dist, bary) = closest_on_edges(&c, q);
                        (dist, bary, false)
                    };
                    if dist > pad {
                        continue;
                    }
                    let t = y * w + x;
                    let df = dist as f32;
                    if df < best_d[t] {
                        best_d[t] = df;
                        owner[t] = SurfacePoint { triangle: f as u32, bary };
                        strict[t] = inside_strictly;
                    } else if df == 0.0 && best_d[t] == 0.0 && inside_strictly && strict[t] {
                        overlapping += 1;
                    }
                }
            }
        }
        let mut coverage = vec![0u8; w * h];
        let (mut points, mut texels) = (Vec::new(), Vec::new());
        for t in 0..w * h {
            if owner[t].triangle == u32::MAX {
                continue;
            }
            coverage[t] = if best_d[t] == 0.0 { Coverage::Inside as u8 } else { Coverage::Gutter as u8 };
            points.push(owner[t]);
            texels.push(t as u32);
        }
        Ok(TexelAtlas { width, height, padding, points, texels, coverage, overlapping, degenerate_uv })
    }

    /// W.
    pub fn width(&self) -> usize {
        self.width
    }

    /// H.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The gutter width in texels.
    pub fn padding(&self) -> usize {
        self.padding
    }

    /// The surface points of the covered texels, (P,), in texel order: what
    /// [`crate::TransferPlan::bake_points`] takes.
    pub fn points(&self) -> &[SurfacePoint] {
        &self.points
    }

    /// The texel index y·W + x of each point, (P,).
    pub fn texels(&self) -> &[u32] {
        &self.texels
    }

    /// (H, W) `u8`: each texel's [`Coverage`] (0 empty, 1 gutter, 2 inside).
    pub fn coverage(&self) -> &[u8] {
        &self.coverage
    }

    /// Texel centres strictly inside more than one triangle (overlapping UV charts; the
    /// first triangle in mesh order holds the texel).
    pub fn overlapping(&self) -> usize {
        self.overlapping
    }

    /// Triangles whose UV image has no area (they cover no texel).
    pub fn degenerate_uv(&self) -> usize {
        self.degenerate_uv
    }

    /// The texture of per-point rows `values` (P, k): (H, W, k) `f32`, zeros at the empty
    /// texels.
    ///
    /// # Errors
    /// [`RenderError::ShapeMismatch`] if `values` is not P rows of `k`.
    pub fn image(&self, values: &[f64], k: usize) -> Result<Vec<f32>, RenderError> {
        if values.len() != self.points.len() * k {
            return Err(RenderError::ShapeMismatch { what: format!("texel values ({}, {k})", self.points.len()), expected: self.points.len() * k, got: values.len() });
        }
        let mut out = vec![0.0f32; self.width * self.height * k];
        if k > 0 {
            for (&t, row) in self.texels.iter().zip(values.chunks_exact(k)) {
                let t = t as usize;
                out[t * k..(t + 1) * k].iter_mut().zip(row).for_each(|(o, v)| *o = *v as f32);
            }
        }
        Ok(out)
    }
}

/// The closest point to `q` on the edges of the triangle `c`: its distance and the
/// barycentrics (weights of the edge's two corners, zero for the third).
fn closest_on_edges(c: &[[f64; 2]; 3], q: [f64; 2]) -> (f64, [f64; 3]) {
    let mut best = (f64::INFINITY, [0.0; 3]);
    for (a, b) in [(0, 1), (1, 2), (2, 0)] {
        let e = sub2(c[b], c[a]);
        let len2 = e[0] * e[0] + e[1] * e[1];
        let r = sub2(q, c[a]);
        let t = if len2 > 0.0 { ((r[0] * e[0] + r[1] * e[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let p = [c[a][0] + t * e[0], c[a][1] + t * e[1]];
        let dist = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        if dist < best.0 {
            let mut bary = [0.0; 3];
            bary[a] = 1.0 - t;
            bary[b] = t;
            best = (dist, bary);
        }
    }
    best
}

/// Baked per-texel transfer: (H, W, n·C) `f32` rows, channel last.
#[derive(Debug, Clone, PartialEq)]
pub struct TexelTransfer {
    /// W.
    pub width: usize,
    /// H.
    pub height: usize,
    /// n = (l_max + 1)², SH coefficients per texel and channel.
    pub n: usize,
    /// C.
    pub channels: usize,
    /// (H, W, n, C) `f32`, row 0 at the top (v = 1).
    pub values: Vec<f32>,
}

impl TexelTransfer {
    /// A texel transfer from its parts, checked.
    ///
    /// # Errors
    /// [`RenderError::InvalidArgument`] for a zero size, `n` not a square or C outside
    /// 1..=4; [`RenderError::ShapeMismatch`] for `values` of another length.
    pub fn new(width: usize, height: usize, n: usize, channels: usize, values: Vec<f32>) -> Result<TexelTransfer, RenderError> {
        let l = (n as f64).sqrt().round() as usize;
        if width == 0 || height == 0 || width.saturating_mul(height) > MAX_TEXELS {
            return Err(RenderError::InvalidArgument { name: "size", message: format!("{width} × {height} texels; expected 1..={MAX_TEXELS} texels in all") });
        }
        if n == 0 || l * l != n {
            return Err(RenderError::InvalidArgument { name: "n", message: format!("{n}; expected a square (l_max + 1)²") });
        }
        if !(1..=crate::transfer::MAX_CHANNELS).contains(&channels) {
            return Err(RenderError::InvalidArgument { name: "channels", message: format!("{channels}; expected 1..={}", crate::transfer::MAX_CHANNELS) });
        }
        let len = width * height * n * channels;
        if values.len() != len {
            return Err(RenderError::ShapeMismatch { what: format!("texel transfer ({height}, {width}, {n}, {channels})"), expected: len, got: values.len() });
        }
        Ok(TexelTransfer { width, height, n, channels, values })
    }

    /// Add `weight` × the bilinear lookup at `uv` to `acc` (n·C,): the four texel centres
    /// around $(uW - ½, (1 - v)H - ½)$, addresses clamped to the edge.
    pub fn sample(&self, uv: [f64; 2], weight: f64, acc: &mut [f64]) {
        let k = self.n * self.channels;
        let (w, h) = (self.width, self.height);
        let fx = (uv[0] * w as f64 - 0.5).clamp(0.0, (w - 1) as f64);
        let fy = ((1.0 - uv[1]) * h as f64 - 0.5).clamp(0.0, (h - 1) as f64);
        // (NaN coordinates clamp to NaN; `as` turns them into 0, with NaN weights: callers
        // give finite (u, v), checked when the mesh was read)
        let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (ax, ay) = (fx - x0 as f64, fy - y0 as f64);
        for (x, y, wt) in [(x0, y0, (1.0 - ax) * (1.0 - ay)), (x1, y0, ax * (1.0 - ay)), (x0, y1, (1.0 - ax) * ay), (x1, y1, ax * ay)] {
            let wt = wt * weight;
            if wt == 0.0 {
                continue;
            }
            let t = (y * w + x) * k;
            acc[..k].iter_mut().zip(&self.values[t..t + k]).for_each(|(a, v)| *a += wt * *v as f64);
        }
    }
}
