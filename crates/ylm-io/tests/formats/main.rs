//! Integration tests for every format in ylm-io, one module per format, and the engine
//! exports. One test binary, so that a release build links once.

mod common;
mod export;
mod exr;
mod hdr;
mod mesh;
mod npy;
mod npz;
mod pfm;
mod png;
