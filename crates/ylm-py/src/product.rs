//! Bindings of `ylm_core::product`, `ylm_core::convolution` and `ylm_core::lights`. The
//! Python package (`ylm.product`, `ylm.kernels`, `ylm.lights`) reshapes to 2-D C-contiguous
//! float64 (n, C) first and restores the caller's shape.

use crate::{compute, errors::to_py};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;
use ylm_core::convolution::ZonalKernel;
use ylm_core::lights::{self, Normalization};
use ylm_core::product as cp;
use ylm_core::Threads;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Gaunt>()?;
    m.add_function(wrap_pyfunction!(product, m)?)?;
    m.add_function(wrap_pyfunction!(product_flat, m)?)?;
    m.add_function(wrap_pyfunction!(dot, m)?)?;
    m.add_function(wrap_pyfunction!(kernel_clamped_cosine, m)?)?;
    m.add_function(wrap_pyfunction!(kernel_phong, m)?)?;
    m.add_function(wrap_pyfunction!(kernel_gaussian, m)?)?;
    m.add_function(wrap_pyfunction!(kernel_from_function, m)?)?;
    m.add_function(wrap_pyfunction!(kernel_from_zonal, m)?)?;
    m.add_function(wrap_pyfunction!(convolve, m)?)?;
    m.add_function(wrap_pyfunction!(light_directional, m)?)?;
    m.add_function(wrap_pyfunction!(light_cone, m)?)?;
    m.add_function(wrap_pyfunction!(light_sphere, m)?)?;
    m.add_function(wrap_pyfunction!(light_hemisphere, m)?)?;
    m.add_function(wrap_pyfunction!(light_ambient, m)?)?;
    m.add_function(wrap_pyfunction!(directxmath_scale, m)?)?;
    m.add_function(wrap_pyfunction!(optimal_linear_direction, m)?)?;
    m.add_function(wrap_pyfunction!(dominant_light, m)?)?;
    Ok(())
}

type Arr1<'py> = Bound<'py, PyArray1<f64>>;
type Arr2<'py> = Bound<'py, PyArray2<f64>>;

fn arr2<'py>(py: Python<'py>, v: Vec<f64>, cols: usize) -> PyResult<Arr2<'py>> {
    let rows = v.len() / cols.max(1);
    Ok(PyArray1::from_vec(py, v).reshape([rows, cols])?)
}

fn slice2<'a>(a: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| pyo3::exceptions::PyValueError::new_err("expected a C-contiguous array"))
}

fn l_of(n: usize) -> Option<usize> {
    let l = (n as f64).sqrt().round() as usize;
    (l * l == n && l > 0).then(|| l - 1)
}

fn l_max_of(py: Python<'_>, name: &str, n: usize) -> PyResult<usize> {
    l_of(n).ok_or_else(|| {
        crate::errors::raise(py, "ShapeError", format!("{name}: expected (l_max+1)² coefficient rows, got {n} rows (not a square)"))
    })
}

fn dir3(v: Vec<f64>, py: Python<'_>, name: &str) -> PyResult<[f64; 3]> {
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| crate::errors::raise(py, "ShapeError", format!("{name}: expected 3 numbers (x, y, z), got {}", v.len())))
}

/// The real Gaunt tensor G(k; i, j) = ∫ y_i y_j y_k dω (sparse; exact to rounding).
#[pyclass(frozen, module = "ylm._native")]
pub struct Gaunt {
    inner: Arc<cp::Gaunt>,
}

