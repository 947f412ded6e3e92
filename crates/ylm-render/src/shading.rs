//! Shading as dot products: a transfer image traced once, shaded under any light.
//!
//! The reflection equation of precomputed radiance transfer (Sloan et al. 2002, eq. 3) at a
//! pixel $p$ is a dot product, $B_{p,c} = \sum_i T_{p,i} L_{i,c}$, of the pixel's transfer
//! vector with the light's SH coefficients. [`trace`] casts the primary rays of a camera once
//! and stores, per pixel, the transfer vector of the surface it sees, interpolated
//! barycentrically from the vertices (and averaged over `k × k` subpixel samples); a pixel
//! whose ray misses the mesh stores $y_i(\mathbf d)$, the basis at its view direction, so the
//! same dot product gives the light's reconstructed radiance there (the background). Every
//! light, and every rotation of it, then costs one [`shade`] over the image: rotate the
//! light's coefficients (`ylm_core::rotation`), never the transfer.
//!
//! Interpolating $T$ and then taking the dot product equals interpolating the per-vertex
//! radiance $T_v\cdot L$ (both are linear), so [`shade_vertices`] + the same barycentrics
//! gives the same image; the per-pixel buffer is what a deferred renderer keeps, and what
//! the shading benchmark measures.
//!
//! A transfer with C colour channels (V, n, C) (a coloured albedo, `crate::Albedo`) shades
//! channel by channel, $B_{p,c} = \sum_i T_{p,i,c} L_{i,c}$: [`trace_channels`] keeps all
//! n·C values per pixel, and [`shade_into`] takes either kind of image.
//!
//! # Layout of a [`TransferImage`]
//! `planes`: `(H, n·C, W)` `f32`, row-planar: for image row `y`, `n·C` contiguous runs of
//! `W` values, one per coefficient and channel (index $i\,C + c$; C = 1 for a (V, n)
//! transfer). The shading kernel streams each run with SIMD, and rows are
//! independent, so rows go to threads; results do not depend on the thread count.

use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::error::RenderError;
use rayon::prelude::*;
use ylm_core::{ShEval, Threads};

/// Most pixels an image may have (`width * height * supersample²` rays ≤ 2^31 as well).
pub const MAX_PIXELS: usize = 1 << 26;

/// What a pixel whose ray misses the mesh shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Background {
    /// The light's SH reconstruction in the view direction ($y_i(\mathbf d)$ stored).
    Light,
    /// Zero radiance.
    Black,
}

/// Settings of [`trace`].
#[derive(Debug, Clone, Copy)]
pub struct TraceOptions {
    /// Image width W in pixels.
    pub width: usize,
    /// Image height H in pixels.
    pub height: usize,
    /// `k`: a `k × k` grid of samples per pixel (1 = the pixel centre).
    pub supersample: usize,
    /// What misses show.
    pub background: Background,
    /// `cs_phase` of the transfer (for the background basis values).
    pub cs_phase: bool,
    /// Threads; the image does not depend on it.
    pub threads: Threads,
}

/// Per-pixel transfer vectors of one view (see the module docs for the layout).
#[derive(Debug, Clone)]
pub struct TransferImage {
    /// W.
    pub width: usize,
    /// H.
    pub height: usize,
    /// n, SH coefficients per pixel and channel.
    pub n: usize,
    /// C, the transfer's channels (1 for a (V, n) transfer).
    pub channels: usize,
    /// `(H, n·C, W)` `f32`.
    pub planes: Vec<f32>,
    /// Fraction of each pixel's samples that hit the mesh, `(H, W)` `f32` (an alpha mask).
    pub coverage: Vec<f32>,
}

/// Trace the view of `camera` through `bvh` (built from `triangles`) and interpolate the
/// per-vertex `transfer` at each visible point.
///
/// # Shapes
/// `triangles`: (F, 3), the ones the BVH was built from; `transfer`: (V, n) `f64`
/// row-major, `n = (l_max+1)²`.
///
/// # Errors
/// [`RenderError::InvalidArgument`] for a zero or too large image or supersampling, or an
/// `n` that is not a square; [`RenderError::ShapeMismatch`] if `transfer` is not a whole
/// number of rows or a triangle indexes past them.
pub fn trace(
    bvh: &Bvh,
    triangles: &[[u32; 3]],
    transfer: &[f64],
    n: usize,
    camera: &Camera,
    opts: &TraceOptions,
) -> Result<TransferImage, RenderError> {
    trace_channels(bvh, triangles, transfer, n, 1, camera, opts)
}

