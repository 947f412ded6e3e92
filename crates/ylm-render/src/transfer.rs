//! Diffuse radiance transfer per vertex or surface point, and glossy transfer matrices (precomputed radiance transfer, Sloan–Kautz–Snyder).
//!
//! A transfer vector $T_p$ turns the SH coefficients $L_i$ of distant lighting into the
//! exit radiance of a diffuse surface point $p$: $B_p = \sum_i T_{p,i} L_i$. All directions are
//! in the **mesh's own frame** (no axis conversion): light coefficients must be expressed in
//! that frame, with the same `cs_phase` (docs/CONVENTIONS.md, rows "definition", "phase",
//! "index"). Index $i = l(l+1)+m$, $n = (l_{max}+1)^2$ values per vertex.
//!
//! # Definitions (\[1\] §4, \[2\])
//!
//! With $\rho_p$ the albedo, $\mathbf n_p$ the unit vertex normal,
//! $H_p(\omega) = \max(\mathbf n_p\cdot\omega, 0)$ and $V_p(\omega) \in \{0, 1\}$ the visibility
//! of distant light from $p$ along $\omega$:
//!
//! - **unshadowed**: $T^{U}_{p,lm} = \frac{\rho_p}{\pi}\int_{S^2} H_p(\omega)\,y_l^m(\omega)\,d\omega
//!   = \frac{\rho_p}{\pi}\,\hat a_l\,y_l^m(\mathbf n_p)$, closed form, no rays: $H_p$ is the
//!   clamped-cosine zonal kernel turned to $\mathbf n_p$, whose coefficients are
//!   $\sqrt{4\pi/(2l+1)}\,k_l\,y_l^m(\mathbf n_p)$ by the addition theorem (as
//!   `ylm_core::rotation::Rotation::apply_zonal`), and $\sqrt{4\pi/(2l+1)}\,k_l = \hat a_l$ =
//!   $\pi, 2\pi/3, \pi/4, 0, -\pi/24, \dots$
//!   ([`ylm_core::convolution::ZonalKernel::clamped_cosine`]; Ramamoorthi–Hanrahan \[3\] eq. 9);
//! - **shadowed**: $T^{S}_{p,i} = \frac{\rho_p}{\pi}\sum_{s} w_s\,V_p(\omega_s)\,H_p(\omega_s)\,y_i(\omega_s)$;
//! - **interreflected**, bounce by bounce (\[1\] §5): with $T^0 = T^S$,
//!   $T^{b+1}_{p,i} = \frac{\rho_p}{\pi}\sum_s w_s\,(1 - V_p(\omega_s))\,H_p(\omega_s)\,T^b_{q_s,i}$,
//!   where $q_s$ is the closest hit of the ray from $p$ along $\omega_s$ and $T^b_{q_s}$ is
//!   interpolated barycentrically from the hit triangle's vertices. Only hits on the
//!   **front** of a triangle (the side its counter-clockwise normal faces) carry light; a ray
//!   that hits a back face is occluded but contributes nothing. Total:
//!   $T = T^S + \sum_{b=1}^{N_b} T^b$.
//!
//! # Glossy transfer matrices (\[1\] §6)
//!
//! A glossy surface reflects the light arriving at it, not just its irradiance, so a vector
//! per vertex is not enough: the **transferred incident radiance** $L'_p(\omega)$, the light
//! that reaches $p$ after shadowing and interreflection, has coefficients $L'_p = M_p L$
//! with a matrix $M_p$ (n, n) per vertex. With $H'_p(\omega) = [\mathbf n_p\cdot\omega > 0]$
//! (light from below the tangent plane does not arrive):
//!
//! - **unshadowed**: $M^{U}_{p,ij} = \int_{S^2} H'_p\,y_i\,y_j\,d\omega$, by a quadrature
//!   of the hemisphere that is exact for these products (Gauss–Legendre in $\cos\theta$
//!   with $l_{max}+1$ nodes, $2l_{max}+1$ azimuths), no rays. $M^U(\mathbf n) +
//!   M^U(-\mathbf n) = I$ by orthonormality.
//! - **shadowed**: $M^{S}_{p,ij} = \frac{4\pi}{N}\sum_s V_p(\omega_s)\,H'_p(\omega_s)\,y_i(\omega_s)\,y_j(\omega_s)$;
//!   symmetric, like $M^U$.
//! - **interreflected**: $M^{S} + M^{B}$, with $M^{B}_{p,ij} = \frac{4\pi}{N}\sum_s
//!   (1 - V_p(\omega_s))\,H'_p(\omega_s)\,y_i(\omega_s)\,T_{q_s,j}$: the other surfaces
//!   are diffuse, and the light leaving the front of the hit point $q_s$ towards $p$ is
//!   its diffuse exit radiance $T_{q_s}\cdot L$, with $T$ the diffuse transfer (usually the
//!   interreflected total). Not symmetric.
//!
//! Matrices hold no albedo (the specular reflectance scales them when shading); with
//! C > 1 channels the rows are (n, n, C): channel $c$ of $M^B$ gathers channel $c$ of $T$,
//! and $M^U$, $M^S$ repeat in every channel. The exit radiance towards a viewer, for a lobe
//! symmetric about the reflected view direction, is the convolution of $L'_p$ with the lobe
//! evaluated there ([`crate::shading::glossy_view_transfer`]).
//!
//! # At surface points and texels
//!
//! [`TransferPlan::bake_points`] bakes the same passes at points inside triangles
//! ([`SurfacePoint`]: a triangle and barycentrics) instead of at vertices: the position,
//! the vertex normal (renormalised) and the albedo are interpolated from the triangle's
//! corners. A point's bounce still gathers the **per-vertex** passes at its rays' hits, so an
//! interreflected point is its shadowed pass plus one bounce over
//! $\sum_{b<N_b} T^b$ (the bounces are linear in what they gather). The texels of a UV atlas
//! ([`crate::texels::TexelAtlas`]) are such points.
//!
//! # Sampling
//!
//! The directions $\omega_s$, $s = 0..N$, are Fibonacci points ([`ylm_core::grid::fibonacci`]):
//! deterministic and nearly uniform, with equal weights $w_s = 4\pi/N$. The integrand is
//! discontinuous (visibility) and kinked (the clamped cosine), so the error of the sum falls
//! more slowly than for smooth functions; for an unoccluded vertex at $l_{max} = 4$ the
//! largest coefficient error is about $1.0\cdot10^{-3}\rho$ at $N = 256$ and
//! $1.8\cdot10^{-5}\rho$ at $N = 4096$ (measured over several normals, see the tests).
//!
//! Rays start at $\mathbf x_p + \epsilon\,\mathbf n_p$ with $\epsilon$ =
//! [`TransferOptions::offset`] × the mesh's bounding-box diagonal (default $10^{-4}$), so a
//! ray does not hit the triangles around its own vertex; $t \in (0, \infty)$.
//!
//! Vertices with a zero normal (no triangle uses them, see `ylm_io::mesh`) get a zero row.
//!
//! # Casting each ray once
//!
//! A site's sample rays are the same in every pass: the shadowed pass needs to know which
//! are occluded, a bounce needs the closest hit of each occluded one, and a glossy pass
//! needs one or the other. A [`HitCache`] ([`BakeControl::hits`]) records, per site, the
//! occluded rays in sample order (24 bytes each, with their closest hits), the first time
//! a pass casts them; later passes read them back and cast nothing. The rays are cast as
//! packets of shadow rays ([`crate::bvh::Bvh::occluded_packet`]) and then, only for the
//! occluded ones, as single closest-hit rays, which costs less than a closest-hit ray for
//! every direction when most are unoccluded. With the cache an interreflected bake of
//! $N_b$ bounces, or a shadowed bake with its glossy matrices, casts one set of rays
//! instead of $1 + N_b$ or two. The cache keeps at most its byte budget
//! ([`DEFAULT_HIT_CACHE_BYTES`] in [`TransferPlan::bake`]); a site that does not fit is
//! cast again by each pass. The result is the same bits with or without it.
//!
//! # Colour: C channels
//!
//! With an albedo per colour channel ([`Albedo::UniformChannels`],
//! [`Albedo::PerVertexChannels`]), $\rho_p$ becomes $\rho_{p,c}$ and the transfer has C
//! channels, (V, n, C), channel last: $B_{p,c} = \sum_i T_{p,i,c} L_{i,c}$. The unshadowed and
//! shadowed transfer are the albedo-free integral times $\rho_{p,c}$ (one set of rays); the
//! bounces gather channel $c$ of the previous pass, so colour bleeds (a red wall reddens
//! what it lights) and the channels are not multiples of one another. Channel $c$ is bit
//! for bit the transfer baked with the scalar albedo $\rho_{\cdot,c}$.
//!
//! # Parallelism, determinism, checkpoints
//!
//! Every vertex's row is computed by the same sequential code (samples in a fixed order), so
//! the result is bit-identical whatever [`BakeControl::threads`] is. Work goes to rayon in
//! chunks of [`CHUNK`] vertices. [`TransferPlan::bake_range`] computes any vertex range of
//! one pass, so a caller can checkpoint and resume: bake ranges, save each finished one, and
//! after a restart bake only the missing ranges (for the interreflected transfer, each
//! bounce needs the complete previous pass, so save passes as they finish):
//!
//! ```
//! use ylm_render::{TransferOptions, TransferPlan, Pass, BakeControl};
//! # let mesh = ylm_io::mesh::Mesh::new(
//! #     vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
//! let plan = TransferPlan::new(&mesh, &TransferOptions::default()).unwrap();
//! let (v, n) = (plan.n_vertices(), plan.n());
//! let mut t = vec![0.0; v * n];                      // (V, n)
//! let chunk = 2;                                     // vertices per checkpoint
//! for start in (0..v).step_by(chunk) {
//!     let end = (start + chunk).min(v);
//!     // skip ranges already saved by an earlier run here
//!     plan.bake_range(Pass::Shadowed, start..end, &mut t[start * n..end * n], &BakeControl::default()).unwrap();
//!     // save t[start * n..end * n] here
//! }
//! ```
//!
//! # References
//! 1. P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed radiance transfer for real-time
//!    rendering in dynamic, low-frequency lighting environments", SIGGRAPH 2002: §4 (diffuse
//!    unshadowed, shadowed and interreflected transfer) and §5 (the multi-pass simulator,
//!    interreflections gathered from the previous pass at the hit points).
//! 2. R. Green, "Spherical Harmonic Lighting: The Gritty Details", GDC 2003, §"Diffuse
//!    shadowed / interreflected transfer".
//! 3. R. Ramamoorthi, P. Hanrahan, "An efficient representation for irradiance environment
//!    maps", SIGGRAPH 2001, eq. 9.

