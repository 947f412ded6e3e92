//! Bindings of `ylm_core::grid`, `ylm_core::sht` and `ylm_core::spectrum`. The Python
//! package (`ylm.grid`, `ylm.sht`) reshapes arrays to 2-D C-contiguous float64 first.

use crate::{compute, errors::raise};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::sync::Arc;
use ylm_core::grid::{self as cg, GridKind, RingGrid};
use ylm_core::Threads;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Grid>()?;
    m.add_class::<ShtPlan>()?;
    m.add_function(wrap_pyfunction!(fibonacci, m)?)?;
    m.add_function(wrap_pyfunction!(stratified, m)?)?;
    m.add_function(wrap_pyfunction!(power_per_degree, m)?)?;
    m.add_function(wrap_pyfunction!(truncation_error, m)?)?;
    Ok(())
}

fn arr2<'py>(py: Python<'py>, v: Vec<f64>, rows: usize, cols: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(PyArray1::from_vec(py, v).reshape([rows, cols])?)
}

fn slice2<'a>(a: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| pyo3::exceptions::PyValueError::new_err("expected a C-contiguous array"))
}

/// An iso-latitude ring grid with quadrature weights.
#[pyclass(frozen, module = "ylm._native")]
pub struct Grid {
    pub(crate) inner: Arc<RingGrid>,
}

fn wrap(py: Python<'_>, g: ylm_core::Result<RingGrid>) -> PyResult<Grid> {
    Ok(Grid { inner: Arc::new(g.map_err(|e| crate::errors::to_py(py, e))?) })
}

#[pymethods]
impl Grid {
    #[staticmethod]
    fn gauss_legendre(py: Python<'_>, n_theta: usize, n_phi: usize) -> PyResult<Self> {
        wrap(py, RingGrid::gauss_legendre(n_theta, n_phi))
    }
    #[staticmethod]
    fn equiangular(py: Python<'_>, n_theta: usize, n_phi: usize, kind: &str) -> PyResult<Self> {
        let k = match kind {
            "dh" => GridKind::DriscollHealy,
            "cc" => GridKind::ClenshawCurtis,
            "fejer" => GridKind::Fejer,
            _ => return Err(raise(py, "ArgumentError", format!("kind: expected 'dh', 'cc' or 'fejer', got {kind:?}"))),
        };
        wrap(py, RingGrid::equiangular(k, n_theta, n_phi))
    }
    #[staticmethod]
    fn equirect(py: Python<'_>, height: usize, width: usize) -> PyResult<Self> {
        wrap(py, RingGrid::equirect(height, width))
    }
    #[staticmethod]
    fn healpix(py: Python<'_>, nside: usize) -> PyResult<Self> {
        wrap(py, RingGrid::healpix(nside))
    }
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind.name()
    }
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.theta)
    }
    #[getter]
    fn phi0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.phi0)
    }
    #[getter]
    fn n_phi(&self) -> Vec<usize> {
        self.inner.n_phi.clone()
    }
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.weights)
    }
    #[getter]
    fn n_samples(&self) -> usize {
        self.inner.n_samples()
    }
    #[getter]
    fn exact_l_max(&self) -> Option<usize> {
        self.inner.exact_l_max()
    }
    #[getter]
    fn analysis_l_max(&self) -> usize {
        self.inner.analysis_l_max()
    }
    /// Sample directions (n_samples, 3).
    fn directions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        arr2(py, self.inner.directions(), self.inner.n_samples(), 3)
    }
}

/// Fibonacci directions (n, 3).
#[pyfunction]
fn fibonacci<'py>(py: Python<'py>, n: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    arr2(py, cg::fibonacci(n), n, 3)
}

/// Stratified Monte Carlo directions (n_z·n_phi, 3) from a fixed seed.
#[pyfunction]
fn stratified<'py>(py: Python<'py>, n_z: usize, n_phi: usize, seed: u64) -> PyResult<Bound<'py, PyArray2<f64>>> {
    arr2(py, cg::stratified(n_z, n_phi, seed), n_z * n_phi, 3)
}