/// [`trace`] for a transfer of C channels, (V, n, C) `f64` row-major (channel last); misses
/// store $y_i(\mathbf d)$ in every channel.
///
/// # Errors
/// As [`trace`], and [`RenderError::InvalidArgument`] for C outside 1..=4.
pub fn trace_channels(
    bvh: &Bvh,
    triangles: &[[u32; 3]],
    transfer: &[f64],
    n: usize,
    channels: usize,
    camera: &Camera,
    opts: &TraceOptions,
) -> Result<TransferImage, RenderError> {
    check_trace(n, channels, opts)?;
    let shape = if channels == 1 { format!("{n}") } else { format!("{n}, {channels}") };
    let row = n * channels;
    if !transfer.len().is_multiple_of(row) {
        return Err(RenderError::ShapeMismatch { what: format!("transfer (V, {shape})"), expected: (transfer.len() / row + 1) * row, got: transfer.len() });
    }
    let nv = transfer.len() / row;
    if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i as usize >= nv)) {
        return Err(RenderError::ShapeMismatch { what: format!("transfer (V, {shape}) for triangle {t:?}"), expected: (t.iter().max().copied().unwrap_or(0) as usize + 1) * row, got: transfer.len() });
    }
    let lookup = |tri: u32, b: [f64; 3], weight: f64, a: &mut [f64]| {
        let t = triangles[tri as usize];
        for j in 0..3 {
            let q = &transfer[t[j] as usize * row..(t[j] as usize + 1) * row];
            let bj = b[j] * weight;
            a.iter_mut().zip(q).for_each(|(a, q)| *a += bj * q);
        }
    };
    trace_with(bvh, n, channels, camera, opts, &lookup)
}

/// Trace the view of `camera` through `bvh` and look up per-texel transfer at each visible
/// point: the hit's (u, v), interpolated from its triangle's corners in `uvs`, sampled
/// bilinearly from `texels` ([`crate::texels::TexelTransfer::sample`]), plus, with
/// `vertex_extra = Some((triangles, extra))`, the per-vertex rows `extra` (V, n·C)
/// interpolated barycentrically (e.g. a glossy view transfer, which stays per vertex).
///
/// # Shapes
/// `uvs`: the layer of the mesh the BVH was built from (one corner triple per triangle).
///
/// # Errors
/// As [`trace`]; [`RenderError::ShapeMismatch`] if `uvs` has fewer triangles than the BVH.
pub fn trace_texels(
    bvh: &Bvh,
    uvs: &ylm_io::mesh::UvLayer,
    texels: &crate::texels::TexelTransfer,
    vertex_extra: Option<(&[[u32; 3]], &[f64])>,
    camera: &Camera,
    opts: &TraceOptions,
) -> Result<TransferImage, RenderError> {
    check_trace(texels.n, texels.channels, opts)?;
    let row = texels.n * texels.channels;
    if let Some((triangles, extra)) = vertex_extra {
        let nv = extra.len() / row;
        if !extra.len().is_multiple_of(row) || triangles.iter().any(|t| t.iter().any(|&i| i as usize >= nv)) {
            return Err(RenderError::ShapeMismatch { what: format!("vertex transfer (V, {row}) added to the texels"), expected: (triangles.iter().flatten().max().copied().unwrap_or(0) as usize + 1) * row, got: extra.len() });
        }
    }
    if uvs.triangles.len() < bvh.n_triangles() {
        return Err(RenderError::ShapeMismatch { what: "texture coordinates (F, 3) of the mesh".into(), expected: bvh.n_triangles(), got: uvs.triangles.len() });
    }
    if let Some(f) = uvs.triangles.iter().position(|t| t.iter().any(|&i| i as usize >= uvs.coords.len())) {
        return Err(RenderError::ShapeMismatch { what: format!("texture coordinates for triangle {f}"), expected: uvs.coords.len(), got: uvs.triangles[f].iter().max().copied().unwrap_or(0) as usize + 1 });
    }
    let lookup = |tri: u32, b: [f64; 3], weight: f64, a: &mut [f64]| {
        let c = uvs.corners(tri as usize);
        let uv = [0, 1].map(|k| b[0] * c[0][k] + b[1] * c[1][k] + b[2] * c[2][k]);
        texels.sample(uv, weight, a);
        if let Some((triangles, extra)) = vertex_extra {
            let t = triangles[tri as usize];
            for j in 0..3 {
                let q = &extra[t[j] as usize * row..(t[j] as usize + 1) * row];
                let bj = b[j] * weight;
                a.iter_mut().zip(q).for_each(|(a, q)| *a += bj * q);
            }
        }
    };
    trace_with(bvh, texels.n, texels.channels, camera, opts, &lookup)
}

