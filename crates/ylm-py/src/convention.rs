//! Bindings of `ylm_core::convention` (peer conventions: pyshtools, healpy / ducc0, e3nn,
//! sphericart, the Condon–Shortley phase). Flat float64 in and out; shapes, dtypes and the
//! complex view are handled by `python/ylm/conventions.py`.

use crate::errors::to_py;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use ylm_core::convention as cv;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(conv_set_cs_phase, m)?)?;
    m.add_function(wrap_pyfunction!(conv_to_pyshtools, m)?)?;
    m.add_function(wrap_pyfunction!(conv_from_pyshtools, m)?)?;
    m.add_function(wrap_pyfunction!(conv_to_healpy, m)?)?;
    m.add_function(wrap_pyfunction!(conv_from_healpy, m)?)?;
    m.add_function(wrap_pyfunction!(conv_to_e3nn, m)?)?;
    m.add_function(wrap_pyfunction!(conv_from_e3nn, m)?)?;
    m.add("UNNORM_L_MAX", cv::UNNORM_L_MAX)?;
    Ok(())
}

fn out<'py>(py: Python<'py>, r: ylm_core::Result<Vec<f64>>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    r.map(|v| PyArray1::from_vec(py, v)).map_err(|e| to_py(py, e))
}

/// (n, C) flat coefficients with the phase changed from ``cs_from`` to ``cs_to``.
#[pyfunction]
fn conv_set_cs_phase<'py>(py: Python<'py>, coeffs: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, cs_from: bool, cs_to: bool) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mut v = coeffs.as_slice()?.to_vec();
    out(py, cv::set_cs_phase(&mut v, l_max, channels, cs_from, cs_to).map(|()| v))
}

/// (n, C) → (C, 2, L+1, L+1), flat.
#[pyfunction]
fn conv_to_pyshtools<'py>(py: Python<'py>, coeffs: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, cs_phase: bool, normalization: &str, pysh_cs: bool) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let norm = cv::PyshNorm::parse(normalization).map_err(|e| to_py(py, e))?;
    out(py, cv::to_pyshtools(coeffs.as_slice()?, l_max, channels, cs_phase, norm, pysh_cs))
}

/// (C, 2, L+1, L+1) → (n, C), flat.
#[pyfunction]
fn conv_from_pyshtools<'py>(py: Python<'py>, cilm: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, normalization: &str, pysh_cs: bool, cs_phase: bool) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let norm = cv::PyshNorm::parse(normalization).map_err(|e| to_py(py, e))?;
    out(py, cv::from_pyshtools(cilm.as_slice()?, l_max, channels, norm, pysh_cs, cs_phase))
}

/// (n, C) → (C, n_alm, 2) (real, imaginary), flat.
#[pyfunction]
fn conv_to_healpy<'py>(py: Python<'py>, coeffs: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, cs_phase: bool) -> PyResult<Bound<'py, PyArray1<f64>>> {
    out(py, cv::to_healpy(coeffs.as_slice()?, l_max, channels, cs_phase))
}

/// (C, n_alm, 2) → (n, C), flat.
#[pyfunction]
fn conv_from_healpy<'py>(py: Python<'py>, alm: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, cs_phase: bool, m0_imag_tol: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    out(py, cv::from_healpy(alm.as_slice()?, l_max, channels, cs_phase, m0_imag_tol))
}

/// (n, C) → (n, C) e3nn, flat.
#[pyfunction]
fn conv_to_e3nn<'py>(py: Python<'py>, coeffs: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, cs_phase: bool, normalization: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let norm = cv::E3nnNorm::parse(normalization).map_err(|e| to_py(py, e))?;
    out(py, cv::to_e3nn(coeffs.as_slice()?, l_max, channels, cs_phase, norm))
}

/// (n, C) e3nn → (n, C), flat.
#[pyfunction]
fn conv_from_e3nn<'py>(py: Python<'py>, coeffs: PyReadonlyArray1<'py, f64>, l_max: usize, channels: usize, normalization: &str, cs_phase: bool) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let norm = cv::E3nnNorm::parse(normalization).map_err(|e| to_py(py, e))?;
    out(py, cv::from_e3nn(coeffs.as_slice()?, l_max, channels, norm, cs_phase))
}