#[pymethods]
impl Gaunt {
    #[new]
    #[pyo3(signature = (l_a, l_b, l_out, cs_phase=true))]
    fn new(py: Python<'_>, l_a: usize, l_b: usize, l_out: usize, cs_phase: bool) -> PyResult<Self> {
        let g = compute(py, move || cp::Gaunt::new(l_a, l_b, l_out, cs_phase))?;
        Ok(Gaunt { inner: Arc::new(g) })
    }
    #[getter]
    fn l_a(&self) -> usize {
        self.inner.l_a()
    }
    #[getter]
    fn l_b(&self) -> usize {
        self.inner.l_b()
    }
    #[getter]
    fn l_out(&self) -> usize {
        self.inner.l_out()
    }
    #[getter]
    fn cs_phase(&self) -> bool {
        self.inner.cs_phase()
    }
    #[getter]
    fn nnz(&self) -> usize {
        self.inner.nnz()
    }
    /// G(k; i, j) (zero where the selection rules forbid it).
    fn get(&self, k: usize, i: usize, j: usize) -> f64 {
        self.inner.get(k, i, j)
    }
    /// The non-zero entries as four arrays (k, i, j, value), sorted by k.
    fn entries<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<u64>>, Bound<'py, PyArray1<u64>>, Bound<'py, PyArray1<u64>>, Arr1<'py>) {
        let n = self.inner.nnz();
        let (mut k, mut i, mut j, mut v) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for (a, b, c, x) in self.inner.entries() {
            k.push(a as u64);
            i.push(b as u64);
            j.push(c as u64);
            v.push(x);
        }
        (PyArray1::from_vec(py, k), PyArray1::from_vec(py, i), PyArray1::from_vec(py, j), PyArray1::from_vec(py, v))
    }
    /// f (n_a, C), g (n_b, C) → (n_out, C).
    fn product<'py>(&self, py: Python<'py>, f: PyReadonlyArray2<'py, f64>, g: PyReadonlyArray2<'py, f64>) -> PyResult<Arr2<'py>> {
        let c = f.shape()[1];
        let (fs, gs) = (slice2(&f)?, slice2(&g)?);
        let t = self.inner.clone();
        let out = compute(py, move || t.product(fs, gs, c))?;
        arr2(py, out, c)
    }
    /// f (n_a,) → M (n_out, n_b) with (M g)_k = Σ_ij G(k; i, j) f_i g_j.
    fn product_matrix<'py>(&self, py: Python<'py>, f: PyReadonlyArray1<'py, f64>) -> PyResult<Arr2<'py>> {
        let fs = f.as_slice()?;
        let t = self.inner.clone();
        let nb = (t.l_b() + 1) * (t.l_b() + 1);
        let out = compute(py, move || t.product_matrix(fs))?;
        arr2(py, out, nb)
    }
}

/// Product projection: f (n_a, C), g (n_b, C) → (n_out, C); `method` "auto" | "gaunt" | "grid".
#[pyfunction]
#[pyo3(signature = (f, g, l_out, cs_phase, method, threads=None))]
fn product<'py>(
    py: Python<'py>,
    f: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    l_out: usize,
    cs_phase: bool,
    method: &str,
    threads: Option<usize>,
) -> PyResult<Arr2<'py>> {
    let c = f.shape()[1];
    if g.shape()[1] != c {
        return Err(crate::errors::raise(py, "ShapeError", format!("f has {c} channels but g has {}; expected the same", g.shape()[1])));
    }
    let l_a = l_max_of(py, "f", f.shape()[0])?;
    let l_b = l_max_of(py, "g", g.shape()[0])?;
    let (fs, gs) = (slice2(&f)?, slice2(&g)?);
    let t = Threads::from_option(threads);
    let top = l_a.max(l_b).max(l_out);
    let gaunt = match method {
        "auto" => top <= cp::PRODUCT_GAUNT_MAX_L,
        "gaunt" => true,
        "grid" => false,
        _ => return Err(crate::errors::raise(py, "ArgumentError", format!("method: expected 'auto', 'gaunt' or 'grid', got {method:?}"))),
    };
    let out = if gaunt && top <= cp::PRODUCT_GAUNT_MAX_L {
        // the core's cached small tensor; no GIL release for microsecond work
        cp::product(fs, l_a, gs, l_b, l_out, c, cs_phase, t).map_err(|e| to_py(py, e))?
    } else if gaunt {
        compute(py, move || cp::Gaunt::new(l_a, l_b, l_out, cs_phase)?.product(fs, gs, c))?
    } else {
        compute(py, move || cp::product_grid(fs, l_a, gs, l_b, l_out, c, cs_phase, t))?
    };
    arr2(py, out, c)
}

/// The common case without the Python wrapper's reshaping: f (n_a,), g (n_b,) float64
/// → (n_out,), `l_out` defaulting to the larger input degree, "auto" method.
#[pyfunction]
#[pyo3(signature = (f, g, l_out=None, cs_phase=true))]
fn product_flat<'py>(
    py: Python<'py>,
    f: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
    l_out: Option<usize>,
    cs_phase: bool,
) -> PyResult<Arr1<'py>> {
    let l_a = l_max_of(py, "f", f.len())?;
    let l_b = l_max_of(py, "g", g.len())?;
    let l_out = l_out.unwrap_or(l_a.max(l_b));
    let (fs, gs) = (f.as_slice()?, g.as_slice()?);
    let t = Threads::All;
    let out = if l_a.max(l_b).max(l_out) <= cp::PRODUCT_GAUNT_MAX_L {
        cp::product(fs, l_a, gs, l_b, l_out, 1, cs_phase, t).map_err(|e| to_py(py, e))?
    } else {
        compute(py, move || cp::product(fs, l_a, gs, l_b, l_out, 1, cs_phase, t))?
    };
    Ok(PyArray1::from_vec(py, out))
}

