//! Bindings of `ylm-render` (BVH ray queries, per-vertex transfer) and `ylm_io::mesh`
//! (mesh files), for `ylm.prt`.
//!
//! Glue only: `python/ylm/prt.py` converts dtypes and allocates the outputs; these
//! functions check dtypes and shapes again, convert the arrays into the crates' types,
//! call them inside [`crate::render`] (GIL released, `RenderError` → `ylm.errors`) and fill
//! the outputs. Ray queries are parallel here, over fixed chunks of rays: each ray is one
//! call of `Bvh::occluded` / `Bvh::intersect`, so results do not depend on the thread count.

use crate::errors::raise;
use crate::render;
use crate::sh::{input, output, shape_str};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rayon::prelude::*;
use ylm_core::Threads;
use ylm_io::mesh::Mesh;
use ylm_io::IoError;
use ylm_render::{Albedo, BakeControl, Pass, RenderError, TransferKind, TransferOptions, TransferPlan};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Bvh>()?;
    m.add_function(wrap_pyfunction!(mesh_read, m)?)?;
    m.add_function(wrap_pyfunction!(mesh_normals_into, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_into, m)?)?;
    m.add_function(wrap_pyfunction!(glossy_view_transfer_into, m)?)?;
    m.add_function(wrap_pyfunction!(texel_transfer, m)?)?;
    m.add("MAX_SAMPLES", ylm_render::transfer::MAX_SAMPLES)?;
    Ok(())
}

/// Rays per work item of a parallel query.
const RAY_CHUNK: usize = 1024;

/// A C-contiguous `T` array of exactly `shape`.
fn array<'py, T: numpy::Element>(a: &Bound<'py, PyAny>, what: &str, shape: &[Option<usize>]) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let arr = input::<T>(a, what)?;
    let ok = arr.ndim() == shape.len() && arr.shape().iter().zip(shape).all(|(g, e)| e.is_none_or(|e| e == *g));
    if !ok {
        let want: Vec<String> = shape.iter().map(|e| e.map_or("_".to_string(), |e| e.to_string())).collect();
        return Err(raise(a.py(), "ShapeError", format!("{what}: expected shape ({}), got {}", want.join(", "), shape_str(arr.shape()))));
    }
    Ok(arr)
}

fn points(s: &[f64]) -> Vec<[f64; 3]> {
    s.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
}

/// int64 face indices → `u32`, naming the first one no vertex has.
fn triangles(s: &[i64], n_vertices: usize) -> Result<Vec<[u32; 3]>, RenderError> {
    s.chunks_exact(3)
        .enumerate()
        .map(|(face, t)| {
            let mut out = [0u32; 3];
            for (o, &i) in out.iter_mut().zip(t) {
                *o = u32::try_from(i).ok().filter(|&i| (i as usize) < n_vertices).ok_or(IoError::IndexOutOfRange {
                    format: "mesh",
                    face,
                    index: i,
                    n_vertices,
                })?;
            }
            Ok(out)
        })
        .collect()
}

/// A [`Mesh`] from `vertices` (V, 3) f64, `faces` (F, 3) i64, `normals` (V, 3) f64 or None,
/// validated. Runs without the GIL.
fn mesh(v: &[f64], f: &[i64], n: Option<&[f64]>) -> Result<Mesh, RenderError> {
    let positions = points(v);
    let tris = triangles(f, positions.len())?;
    Ok(Mesh::new(positions, tris, n.map(points))?)
}

