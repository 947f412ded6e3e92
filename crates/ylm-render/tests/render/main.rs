//! Integration tests of ylm-render: the BVH against brute force, and transfer against
//! closed forms (rotated clamped cosine, spherical-cap visibility, interreflection inside an
//! open sphere), shading (constant light, thread counts, the SIMD kernel against a plain sum),
//! the camera and the procedural scenes.

mod bvh;
mod common;
mod shading;
mod transfer;