use crate::bvh::{Bvh, PACKET};
use crate::error::RenderError;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::ops::Range;
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use ylm_core::{ShEval, Threads};
use ylm_io::mesh::Mesh;

/// Vertices per work item (and between progress reports / cancellation checks).
pub const CHUNK: usize = 64;
/// Most sample directions a plan accepts.
pub const MAX_SAMPLES: usize = 1 << 22;
/// Most albedo (and transfer) channels.
pub const MAX_CHANNELS: usize = 4;

/// Diffuse albedo ρ (reflectance, usually in [0, 1]).
#[derive(Debug, Clone, PartialEq)]
pub enum Albedo {
    /// One value for every vertex.
    Uniform(f64),
    /// One value per vertex, (V,) `f64`.
    PerVertex(Vec<f64>),
    /// One value per colour channel for every vertex, (C,) `f64` (e.g. RGB): the transfer
    /// then has C channels, (V, n, C).
    UniformChannels(Vec<f64>),
    /// One value per vertex and channel, (V, C) `f64` row-major: the transfer has C
    /// channels, (V, n, C).
    PerVertexChannels {
        /// C ≥ 1.
        channels: usize,
        /// (V, C).
        values: Vec<f64>,
    },
}

impl Albedo {
    /// Channels C of the transfer this albedo gives: 1 for [`Albedo::Uniform`] and
    /// [`Albedo::PerVertex`] (a (V, n) transfer), else the albedo's channel count.
    pub fn channels(&self) -> usize {
        match self {
            Albedo::Uniform(_) | Albedo::PerVertex(_) => 1,
            Albedo::UniformChannels(a) => a.len(),
            Albedo::PerVertexChannels { channels, .. } => *channels,
        }
    }
}

/// Settings of a [`TransferPlan`].
#[derive(Debug, Clone, PartialEq)]
pub struct TransferOptions {
    /// Largest SH degree; each vertex gets $(l_{max}+1)^2$ values.
    pub l_max: usize,
    /// Condon–Shortley phase in $y_l^m$ (docs/CONVENTIONS.md; default `true`).
    pub cs_phase: bool,
    /// Number N of Fibonacci sample directions for the shadowed and interreflected passes.
    pub n_samples: usize,
    /// Ray origin offset along the normal, relative to the bounding-box diagonal.
    pub offset: f64,
    /// Diffuse albedo.
    pub albedo: Albedo,
}

impl Default for TransferOptions {
    /// `l_max = 2`, `cs_phase = true`, 256 samples, offset 1e-4, albedo 1.
    fn default() -> Self {
        TransferOptions { l_max: 2, cs_phase: true, n_samples: 256, offset: 1e-4, albedo: Albedo::Uniform(1.0) }
    }
}

/// Which transfer [`TransferPlan::bake`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransferKind {
    /// Closed form, no rays.
    Unshadowed,
    /// Sampled, with visibility.
    Shadowed,
    /// Shadowed plus `bounces` interreflection passes.
    Interreflected {
        /// Number of bounces $N_b$ (0 gives the shadowed transfer).
        bounces: usize,
    },
}

/// One pass of a bake, for [`TransferPlan::bake_range`].
#[derive(Debug, Clone, Copy)]
pub enum Pass<'a> {
    /// $T^U$.
    Unshadowed,
    /// $T^S = T^0$.
    Shadowed,
    /// $T^{b+1}$ from the complete previous pass $T^b$, (V, n) `f64`.
    Bounce {
        /// The previous pass (the shadowed transfer for the first bounce, not the total).
        previous: &'a [f64],
    },
    /// The glossy transfer matrix $M^U$ (exact quadrature, no rays); rows (n, n), or
    /// (n, n, C) for C > 1 channels (see the module docs, "Glossy transfer matrices").
    GlossyUnshadowed,
    /// The glossy transfer matrix $M^S$ (visibility, sampled).
    GlossyShadowed,
    /// The glossy transfer matrix $M^S + M^B$: the direct light plus the diffuse exit
    /// radiance of the surfaces the rays hit.
    GlossyInterreflected {
        /// The complete diffuse transfer of those surfaces (usually the interreflected
        /// total, [`TransferPlan::bake`]), (V, n) or (V, n, C).
        diffuse: &'a [f64],
    },
}

impl Pass<'_> {
    /// Whether the pass computes glossy transfer matrices (rows of n·n·C values) rather
    /// than transfer vectors (rows of n·C).
    pub fn is_glossy(&self) -> bool {
        matches!(self, Pass::GlossyUnshadowed | Pass::GlossyShadowed | Pass::GlossyInterreflected { .. })
    }
}