/// Read a mesh file: (vertices (V, 3) f64, faces (F, 3) i64, normals (V, 3) f64,
/// colours (V, 3) f64 linear RGB or None, (uvs (U, 2) f64, uv_faces (F, 3) i64) or None,
/// warnings). Normals are the file's (normalised) or
/// angle-weighted; see `ylm.prt.load_mesh`.
/// ``colours`` is "auto", "srgb" or "linear" (``ylm_io::mesh::ColourEncoding``).
#[pyfunction]
#[pyo3(signature = (path, colours="auto"))]
#[allow(clippy::type_complexity)]
fn mesh_read<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    colours: &str,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray2<f64>>,
    Option<Bound<'py, PyArray2<f64>>>,
    Option<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)>,
    Vec<String>,
)> {
    let enc: ylm_io::mesh::ColourEncoding = colours.parse().map_err(|e| raise(py, "ArgumentError", format!("colours: {e}")))?;
    let opts = ylm_io::mesh::ReadOptions { colours: enc };
    let (m, w) = render(py, || Ok(ylm_io::mesh::read_mesh_with(&path, &opts)?))?;
    let nv = m.n_vertices();
    let normals = match m.normals {
        Some(n) => n,
        None => render(py, || Ok(m.angle_weighted_normals().0))?,
    };
    let flat = |p: Vec<[f64; 3]>| p.into_iter().flatten().collect::<Vec<f64>>();
    let faces: Vec<i64> = m.triangles.iter().flatten().map(|&i| i64::from(i)).collect();
    let nf = m.triangles.len();
    Ok((
        PyArray1::from_vec(py, flat(m.positions)).reshape([nv, 3])?,
        PyArray1::from_vec(py, faces).reshape([nf, 3])?,
        PyArray1::from_vec(py, flat(normals)).reshape([nv, 3])?,
        m.colours.map(|c| PyArray1::from_vec(py, flat(c)).reshape([nv, 3])).transpose()?,
        m.uvs
            .map(|uv| -> PyResult<_> {
                let nu = uv.coords.len();
                let c: Vec<f64> = uv.coords.into_iter().flatten().collect();
                let t: Vec<i64> = uv.triangles.iter().flatten().map(|&i| i64::from(i)).collect();
                Ok((PyArray1::from_vec(py, c).reshape([nu, 2])?, PyArray1::from_vec(py, t).reshape([nf, 3])?))
            })
            .transpose()?,
        w.messages(),
    ))
}

/// Angle-weighted vertex normals of (vertices (V, 3) f64, faces (F, 3) i64) into `out`
/// (V, 3) f64 (see `ylm_io::mesh`; zero for a vertex no non-degenerate triangle uses).
#[pyfunction]
fn mesh_normals_into(py: Python<'_>, vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>, out: &Bound<'_, PyAny>) -> PyResult<()> {
    let v = array::<f64>(vertices, "vertices", &[None, Some(3)])?;
    let f = array::<i64>(faces, "faces", &[None, Some(3)])?;
    let o = output::<f64>(out, "out (normals)", v.shape())?;
    let (rv, rf) = (v.readonly(), f.readonly());
    let mut ro = o.try_readwrite().map_err(|_| raise(py, "ShapeError", "out: the array is read-only or already borrowed".into()))?;
    let (sv, sf, so) = (rv.as_slice()?, rf.as_slice()?, ro.as_slice_mut()?);
    render(py, || {
        let normals = mesh(sv, sf, None)?.angle_weighted_normals().0;
        so.iter_mut().zip(normals.iter().flatten()).for_each(|(o, n)| *o = *n);
        Ok(())
    })
}

/// A BVH over a triangle mesh, built once (binned SAH, f64); thread-safe queries.
///
/// The Python API is ``ylm.prt.Bvh``, which validates and allocates, then calls
/// :meth:`occluded_into` / :meth:`intersect_into`.
#[pyclass(frozen, module = "ylm._native")]
pub struct Bvh {
    inner: ylm_render::Bvh,
}

/// `(origins, directions)` as (R, 3) f64 arrays of equal R.
fn rays<'py>(origins: &Bound<'py, PyAny>, directions: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
    let o = array::<f64>(origins, "origins", &[None, Some(3)])?;
    let d = array::<f64>(directions, "directions", &[Some(o.shape()[0]), Some(3)])?;
    Ok((o, d))
}

fn check_t_max(py: Python<'_>, t_max: f64) -> PyResult<()> {
    if t_max.is_nan() || t_max < 0.0 {
        return Err(raise(py, "ArgumentError", format!("t_max = {t_max}; expected a value >= 0 (inf for unbounded rays)")));
    }
    Ok(())
}

/// Run `f(first_ray, item)` over the items (chunks of [`RAY_CHUNK`] rays) of `iter` on
/// `threads` (one thread: the pool of one, in order).
fn for_rays<I, F>(threads: Threads, iter: I, f: F)
where
    I: IndexedParallelIterator,
    F: Fn(usize, I::Item) + Send + Sync,
{
    ylm_core::parallel::install(threads, || iter.enumerate().for_each(|(c, x)| f(c * RAY_CHUNK, x)));
}