/// ∫ F G dω per channel: f, g (n, C) → (C,).
#[pyfunction]
fn dot<'py>(py: Python<'py>, f: PyReadonlyArray2<'py, f64>, g: PyReadonlyArray2<'py, f64>) -> PyResult<Arr1<'py>> {
    let c = f.shape()[1];
    if g.shape()[1] != c {
        return Err(crate::errors::raise(py, "ShapeError", format!("f has {c} channels but g has {}; expected the same", g.shape()[1])));
    }
    let v = cp::dot(slice2(&f)?, slice2(&g)?, c).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_vec(py, v))
}

/// a_hat (l_max+1,) of max(cos θ, 0).
#[pyfunction]
fn kernel_clamped_cosine<'py>(py: Python<'py>, l_max: usize) -> PyResult<Arr1<'py>> {
    ylm_core::sh::check_l_max(l_max as i64).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_slice(py, ZonalKernel::clamped_cosine(l_max).a_hat()))
}

/// a_hat of max(cos θ, 0)^p (normalised to unit integral if asked).
#[pyfunction]
fn kernel_phong<'py>(py: Python<'py>, p: f64, l_max: usize, normalized: bool) -> PyResult<Arr1<'py>> {
    let k = ZonalKernel::phong(p, l_max, normalized).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_slice(py, k.a_hat()))
}

/// a_hat = exp(−l(l+1)σ²/2).
#[pyfunction]
fn kernel_gaussian<'py>(py: Python<'py>, sigma: f64, l_max: usize) -> PyResult<Arr1<'py>> {
    let k = ZonalKernel::gaussian(sigma, l_max).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_slice(py, k.a_hat()))
}

/// a_hat of a kernel k(t), t = cos θ, by Gauss–Legendre: `k` is called once on the array of
/// nodes and must return an array of the same length.
#[pyfunction]
#[pyo3(signature = (k, l_max, n_nodes=None))]
fn kernel_from_function<'py>(py: Python<'py>, k: &Bound<'py, PyAny>, l_max: usize, n_nodes: Option<usize>) -> PyResult<Arr1<'py>> {
    let n = n_nodes.unwrap_or(4 * (l_max + 1) + 64);
    if n == 0 || n > ylm_core::convolution::MAX_NODES {
        // let the core phrase the error
        return ZonalKernel::from_function(|_| 0.0, l_max, Some(n)).map(|_| unreachable!()).map_err(|e| to_py(py, e));
    }
    let (t, _) = ylm_core::quadrature::gauss_legendre(n);
    let vals = k.call1((PyArray1::from_slice(py, &t),)).map_err(|e| {
        let err = crate::errors::raise(py, "FunctionError", format!("the kernel k(t) raised {e}"));
        err.set_cause(py, Some(e));
        err
    })?;
    let np = py.import("numpy")?;
    let vals = np.call_method1("asarray", (vals, "float64"))?.call_method0("ravel")?;
    let vals: Vec<f64> = vals.extract()?;
    if vals.len() != n {
        return Err(crate::errors::raise(py, "FunctionError", format!("the kernel k(t) returned {} values for {n} nodes; expected one per node", vals.len())));
    }
    let lookup: HashMap<u64, f64> = t.iter().zip(&vals).map(|(t, v)| (t.to_bits(), *v)).collect();
    let kern = ZonalKernel::from_function(|x| lookup.get(&x.to_bits()).copied().unwrap_or(f64::NAN), l_max, Some(n)).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_slice(py, kern.a_hat()))
}

/// a_hat from the zonal coefficients k_l0 (l_max+1,).
#[pyfunction]
fn kernel_from_zonal<'py>(py: Python<'py>, k_l0: PyReadonlyArray1<'py, f64>) -> PyResult<Arr1<'py>> {
    let k = ZonalKernel::from_zonal_coefficients(k_l0.as_slice()?).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_slice(py, k.a_hat()))
}