/// How a bake runs: threads, progress reports, cancellation.
#[derive(Clone, Copy, Default)]
pub struct BakeControl<'a> {
    /// Threads to use; results do not depend on it.
    pub threads: Threads,
    /// Called as `progress(done, total)` after each chunk, from worker threads, with the
    /// vertices finished so far (over all passes of a [`TransferPlan::bake`]; for
    /// [`TransferPlan::bake_range`], within the range). Calls may arrive out of order.
    pub progress: Option<&'a (dyn Fn(usize, usize) + Sync)>,
    /// When set to `true` (by another thread), the bake stops at the next check (every
    /// 16 vertices) with [`RenderError::Cancelled`].
    pub cancel: Option<&'a AtomicBool>,
    /// Where the rays of each site are recorded the first time they are cast and read back
    /// by later passes over the same sites ([`HitCache`]; module docs, "Casting each ray
    /// once"). Results are the same bits with or without it.
    pub hits: Option<&'a HitCache>,
}

impl<'a> BakeControl<'a> {
    /// This control with `own` as its hit cache where it has none.
    fn or_hits<'b>(&self, own: Option<&'b HitCache>) -> BakeControl<'b>
    where
        'a: 'b,
    {
        BakeControl { hits: self.hits.or(own), ..*self }
    }
}

impl std::fmt::Debug for BakeControl<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BakeControl")
            .field("threads", &self.threads)
            .field("progress", &self.progress.is_some())
            .field("cancel", &self.cancel.map(|c| c.load(Ordering::Relaxed)))
            .field("hits", &self.hits)
            .finish()
    }
}

/// Everything a bake needs, built once: geometry, BVH, sample directions and the SH values
/// at them. `Send + Sync`; the bake methods take `&self`.
#[derive(Debug)]
pub struct TransferPlan {
    /// (V, 3)
    positions: Vec<[f64; 3]>,
    /// (F, 3)
    triangles: Vec<[u32; 3]>,
    /// (V, 3), unit or zero
    normals: Vec<[f64; 3]>,
    /// (V, C)
    albedo: Vec<f64>,
    /// C, the transfer's channels (1 for a scalar albedo).
    channels: usize,
    l_max: usize,
    cs_phase: bool,
    /// (l_max + 1,): clamped-cosine $\hat a_l$
    a_hat: Vec<f64>,
    /// (N, 3) unit sample directions
    samples: Vec<[f64; 3]>,
    /// (N,): the sample indices in [`crate::bvh::coherent_order`], cast as packets of
    /// [`crate::bvh::PACKET`] shadow rays.
    packets: Vec<u32>,
    /// (⌈N / 8⌉, 8, 3): the directions of each packet of `packets`, zero in the unused
    /// lanes of the last one (so that they are never above a tangent plane).
    packet_dirs: Vec<[[f64; 3]; PACKET]>,
    /// (N, n): $y_i(\omega_s)$
    sh: Vec<f64>,
    /// (K, 3) and (K,): a quadrature of the upper hemisphere about +z, exact for the
    /// products $y_i y_j$ (the glossy unshadowed pass turns it to each normal).
    hemisphere: (Vec<[f64; 3]>, Vec<f64>),
    /// SH evaluation plan for the normals (unshadowed pass).
    eval: ShEval<f64>,
    /// Absolute ray offset $\epsilon$.
    epsilon: f64,
    bvh: Bvh,
}

/// A point on the mesh's surface: triangle `triangle` of the mesh the plan was built from
/// and the barycentric weights of its three corners (in the triangle's corner order), each
/// ≥ 0 and summing to 1. The transfer there is baked from the interpolated position, the
/// interpolated vertex normal (renormalised; the face normal where the interpolation
/// cancels) and the interpolated albedo ([`TransferPlan::bake_points`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Index into the mesh's triangles, (F,).
    pub triangle: u32,
    /// Barycentric weights of the triangle's corners.
    pub bary: [f64; 3],
}

/// Where a bake's rows are: the plan's vertices, or points on its surface.
#[derive(Clone, Copy)]
enum Sites<'a> {
    Vertices,
    Points(&'a [SurfacePoint]),
}

/// What a row is baked from: a position, a unit (or zero: no surface) normal, and the
/// albedo of each channel.
#[derive(Clone, Copy)]
struct Site {
    position: [f64; 3],
    normal: [f64; 3],
    albedo: [f64; MAX_CHANNELS],
}

