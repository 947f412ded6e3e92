//! Bindings of `ylm_core::basis`: one `Space` class; the Python package `ylm.basis` builds
//! the user-facing classes (Tent, Legendre, ...) on it and normalises shapes to 2-D
//! C-contiguous float64 before calling here.

use crate::{compute, errors::raise, errors::to_py};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::sync::Arc;
use ylm_core::basis::{self as core, LstsqMethod, Rule, Tolerance};
use ylm_core::{CoreError, Threads};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Space>()?;
    Ok(())
}

/// A basis with its cached, factored Gram matrix (see `ylm_core::basis::Space`).
#[pyclass(frozen, module = "ylm._native")]
pub struct Space {
    inner: Arc<core::Space>,
}

type Arr2<'py> = Bound<'py, PyArray2<f64>>;

fn arr2<'py>(py: Python<'py>, v: Vec<f64>, rows: usize, cols: usize) -> PyResult<Arr2<'py>> {
    Ok(PyArray1::from_vec(py, v).reshape([rows, cols])?)
}

fn slice2<'a>(a: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| pyo3::exceptions::PyValueError::new_err("expected a C-contiguous array"))
}

fn make(py: Python<'_>, r: ylm_core::Result<impl core::Basis + 'static>) -> PyResult<Space> {
    let b = r.map_err(|e| to_py(py, e))?;
    Ok(Space { inner: Arc::new(core::Space::new(b)) })
}

/// Wrap a Python callable as a core [`core::Function`]; a Python exception is kept in
/// `failure` and reported as [`CoreError::FunctionFailed`].
fn python_function<'py>(
    py: Python<'py>,
    f: &'py Bound<'py, PyAny>,
    dim: usize,
    failure: &'py std::cell::RefCell<Option<PyErr>>,
) -> impl FnMut(&[f64]) -> ylm_core::Result<Vec<f64>> + 'py {
    move |points: &[f64]| {
        let rows = points.len() / dim;
        let run = || -> PyResult<Vec<f64>> {
            let x = PyArray1::from_slice(py, points);
            let x: Bound<'_, PyAny> = if dim == 1 { x.into_any() } else { x.reshape([rows, dim])?.into_any() };
            let y = f.call1((x,))?;
            let np = py.import("numpy")?;
            let y = np.call_method1("asarray", (y, "float64"))?;
            let y = np.call_method1("ascontiguousarray", (y,))?;
            let shape: Vec<usize> = y.getattr("shape")?.extract()?;
            if shape.is_empty() || shape[0] != rows || shape.len() > 2 {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "returned shape {shape:?}; expected ({rows},) or ({rows}, C) for {rows} points"
                )));
            }
            let y = y.call_method1("reshape", (-1,))?;
            let y = y.cast::<PyArray1<f64>>()?.readonly();
            Ok(y.as_slice()?.to_vec())
        };
        run().map_err(|e| {
            let msg = format!("raised {}", e.value(py).repr().map(|r| r.to_string()).unwrap_or_default());
            *failure.borrow_mut() = Some(e);
            CoreError::FunctionFailed(msg)
        })
    }
}

/// Map a core error from a callable route: re-raise as ylm.errors.FunctionError with the
/// user's exception as its cause.
fn function_error(py: Python<'_>, e: CoreError, failure: &std::cell::RefCell<Option<PyErr>>) -> PyErr {
    let err = to_py(py, e);
    if let Some(cause) = failure.borrow_mut().take() {
        err.set_cause(py, Some(cause));
    }
    err
}

fn method(py: Python<'_>, m: &str) -> PyResult<LstsqMethod> {
    match m {
        "auto" => Ok(LstsqMethod::Auto),
        "normal" => Ok(LstsqMethod::Normal),
        "qr" => Ok(LstsqMethod::Qr),
        _ => Err(raise(py, "ArgumentError", format!("method: expected 'auto', 'normal' or 'qr', got {m:?}"))),
    }
}

fn method_name(m: LstsqMethod) -> &'static str {
    match m {
        LstsqMethod::Auto => "auto",
        LstsqMethod::Normal => "normal",
        LstsqMethod::Qr => "qr",
    }
}