#[pymethods]
impl Bvh {
    /// Build the BVH of ``faces`` (F, 3) int64 over ``vertices`` (V, 3) float64.
    #[new]
    fn new(py: Python<'_>, vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<Self> {
        let v = array::<f64>(vertices, "vertices", &[None, Some(3)])?;
        let f = array::<i64>(faces, "faces", &[None, Some(3)])?;
        let (rv, rf) = (v.readonly(), f.readonly());
        let (sv, sf) = (rv.as_slice()?, rf.as_slice()?);
        let inner = render(py, || {
            let p = points(sv);
            ylm_render::Bvh::new(&p, &triangles(sf, p.len())?)
        })?;
        Ok(Bvh { inner })
    }

    /// Number of triangles F.
    #[getter]
    fn n_triangles(&self) -> usize {
        self.inner.n_triangles()
    }

    /// Number of BVH nodes.
    #[getter]
    fn n_nodes(&self) -> usize {
        self.inner.n_nodes()
    }

    /// Any-hit queries of (R, 3) float64 rays for 0 < t < t_max into ``out`` (R,) bool.
    #[pyo3(signature = (origins, directions, t_max, out, threads=None))]
    fn occluded_into(
        &self,
        py: Python<'_>,
        origins: &Bound<'_, PyAny>,
        directions: &Bound<'_, PyAny>,
        t_max: f64,
        out: &Bound<'_, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<()> {
        check_t_max(py, t_max)?;
        let (o, d) = rays(origins, directions)?;
        let r = o.shape()[0];
        let out = output::<bool>(out, "out (occluded)", &[r])?;
        let (ro, rd) = (o.readonly(), d.readonly());
        let mut rw = out.try_readwrite().map_err(|_| raise(py, "ShapeError", "out: the array is read-only or already borrowed".into()))?;
        let (so, sd, sw) = (ro.as_slice()?, rd.as_slice()?, rw.as_slice_mut()?);
        let bvh = &self.inner;
        render(py, || {
            for_rays(Threads::from_option(threads), sw.par_chunks_mut(RAY_CHUNK), |first, hit: &mut [bool]| {
                for (k, h) in hit.iter_mut().enumerate() {
                    let i = 3 * (first + k);
                    *h = bvh.occluded([so[i], so[i + 1], so[i + 2]], [sd[i], sd[i + 1], sd[i + 2]], t_max);
                }
            });
            Ok(())
        })
    }

    /// Closest-hit queries of (R, 3) float64 rays for 0 < t < t_max into ``t`` (R,) float64,
    /// ``triangle`` (R,) int64, ``u``, ``v`` (R,) float64; a miss gives (inf, -1, nan, nan).
    #[pyo3(signature = (origins, directions, t_max, t, triangle, u, v, threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn intersect_into(
        &self,
        py: Python<'_>,
        origins: &Bound<'_, PyAny>,
        directions: &Bound<'_, PyAny>,
        t_max: f64,
        t: &Bound<'_, PyAny>,
        triangle: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        v: &Bound<'_, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<()> {
        check_t_max(py, t_max)?;
        let (o, d) = rays(origins, directions)?;
        let r = o.shape()[0];
        let outs = (
            output::<f64>(t, "out (t)", &[r])?,
            output::<i64>(triangle, "out (triangle)", &[r])?,
            output::<f64>(u, "out (u)", &[r])?,
            output::<f64>(v, "out (v)", &[r])?,
        );
        let (ro, rd) = (o.readonly(), d.readonly());
        let busy = |_| raise(py, "ShapeError", "out: an output array is read-only, already borrowed or repeated".into());
        let mut wt = outs.0.try_readwrite().map_err(busy)?;
        let mut wf = outs.1.try_readwrite().map_err(busy)?;
        let mut wu = outs.2.try_readwrite().map_err(busy)?;
        let mut wv = outs.3.try_readwrite().map_err(busy)?;
        let (so, sd) = (ro.as_slice()?, rd.as_slice()?);
        let (st, sf, su, sv) = (wt.as_slice_mut()?, wf.as_slice_mut()?, wu.as_slice_mut()?, wv.as_slice_mut()?);
        let bvh = &self.inner;
        render(py, || {
            let chunks =
                (st.par_chunks_mut(RAY_CHUNK), sf.par_chunks_mut(RAY_CHUNK), su.par_chunks_mut(RAY_CHUNK), sv.par_chunks_mut(RAY_CHUNK))
                    .into_par_iter();
            for_rays(Threads::from_option(threads), chunks, |first, (ct, cf, cu, cv)| {
                for k in 0..ct.len() {
                    let i = 3 * (first + k);
                    let hit = bvh.intersect([so[i], so[i + 1], so[i + 2]], [sd[i], sd[i + 1], sd[i + 2]], t_max);
                    (ct[k], cf[k], cu[k], cv[k]) = match hit {
                        Some(h) => (h.t, i64::from(h.triangle), h.u, h.v),
                        None => (f64::INFINITY, -1, f64::NAN, f64::NAN),
                    };
                }
            });
            Ok(())
        })
    }
}

