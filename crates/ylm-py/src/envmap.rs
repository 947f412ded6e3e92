//! Bindings of `ylm_core::envmap` (layouts, texel solid angles, projection) and of
//! `ylm_io::read_image`, for `ylm.envmap`.
//!
//! Glue only: `python/ylm/envmap.py` checks dtypes and shapes and makes arrays
//! C-contiguous; these functions check them again, resolve the layout and NaN policy
//! names, and call the core inside [`crate::compute`] (GIL released, `CoreError` →
//! `ylm.errors`). File errors go through [`crate::errors::io_to_py`].
//!
//! Pixels are (H, W, C) row-major from the top row, channels interleaved
//! (docs/CONVENTIONS.md, "Environment maps"). float32 pixels go to
//! [`ylm_core::envmap::project`] as they are, float32 or float64 (never rounded).

use crate::compute;
use crate::errors::{io_to_py, raise};
use crate::sh::{input, shape_str};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use ylm_core::envmap::{latlong, Layout, NanPolicy};
use ylm_core::Threads;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(envmap_read, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_project, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_project_file, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_texels, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_layouts, m)?)?;
    m.add("ENVMAP_PIXEL_EXACT_L_MAX", latlong::PIXEL_EXACT_L_MAX)?;
    Ok(())
}

/// `name` as a layout, or `None` for `"auto"`.
fn layout_of(py: Python<'_>, name: &str) -> PyResult<Option<Layout>> {
    if name == "auto" {
        return Ok(None);
    }
    Layout::from_name(name).map(Some).ok_or_else(|| {
        let names: Vec<String> = Layout::ALL.iter().map(|l| format!("'{}'", l.name())).collect();
        raise(py, "ArgumentError", format!("layout: expected 'auto', {}, got {name:?}", names.join(", ")))
    })
}

/// `name` as a NaN policy (`"error"` or `"zero"`).
fn nan_of(py: Python<'_>, name: &str) -> PyResult<NanPolicy> {
    match name {
        "error" => Ok(NanPolicy::Error),
        "zero" => Ok(NanPolicy::Zero),
        _ => Err(raise(py, "ArgumentError", format!("nan: expected 'error' or 'zero', got {name:?}"))),
    }
}

/// The names `layout=` accepts besides `"auto"`, in the order of the docs.
#[pyfunction]
fn envmap_layouts() -> Vec<&'static str> {
    Layout::ALL.iter().map(|l| l.name()).collect()
}

/// Read an image file (Radiance .hdr, PFM, PNG, OpenEXR; chosen by magic bytes) as
/// (H, W, C) float32, top row first, linear values.
#[pyfunction]
fn envmap_read<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let img = py.detach(|| ylm_io::read_image(&path)).map_err(|e| io_to_py(py, e))?;
    let (h, w, c) = (img.height, img.width, img.channels);
    Ok(PyArray1::from_vec(py, img.data).reshape([h, w, c])?)
}

/// Project pixels (H, W, C) float32 or float64 (C-contiguous) onto real SH: (n, C) float64,
/// n = (l_max+1)².
#[pyfunction]
#[pyo3(signature = (pixels, l_max, layout, cs_phase, nan, threads=None))]
fn envmap_project<'py>(
    py: Python<'py>,
    pixels: &Bound<'py, PyAny>,
    l_max: i64,
    layout: &str,
    cs_phase: bool,
    nan: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let l_max = ylm_core::sh::check_l_max(l_max).map_err(|e| crate::errors::to_py(py, e))?;
    let nan = nan_of(py, nan)?;
    let layout = layout_of(py, layout)?;
    let shape = pixels.cast::<numpy::PyUntypedArray>().map(|a| a.shape().to_vec()).unwrap_or_default();
    if shape.len() != 3 {
        return Err(raise(py, "ShapeError", format!("pixels: expected shape (H, W, C), got {}", shape_str(&shape))));
    }
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    let layout = match layout {
        Some(l) => l,
        None => Layout::detect(w, h).map_err(|e| crate::errors::to_py(py, e))?,
    };
    let t = Threads::from_option(threads);
    let n = (l_max + 1) * (l_max + 1);
    let out = if pixels.cast::<PyArrayDyn<f32>>().is_ok() {
        let a = input::<f32>(pixels, "pixels")?;
        let ro = a.readonly();
        let s = ro.as_slice()?;
        compute(py, || ylm_core::envmap::project(s, w, h, c, layout, l_max, cs_phase, nan, t))?
    } else {
        if pixels.cast::<PyArrayDyn<f64>>().is_err() {
            return Err(raise(py, "DTypeError", format!("pixels: expected dtype float32 or float64, got {}", dtype_of(pixels))));
        }
        let a = input::<f64>(pixels, "pixels")?;
        let ro = a.readonly();
        let s = ro.as_slice()?;
        compute(py, || ylm_core::envmap::project(s, w, h, c, layout, l_max, cs_phase, nan, t))?
    };
    Ok(PyArray1::from_vec(py, out).reshape([n, c])?)
}

