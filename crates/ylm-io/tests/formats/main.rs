//! Integration tests for every format in ylm-io, one module per format.

mod common;
mod exr;
mod hdr;
mod mesh;
mod npy;
mod npz;
mod pfm;
mod png;