/// Per-vertex diffuse transfer of the mesh (vertices (V, 3) f64, faces (F, 3) i64, normals
/// (V, 3) f64 or None) into ``out`` (V, (l_max+1)^2) f64, or (V, (l_max+1)^2, C) for a
/// (V, C) albedo (see ``ylm.prt.transfer``). ``albedo`` is a float, a (V,) or a (V, C)
/// float64 array; ``mode`` is "unshadowed", "shadowed" or "interreflected".
///
/// With ``glossy``, the glossy transfer matrices instead, into ``out`` (V, n, n) or
/// (V, n, n, C) (see ``ylm.prt.glossy_transfer``).
#[pyfunction]
#[pyo3(signature = (vertices, faces, normals, l_max, mode, bounces, n_samples, albedo, cs_phase, offset, out, threads=None, glossy=false))]
#[allow(clippy::too_many_arguments)]
fn transfer_into(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    normals: Option<&Bound<'_, PyAny>>,
    l_max: i64,
    mode: &str,
    bounces: i64,
    n_samples: i64,
    albedo: &Bound<'_, PyAny>,
    cs_phase: bool,
    offset: f64,
    out: &Bound<'_, PyAny>,
    threads: Option<usize>,
    glossy: bool,
) -> PyResult<()> {
    let a = bake_args(py, vertices, faces, normals, l_max, mode, bounces, n_samples, albedo, cs_phase, offset)?;
    let (nv, n) = (a.positions.len(), ylm_core::count(a.opts.l_max));
    let o = match (a.channels, glossy) {
        (Some(c), false) => output::<f64>(out, "out (transfer)", &[nv, n, c])?,
        (None, false) => output::<f64>(out, "out (transfer)", &[nv, n])?,
        (Some(c), true) => output::<f64>(out, "out (glossy transfer)", &[nv, n, n, c])?,
        (None, true) => output::<f64>(out, "out (glossy transfer)", &[nv, n, n])?,
    };
    let mut ro = o.try_readwrite().map_err(|_| raise(py, "ShapeError", "out: the array is read-only or already borrowed".into()))?;
    let so = ro.as_slice_mut()?;
    let kind = a.kind;
    render(py, || {
        let plan = TransferPlan::new(&a.mesh()?, &a.opts)?;
        let ctl = BakeControl { threads: Threads::from_option(threads), ..Default::default() };
        if glossy {
            so.copy_from_slice(&plan.bake_glossy(kind, &ctl)?);
            return Ok(());
        }
        match kind {
            TransferKind::Unshadowed => plan.bake_range(Pass::Unshadowed, 0..nv, so, &ctl),
            TransferKind::Shadowed => plan.bake_range(Pass::Shadowed, 0..nv, so, &ctl),
            kind => {
                so.copy_from_slice(&plan.bake(kind, &ctl)?);
                Ok(())
            }
        }
    })
}

/// The arguments of a bake, checked and copied (the bake runs without the GIL).
struct BakeArgs {
    kind: TransferKind,
    opts: TransferOptions,
    /// C for a (V, C) albedo
    channels: Option<usize>,
    positions: Vec<[f64; 3]>,
    faces: Vec<i64>,
    normals: Option<Vec<[f64; 3]>>,
}

impl BakeArgs {
    /// The validated mesh (without the GIL).
    fn mesh(&self) -> Result<Mesh, RenderError> {
        let tris = triangles(&self.faces, self.positions.len())?;
        Ok(Mesh::new(self.positions.clone(), tris, self.normals.clone())?)
    }
}

