//! The `ylm._native` extension: thin PyO3 glue over `ylm-core` (and `ylm-render` /
//! `ylm-io` for `ylm.prt`).
//!
//! Each `#[pyfunction]` extracts array views, validates dtypes and shapes, calls the core
//! inside [`compute`] (or [`render`], its twin for `RenderError`: the places that release
//! the GIL and convert errors), and returns. There is no maths here; see `crates/ylm-core`
//! and `crates/ylm-render`.

mod basis;
mod convention;
mod envmap;
mod errors;
mod product;
mod prt;
mod rotation;
mod sh;
mod sht;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    sh::register(m)?;
    basis::register(m)?;
    convention::register(m)?;
    sht::register(m)?;
    rotation::register(m)?;
    product::register(m)?;
    prt::register(m)?;
    envmap::register(m)?;
    Ok(())
}

/// Run `f` with the GIL released and map a core error to the `ylm.errors` hierarchy.
pub(crate) fn compute<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Send + FnOnce() -> ylm_core::Result<T>,
    T: Send,
{
    py.detach(f).map_err(|e| errors::to_py(py, e))
}

/// [`compute`] for `ylm-render` and `ylm-io` work: run `f` with the GIL released and map a
/// `RenderError` (which wraps `IoError` and `CoreError`) to the `ylm.errors` hierarchy.
pub(crate) fn render<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Send + FnOnce() -> Result<T, ylm_render::RenderError>,
    T: Send,
{
    py.detach(f).map_err(|e| errors::render_to_py(py, e))
}
