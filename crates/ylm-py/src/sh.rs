//! Bindings of `ylm_core::sh` (evaluation of real spherical harmonics).

use crate::{compute, errors::raise};
use numpy::{Element, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use ylm_core::{Real, ShEval, Stores, Threads};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(check_l_max, m)?)?;
    m.add_function(wrap_pyfunction!(sh_eval_into, m)?)?;
    m.add_function(wrap_pyfunction!(sh_eval_angles_into, m)?)?;
    m.add_function(wrap_pyfunction!(index, m)?)?;
    m.add_function(wrap_pyfunction!(lm, m)?)?;
    m.add_function(wrap_pyfunction!(plm_column, m)?)?;
    m.add("MAX_L_MAX", ylm_core::MAX_L_MAX)?;
    Ok(())
}

/// Validate `l_max` (0 <= l_max <= MAX_L_MAX) and return it.
#[pyfunction]
fn check_l_max(py: Python<'_>, l_max: i64) -> PyResult<usize> {
    ylm_core::sh::check_l_max(l_max).map_err(|e| crate::errors::to_py(py, e))
}

/// Flat index i = l(l+1)+m.
#[pyfunction]
fn index(py: Python<'_>, l: i64, m: i64) -> PyResult<usize> {
    ylm_core::index(l, m).map_err(|e| crate::errors::to_py(py, e))
}

/// Inverse of `index`: (l, m) of a flat index.
#[pyfunction]
fn lm(i: usize) -> (i64, i64) {
    ylm_core::lm(i)
}

pub(crate) fn dtype_name(a: &Bound<'_, PyAny>) -> String {
    a.getattr("dtype")
        .and_then(|d| d.str().map(|s| s.to_string()))
        .unwrap_or_else(|_| a.get_type().name().map(|n| n.to_string()).unwrap_or_default())
}

pub(crate) fn shape_str(a: &[usize]) -> String {
    format!("{a:?}").replace('[', "(").replace(']', ")")
}

/// Readonly contiguous slice of an input array of element type T.
pub(crate) fn input<'py, T: Element>(a: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let py = a.py();
    let arr = a
        .cast::<PyArrayDyn<T>>()
        .map_err(|_| raise(py, "DTypeError", format!("{what}: expected dtype {}, got {}", std::any::type_name::<T>(), dtype_name(a))))?;
    if !arr.is_c_contiguous() {
        return Err(raise(py, "ShapeError", format!("{what}: expected a C-contiguous array")));
    }
    Ok(arr.clone())
}

pub(crate) fn output<'py, T: Element>(a: &Bound<'py, PyAny>, what: &str, shape: &[usize]) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let py = a.py();
    let arr = input::<T>(a, what)?;
    if arr.shape() != shape {
        return Err(raise(
            py,
            "ShapeError",
            format!("{what}: expected shape {}, got {}", shape_str(shape), shape_str(arr.shape())),
        ));
    }
    Ok(arr)
}

#[allow(clippy::too_many_arguments)]
fn eval_typed<T: Real + Element>(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: Option<&Bound<'_, PyAny>>,
    l_max: usize,
    cs_phase: bool,
    values: &Bound<'_, PyAny>,
    grad: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    fresh: bool,
) -> PyResult<()> {
    let a = input::<T>(a, if b.is_some() { "theta" } else { "dirs" })?;
    let npts = if b.is_some() {
        if a.ndim() != 1 {
            return Err(raise(py, "ShapeError", format!("theta: expected shape (N,), got {}", shape_str(a.shape()))));
        }
        a.shape()[0]
    } else {
        if a.ndim() != 2 || a.shape()[1] != 3 {
            return Err(raise(py, "ShapeError", format!("dirs: expected shape (N, 3), got {}", shape_str(a.shape()))));
        }
        a.shape()[0]
    };
    let b = match b {
        Some(b) => {
            let b = input::<T>(b, "phi")?;
            if b.shape() != [npts] {
                return Err(raise(py, "ShapeError", format!("phi: expected shape ({npts},), got {}", shape_str(b.shape()))));
            }
            Some(b)
        }
        None => None,
    };
    let n = ylm_core::count(l_max);
    let values = output::<T>(values, "out (values)", &[npts, n])?;
    let grad = grad.map(|g| output::<T>(g, "out (gradients)", &[npts, 3, n])).transpose()?;
    let with_grad = grad.is_some();
    let stores = if fresh { Stores::Cached } else { Stores::Auto };
    let plan = compute(py, || Ok(ShEval::<T>::new(l_max, cs_phase, with_grad)?.with_stores(stores)))?;
    let ra = a.readonly();
    let rb = b.as_ref().map(|b| b.readonly());
    let read_only = |_| raise(py, "ShapeError", "out: the array is read-only or already borrowed".to_string());
    let mut rv = values.try_readwrite().map_err(read_only)?;
    let mut rg = grad.as_ref().map(|g| g.try_readwrite().map_err(read_only)).transpose()?;
    let sa = ra.as_slice().expect("contiguous");
    let sb = rb.as_ref().map(|r| r.as_slice().expect("contiguous"));
    let sv = rv.as_slice_mut().expect("contiguous");
    let sg = rg.as_mut().map(|r| r.as_slice_mut().expect("contiguous"));
    let threads = Threads::from_option(threads);
    compute(py, move || match sb {
        None => plan.eval_xyz_into(sa, sv, sg, threads),
        Some(sb) => plan.eval_angles_into(sa, sb, sv, sg, threads),
    })
}