fn rule(py: Python<'_>, points: &PyReadonlyArray2<'_, f64>, weights: &PyReadonlyArray1<'_, f64>) -> PyResult<Rule> {
    let dim = points.shape()[1];
    Rule::new(dim, slice2(points)?.to_vec(), weights.as_slice()?.to_vec()).map_err(|e| to_py(py, e))
}

/// (values (n, C), error_estimate, converged, level, evaluations)
type IntegratedPy<'py> = (Arr2<'py>, f64, bool, u32, usize);

#[pymethods]
impl Space {
    #[staticmethod]
    fn tent_uniform(py: Python<'_>, n: i64, a: f64, b: f64) -> PyResult<Self> {
        make(py, core::Tent::uniform(n, a, b))
    }
    #[staticmethod]
    fn tent_knots(py: Python<'_>, knots: Vec<f64>) -> PyResult<Self> {
        make(py, core::Tent::with_knots(knots))
    }
    #[staticmethod]
    fn box_uniform(py: Python<'_>, n: i64, a: f64, b: f64) -> PyResult<Self> {
        make(py, core::BoxBasis::uniform(n, a, b))
    }
    #[staticmethod]
    fn box_edges(py: Python<'_>, edges: Vec<f64>) -> PyResult<Self> {
        make(py, core::BoxBasis::with_edges(edges))
    }
    #[staticmethod]
    fn bspline_uniform(py: Python<'_>, n: i64, a: f64, b: f64) -> PyResult<Self> {
        make(py, core::BSpline::uniform(n, a, b))
    }
    #[staticmethod]
    fn bspline_knots(py: Python<'_>, breaks: Vec<f64>) -> PyResult<Self> {
        make(py, core::BSpline::with_breaks(breaks))
    }
    #[staticmethod]
    fn legendre(py: Python<'_>, n: i64, a: f64, b: f64) -> PyResult<Self> {
        make(py, core::Legendre::new(n, a, b))
    }
    #[staticmethod]
    fn chebyshev(py: Python<'_>, n: i64, a: f64, b: f64) -> PyResult<Self> {
        make(py, core::Chebyshev::new(n, a, b))
    }
    #[staticmethod]
    fn assoc_legendre(py: Python<'_>, n: i64, m: i64) -> PyResult<Self> {
        make(py, core::AssocLegendre::new(n, m))
    }
    #[staticmethod]
    fn spherical_harmonics(py: Python<'_>, l_max: i64, cs_phase: bool) -> PyResult<Self> {
        make(py, core::ShBasis::new(l_max, cs_phase))
    }

