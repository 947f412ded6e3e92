//! # ylm-render: ray casting and precomputed radiance transfer
//!
//! | Module | What |
//! |--------|------|
//! | [`bvh`] | binned-SAH BVH over triangles, any-hit and closest-hit rays (`f64`) |
//! | [`transfer`] | diffuse transfer vectors per vertex or surface point, and glossy transfer matrices: unshadowed (closed form), shadowed, interreflected |
//! | [`texels`] | per-texel transfer over a UV atlas: the texels' surface points, bilinear lookups |
//! | [`camera`] | pinhole camera, primary rays |
//! | [`shading`] | per-pixel transfer images traced once, shaded under any light as dot products; glossy transfer turned into a view's transfer vectors |
//! | [`scene`] | procedural meshes (plane, sphere, torus, box) and the demo scene |
//!
//! Meshes come from [`ylm_io::mesh`]; spherical-harmonic maths (evaluation, the clamped
//! cosine kernel, sample points) from `ylm-core`. Conventions (real SH, `cs_phase`,
//! index $i = l(l+1)+m$) are those of docs/CONVENTIONS.md; directions are in the mesh's own
//! frame.
//!
//! ```
//! use ylm_render::{BakeControl, TransferKind, TransferOptions, TransferPlan};
//! let mesh = ylm_io::mesh::Mesh::new(
//!     vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
//! let plan = TransferPlan::new(&mesh, &TransferOptions { l_max: 1, ..Default::default() }).unwrap();
//! let t = plan.bake(TransferKind::Unshadowed, &BakeControl::default()).unwrap(); // (V, n) = (3, 4)
//! // Constant unit radiance (L_00 = sqrt(4 pi)) on a white surface: exit radiance 1.
//! assert!((t[0] * (4.0 * std::f64::consts::PI).sqrt() - 1.0).abs() < 1e-14);
//! ```

#![warn(missing_docs)]

pub mod bvh;
pub mod camera;
mod error;
pub mod scene;
pub mod shading;
pub mod texels;
pub mod transfer;

pub use bvh::{Bvh, Hit};
pub use camera::Camera;
pub use error::RenderError;
pub use texels::{TexelAtlas, TexelTransfer};
pub use transfer::{Albedo, BakeControl, HitCache, HitRecord, Pass, SurfacePoint, TransferKind, TransferOptions, TransferPlan};