/// `values` (k·C,) whose first k entries hold one value each: write value j into the C
/// slots j·C..(j+1)·C (channel last). Backwards, so each value is read before its slots
/// (j·C ≥ j) are written; nothing to do for C = 1.
fn spread_channels(values: &mut [f64], nc: usize) {
    if nc == 1 {
        return;
    }
    for j in (0..values.len() / nc).rev() {
        let a = values[j];
        values[j * nc..(j + 1) * nc].fill(a);
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl TransferPlan {
    /// Build the plan for `mesh` (validated; its normals are used if present, else
    /// angle-weighted normals are computed; non-zero normals are renormalised).
    ///
    /// # Errors
    /// [`RenderError::Mesh`] if the mesh is invalid; [`RenderError::InvalidArgument`] for a
    /// bad sample count, offset or albedo (negative or non-finite);
    /// [`RenderError::ShapeMismatch`] for a per-vertex albedo of the wrong length;
    /// [`RenderError::Core`] for `l_max` above `ylm_core::MAX_L_MAX` or too large a table.
    pub fn new(mesh: &Mesh, opts: &TransferOptions) -> Result<TransferPlan, RenderError> {
        mesh.validate()?;
        let nv = mesh.n_vertices();
        if opts.n_samples == 0 || opts.n_samples > MAX_SAMPLES {
            return Err(RenderError::InvalidArgument {
                name: "n_samples",
                message: format!("{}; expected 1..={MAX_SAMPLES}", opts.n_samples),
            });
        }
        if !(opts.offset.is_finite() && opts.offset >= 0.0) {
            return Err(RenderError::InvalidArgument {
                name: "offset",
                message: format!("{}; expected a finite value >= 0 (a fraction of the bounding-box diagonal)", opts.offset),
            });
        }
        let channels = opts.albedo.channels();
        if !(1..=MAX_CHANNELS).contains(&channels) {
            return Err(RenderError::InvalidArgument {
                name: "albedo",
                message: format!("{channels} channels; expected 1..={MAX_CHANNELS}"),
            });
        }
        let albedo = match &opts.albedo {
            Albedo::Uniform(a) => vec![*a; nv],
            Albedo::UniformChannels(a) => a.repeat(nv),
            Albedo::PerVertex(a) | Albedo::PerVertexChannels { values: a, .. } => {
                if a.len() != nv * channels {
                    let what = if channels == 1 { "albedo (V,)".into() } else { format!("albedo (V, {channels})") };
                    return Err(RenderError::ShapeMismatch { what, expected: nv * channels, got: a.len() });
                }
                a.clone()
            }
        };
        if let Some(k) = albedo.iter().position(|a| !(a.is_finite() && *a >= 0.0)) {
            let (v, c) = (k / channels, k % channels);
            let at = if channels == 1 { String::new() } else { format!(" in channel {c}") };
            return Err(RenderError::InvalidArgument {
                name: "albedo",
                message: format!("vertex {v} has albedo {}{at}; expected a finite value >= 0", albedo[k]),
            });
        }
        let normals: Vec<[f64; 3]> = match &mesh.normals {
            Some(n) => n
                .iter()
                .map(|n| {
                    let l = dot(*n, *n).sqrt();
                    if l > 0.0 && l.is_finite() {
                        n.map(|c| c / l)
                    } else {
                        [0.0; 3]
                    }
                })
                .collect(),
            None => mesh.angle_weighted_normals().0,
        };
        let plan = ShEval::<f64>::new(opts.l_max, opts.cs_phase, false)?;
        let n = plan.n();
        let flat = ylm_core::grid::fibonacci(opts.n_samples);
        let len = ylm_core::sh::checked_len(opts.n_samples, n, "SH values at the samples (N, n)")?;
        let mut sh = vec![0.0; len];
        plan.eval_xyz_into(&flat, &mut sh, None, Threads::Count(1))?;
        let samples: Vec<[f64; 3]> = flat.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        let packets = crate::bvh::coherent_order(&samples);
        let packet_dirs = packets
            .chunks(PACKET)
            .map(|chunk| std::array::from_fn(|k| chunk.get(k).map_or([0.0; 3], |&s| samples[s as usize])))
            .collect();
        let a_hat = ylm_core::convolution::ZonalKernel::clamped_cosine(opts.l_max).a_hat().to_vec();
        Ok(TransferPlan {
            hemisphere: hemisphere_quadrature(opts.l_max),
            bvh: Bvh::new(&mesh.positions, &mesh.triangles)?,
            positions: mesh.positions.clone(),
            triangles: mesh.triangles.clone(),
            normals,
            albedo,
            channels,
            l_max: opts.l_max,
            cs_phase: opts.cs_phase,
            a_hat,
            samples,
            packets,
            packet_dirs,
            sh,
            eval: plan,
            epsilon: opts.offset * mesh.diagonal(),
        })
    }

    /// Number of vertices V.
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    /// SH coefficients per vertex and channel, $n = (l_{max}+1)^2$.
    pub fn n(&self) -> usize {
        (self.l_max + 1) * (self.l_max + 1)
    }

    /// Channels C of the transfer: 1 for a scalar albedo (rows (n,)), else the albedo's
    /// (rows (n, C), channel last).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Values per vertex row, n·C.
    pub fn row_len(&self) -> usize {
        self.n() * self.channels
    }

    /// Values per vertex row of a glossy pass, n·n·C.
    pub fn glossy_row_len(&self) -> usize {
        self.n() * self.row_len()
    }

    /// The row length of `pass`: [`Self::glossy_row_len`] for a glossy pass, else
    /// [`Self::row_len`].
    pub fn pass_row_len(&self, pass: &Pass<'_>) -> usize {
        if pass.is_glossy() {
            self.glossy_row_len()
        } else {
            self.row_len()
        }
    }

    /// The largest degree.
    pub fn l_max(&self) -> usize {
        self.l_max
    }

    /// Whether $y_l^m$ carry the Condon–Shortley phase.
    pub fn cs_phase(&self) -> bool {
        self.cs_phase
    }

    /// The unit sample directions, (N, 3).
    pub fn samples(&self) -> &[[f64; 3]] {
        &self.samples
    }

    /// The vertex normals used, (V, 3), unit or zero.
    pub fn normals(&self) -> &[[f64; 3]] {
        &self.normals
    }

    /// The absolute ray offset $\epsilon$ (offset × bounding-box diagonal).
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// The BVH of the mesh.
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// Compute one pass for the vertices `range` into `out`.
    ///
    /// # Shapes
    /// `out`: (range.len(), n) `f64` row-major, index $i = l(l+1)+m$ last, or
    /// (range.len(), n, C) with C = [`Self::channels`] > 1; for a glossy pass
    /// (range.len(), n, n) or (range.len(), n, n, C), rows $i$ of the matrix (the
    /// transferred radiance's coefficient) before columns $j$ (the light's). For
    /// [`Pass::Bounce`], `previous`, and for [`Pass::GlossyInterreflected`], `diffuse`:
    /// (V, n) or (V, n, C).
    ///
    /// # Errors
    /// [`RenderError::InvalidArgument`] for a range outside `0..V`, or a
    /// [`BakeControl::hits`] cache for other sites;
    /// [`RenderError::ShapeMismatch`] for `out` or `previous`; [`RenderError::Cancelled`]
    /// (the rows of `range` are then incomplete).
    pub fn bake_range(&self, pass: Pass<'_>, range: Range<usize>, out: &mut [f64], ctl: &BakeControl<'_>) -> Result<(), RenderError> {
        let total = range.len();
        self.run_pass(pass, Sites::Vertices, range, out, ctl, 0, total)
    }

    /// [`Self::bake_range`] at the surface points `points[range]` instead of vertices: rows
    /// (range.len(), n) or (range.len(), n, C) (a glossy pass: (range.len(), n, n[, C])).
    /// [`Pass::Bounce`] and [`Pass::GlossyInterreflected`] still gather a **per-vertex**
    /// pass (V, n[, C]) at the ray hits, so a point's bounce is lit by the vertex passes.
    ///
    /// # Errors
    /// As [`Self::bake_range`] (the range within `0..points.len()`), and
    /// [`RenderError::InvalidArgument`] naming the first point whose triangle is past the
    /// mesh's or whose barycentrics are not finite, ≥ 0 and of sum 1 (to 1e-9).
    pub fn bake_points_range(
        &self,
        pass: Pass<'_>,
        points: &[SurfacePoint],
        range: Range<usize>,
        out: &mut [f64],
        ctl: &BakeControl<'_>,
    ) -> Result<(), RenderError> {
        self.check_points(points.get(range.clone()).unwrap_or(&[]), range.start)?;
        let total = range.len();
        self.run_pass(pass, Sites::Points(points), range, out, ctl, 0, total)
    }

    /// The transfer (P, n), or (P, n, C) for C > 1 channels, of one kind at surface points
    /// (e.g. the texels of a [`crate::texels::TexelAtlas`]): the closed form at each
    /// point's normal; its shadowed transfer; or, interreflected, its shadowed transfer plus
    /// one gathering pass over the sum $\sum_{b < N_b} T^b$ of the per-vertex passes (the
    /// bounces are linear in the pass they gather, so the sum of a point's $N_b$ bounces is
    /// one bounce of that sum). The vertex passes are baked first.
    ///
    /// [`BakeControl::hits`], if given, is a cache for `points`; the vertex passes cast
    /// their rays into one of their own.
    ///
    /// # Errors
    /// As [`Self::bake_points_range`].
    pub fn bake_points(&self, points: &[SurfacePoint], kind: TransferKind, ctl: &BakeControl<'_>) -> Result<Vec<f64>, RenderError> {
        self.check_points(points, 0)?;
        let (np, n) = (points.len(), self.row_len());
        let sites = Sites::Points(points);
        let mut out = vec![0.0; np * n];
        match kind {
            TransferKind::Unshadowed => self.run_pass(Pass::Unshadowed, sites, 0..np, &mut out, ctl, 0, np)?,
            TransferKind::Shadowed | TransferKind::Interreflected { bounces: 0 } => self.run_pass(Pass::Shadowed, sites, 0..np, &mut out, ctl, 0, np)?,
            TransferKind::Interreflected { bounces } => {
                // vertex passes T^0..T^{N_b - 1} (the last bounce is not needed), with their
                // own rays, then the points, whose bounce reads their shadowed pass's rays
                let vertex_ctl = BakeControl { hits: None, ..*ctl };
                let (gather, extra) = self.points_gather(bounces, &vertex_ctl, 2 * np)?;
                let own = ctl.hits.is_none().then(|| HitCache::for_points(points, HitRecord::Hits, DEFAULT_HIT_CACHE_BYTES));
                let ctl = &ctl.or_hits(own.as_ref());
                let total = extra + 2 * np;
                self.run_pass(Pass::Shadowed, sites, 0..np, &mut out, ctl, extra, total)?;
                let mut bounce = vec![0.0; np * n];
                self.run_pass(Pass::Bounce { previous: &gather }, sites, 0..np, &mut bounce, ctl, extra + np, total)?;
                out.iter_mut().zip(&bounce).for_each(|(t, b)| *t += b);
            }
        }
        Ok(out)
    }

    /// The per-vertex sum $\sum_{b < N_b} T^b$ that a point's bounces gather
    /// ([`Self::bake_points`]), (V, n[, C]), and the vertex rows baked for it; progress
    /// counts `later` more rows to follow.
    fn points_gather(&self, bounces: usize, ctl: &BakeControl<'_>, later: usize) -> Result<(Vec<f64>, usize), RenderError> {
        let nv = self.n_vertices();
        let kind = if bounces <= 1 { TransferKind::Shadowed } else { TransferKind::Interreflected { bounces: bounces - 1 } };
        let passes = self.diffuse_passes(kind, ctl, later)?;
        Ok((sum_passes(&passes), nv * passes.len()))
    }

    /// Check `points` (the first at index `first` of the caller's array, for messages).
    fn check_points(&self, points: &[SurfacePoint], first: usize) -> Result<(), RenderError> {
        let nf = self.triangles.len();
        for (k, p) in points.iter().enumerate() {
            let b = p.bary;
            let ok_b = b.iter().all(|x| x.is_finite() && *x >= 0.0) && (b[0] + b[1] + b[2] - 1.0).abs() <= 1e-9;
            if p.triangle as usize >= nf || !ok_b {
                return Err(RenderError::InvalidArgument {
                    name: "points",
                    message: format!(
                        "point {} has triangle {} and barycentrics {:?}; expected a triangle below {nf} and weights >= 0 summing to 1",
                        first + k,
                        p.triangle,
                        b
                    ),
                });
            }
        }
        Ok(())
    }

    /// The site of row `k` of `sites`.
    fn site(&self, sites: Sites<'_>, k: usize) -> Site {
        let nc = self.channels;
        let mut albedo = [0.0; MAX_CHANNELS];
        match sites {
            Sites::Vertices => {
                albedo[..nc].copy_from_slice(&self.albedo[k * nc..(k + 1) * nc]);
                Site { position: self.positions[k], normal: self.normals[k], albedo }
            }
            Sites::Points(points) => {
                let SurfacePoint { triangle, bary } = points[k];
                let t = self.triangles[triangle as usize];
                let (mut position, mut normal) = ([0.0; 3], [0.0; 3]);
                for (c, &v) in t.iter().enumerate() {
                    let v = v as usize;
                    for a in 0..3 {
                        position[a] += bary[c] * self.positions[v][a];
                        normal[a] += bary[c] * self.normals[v][a];
                    }
                    for (a, r) in albedo.iter_mut().zip(&self.albedo[v * nc..(v + 1) * nc]) {
                        *a += bary[c] * r;
                    }
                }
                let len = dot(normal, normal).sqrt();
                let normal = if len > 1e-9 {
                    normal.map(|x| x / len)
                } else {
                    // the corners' normals cancel (or are zero): the face's own
                    let [a, b, c] = t.map(|i| self.positions[i as usize]);
                    let g = cross(sub(b, a), sub(c, a));
                    let gl = dot(g, g).sqrt();
                    if gl > 0.0 {
                        g.map(|x| x / gl)
                    } else {
                        [0.0; 3]
                    }
                };
                Site { position, normal, albedo }
            }
        }
    }

    /// The whole transfer (V, n), or (V, n, C) for C > 1 channels, of one kind (the sum of [`Self::bake_passes`]).
    ///
    /// # Errors
    /// [`RenderError::Cancelled`].
    pub fn bake(&self, kind: TransferKind, ctl: &BakeControl<'_>) -> Result<Vec<f64>, RenderError> {
        Ok(sum_passes(&self.bake_passes(kind, ctl)?))
    }

    /// The passes of a bake, each (V, n) or (V, n, C): `[T^U]`, `[T^S]`, or `[T^S, T^1, ..., T^{N_b}]`.
    ///
    /// # Errors
    /// [`RenderError::Cancelled`].
    pub fn bake_passes(&self, kind: TransferKind, ctl: &BakeControl<'_>) -> Result<Vec<Vec<f64>>, RenderError> {
        self.diffuse_passes(kind, ctl, 0)
    }

    /// [`Self::bake_passes`], reporting progress out of `later` more rows to follow.
    fn diffuse_passes(&self, kind: TransferKind, ctl: &BakeControl<'_>, later: usize) -> Result<Vec<Vec<f64>>, RenderError> {
        let (nv, n) = (self.n_vertices(), self.row_len());
        let n_passes = match kind {
            TransferKind::Unshadowed | TransferKind::Shadowed => 1,
            TransferKind::Interreflected { bounces } => 1 + bounces,
        };
        // the bounces read the shadowed pass's rays back
        let own = (ctl.hits.is_none() && n_passes > 1).then(|| HitCache::for_vertices(self, HitRecord::Hits, DEFAULT_HIT_CACHE_BYTES));
        let ctl = &ctl.or_hits(own.as_ref());
        let total = nv * n_passes + later;
        let mut passes: Vec<Vec<f64>> = Vec::with_capacity(n_passes);
        for k in 0..n_passes {
            let mut out = vec![0.0; nv * n];
            let pass = match (kind, k) {
                (TransferKind::Unshadowed, _) => Pass::Unshadowed,
                (_, 0) => Pass::Shadowed,
                _ => Pass::Bounce { previous: &passes[k - 1] },
            };
            self.run_pass(pass, Sites::Vertices, 0..nv, &mut out, ctl, k * nv, total)?;
            passes.push(out);
        }
        Ok(passes)
    }

    /// The glossy transfer matrices (V, n, n), or (V, n, n, C) for C > 1 channels, of one
    /// kind: $M^U$, $M^S$, or $M^S + M^B$ gathered from the diffuse interreflected transfer
    /// with `bounces` bounces ([`Self::bake`], baked first).
    ///
    /// # Errors
    /// [`RenderError::Cancelled`].
    pub fn bake_glossy(&self, kind: TransferKind, ctl: &BakeControl<'_>) -> Result<Vec<f64>, RenderError> {
        let nv = self.n_vertices();
        let mut out = vec![0.0; nv * self.glossy_row_len()];
        match kind {
            TransferKind::Unshadowed => self.run_pass(Pass::GlossyUnshadowed, Sites::Vertices, 0..nv, &mut out, ctl, 0, nv)?,
            TransferKind::Shadowed => self.run_pass(Pass::GlossyShadowed, Sites::Vertices, 0..nv, &mut out, ctl, 0, nv)?,
            TransferKind::Interreflected { bounces } => {
                // the diffuse total, exactly as `bake` sums it, then the glossy pass, all
                // from one set of rays
                let own = ctl.hits.is_none().then(|| HitCache::for_vertices(self, HitRecord::Hits, DEFAULT_HIT_CACHE_BYTES));
                let ctl = &ctl.or_hits(own.as_ref());
                let diffuse = sum_passes(&self.diffuse_passes(kind, ctl, nv)?);
                let total = nv * (bounces + 2);
                self.run_pass(Pass::GlossyInterreflected { diffuse: &diffuse }, Sites::Vertices, 0..nv, &mut out, ctl, (bounces + 1) * nv, total)?;
            }
        }
        Ok(out)
    }

    #[allow(clippy::too_many_arguments)]
    fn run_pass(
        &self,
        pass: Pass<'_>,
        sites: Sites<'_>,
        range: Range<usize>,
        out: &mut [f64],
        ctl: &BakeControl<'_>,
        done_before: usize,
        total: usize,
    ) -> Result<(), RenderError> {
        let (nv, n) = (self.n_vertices(), self.pass_row_len(&pass));
        let n_sites = match sites {
            Sites::Vertices => nv,
            Sites::Points(p) => p.len(),
        };
        if range.start > range.end || range.end > n_sites {
            return Err(RenderError::InvalidArgument {
                name: "range",
                message: format!("{}..{}; expected a range within 0..{n_sites}", range.start, range.end),
            });
        }
        if out.len() != range.len() * n {
            let tail = if pass.is_glossy() { format!("{}, {}", self.n(), self.shape_tail()) } else { self.shape_tail() };
            return Err(RenderError::ShapeMismatch { what: format!("out ({}, {tail})", range.len()), expected: range.len() * n, got: out.len() });
        }
        let (what, pass_in) = match pass {
            Pass::Bounce { previous } => ("previous pass", Some(previous)),
            Pass::GlossyInterreflected { diffuse } => ("diffuse transfer", Some(diffuse)),
            _ => ("", None),
        };
        if let Some(p) = pass_in {
            if p.len() != nv * self.row_len() {
                return Err(RenderError::ShapeMismatch { what: format!("{what} ({nv}, {})", self.shape_tail()), expected: nv * self.row_len(), got: p.len() });
            }
        }
        if let Some(c) = ctl.hits {
            let (points, kind) = match sites {
                Sites::Vertices => (false, "vertices"),
                Sites::Points(_) => (true, "surface points"),
            };
            if c.points != points || c.rows.len() != n_sites {
                return Err(RenderError::InvalidArgument {
                    name: "hits",
                    message: format!(
                        "a hit cache for {} {}; expected one for these {n_sites} {kind}",
                        c.rows.len(),
                        if c.points { "surface points" } else { "vertices" }
                    ),
                });
            }
        }
        let cache = ctl.hits;
        let done = AtomicUsize::new(0);
        let cancelled = || ctl.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        let work = |(c, rows): (usize, &mut [f64])| -> Result<(), RenderError> {
            if cancelled() {
                return Err(RenderError::Cancelled);
            }
            let first = range.start + c * CHUNK;
            let chunk: Vec<Site> = (first..first + rows.len() / n).map(|k| self.site(sites, k)).collect();
            match pass {
                Pass::Unshadowed => self.unshadowed_rows(&chunk, rows)?,
                _ => {
                    for (j, (row, site)) in rows.chunks_exact_mut(n).zip(&chunk).enumerate() {
                        if j % 16 == 15 && cancelled() {
                            return Err(RenderError::Cancelled);
                        }
                        let k = first + j;
                        match pass {
                            Pass::Bounce { previous } => self.bounce_row(site, k, cache, previous, row),
                            Pass::GlossyUnshadowed => self.glossy_unshadowed_row(site, row)?,
                            Pass::GlossyShadowed => self.glossy_shadowed_row(site, k, cache, row),
                            Pass::GlossyInterreflected { diffuse } => self.glossy_interreflected_row(site, k, cache, diffuse, row),
                            _ => self.shadowed_row(site, k, cache, row),
                        }
                    }
                }
            }
            let d = done.fetch_add(rows.len() / n, Ordering::Relaxed) + rows.len() / n;
            if let Some(p) = ctl.progress {
                p(done_before + d, total);
            }
            Ok(())
        };
        if n == 0 || out.is_empty() {
            return Ok(());
        }
        let threads = ctl.threads.resolve();
        if threads <= 1 || range.len() <= CHUNK {
            out.chunks_mut(CHUNK * n).enumerate().try_for_each(work)
        } else {
            ylm_core::parallel::install(ylm_core::Threads::Count(threads), || out.par_chunks_mut(CHUNK * n).enumerate().try_for_each(work))
        }
    }

    /// $T^U$ at `sites` (k,) filling `rows` (k, n) or (k, n, C).
    fn unshadowed_rows(&self, sites: &[Site], rows: &mut [f64]) -> Result<(), RenderError> {
        let (n, nc) = (self.n(), self.channels);
        let count = sites.len();
        // Zero normals (unused vertices) get +z for the evaluation, then a zero row.
        let xyz: Vec<f64> =
            sites.iter().flat_map(|s| if dot(s.normal, s.normal) > 0.0 { s.normal } else { [0.0, 0.0, 1.0] }).collect();
        self.eval.eval_xyz_into(&xyz, &mut rows[..count * n], None, Threads::Count(1))?;
        spread_channels(rows, nc);
        for (row, site) in rows.chunks_exact_mut(n * nc).zip(sites) {
            let nz = dot(site.normal, site.normal) > 0.0;
            for c in 0..nc {
                let s = if nz { site.albedo[c] / PI } else { 0.0 };
                for l in 0..=self.l_max {
                    let a = s * self.a_hat[l];
                    (l * l..(l + 1) * (l + 1)).for_each(|i| row[i * nc + c] *= a);
                }
            }
        }
        Ok(())
    }

    /// "n" or "n, C": the shape of a row, for messages.
    fn shape_tail(&self) -> String {
        if self.channels == 1 {
            format!("{}", self.n())
        } else {
            format!("{}, {}", self.n(), self.channels)
        }
    }

    /// Multiply the row (n, C) by $(\rho_{v,c}/\pi)(4\pi/N) = 4\rho_{v,c}/N$, channel by channel.
    fn scale_row(&self, site: &Site, row: &mut [f64]) {
        let nc = self.channels;
        let n_samples = self.samples.len() as f64;
        let mut scale = [0.0; MAX_CHANNELS];
        scale.iter_mut().zip(&site.albedo[..nc]).for_each(|(s, r)| *s = 4.0 * r / n_samples);
        for r in row.chunks_exact_mut(nc) {
            r.iter_mut().zip(&scale).for_each(|(r, s)| *r *= s);
        }
    }

    /// Ray origin and normal of a site, or `None` for a zero normal.
    #[inline]
    fn origin(&self, site: &Site) -> Option<([f64; 3], [f64; 3])> {
        let nrm = site.normal;
        if dot(nrm, nrm) == 0.0 {
            return None;
        }
        let p = site.position;
        Some(([0, 1, 2].map(|c| p[c] + self.epsilon * nrm[c]), nrm))
    }

    /// Whether each sample direction is above the tangent plane and occluded from `o`,
    /// (N,): cast as packets of nearby directions (the same answers as one ray at a time).
    fn occlusion(&self, o: [f64; 3], nrm: [f64; 3]) -> Vec<bool> {
        let mut occluded = vec![false; self.samples.len()];
        for (chunk, dirs) in self.packets.chunks(PACKET).zip(&self.packet_dirs) {
            // (the directions are read in place: a copy written and read back at once
            // stalls on store forwarding)
            let active = (0..PACKET).fold(0u8, |m, k| m | ((dot(nrm, dirs[k]) > 0.0) as u8) << k);
            let hit = active & self.bvh.occluded_packet(o, dirs, active, f64::INFINITY);
            for (k, &s) in chunk.iter().enumerate() {
                occluded[s as usize] = hit >> k & 1 == 1;
            }
        }
        occluded
    }

    /// The occluded sample rays of site `k` (origin `o`, normal `nrm`) in sample order:
    /// read from `cache`, or cast now (shadow-ray packets, then one closest-hit ray for
    /// each occluded direction when hits are needed or the cache records them) and kept
    /// there if it has room. With `need_hits`, the rays carry their closest hits.
    fn occluded_rays<'c>(&self, o: [f64; 3], nrm: [f64; 3], k: usize, cache: Option<&'c HitCache>, need_hits: bool) -> Cow<'c, [RayHit]> {
        if let Some(r) = cache.and_then(|c| c.get(k, need_hits)) {
            return Cow::Borrowed(r);
        }
        // (no hits for a full cache that could not keep them)
        let with_hits = need_hits || cache.is_some_and(|c| c.record == HitRecord::Hits && c.bytes() < c.budget);
        let row: Vec<RayHit> = self
            .occlusion(o, nrm)
            .iter()
            .enumerate()
            .filter(|(_, &occluded)| occluded)
            .map(|(s, _)| if with_hits { self.closest_hit(o, s) } else { RayHit { sample: s as u32, triangle: BACK, u: 0.0, v: 0.0 } })
            .collect();
        match cache {
            // (an occlusion-only cache keeps only occlusion-only rows)
            Some(c) if with_hits == (c.record == HitRecord::Hits) => match c.put(k, row) {
                Ok(kept) => Cow::Borrowed(kept),
                Err(row) => Cow::Owned(row),
            },
            _ => Cow::Owned(row),
        }
    }

    /// The closest hit of the occluded sample ray `s` from `o`: the front of a triangle,
    /// or [`BACK`] for a back face.
    #[inline]
    fn closest_hit(&self, o: [f64; 3], s: usize) -> RayHit {
        let w = self.samples[s];
        let back = RayHit { sample: s as u32, triangle: BACK, u: 0.0, v: 0.0 };
        // (an occluded ray always hits; were it not so, it stays occluded and gathers nothing)
        let Some(hit) = self.bvh.intersect(o, w, f64::INFINITY) else { return back };
        let [a, b, c] = self.triangles[hit.triangle as usize].map(|i| self.positions[i as usize]);
        let g = cross(sub(b, a), sub(c, a));
        if dot(g, w) >= 0.0 {
            back
        } else {
            RayHit { sample: s as u32, triangle: hit.triangle, u: hit.u, v: hit.v }
        }
    }

    /// The vertices and barycentric weights of a front hit.
    #[inline]
    fn front(&self, r: &RayHit) -> ([u32; 3], [f64; 3]) {
        (self.triangles[r.triangle as usize], [1.0 - r.u - r.v, r.u, r.v])
    }

    /// $T^S$ at `site` (row `k`) into `row` (n,) or (n, C).
    fn shadowed_row(&self, site: &Site, k: usize, cache: Option<&HitCache>, row: &mut [f64]) {
        row.fill(0.0);
        let Some((o, nrm)) = self.origin(site) else { return };
        let n = self.n();
        // Visibility first, then the sum in sample order.
        let occluded = self.occluded_rays(o, nrm, k, cache, false);
        let mut next = occluded.iter().map(|r| r.sample as usize).peekable();
        for (s, w) in self.samples.iter().enumerate() {
            if next.next_if_eq(&s).is_some() {
                continue;
            }
            let h = dot(nrm, *w);
            if h <= 0.0 {
                continue;
            }
            let y = &self.sh[s * n..(s + 1) * n];
            row[..n].iter_mut().zip(y).for_each(|(r, y)| *r += h * y);
        }
        // The visibility integral is the same for every channel; the albedo scales it.
        spread_channels(row, self.channels);
        self.scale_row(site, row);
    }

    /// $T^{b+1}$ at `site` (row `k`) from the previous pass into `row` (n,) or (n, C):
    /// each channel gathers its own previous pass (the bounces mix albedos channel by
    /// channel).
    fn bounce_row(&self, site: &Site, k: usize, cache: Option<&HitCache>, previous: &[f64], row: &mut [f64]) {
        row.fill(0.0);
        let Some((o, nrm)) = self.origin(site) else { return };
        let n = row.len();
        // a miss or a back face (occluded, no light) gathers nothing
        for r in self.occluded_rays(o, nrm, k, cache, true).iter().filter(|r| r.triangle != BACK) {
            let h = dot(nrm, self.samples[r.sample as usize]);
            let (t, bary) = self.front(r);
            for c in 0..3 {
                let wk = h * bary[c];
                let q = &previous[t[c] as usize * n..(t[c] as usize + 1) * n];
                row.iter_mut().zip(q).for_each(|(r, q)| *r += wk * q);
            }
        }
        self.scale_row(site, row);
    }

    /// $M^U$ at `site` into `row` (n, n) or (n, n, C): the hemisphere quadrature turned
    /// to the normal (any tangent frame: the hemisphere is symmetric about its axis and the
    /// quadrature exact).
    fn glossy_unshadowed_row(&self, site: &Site, row: &mut [f64]) -> Result<(), RenderError> {
        row.fill(0.0);
        let nrm = site.normal;
        if dot(nrm, nrm) == 0.0 {
            return Ok(());
        }
        let (t, b) = tangent_frame(nrm);
        let (nodes, weights) = &self.hemisphere;
        let xyz: Vec<f64> = nodes.iter().flat_map(|p| [0, 1, 2].map(|c| p[0] * t[c] + p[1] * b[c] + p[2] * nrm[c])).collect();
        let n = self.n();
        let mut y = vec![0.0; nodes.len() * n];
        self.eval.eval_xyz_into(&xyz, &mut y, None, Threads::Count(1))?;
        for (yk, &wk) in y.chunks_exact(n).zip(weights) {
            add_outer_upper(&mut row[..n * n], yk, wk);
        }
        mirror_upper(&mut row[..n * n], n);
        spread_channels(row, self.channels);
        Ok(())
    }

    /// $M^S$ at `site` (row `k`) into `row` (n, n) or (n, n, C).
    fn glossy_shadowed_row(&self, site: &Site, k: usize, cache: Option<&HitCache>, row: &mut [f64]) {
        row.fill(0.0);
        let Some((o, nrm)) = self.origin(site) else { return };
        let n = self.n();
        let w = 4.0 * PI / self.samples.len() as f64;
        let occluded = self.occluded_rays(o, nrm, k, cache, false);
        let mut next = occluded.iter().map(|r| r.sample as usize).peekable();
        for (s, dir) in self.samples.iter().enumerate() {
            if next.next_if_eq(&s).is_some() || dot(nrm, *dir) <= 0.0 {
                continue;
            }
            add_outer_upper(&mut row[..n * n], &self.sh[s * n..(s + 1) * n], w);
        }
        mirror_upper(&mut row[..n * n], n);
        spread_channels(row, self.channels);
    }

    /// $M^S + M^B$ at `site` (row `k`) from the diffuse transfer `diffuse` (V, n·C) into
    /// `row` (n, n) or (n, n, C). The unoccluded samples are those of
    /// [`Self::glossy_shadowed_row`], summed in the same order, so with a zero `diffuse`
    /// the two rows are equal bit for bit.
    fn glossy_interreflected_row(&self, site: &Site, k: usize, cache: Option<&HitCache>, diffuse: &[f64], row: &mut [f64]) {
        row.fill(0.0);
        let Some((o, nrm)) = self.origin(site) else { return };
        let (n, nc) = (self.n(), self.row_len());
        let w = 4.0 * PI / self.samples.len() as f64;
        // (n, n·C): the bounce part, y_i(ω_s) times the hit point's diffuse row
        let mut bounce = vec![0.0; n * nc];
        let mut tq = vec![0.0; nc];
        let occluded = self.occluded_rays(o, nrm, k, cache, true);
        let mut next = occluded.iter().peekable();
        for (s, dir) in self.samples.iter().enumerate() {
            let y = &self.sh[s * n..(s + 1) * n];
            match next.next_if(|r| r.sample as usize == s) {
                Some(r) if r.triangle != BACK => {
                    let (t, bary) = self.front(r);
                    tq.fill(0.0);
                    for c in 0..3 {
                        let q = &diffuse[t[c] as usize * nc..(t[c] as usize + 1) * nc];
                        tq.iter_mut().zip(q).for_each(|(a, q)| *a += bary[c] * q);
                    }
                    for (i, yi) in y.iter().enumerate() {
                        let wy = w * yi;
                        bounce[i * nc..(i + 1) * nc].iter_mut().zip(&tq).for_each(|(b, q)| *b += wy * q);
                    }
                }
                Some(_) => {}
                None if dot(nrm, *dir) > 0.0 => add_outer_upper(&mut row[..n * n], y, w),
                None => {}
            }
        }
        mirror_upper(&mut row[..n * n], n);
        spread_channels(row, self.channels);
        row.iter_mut().zip(&bounce).for_each(|(r, b)| *r += b);
    }
}