/// Evaluate real SH at Cartesian directions into preallocated arrays (see `ylm.sh.eval`).
#[pyfunction]
#[pyo3(signature = (dirs, l_max, cs_phase, values, grad=None, threads=None, fresh=false))]
fn sh_eval_into(
    py: Python<'_>,
    dirs: &Bound<'_, PyAny>,
    l_max: i64,
    cs_phase: bool,
    values: &Bound<'_, PyAny>,
    grad: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    fresh: bool,
) -> PyResult<()> {
    let l_max = check_l_max(py, l_max)?;
    if dirs.cast::<PyArrayDyn<f64>>().is_ok() {
        eval_typed::<f64>(py, dirs, None, l_max, cs_phase, values, grad, threads, fresh)
    } else if dirs.cast::<PyArrayDyn<f32>>().is_ok() {
        eval_typed::<f32>(py, dirs, None, l_max, cs_phase, values, grad, threads, fresh)
    } else {
        Err(raise(py, "DTypeError", format!("dirs: expected float32 or float64, got {}", dtype_name(dirs))))
    }
}

/// Evaluate real SH at angles (theta, phi) into preallocated arrays (see `ylm.sh.eval_angles`).
#[pyfunction]
#[pyo3(signature = (theta, phi, l_max, cs_phase, values, grad=None, threads=None, fresh=false))]
#[allow(clippy::too_many_arguments)]
fn sh_eval_angles_into(
    py: Python<'_>,
    theta: &Bound<'_, PyAny>,
    phi: &Bound<'_, PyAny>,
    l_max: i64,
    cs_phase: bool,
    values: &Bound<'_, PyAny>,
    grad: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    fresh: bool,
) -> PyResult<()> {
    let l_max = check_l_max(py, l_max)?;
    if theta.cast::<PyArrayDyn<f64>>().is_ok() {
        eval_typed::<f64>(py, theta, Some(phi), l_max, cs_phase, values, grad, threads, fresh)
    } else if theta.cast::<PyArrayDyn<f32>>().is_ok() {
        eval_typed::<f32>(py, theta, Some(phi), l_max, cs_phase, values, grad, threads, fresh)
    } else {
        Err(raise(py, "DTypeError", format!("theta: expected float32 or float64, got {}", dtype_name(theta))))
    }
}

/// Fully normalised P̄_l^m(cos θ) for one m, l = m..=l_max: (N, l_max - m + 1), float64.
#[pyfunction]
fn plm_column<'py>(py: Python<'py>, m: usize, l_max: i64, theta: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let l_max = check_l_max(py, l_max)?;
    if m > l_max {
        return Err(raise(py, "ArgumentError", format!("m = {m} must satisfy 0 <= m <= l_max = {l_max}")));
    }
    let t = input::<f64>(theta, "theta")?;
    if t.ndim() != 1 {
        return Err(raise(py, "ShapeError", format!("theta: expected shape (N,), got {}", shape_str(t.shape()))));
    }
    let rt = t.readonly();
    let st = rt.as_slice().expect("contiguous");
    if let Some(row) = st.iter().position(|v| !v.is_finite()) {
        return Err(crate::errors::to_py(py, ylm_core::CoreError::NonFinite { what: "theta", row }));
    }
    let n = st.len();
    let v = compute(py, || Ok(ylm_core::legendre::plm_column(m, l_max, st)))?;
    let arr = numpy::PyArray1::from_vec(py, v);
    Ok(arr.reshape(vec![n, l_max + 1 - m])?)
}
