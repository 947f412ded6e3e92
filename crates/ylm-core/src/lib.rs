//! # ylm-core
//!
//! The mathematics of ylm: real spherical harmonics of any degree, and (in later modules)
//! bases, quadrature, transforms, rotation and products. No I/O, no Python.
//!
//! Conventions are a contract written in `docs/CONVENTIONS.md`; every function that depends
//! on one says so.
//!
//! ```
//! use ylm_core::{sh::eval_xyz, Threads};
//! let y = eval_xyz(&[0.0f64, 0.0, 1.0], 2, true, Threads::Count(1)).unwrap();
//! assert_eq!(y.len(), 9);
//! assert!((y[0] - 0.5 / std::f64::consts::PI.sqrt()).abs() < 1e-16);
//! ```

pub mod basis;
pub mod convention;
pub mod convolution;
pub mod envmap;
pub mod error;
mod fft;
#[cfg(test)]
mod test_data;
pub mod grid;
pub mod index;
pub mod legendre;
pub mod lights;
pub mod parallel;
pub mod product;
pub mod quadrature;
pub mod real;
pub mod rotation;
pub mod sh;
pub mod sht;
pub mod spectrum;
pub mod window;

pub use error::{CoreError, Result};
pub use index::{count, index, lm};
pub use parallel::Threads;
pub use real::Real;
pub use sh::{eval_xyz, eval_xyz_grad, ShEval, Stores, MAX_L_MAX};