/// The total of a bake's passes (each of one length, e.g. (V, n) or (V, n, C)), added in
/// pass order: the sum [`TransferPlan::bake`] returns.
pub fn sum_passes(passes: &[Vec<f64>]) -> Vec<f64> {
    let mut total = passes.first().cloned().unwrap_or_default();
    for p in passes.iter().skip(1) {
        total.iter_mut().zip(p).for_each(|(t, b)| *t += b);
    }
    total
}

/// One occluded sample ray of a site: its sample index $s$ and, when known, its closest
/// hit (24 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
struct RayHit {
    /// The sample index, 0..N.
    sample: u32,
    /// The hit triangle (the plan's, (F,)) when the front of it was hit; [`BACK`] for a
    /// back face, or for an occlusion-only record (then the hit is unknown).
    triangle: u32,
    /// The hit's barycentric coordinates of the triangle's second and third corners.
    u: f64,
    v: f64,
}

/// [`RayHit::triangle`] of a ray that is occluded but gathers no light.
const BACK: u32 = u32::MAX;

/// What a [`HitCache`] records of each site's sample rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HitRecord {
    /// Which rays are occluded (4 bytes' worth per occluded ray, stored in 24): enough for
    /// the shadowed and glossy shadowed passes, not for bounces.
    Occlusion,
    /// The closest hit of every occluded ray (24 bytes each): enough for every pass.
    Hits,
}