    /// Short name of the basis.
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.basis().name()
    }
    /// Number of basis functions.
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }
    /// Coordinates per point (1 on an interval, 3 on the sphere).
    #[getter]
    fn dim(&self) -> usize {
        self.inner.basis().domain().dim()
    }
    /// (a, b) for an interval, None for the sphere.
    #[getter]
    fn domain(&self) -> Option<(f64, f64)> {
        match self.inner.basis().domain() {
            core::Domain::Interval { a, b } => Some((a, b)),
            core::Domain::Sphere => None,
        }
    }
    #[getter]
    fn orthonormal(&self) -> bool {
        self.inner.basis().is_orthonormal()
    }
    #[getter]
    fn gram_bandwidth(&self) -> usize {
        self.inner.basis().gram_bandwidth()
    }

    /// Basis values at points (N, dim): (N, n).
    #[pyo3(signature = (points, threads=None))]
    fn eval<'py>(&self, py: Python<'py>, points: PyReadonlyArray2<'py, f64>, threads: Option<usize>) -> PyResult<Arr2<'py>> {
        let p = slice2(&points)?;
        let rows = points.shape()[0];
        let s = self.inner.clone();
        let v = compute(py, || s.eval(p, Threads::from_option(threads)))?;
        arr2(py, v, rows, self.inner.n())
    }

    /// Dual basis values at points: (N, n).
    #[pyo3(signature = (points, threads=None))]
    fn eval_dual<'py>(&self, py: Python<'py>, points: PyReadonlyArray2<'py, f64>, threads: Option<usize>) -> PyResult<Arr2<'py>> {
        let p = slice2(&points)?;
        let rows = points.shape()[0];
        let s = self.inner.clone();
        let v = compute(py, || s.eval_dual(p, Threads::from_option(threads)))?;
        arr2(py, v, rows, self.inner.n())
    }

    /// The Gram matrix (n, n).
    fn gram<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        let s = self.inner.clone();
        let v = compute(py, || Ok(s.gram()?.to_dense()))?;
        arr2(py, v, self.inner.n(), self.inner.n())
    }

    /// The explicit inverse of the Gram matrix (n, n).
    fn gram_inverse<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        let s = self.inner.clone();
        let v = compute(py, || Ok(s.gram()?.inverse()))?;
        arr2(py, v, self.inner.n(), self.inner.n())
    }

    /// (condition number, is_estimate) of the Gram matrix.
    fn condition_number(&self, py: Python<'_>) -> PyResult<(f64, bool)> {
        let s = self.inner.clone();
        compute(py, || {
            let g = s.gram()?;
            Ok((g.condition_number(), g.condition_is_estimate()))
        })
    }

    /// The basis's quadrature rule at a level: (points (N, dim), weights (N,)).
    fn quadrature<'py>(&self, py: Python<'py>, level: u32) -> PyResult<(Arr2<'py>, Bound<'py, PyArray1<f64>>)> {
        if level > 20 {
            return Err(raise(py, "ArgumentError", format!("level = {level} is too fine; use at most 20")));
        }
        let r = self.inner.basis().quadrature(level);
        let rows = r.len();
        Ok((arr2(py, r.points, rows, r.dim)?, PyArray1::from_vec(py, r.weights)))
    }

    /// The natural roughness penalty (n,), or None.
    fn roughness<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.basis().roughness().map(|v| PyArray1::from_vec(py, v))
    }

    /// Inner products / coefficients of a callable. `kind`: "inner", "fit" or "project".
    #[pyo3(signature = (f, kind, rtol, atol, threads=None))]
    fn integrate_fn<'py>(&self, py: Python<'py>, f: &Bound<'py, PyAny>, kind: &str, rtol: f64, atol: f64, threads: Option<usize>) -> PyResult<IntegratedPy<'py>> {
        if !(rtol.is_finite() && rtol > 0.0 && atol.is_finite() && atol >= 0.0) {
            return Err(raise(py, "ArgumentError", format!("rtol = {rtol} must be > 0 and atol = {atol} >= 0")));
        }
        let failure = std::cell::RefCell::new(None);
        let mut func = python_function(py, f, self.dim(), &failure);
        let tol = Tolerance { rtol, atol };
        let t = Threads::from_option(threads);
        let r = match kind {
            "inner" => self.inner.inner_products_fn(&mut func, tol, t),
            "fit" => self.inner.fit_fn(&mut func, tol, t),
            "project" => self.inner.project_fn(&mut func, tol, t),
            _ => return Err(raise(py, "ArgumentError", format!("kind {kind:?}"))),
        }
        .map_err(|e| function_error(py, e, &failure))?;
        let rows = self.inner.n();
        Ok((arr2(py, r.values, rows, r.channels)?, r.error_estimate, r.converged, r.level, r.evaluations))
    }

    /// Inner products / coefficients from samples (N, C) on a rule. `kind` as above.
    #[pyo3(signature = (points, weights, values, kind, threads=None))]
    fn integrate_samples<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        weights: PyReadonlyArray1<'py, f64>,
        values: PyReadonlyArray2<'py, f64>,
        kind: &str,
        threads: Option<usize>,
    ) -> PyResult<Arr2<'py>> {
        let r = rule(py, &points, &weights)?;
        let c = values.shape()[1];
        let v = slice2(&values)?;
        let s = self.inner.clone();
        let t = Threads::from_option(threads);
        let out = match kind {
            "inner" => compute(py, || s.inner_products_samples(&r, v, c, t))?,
            "fit" => compute(py, || s.fit_samples(&r, v, c, t))?,
            "project" => compute(py, || s.project_samples(&r, v, c, t))?,
            _ => return Err(raise(py, "ArgumentError", format!("kind {kind:?}"))),
        };
        arr2(py, out, self.inner.n(), c)
    }

    /// Weighted least squares: (coeffs (n, C), residual (C,), condition, rank, method).
    #[pyo3(signature = (points, values, weights=None, reg=0.0, penalty=None, method="auto", threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn fit_scattered<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        values: PyReadonlyArray2<'py, f64>,
        weights: Option<PyReadonlyArray1<'py, f64>>,
        reg: f64,
        penalty: Option<PyReadonlyArray1<'py, f64>>,
        method: &str,
        threads: Option<usize>,
    ) -> PyResult<(Arr2<'py>, Bound<'py, PyArray1<f64>>, f64, usize, &'static str)> {
        let m = self::method(py, method)?;
        let c = values.shape()[1];
        let (p, v) = (slice2(&points)?, slice2(&values)?);
        let w = weights.as_ref().map(|w| w.as_slice()).transpose()?;
        let pen = penalty.as_ref().map(|w| w.as_slice()).transpose()?;
        let s = self.inner.clone();
        let fit = compute(py, || s.fit_scattered(p, v, c, w, reg, pen, m, Threads::from_option(threads)))?;
        Ok((arr2(py, fit.coeffs, self.inner.n(), c)?, PyArray1::from_vec(py, fit.residual), fit.condition, fit.rank, method_name(fit.method)))
    }

    /// Evaluate an approximation: coeffs (n, C), points (N, dim) → (N, C).
    #[pyo3(signature = (coeffs, points, threads=None))]
    fn synthesis<'py>(&self, py: Python<'py>, coeffs: PyReadonlyArray2<'py, f64>, points: PyReadonlyArray2<'py, f64>, threads: Option<usize>) -> PyResult<Arr2<'py>> {
        let c = coeffs.shape()[1];
        let rows = points.shape()[0];
        let (cs, p) = (slice2(&coeffs)?, slice2(&points)?);
        let s = self.inner.clone();
        let v = compute(py, || s.synthesis(cs, c, p, Threads::from_option(threads)))?;
        arr2(py, v, rows, c)
    }

    /// ∫ F G from coefficients (n, C) each: (C,).
    fn product_integral<'py>(&self, py: Python<'py>, cf: PyReadonlyArray2<'py, f64>, cg: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if cf.shape() != cg.shape() {
            return Err(raise(py, "ShapeError", format!("coefficients: shapes {:?} and {:?} differ", cf.shape(), cg.shape())));
        }
        let c = cf.shape()[1];
        let (a, b) = (slice2(&cf)?, slice2(&cg)?);
        let s = self.inner.clone();
        Ok(PyArray1::from_vec(py, compute(py, || s.product_integral(a, b, c))?))
    }

    /// L2 error against a callable: (absolute (C,), relative (C,), norm (C,), converged).
    #[pyo3(signature = (f, coeffs, rtol, atol, threads=None))]
    #[allow(clippy::type_complexity)]
    fn l2_error_fn<'py>(
        &self,
        py: Python<'py>,
        f: &Bound<'py, PyAny>,
        coeffs: PyReadonlyArray2<'py, f64>,
        rtol: f64,
        atol: f64,
        threads: Option<usize>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, bool)> {
        let c = coeffs.shape()[1];
        let cs = slice2(&coeffs)?;
        let failure = std::cell::RefCell::new(None);
        let mut func = python_function(py, f, self.dim(), &failure);
        let e = self
            .inner
            .l2_error_fn(&mut func, cs, c, Tolerance { rtol, atol }, Threads::from_option(threads))
            .map_err(|e| function_error(py, e, &failure))?;
        Ok((PyArray1::from_vec(py, e.absolute), PyArray1::from_vec(py, e.relative), PyArray1::from_vec(py, e.norm), e.converged))
    }

    /// L2 error against samples (N, C) on a rule: (absolute, relative, norm).
    #[pyo3(signature = (points, weights, values, coeffs, threads=None))]
    #[allow(clippy::type_complexity)]
    fn l2_error_samples<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        weights: PyReadonlyArray1<'py, f64>,
        values: PyReadonlyArray2<'py, f64>,
        coeffs: PyReadonlyArray2<'py, f64>,
        threads: Option<usize>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let r = rule(py, &points, &weights)?;
        let c = values.shape()[1];
        let (v, cs) = (slice2(&values)?, slice2(&coeffs)?);
        let s = self.inner.clone();
        let e = compute(py, || s.l2_error_samples(&r, v, cs, c, Threads::from_option(threads)))?;
        Ok((PyArray1::from_vec(py, e.absolute), PyArray1::from_vec(py, e.relative), PyArray1::from_vec(py, e.norm)))
    }
}