/// A reusable transform plan (grid + l_max).
#[pyclass(frozen, module = "ylm._native")]
pub struct ShtPlan {
    inner: Arc<ylm_core::sht::ShtPlan>,
}

#[pymethods]
impl ShtPlan {
    #[new]
    #[pyo3(signature = (grid, l_max, cs_phase, precompute=true))]
    fn new(py: Python<'_>, grid: &Grid, l_max: i64, cs_phase: bool, precompute: bool) -> PyResult<Self> {
        let l = ylm_core::sh::check_l_max(l_max).map_err(|e| crate::errors::to_py(py, e))?;
        let g = (*grid.inner).clone();
        let p = compute(py, move || {
            if precompute {
                ylm_core::sht::ShtPlan::new(g, l, cs_phase)
            } else {
                ylm_core::sht::ShtPlan::one_shot(g, l, cs_phase)
            }
        })?;
        Ok(ShtPlan { inner: Arc::new(p) })
    }
    #[getter]
    fn l_max(&self) -> usize {
        self.inner.l_max()
    }
    #[getter]
    fn cs_phase(&self) -> bool {
        self.inner.cs_phase()
    }
    /// coeffs (n, C) → samples (n_samples, C)
    #[pyo3(signature = (coeffs, threads=None))]
    fn synthesis<'py>(&self, py: Python<'py>, coeffs: PyReadonlyArray2<'py, f64>, threads: Option<usize>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = coeffs.shape()[1];
        let cs = slice2(&coeffs)?;
        let p = self.inner.clone();
        let ns = p.grid().n_samples();
        let out = compute(py, move || {
            let mut f = vec![0.0; ylm_core::sh::checked_len(ns, c, "samples")?];
            p.synthesis(cs, &mut f, c, Threads::from_option(threads))?;
            Ok(f)
        })?;
        arr2(py, out, ns, c)
    }
    /// samples (n_samples, C) → coeffs (n, C); `weighted`: analysis (True) or adjoint (False)
    #[pyo3(signature = (samples, weighted, threads=None))]
    fn analysis<'py>(&self, py: Python<'py>, samples: PyReadonlyArray2<'py, f64>, weighted: bool, threads: Option<usize>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = samples.shape()[1];
        let s = slice2(&samples)?;
        let p = self.inner.clone();
        let n = p.n_coeffs();
        let out = compute(py, move || {
            let mut a = vec![0.0; n * c];
            let t = Threads::from_option(threads);
            if weighted {
                p.analysis(s, &mut a, c, t)?
            } else {
                p.adjoint_synthesis(s, &mut a, c, t)?
            }
            Ok(a)
        })?;
        arr2(py, out, n, c)
    }
}

/// Power per degree (l_max+1, C) of coefficients (n, C).
#[pyfunction]
fn power_per_degree<'py>(py: Python<'py>, coeffs: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = coeffs.shape()[1];
    let s = slice2(&coeffs)?;
    let p = compute(py, || ylm_core::spectrum::power_per_degree(s, c))?;
    let rows = p.len() / c.max(1);
    arr2(py, p, rows, c)
}

/// Truncation error (l_max+1, C) from the power (l_max+1, C) and optional ‖f‖² (C,).
#[pyfunction]
#[pyo3(signature = (power, total=None))]
fn truncation_error<'py>(py: Python<'py>, power: PyReadonlyArray2<'py, f64>, total: Option<PyReadonlyArray1<'py, f64>>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = power.shape()[1];
    let rows = power.shape()[0];
    let s = slice2(&power)?;
    let t = total.as_ref().map(|t| t.as_slice()).transpose()?;
    if let Some(t) = t {
        if t.len() != c {
            return Err(raise(py, "ShapeError", format!("total: expected ({c},), got ({},)", t.len())));
        }
    }
    let e = compute(py, || ylm_core::spectrum::truncation_error(s, c, t))?;
    arr2(py, e, rows, c)
}