/// The occluded sample rays of each site of a bake (vertices, or a set of surface points),
/// recorded the first time a pass casts them and read back by the later passes over the
/// same sites, so that a shadowed pass, its bounces and a glossy pass cast each ray once
/// (module docs, "Casting each ray once").
///
/// Up to `budget` bytes are kept; a site whose rays do not fit is cast again by each pass
/// that needs it. Either way the results are the same bits. `Sync`: a parallel bake fills
/// it from every worker. A cache belongs to one [`TransferPlan`] and one set of sites.
pub struct HitCache {
    record: HitRecord,
    /// For surface points (their count is `rows.len()`), not the plan's vertices.
    points: bool,
    /// (sites,): each site's occluded rays in sample order, once recorded.
    rows: Vec<OnceLock<Box<[RayHit]>>>,
    bytes: AtomicUsize,
    budget: usize,
}

impl std::fmt::Debug for HitCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HitCache")
            .field("record", &self.record)
            .field("sites", &self.rows.len())
            .field("points", &self.points)
            .field("bytes", &self.bytes())
            .field("budget", &self.budget)
            .finish()
    }
}

/// The [`HitCache`] budget of [`TransferPlan::bake`], [`TransferPlan::bake_glossy`] and
/// [`TransferPlan::bake_points`]: 2 GiB.
pub const DEFAULT_HIT_CACHE_BYTES: usize = 2 << 30;