/// The checks of [`trace`] on the image and the transfer's shape.
fn check_trace(n: usize, channels: usize, opts: &TraceOptions) -> Result<(), RenderError> {
    let (w, h, k) = (opts.width, opts.height, opts.supersample);
    let bad = |name: &'static str, message: String| RenderError::InvalidArgument { name, message };
    if w == 0 || h == 0 || w.saturating_mul(h) > MAX_PIXELS {
        return Err(bad("size", format!("{w} × {h}; expected 1..={MAX_PIXELS} pixels")));
    }
    if k == 0 || k > 16 || w * h * k * k > 1 << 31 {
        return Err(bad("supersample", format!("{k}; expected 1..=16 with at most 2^31 rays in all")));
    }
    let l = (n as f64).sqrt().round() as usize;
    if n == 0 || l * l != n {
        return Err(bad("n", format!("{n}; expected a square (l_max + 1)²")));
    }
    if !(1..=crate::transfer::MAX_CHANNELS).contains(&channels) {
        return Err(bad("channels", format!("{channels}; expected 1..={}", crate::transfer::MAX_CHANNELS)));
    }
    Ok(())
}

/// A per-hit transfer lookup: `(triangle, barycentrics, weight, acc)` adds weight × the
/// transfer at the hit to `acc` (n·C,).
type Lookup<'a> = dyn Fn(u32, [f64; 3], f64, &mut [f64]) + Sync + 'a;

/// The tracing loop of [`trace_channels`] and [`trace_texels`] (checked by the caller).
fn trace_with(bvh: &Bvh, n: usize, channels: usize, camera: &Camera, opts: &TraceOptions, lookup: &Lookup<'_>) -> Result<TransferImage, RenderError> {
    let (w, h, k) = (opts.width, opts.height, opts.supersample);
    let l = (n as f64).sqrt().round() as usize;
    let (sh_n, n) = (n, n * channels); // n is the row length from here on
    let eval = ShEval::<f64>::new(l - 1, opts.cs_phase, false)?;
    let mut planes = vec![0.0f32; h * n * w];
    let mut coverage = vec![0.0f32; h * w];
    let inv = 1.0 / (k * k) as f64;
    let row = |(y, (plane, cov)): (usize, (&mut [f32], &mut [f32]))| -> Result<(), RenderError> {
        let mut acc = vec![0.0f64; w * n]; // (W, n)
        let mut miss_dirs: Vec<f64> = Vec::new();
        let mut miss_px: Vec<usize> = Vec::new();
        for x in 0..w {
            let mut hits = 0usize;
            for sy in 0..k {
                for sx in 0..k {
                    let (px, py) = (x as f64 + (sx as f64 + 0.5) / k as f64, y as f64 + (sy as f64 + 0.5) / k as f64);
                    let d = camera.direction(px, py, w, h);
                    match bvh.intersect(camera.eye, d, f64::INFINITY) {
                        Some(hit) => {
                            hits += 1;
                            let b = [1.0 - hit.u - hit.v, hit.u, hit.v];
                            lookup(hit.triangle, b, inv, &mut acc[x * n..(x + 1) * n]);
                        }
                        None if opts.background == Background::Light => {
                            miss_dirs.extend_from_slice(&d);
                            miss_px.push(x);
                        }
                        None => {}
                    }
                }
            }
            cov[x] = (hits as f64 * inv) as f32;
        }
        if !miss_px.is_empty() {
            let mut y_vals = vec![0.0f64; miss_px.len() * sh_n];
            eval.eval_xyz_into(&miss_dirs, &mut y_vals, None, Threads::Count(1))?;
            for (x, yv) in miss_px.iter().zip(y_vals.chunks_exact(sh_n)) {
                let a = acc[x * n..(x + 1) * n].chunks_exact_mut(channels);
                a.zip(yv).for_each(|(a, y)| a.iter_mut().for_each(|a| *a += inv * y));
            }
        }
        for i in 0..n {
            for x in 0..w {
                plane[i * w + x] = acc[x * n + i] as f32;
            }
        }
        Ok(())
    };
    let work = planes.par_chunks_mut(n * w).zip(coverage.par_chunks_mut(w)).enumerate();
    ylm_core::parallel::install(opts.threads, || work.try_for_each(row))?;
    Ok(TransferImage { width: w, height: h, n: sh_n, channels, planes, coverage })
}