/// The checks shared by [`transfer_into`] and [`texel_transfer`].
#[allow(clippy::too_many_arguments)]
fn bake_args(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    normals: Option<&Bound<'_, PyAny>>,
    l_max: i64,
    mode: &str,
    bounces: i64,
    n_samples: i64,
    albedo: &Bound<'_, PyAny>,
    cs_phase: bool,
    offset: f64,
) -> PyResult<BakeArgs> {
    let l_max = ylm_core::sh::check_l_max(l_max).map_err(|e| crate::errors::to_py(py, e))?;
    let bad = |name: &str, msg: String| raise(py, "ArgumentError", format!("{name}: {msg}"));
    let kind = match mode {
        "unshadowed" => TransferKind::Unshadowed,
        "shadowed" => TransferKind::Shadowed,
        "interreflected" => TransferKind::Interreflected {
            bounces: usize::try_from(bounces).map_err(|_| bad("bounces", format!("{bounces}; expected an integer >= 0")))?,
        },
        _ => return Err(bad("mode", format!("{mode:?}; expected \"unshadowed\", \"shadowed\" or \"interreflected\""))),
    };
    let n_samples = usize::try_from(n_samples)
        .map_err(|_| bad("n_samples", format!("{n_samples}; expected 1..={}", ylm_render::transfer::MAX_SAMPLES)))?;
    let v = array::<f64>(vertices, "vertices", &[None, Some(3)])?;
    let nv = v.shape()[0];
    let f = array::<i64>(faces, "faces", &[None, Some(3)])?;
    let nrm = normals.map(|n| array::<f64>(n, "normals", &[Some(nv), Some(3)])).transpose()?;
    // A (V,) or (V, C) float64 array, or anything that is a float.
    let per_vertex = match albedo.cast::<PyArrayDyn<f64>>() {
        Ok(a) if a.ndim() == 2 => Some(array::<f64>(albedo, "albedo", &[Some(nv), None])?),
        Ok(_) => Some(array::<f64>(albedo, "albedo", &[Some(nv)])?),
        Err(_) => None,
    };
    let uniform = match per_vertex {
        Some(_) => 0.0,
        None => albedo.extract::<f64>().map_err(|_| bad("albedo", "expected a float or a (V,) or (V, C) float64 array".into()))?,
    };
    let channels = per_vertex.as_ref().filter(|a| a.ndim() == 2).map(|a| a.shape()[1]);
    if let Some(c) = channels {
        if !(1..=ylm_render::transfer::MAX_CHANNELS).contains(&c) {
            return Err(raise(py, "ShapeError", format!("albedo: expected shape ({nv}, C) with C in 1..={}, got ({nv}, {c})", ylm_render::transfer::MAX_CHANNELS)));
        }
    }
    let albedo = match (per_vertex.as_ref().map(|a| a.readonly()), channels) {
        (Some(a), Some(c)) => Albedo::PerVertexChannels { channels: c, values: a.as_slice()?.to_vec() },
        (Some(a), None) => Albedo::PerVertex(a.as_slice()?.to_vec()),
        (None, _) => Albedo::Uniform(uniform),
    };
    let positions = points(v.readonly().as_slice()?);
    let faces = f.readonly().as_slice()?.to_vec();
    let normals = match &nrm {
        Some(n) => Some(points(n.readonly().as_slice()?)),
        None => None,
    };
    let opts = TransferOptions { l_max, cs_phase, n_samples, offset, albedo };
    Ok(BakeArgs { kind, opts, channels, positions, faces, normals })
}