impl HitCache {
    /// An empty cache for the vertices of `plan`.
    pub fn for_vertices(plan: &TransferPlan, record: HitRecord, budget: usize) -> HitCache {
        HitCache::new(plan.n_vertices(), false, record, budget)
    }

    /// An empty cache for the surface points `points` of `plan` (their count is checked
    /// when a pass uses it).
    pub fn for_points(points: &[SurfacePoint], record: HitRecord, budget: usize) -> HitCache {
        HitCache::new(points.len(), true, record, budget)
    }

    fn new(sites: usize, points: bool, record: HitRecord, budget: usize) -> HitCache {
        HitCache { record, points, rows: (0..sites).map(|_| OnceLock::new()).collect(), bytes: AtomicUsize::new(0), budget }
    }

    /// What it records.
    pub fn record(&self) -> HitRecord {
        self.record
    }

    /// Bytes held so far (at most the budget).
    pub fn bytes(&self) -> usize {
        self.bytes.load(Ordering::Relaxed)
    }

    /// Sites recorded so far.
    pub fn recorded(&self) -> usize {
        self.rows.iter().filter(|r| r.get().is_some()).count()
    }

    /// The recorded rays of site `k`, if any (and, for `need_hits`, if they hold the hits).
    fn get(&self, k: usize, need_hits: bool) -> Option<&[RayHit]> {
        if need_hits && self.record != HitRecord::Hits {
            return None;
        }
        self.rows.get(k)?.get().map(|r| &r[..])
    }