/// (k ⋆ f)_lm = a_hat_l f_lm: coeffs (n, C), a_hat (≥ l_max+1,) → (n, C).
#[pyfunction]
fn convolve<'py>(py: Python<'py>, coeffs: PyReadonlyArray2<'py, f64>, a_hat: PyReadonlyArray1<'py, f64>) -> PyResult<Arr2<'py>> {
    let c = coeffs.shape()[1];
    let l = l_max_of(py, "coeffs", coeffs.shape()[0])?;
    let k = ZonalKernel::from_a_hat(a_hat.as_slice()?.to_vec()).map_err(|e| to_py(py, e))?;
    let out = k.apply_to(slice2(&coeffs)?, l, c).map_err(|e| to_py(py, e))?;
    arr2(py, out, c)
}

#[pyfunction]
fn light_directional<'py>(py: Python<'py>, direction: Vec<f64>, l_max: usize, cs_phase: bool, directxmath: bool) -> PyResult<Arr1<'py>> {
    let d = dir3(direction, py, "direction")?;
    let norm = if directxmath { Normalization::DirectXMath } else { Normalization::UnitIntensity };
    Ok(PyArray1::from_vec(py, lights::directional(d, l_max, cs_phase, norm).map_err(|e| to_py(py, e))?))
}

#[pyfunction]
fn light_cone<'py>(py: Python<'py>, direction: Vec<f64>, half_angle: f64, l_max: usize, cs_phase: bool) -> PyResult<Arr1<'py>> {
    let d = dir3(direction, py, "direction")?;
    Ok(PyArray1::from_vec(py, lights::cone(d, half_angle, l_max, cs_phase).map_err(|e| to_py(py, e))?))
}

#[pyfunction]
fn light_sphere<'py>(py: Python<'py>, center: Vec<f64>, radius: f64, l_max: usize, cs_phase: bool) -> PyResult<Arr1<'py>> {
    let c = dir3(center, py, "center")?;
    Ok(PyArray1::from_vec(py, lights::sphere(c, radius, l_max, cs_phase).map_err(|e| to_py(py, e))?))
}

#[pyfunction]
fn light_hemisphere<'py>(py: Python<'py>, up: Vec<f64>, top: f64, bottom: f64, l_max: usize, cs_phase: bool) -> PyResult<Arr1<'py>> {
    let u = dir3(up, py, "up")?;
    Ok(PyArray1::from_vec(py, lights::hemisphere(u, top, bottom, l_max, cs_phase).map_err(|e| to_py(py, e))?))
}

#[pyfunction]
fn light_ambient<'py>(py: Python<'py>, l_max: usize) -> PyResult<Arr1<'py>> {
    ylm_core::sh::check_l_max(l_max as i64).map_err(|e| to_py(py, e))?;
    Ok(PyArray1::from_vec(py, lights::ambient(l_max)))
}

#[pyfunction]
fn directxmath_scale(l_max: usize) -> f64 {
    lights::directxmath_scale(l_max)
}

#[pyfunction]
#[pyo3(signature = (coeffs, cs_phase, weights=None))]
fn optimal_linear_direction(py: Python<'_>, coeffs: PyReadonlyArray2<'_, f64>, cs_phase: bool, weights: Option<Vec<f64>>) -> PyResult<[f64; 3]> {
    let c = coeffs.shape()[1];
    let l = l_max_of(py, "coeffs", coeffs.shape()[0])?;
    lights::optimal_linear_direction(slice2(&coeffs)?, l, c, cs_phase, weights.as_deref()).map_err(|e| to_py(py, e))
}

/// (direction (3,), colour (C,), ambient (C,)).
#[pyfunction]
#[pyo3(signature = (coeffs, cs_phase, weights=None))]
fn dominant_light(py: Python<'_>, coeffs: PyReadonlyArray2<'_, f64>, cs_phase: bool, weights: Option<Vec<f64>>) -> PyResult<([f64; 3], Vec<f64>, Vec<f64>)> {
    let c = coeffs.shape()[1];
    let l = l_max_of(py, "coeffs", coeffs.shape()[0])?;
    let d = lights::dominant_light(slice2(&coeffs)?, l, c, cs_phase, weights.as_deref()).map_err(|e| to_py(py, e))?;
    Ok((d.direction, d.colour, d.ambient))
}