/// Why a streamed projection of a file stopped: the file, or the projection.
enum FileFailed {
    Io(ylm_io::IoError),
    Core(ylm_core::CoreError),
}

impl From<ylm_core::CoreError> for FileFailed {
    fn from(e: ylm_core::CoreError) -> Self {
        FileFailed::Core(e)
    }
}

/// Project a lat-long Radiance .hdr file while it decodes: `ylm_io::hdr::rows` feeds
/// [`latlong::project_latlong_stream`] chunk by chunk (the pool projects one chunk while the
/// calling thread decodes the next). (n, 3) float64, the bits of reading then projecting;
/// `None` when the file is not a .hdr stored top-first with a 2:1 size, or `l_max` is above
/// the pixel-exact range: the caller then reads and projects.
#[pyfunction]
#[pyo3(signature = (path, l_max, cs_phase, nan, threads=None))]
fn envmap_project_file<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    l_max: i64,
    cs_phase: bool,
    nan: &str,
    threads: Option<usize>,
) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
    let l_max = ylm_core::sh::check_l_max(l_max).map_err(|e| crate::errors::to_py(py, e))?;
    let nan = nan_of(py, nan)?;
    if l_max > latlong::PIXEL_EXACT_L_MAX {
        return Ok(None);
    }
    let t = Threads::from_option(threads);
    let out = py.detach(|| -> Result<Option<Vec<f64>>, FileFailed> {
        let bytes = ylm_io::read_file(&path).map_err(FileFailed::Io)?;
        if !bytes.starts_with(b"#?") {
            return Ok(None);
        }
        let in_file = |e: ylm_io::IoError| FileFailed::Io(e.in_file(&path));
        let Some(mut rows) = ylm_io::hdr::rows(&bytes).map_err(in_file)? else {
            return Ok(None);
        };
        if !matches!(Layout::detect(rows.width(), rows.height()), Ok(Layout::LatLong)) {
            return Ok(None);
        }
        let plan = latlong::LatLongPlan::new(rows.width(), rows.height(), 3, l_max, cs_phase, nan)?;
        latlong::project_latlong_stream(&plan, t, |_, buf| rows.read(buf).map_err(in_file)).map(Some)
    });
    match out {
        Ok(Some(c)) => Ok(Some(PyArray1::from_vec(py, c).reshape([(l_max + 1) * (l_max + 1), 3])?)),
        Ok(None) => Ok(None),
        Err(FileFailed::Io(e)) => Err(io_to_py(py, e)),
        Err(FileFailed::Core(e)) => Err(crate::errors::to_py(py, e)),
    }
}

fn dtype_of(a: &Bound<'_, PyAny>) -> String {
    a.getattr("dtype").map(|d| d.to_string()).unwrap_or_else(|_| a.get_type().to_string())
}

/// Texel directions (H, W, 3) float64 (unit, ylm frame) and exact solid angles (H, W)
/// float64 of a layout (`"auto"` detects it from the size).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn envmap_texels<'py>(
    py: Python<'py>,
    layout: &str,
    width: usize,
    height: usize,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray2<f64>>)> {
    let layout = match layout_of(py, layout)? {
        Some(l) => l,
        None => Layout::detect(width, height).map_err(|e| crate::errors::to_py(py, e))?,
    };
    let (d, w) = compute(py, || ylm_core::envmap::texels(layout, width, height))?;
    Ok((PyArray1::from_vec(py, d).reshape([height, width, 3])?, PyArray1::from_vec(py, w).reshape([height, width])?))
}