    /// Keep `row` for site `k` if it fits the budget and the site has none yet: the kept
    /// row, or `row` back.
    fn put(&self, k: usize, row: Vec<RayHit>) -> Result<&[RayHit], Vec<RayHit>> {
        let size = row.len() * std::mem::size_of::<RayHit>() + std::mem::size_of::<Box<[RayHit]>>();
        let Some(slot) = self.rows.get(k) else { return Err(row) };
        if self.bytes.fetch_add(size, Ordering::Relaxed) + size > self.budget {
            self.bytes.fetch_sub(size, Ordering::Relaxed);
            return Err(row);
        }
        match slot.set(row.into_boxed_slice()) {
            Ok(()) => Ok(slot.get().map_or(&[][..], |r| &r[..])),
            Err(row) => {
                // recorded meanwhile
                self.bytes.fetch_sub(size, Ordering::Relaxed);
                Err(row.into_vec())
            }
        }
    }
}

/// `m[i, j] += w y_i y_j` for `j >= i`; `m`: (n, n), `y`: (n,).
#[inline]
fn add_outer_upper(m: &mut [f64], y: &[f64], w: f64) {
    let n = y.len();
    for i in 0..n {
        let wy = w * y[i];
        m[i * n + i..(i + 1) * n].iter_mut().zip(&y[i..]).for_each(|(m, y)| *m += wy * y);
    }
}

/// Copy the upper triangle of `m` (n, n) to the lower.
fn mirror_upper(m: &mut [f64], n: usize) {
    for i in 0..n {
        for j in 0..i {
            m[i * n + j] = m[j * n + i];
        }
    }
}

/// Unit tangent `t` and bitangent `b` with (t, b, n) right-handed orthonormal (Duff et al.,
/// "Building an orthonormal basis, revisited", JCGT 2017).
fn tangent_frame(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let s = 1.0f64.copysign(n[2]);
    let a = -1.0 / (s + n[2]);
    let b = n[0] * n[1] * a;
    ([1.0 + s * n[0] * n[0] * a, s * b, -s * n[0]], [b, s + n[1] * n[1] * a, -n[1]])
}

/// A quadrature of the hemisphere $z > 0$ exact for $y_i y_j$, $l, l' \le l_{max}$:
/// Gauss–Legendre in $z \in (0, 1)$ with $l_{max} + 1$ nodes (after the $\varphi$ integral
/// the integrand is a polynomial of degree $\le 2 l_{max}$ in $z$) times $2 l_{max} + 1$
/// equally spaced azimuths (exact for trigonometric degree $\le 2 l_{max}$). Nodes (K, 3),
/// weights (K,), summing to $2\pi$.
fn hemisphere_quadrature(l_max: usize) -> (Vec<[f64; 3]>, Vec<f64>) {
    let (x, wx) = ylm_core::quadrature::gauss_legendre(l_max + 1);
    let n_phi = 2 * l_max + 1;
    let dphi = 2.0 * PI / n_phi as f64;
    let mut nodes = Vec::with_capacity(x.len() * n_phi);
    let mut weights = Vec::with_capacity(x.len() * n_phi);
    for (&xk, &wk) in x.iter().zip(&wx) {
        let z = 0.5 * (xk + 1.0);
        let r = (1.0 - z * z).max(0.0).sqrt();
        for j in 0..n_phi {
            let phi = j as f64 * dphi;
            nodes.push([r * phi.cos(), r * phi.sin(), z]);
            weights.push(0.5 * wk * dphi);
        }
    }
    (nodes, weights)
}
