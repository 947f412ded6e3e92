//! Integration tests of ylm-render: the BVH against brute force, and transfer against
//! closed forms (rotated clamped cosine, spherical-cap visibility, interreflection inside an
//! open sphere), shading (constant light, thread counts, the SIMD kernel against a plain sum),
//! the camera and the procedural scenes; rendered images against analytic reference images.

mod bvh;
mod glossy;
mod common;
mod reference;
mod shading;
mod texels;
mod transfer;