/// One image row, `out` (W, C). A one-channel image (`per_channel = false`, `planes`
/// (n, W)): `out[x, c] = Σ_i light[i, c] · planes[i, x]`. A C-channel image (`planes`
/// (n·C, W)): `out[x, c] = Σ_i light[i, c] · planes[i·C + c, x]`. AVX2 + FMA where the CPU
/// has them (16 pixels × C accumulators held in registers), else a portable loop.
fn shade_row(planes: &[f32], light: &[f32], c: usize, per_channel: bool, w: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the functions are compiled for.
        unsafe {
            if per_channel {
                shade_row_channels_avx2(planes, light, c, w, out)
            } else {
                shade_row_avx2(planes, light, c, w, out)
            }
        };
        return;
    }
    shade_row_portable(planes, light, c, per_channel, w, 0, out);
}

/// Pixels `x0..w` of [`shade_row`], one at a time (also the tail of the AVX2 kernels).
fn shade_row_portable(planes: &[f32], light: &[f32], c: usize, per_channel: bool, w: usize, x0: usize, out: &mut [f32]) {
    let n = light.len() / c;
    // plane of (i, ch): i for a one-channel image, i·C + ch for a C-channel one
    let (stride, step) = if per_channel { (c, 1) } else { (1, 0) };
    for x in x0..w {
        for ch in 0..c {
            let mut a = 0.0f32;
            for i in 0..n {
                a += light[i * c + ch] * planes[(i * stride + ch * step) * w + x];
            }
            out[x * c + ch] = a;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn shade_row_channels_avx2(planes: &[f32], light: &[f32], c: usize, w: usize, out: &mut [f32]) {
    use std::arch::x86_64::*;
    const B: usize = 16;
    let n = light.len() / c;
    assert!(planes.len() >= n * c * w && out.len() >= w * c && (1..=4).contains(&c));
    let full = w / B * B;
    let mut tmp = [0.0f32; B];
    for x0 in (0..full).step_by(B) {
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        for i in 0..n {
            for ch in 0..c {
                // SAFETY: (i·C + ch)·w + x0 + 16 <= n·C·w, checked above.
                let p = planes.as_ptr().add((i * c + ch) * w + x0);
                let l = _mm256_set1_ps(*light.get_unchecked(i * c + ch));
                acc[ch][0] = _mm256_fmadd_ps(l, _mm256_loadu_ps(p), acc[ch][0]);
                acc[ch][1] = _mm256_fmadd_ps(l, _mm256_loadu_ps(p.add(8)), acc[ch][1]);
            }
        }
        for ch in 0..c {
            _mm256_storeu_ps(tmp.as_mut_ptr(), acc[ch][0]);
            _mm256_storeu_ps(tmp.as_mut_ptr().add(8), acc[ch][1]);
            for (k, v) in tmp.iter().enumerate() {
                out[(x0 + k) * c + ch] = *v;
            }
        }
    }
    shade_row_portable(planes, light, c, true, w, full, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn shade_row_avx2(planes: &[f32], light: &[f32], c: usize, w: usize, out: &mut [f32]) {
    use std::arch::x86_64::*;
    const B: usize = 16;
    let n = light.len() / c;
    assert!(planes.len() >= n * w && out.len() >= w * c && (1..=4).contains(&c));
    let full = w / B * B;
    let mut tmp = [0.0f32; B];
    for x0 in (0..full).step_by(B) {
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        for i in 0..n {
            // SAFETY: i * w + x0 + 16 <= n * w (x0 + 16 <= full <= w), checked above.
            let p = planes.as_ptr().add(i * w + x0);
            let (p0, p1) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
            for ch in 0..c {
                let l = _mm256_set1_ps(*light.get_unchecked(i * c + ch));
                acc[ch][0] = _mm256_fmadd_ps(l, p0, acc[ch][0]);
                acc[ch][1] = _mm256_fmadd_ps(l, p1, acc[ch][1]);
            }
        }
        for ch in 0..c {
            _mm256_storeu_ps(tmp.as_mut_ptr(), acc[ch][0]);
            _mm256_storeu_ps(tmp.as_mut_ptr().add(8), acc[ch][1]);
            for (k, v) in tmp.iter().enumerate() {
                out[(x0 + k) * c + ch] = *v;
            }
        }
    }
    shade_row_portable(planes, light, c, false, w, full, out);
}

/// $B_{p,c} = \sum_i T_{p,i} L_{i,c}$ for every pixel of `image`, or
/// $\sum_i T_{p,i,c} L_{i,c}$ for an image of C channels.
///
/// # Shapes
/// `light`: (n, C) `f32`, C ≤ 4; `out`: (H, W, C) `f32`, interleaved. The image has 1 or
/// C channels.
///
/// # Errors
/// [`RenderError::ShapeMismatch`] for `light` or `out`, or an image whose channels are
/// neither 1 nor C; [`RenderError::InvalidArgument`] for C outside 1..=4.
pub fn shade_into(image: &TransferImage, light: &[f32], channels: usize, out: &mut [f32], threads: Threads) -> Result<(), RenderError> {
    let (w, h, n) = (image.width, image.height, image.n);
    if !(1..=4).contains(&channels) {
        return Err(RenderError::InvalidArgument { name: "channels", message: format!("{channels}; expected 1..=4") });
    }
    if light.len() != n * channels {
        return Err(RenderError::ShapeMismatch { what: format!("light ({n}, {channels})"), expected: n * channels, got: light.len() });
    }
    if out.len() != w * h * channels {
        return Err(RenderError::ShapeMismatch { what: format!("out ({h}, {w}, {channels})"), expected: w * h * channels, got: out.len() });
    }
    let tc = image.channels;
    if tc != 1 && tc != channels {
        return Err(RenderError::ShapeMismatch { what: format!("light ({n}, {tc}) for a transfer image of {tc} channels"), expected: n * tc, got: light.len() });
    }
    let m = n * tc;
    let row = |(planes, out): (&[f32], &mut [f32])| shade_row(planes, light, channels, tc > 1, w, out);
    let rows = image.planes.chunks_exact(m * w).zip(out.chunks_exact_mut(w * channels));
    if threads.resolve() <= 1 {
        rows.for_each(row);
    } else {
        let rows = image.planes.par_chunks_exact(m * w).zip(out.par_chunks_exact_mut(w * channels));
        ylm_core::parallel::install(threads, || rows.for_each(row));
    }
    Ok(())
}

/// [`shade_into`] into a new (H, W, C) buffer.
///
/// # Errors
/// As [`shade_into`].
pub fn shade(image: &TransferImage, light: &[f32], channels: usize, threads: Threads) -> Result<Vec<f32>, RenderError> {
    let mut out = vec![0.0f32; image.width * image.height * channels];
    shade_into(image, light, channels, &mut out, threads)?;
    Ok(out)
}

/// Per-vertex exit radiance $B_{v,c} = \sum_i T_{v,i} L_{i,c}$.
///
/// # Shapes
/// `transfer`: (V, n) `f64`; `light`: (n, C) `f64`; result (V, C).
///
/// # Errors
/// [`RenderError::ShapeMismatch`] when `light` is not (n, C) or `transfer` not (V, n).
pub fn shade_vertices(transfer: &[f64], n: usize, light: &[f64], channels: usize) -> Result<Vec<f64>, RenderError> {
    if n == 0 || channels == 0 || light.len() != n * channels {
        return Err(RenderError::ShapeMismatch { what: format!("light ({n}, {channels})"), expected: n * channels, got: light.len() });
    }
    if transfer.len() % n != 0 {
        return Err(RenderError::ShapeMismatch { what: format!("transfer (V, {n})"), expected: (transfer.len() / n + 1) * n, got: transfer.len() });
    }
    let mut out = vec![0.0; transfer.len() / n * channels];
    for (t, o) in transfer.chunks_exact(n).zip(out.chunks_exact_mut(channels)) {
        for (i, ti) in t.iter().enumerate() {
            for (ch, oc) in o.iter_mut().enumerate() {
                *oc += ti * light[i * channels + ch];
            }
        }
    }
    Ok(out)
}

/// Per-vertex exit radiance of a C-channel transfer, $B_{v,c} = \sum_i T_{v,i,c} L_{i,c}$.
///
/// # Shapes
/// `transfer`: (V, n, C) `f64`; `light`: (n, C) `f64`; result (V, C).
///
/// # Errors
/// [`RenderError::ShapeMismatch`] when `light` is not (n, C) or `transfer` not (V, n, C).
pub fn shade_vertices_channels(transfer: &[f64], n: usize, light: &[f64], channels: usize) -> Result<Vec<f64>, RenderError> {
    let m = n * channels;
    if n == 0 || channels == 0 || light.len() != m {
        return Err(RenderError::ShapeMismatch { what: format!("light ({n}, {channels})"), expected: m, got: light.len() });
    }
    if transfer.len() % m != 0 {
        return Err(RenderError::ShapeMismatch { what: format!("transfer (V, {n}, {channels})"), expected: (transfer.len() / m + 1) * m, got: transfer.len() });
    }
    let mut out = vec![0.0; transfer.len() / n];
    for (t, o) in transfer.chunks_exact(m).zip(out.chunks_exact_mut(channels)) {
        for (t, l) in t.chunks_exact(channels).zip(light.chunks_exact(channels)) {
            o.iter_mut().zip(t).zip(l).for_each(|((o, t), l)| *o += t * l);
        }
    }
    Ok(out)
}

/// The view-dependent transfer vectors of glossy vertices seen from `eye` (Sloan et al.
/// 2002, §6): the exit radiance towards the eye is $B_{v,c} = \sum_j g_{v,j,c} L_{j,c}$ with
///
/// $$g_{v,j,c} = \sum_i \hat g_{l(i)}\,y_i(\mathbf r_v)\,M_{v,i,j,c},\qquad
/// \mathbf r_v = 2(\mathbf n_v\cdot\mathbf e_v)\,\mathbf n_v - \mathbf e_v,$$
///
/// where $M_v$ is the vertex's glossy transfer matrix (`crate::transfer`, "Glossy transfer
/// matrices"), $\mathbf e_v$ the unit vector from the vertex to the eye, $\mathbf r_v$ its
/// mirror image about the normal, and $\hat g_l$ the Funk–Hecke factors of a lobe
/// symmetric about $\mathbf r_v$ (`ylm_core::convolution::ZonalKernel::a_hat`; for the
/// normalised Phong lobe $\frac{p+1}{2\pi}\max(\omega\cdot\mathbf r, 0)^p$,
/// `ZonalKernel::phong(p, l_max, true)`): $B_v = \int L'_v(\omega)\,G(\omega\cdot\mathbf r_v)\,d\omega$
/// for the band-limited transferred radiance $L'_v = M_v L$. The specular reflectance
/// multiplies the result. A fixed view makes glossy shading a dot product again, so the
/// vectors trace into a [`TransferImage`] like diffuse transfer, and every light rotation
/// of that view costs one [`shade`]. Vertices with a zero normal, or at the eye, get zero.
///
/// # Shapes
/// `glossy`: (V, n, n) `f64`, or (V, n, n, C) for C = `channels` > 1; `positions`,
/// `normals`: (V, 3) (normalised here; zero for none); `lobe`: (l_max + 1,), $n = (l_{max}+1)^2$. Returns (V, n) or (V, n, C).
///
/// # Errors
/// [`RenderError::InvalidArgument`] for C outside 1..=4, an empty `lobe` or a non-finite
/// eye; [`RenderError::ShapeMismatch`] for `normals` or `glossy` of the wrong length.
#[allow(clippy::too_many_arguments)]
pub fn glossy_view_transfer(
    glossy: &[f64],
    channels: usize,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    eye: [f64; 3],
    lobe: &[f64],
    cs_phase: bool,
    threads: Threads,
) -> Result<Vec<f64>, RenderError> {
    let bad = |name: &'static str, message: String| RenderError::InvalidArgument { name, message };
    if !(1..=crate::transfer::MAX_CHANNELS).contains(&channels) {
        return Err(bad("channels", format!("{channels}; expected 1..={}", crate::transfer::MAX_CHANNELS)));
    }
    if lobe.is_empty() {
        return Err(bad("lobe", "no degrees; expected the lobe's factors for l = 0..=l_max".into()));
    }
    if let Some(l) = lobe.iter().position(|g| !g.is_finite()) {
        return Err(bad("lobe", format!("factor {} at l = {l}; expected finite values", lobe[l])));
    }
    if !eye.iter().all(|e| e.is_finite()) {
        return Err(bad("eye", format!("{eye:?}; expected a finite point")));
    }
    let nv = positions.len();
    if normals.len() != nv {
        return Err(RenderError::ShapeMismatch { what: "normals (V, 3)".into(), expected: nv, got: normals.len() });
    }
    let l_max = lobe.len() - 1;
    let n = (l_max + 1) * (l_max + 1);
    let row = n * channels;
    let tail = if channels == 1 { format!("{n}, {n}") } else { format!("{n}, {n}, {channels}") };
    if glossy.len() != nv * n * row {
        return Err(RenderError::ShapeMismatch { what: format!("glossy ({nv}, {tail})"), expected: nv * n * row, got: glossy.len() });
    }
    let eval = ShEval::<f64>::new(l_max, cs_phase, false)?;
    let mut out = vec![0.0; nv * row];
    let chunk = crate::transfer::CHUNK;
    let work = |(k, rows): (usize, &mut [f64])| -> Result<(), RenderError> {
        let first = k * chunk;
        let count = rows.len() / row;
        let mut xyz = vec![0.0; 3 * count];
        let mut live = vec![false; count];
        for v in 0..count {
            let (p, nrm) = (positions[first + v], normals[first + v]);
            let e = [eye[0] - p[0], eye[1] - p[1], eye[2] - p[2]];
            let (le, ln) = ((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(), (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt());
            let r = if le > 0.0 && ln > 0.0 {
                let nrm = nrm.map(|c| c / ln);
                let e = e.map(|c| c / le);
                let d = 2.0 * (nrm[0] * e[0] + nrm[1] * e[1] + nrm[2] * e[2]);
                [d * nrm[0] - e[0], d * nrm[1] - e[1], d * nrm[2] - e[2]]
            } else {
                [0.0, 0.0, 1.0]
            };
            live[v] = le > 0.0 && ln > 0.0 && r.iter().all(|c| c.is_finite());
            xyz[3 * v..3 * v + 3].copy_from_slice(if live[v] { &r } else { &[0.0, 0.0, 1.0] });
        }
        let mut y = vec![0.0; count * n];
        eval.eval_xyz_into(&xyz, &mut y, None, Threads::Count(1))?;
        for (v, o) in rows.chunks_exact_mut(row).enumerate() {
            if !live[v] {
                continue;
            }
            let m = &glossy[(first + v) * n * row..(first + v + 1) * n * row];
            for l in 0..=l_max {
                for i in l * l..(l + 1) * (l + 1) {
                    let a = lobe[l] * y[v * n + i];
                    o.iter_mut().zip(&m[i * row..(i + 1) * row]).for_each(|(o, m)| *o += a * m);
                }
            }
        }
        Ok(())
    };
    if nv > 0 {
        ylm_core::parallel::install(threads, || out.par_chunks_mut(chunk * row).enumerate().try_for_each(work))?;
    }
    Ok(out)
}