/// Per-texel transfer (see ``ylm.prt.texel_transfer``): the bake of ``transfer_into`` at
/// the texels of a ``width`` × ``height`` atlas with a gutter of ``padding`` texels over the
/// texture coordinates ``uvs`` (U, 2) f64 indexed by ``uv_faces`` (F, 3) i64. Returns
/// (rows (P, n) or (P, n, C) f64, texels (P,) i64 = y·W + x, coverage (H, W) u8,
/// overlapping texel centres, triangles without UV area).
#[pyfunction]
#[pyo3(signature = (vertices, faces, normals, uvs, uv_faces, width, height, padding, l_max, mode, bounces, n_samples, albedo, cs_phase, offset, threads=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn texel_transfer<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    normals: Option<&Bound<'py, PyAny>>,
    uvs: &Bound<'py, PyAny>,
    uv_faces: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    padding: usize,
    l_max: i64,
    mode: &str,
    bounces: i64,
    n_samples: i64,
    albedo: &Bound<'py, PyAny>,
    cs_phase: bool,
    offset: f64,
    threads: Option<usize>,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<u8>>, usize, usize)> {
    let a = bake_args(py, vertices, faces, normals, l_max, mode, bounces, n_samples, albedo, cs_phase, offset)?;
    let nf = a.faces.len() / 3;
    let coords: Vec<[f64; 2]> = array::<f64>(uvs, "uvs", &[None, Some(2)])?.readonly().as_slice()?.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let corners: Vec<i64> = array::<i64>(uv_faces, "uv_faces", &[Some(nf), Some(3)])?.readonly().as_slice()?.to_vec();
    let kind = a.kind;
    let (rows, atlas) = render(py, || {
        let nu = coords.len();
        let uv_tris = corners
            .chunks_exact(3)
            .enumerate()
            .map(|(face, t)| {
                let c = [0, 1, 2].map(|k| u32::try_from(t[k]).ok().filter(|&i| (i as usize) < nu));
                match c {
                    [Some(x), Some(y), Some(z)] => Ok([x, y, z]),
                    _ => Err(IoError::BadUv { format: "mesh", message: format!("triangle {face} has corner indices {t:?}, but there are {nu} coordinates (valid indices 0..{nu})") }),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mesh = a.mesh()?.with_uvs(ylm_io::mesh::UvLayer { coords: coords.clone(), triangles: uv_tris })?;
        let atlas = ylm_render::TexelAtlas::new(&mesh, width, height, padding)?;
        let plan = TransferPlan::new(&mesh, &a.opts)?;
        let ctl = BakeControl { threads: Threads::from_option(threads), ..Default::default() };
        Ok((plan.bake_points(atlas.points(), kind, &ctl)?, atlas))
    })?;
    let (np, n) = (atlas.points().len(), ylm_core::count(a.opts.l_max));
    let shape: Vec<usize> = match a.channels {
        Some(c) => vec![np, n, c],
        None => vec![np, n],
    };
    let texels: Vec<i64> = atlas.texels().iter().map(|&t| i64::from(t)).collect();
    Ok((
        PyArray1::from_vec(py, rows).reshape(shape)?,
        PyArray1::from_vec(py, texels),
        PyArray1::from_vec(py, atlas.coverage().to_vec()).reshape([height, width])?,
        atlas.overlapping(),
        atlas.degenerate_uv(),
    ))
}

/// View-dependent transfer of glossy vertices seen from ``eye`` (see
/// ``ylm.prt.glossy_view_transfer``): ``glossy`` (V, n, n) or (V, n, n, C) f64, ``vertices``
/// and ``normals`` (V, 3) f64, ``lobe`` (l_max+1,) f64, into ``out`` (V, n) or (V, n, C).
#[pyfunction]
#[pyo3(signature = (glossy, vertices, normals, eye, lobe, cs_phase, out, threads=None))]
#[allow(clippy::too_many_arguments)]
fn glossy_view_transfer_into(
    py: Python<'_>,
    glossy: &Bound<'_, PyAny>,
    vertices: &Bound<'_, PyAny>,
    normals: &Bound<'_, PyAny>,
    eye: [f64; 3],
    lobe: &Bound<'_, PyAny>,
    cs_phase: bool,
    out: &Bound<'_, PyAny>,
    threads: Option<usize>,
) -> PyResult<()> {
    let v = array::<f64>(vertices, "vertices", &[None, Some(3)])?;
    let nv = v.shape()[0];
    let nrm = array::<f64>(normals, "normals", &[Some(nv), Some(3)])?;
    let lb = array::<f64>(lobe, "lobe", &[None])?;
    let nl = lb.shape()[0];
    let n = nl * nl;
    let g = input::<f64>(glossy, "glossy")?;
    let channels = match g.shape() {
        [a, b, c] if *a == nv && *b == n && *c == n => None,
        [a, b, c, k] if *a == nv && *b == n && *c == n => Some(*k),
        s => return Err(raise(py, "ShapeError", format!("glossy: expected shape ({nv}, {n}, {n}) or ({nv}, {n}, {n}, C) for l_max = {}, got {s:?}", nl.saturating_sub(1)))),
    };
    let o = match channels {
        Some(c) => output::<f64>(out, "out (view transfer)", &[nv, n, c])?,
        None => output::<f64>(out, "out (view transfer)", &[nv, n])?,
    };
    let (rg, rv, rn, rl) = (g.readonly(), v.readonly(), nrm.readonly(), lb.readonly());
    let mut ro = o.try_readwrite().map_err(|_| raise(py, "ShapeError", "out: the array is read-only or already borrowed".into()))?;
    let (sg, sv, sn, sl, so) = (rg.as_slice()?, rv.as_slice()?, rn.as_slice()?, rl.as_slice()?, ro.as_slice_mut()?);
    render(py, || {
        let r = ylm_render::shading::glossy_view_transfer(sg, channels.unwrap_or(1), &points(sv), &points(sn), eye, sl, cs_phase, Threads::from_option(threads))?;
        so.copy_from_slice(&r);
        Ok(())
    })
}
