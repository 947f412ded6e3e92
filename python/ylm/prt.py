"""Precomputed radiance transfer (PRT) and ray casting on triangle meshes.

The maths lives in ``crates/ylm-render`` (a binned-SAH BVH in float64, per-vertex diffuse
transfer after Sloan, Kautz & Snyder 2002) and the mesh readers in ``crates/ylm-io``; this
module validates, allocates and documents.

- :class:`Mesh` and :func:`load_mesh` (OBJ, PLY, STL, glTF): vertices, faces, normals.
- :class:`Bvh`: build once, then :meth:`Bvh.occluded` (any hit) and :meth:`Bvh.intersect`
  (closest hit) on batches of rays, multithreaded; :func:`occluded` and :func:`intersect`
  are one-shot shortcuts.
- :func:`transfer`: per-vertex transfer vectors ``T`` (V, n), unshadowed, shadowed or
  interreflected; :func:`shade`: exit radiance ``T @ L`` under SH lighting ``L``.

Conventions (docs/CONVENTIONS.md): real orthonormal SH, flat index ``i = l(l+1)+m``,
Condon–Shortley phase on by default, ``n = (l_max+1)**2``. All directions are in the
**mesh's own frame**: no axis conversion is applied, so light coefficients must be projected
in that frame (a y-up asset under z-up light needs the rotation of the "Frame" row).
Triangles are counter-clockwise seen from the side their normal points to.
"""

from __future__ import annotations

import math
import operator
import os
from typing import NamedTuple, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _native, kernels
from .errors import ArgumentError, DirectionError, DTypeError, ShapeError
from .sh import _l_max

__all__ = [
    "Mesh",
    "load_mesh",
    "Bvh",
    "Hits",
    "occluded",
    "intersect",
    "transfer",
    "glossy_transfer",
    "glossy_view_transfer",
    "texel_transfer",
    "TexelTransfer",
    "shade",
    "MODES",
    "MAX_SAMPLES",
]

#: The transfer modes of :func:`transfer`.
MODES = ("unshadowed", "shadowed", "interreflected")
#: Most sample directions :func:`transfer` accepts (``ylm_render::transfer::MAX_SAMPLES``).
MAX_SAMPLES: int = _native.MAX_SAMPLES

MeshLike = Union["Mesh", Tuple[ArrayLike, ArrayLike]]

#: Rows per BLAS call in :func:`shade` (2048 × 25 float32 inputs: 200 KB, in L2).
_SHADE_ROWS = 2048


def _points(a: ArrayLike, name: str, rows: Optional[int] = None) -> NDArray[np.float64]:
    """(R, 3) float64, C-contiguous; floats and integers are converted, others refused."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(f"{name}: expected float32 or float64 (or integers), got {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3 or (rows is not None and arr.shape[0] != rows):
        want = f"({rows}, 3)" if rows is not None else "(N, 3)"
        raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _faces(a: ArrayLike) -> NDArray[np.int64]:
    """(F, 3) int64, C-contiguous (indices are range-checked in Rust, which names the face)."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "iu":
        raise DTypeError(f"faces: expected an integer dtype, got {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ShapeError(f"faces: expected shape (F, 3), got {arr.shape}")
    if arr.dtype == np.uint64 and arr.size and int(arr.max()) > np.iinfo(np.int64).max:
        raise ArgumentError(f"faces: index {int(arr.max())} is out of range (expected 0 <= index < V)")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _rays(origins: ArrayLike, directions: ArrayLike) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    o = _points(origins, "origins")
    d = _points(directions, "directions", rows=o.shape[0])
    for arr, name in ((o, "origins"), (d, "directions")):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            row = int(np.argmax(bad))
            raise DirectionError(f"{name}: row {row} is not finite: {arr[row].tolist()}")
    zero = ~d.any(axis=1)
    if zero.any():
        raise DirectionError(f"directions: row {int(np.argmax(zero))} is the zero vector")
    return o, d


def _t_max(t_max: float) -> float:
    t = float(t_max)
    if not t >= 0.0:
        raise ArgumentError(f"t_max = {t_max}; expected a value >= 0 (inf for unbounded rays)")
    return t


def _threads(threads: Optional[int]) -> Optional[int]:
    if threads is None:
        return None
    n = operator.index(threads)
    if n < 0:
        raise ArgumentError(f"threads = {n}; expected None, 0 (all cores) or a positive count")
    return n


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class Mesh:
    """A triangle mesh: vertex positions, triangles, per-vertex normals and colours.

    Parameters
    ----------
    vertices : array_like, shape (V, 3), float64
        Vertex positions (float32 and integers are converted to float64). Must be finite.
    faces : array_like, shape (F, 3), integer
        Zero-based vertex indices of each triangle, counter-clockwise seen from outside
        (the side the normals point to). At least one triangle.
    normals : array_like, shape (V, 3), float64, optional
        Per-vertex normals (normalised where used; a zero normal marks "no surface" and gets
        zero transfer). ``None`` (default): angle-weighted normals (Thürmer–Wüthrich), see
        ``ylm_io::mesh``; a vertex no non-degenerate triangle uses gets ``[0, 0, 0]``.
    colours : array_like, shape (V, 3), float64, optional
        Per-vertex linear RGB diffuse colour, each component finite and >= 0: what
        ``transfer(mesh, ..., albedo="mesh")`` bakes. ``None`` (default): no colours.
    uvs : array_like, shape (U, 2), float64, optional
        Texture coordinates (u, v), (0, 0) the lower-left corner of the texture, v up (the
        OBJ convention; docs/CONVENTIONS.md). With ``uv_faces=None`` there must be one per
        vertex (U = V), used by every corner of that vertex.
    uv_faces : array_like, shape (F, 3), integer, optional
        Per triangle, the indices into ``uvs`` of its corners (so a vertex on a UV seam
        keeps one position while its faces give it different coordinates).

    Attributes
    ----------
    vertices : ndarray, shape (V, 3), float64, read-only
    faces : ndarray, shape (F, 3), int64, read-only
    normals : ndarray, shape (V, 3), float64, read-only
    colours : ndarray, shape (V, 3), float64, read-only, or None
        From :func:`load_mesh`: OBJ material ``Kd`` (angle-weighted where materials meet) or
        ``v x y z r g b`` colours (sRGB, decoded), PLY ``red green blue`` (sRGB, decoded),
        glTF ``baseColorFactor`` × ``COLOR_0`` (linear); ``None`` when the file has none.
    uvs : ndarray, shape (U, 2), float64, read-only, or None
        From :func:`load_mesh`: OBJ ``vt``, PLY ``u v``, glTF ``TEXCOORD_0`` read as (u, 1 − v).
    uv_faces : ndarray, shape (F, 3), int64, read-only, or None
    warnings : tuple of str
        What :func:`load_mesh` cleaned or noticed (degenerate triangles removed, duplicate
        triangles, recomputed normals, ...); empty for a mesh built from arrays, which is
        taken as given.

    Raises
    ------
    DTypeError, ShapeError
        Wrong dtype or shape (including an empty mesh: no vertices or no triangles).
    DirectionError
        A non-finite vertex (the vertex is named).
    ArgumentError
        A face index outside ``0 <= index < V`` (the face and index are named); a colour
        component that is negative or not finite (the vertex is named).
    """

    __slots__ = ("vertices", "faces", "normals", "colours", "uvs", "uv_faces", "warnings", "_bvh")

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    normals: NDArray[np.float64]
    colours: Optional[NDArray[np.float64]]
    uvs: Optional[NDArray[np.float64]]
    uv_faces: Optional[NDArray[np.int64]]
    warnings: Tuple[str, ...]

    def __init__(
        self,
        vertices: ArrayLike,
        faces: ArrayLike,
        normals: Optional[ArrayLike] = None,
        colours: Optional[ArrayLike] = None,
        uvs: Optional[ArrayLike] = None,
        uv_faces: Optional[ArrayLike] = None,
    ) -> None:
        v = np.array(_points(vertices, "vertices"), dtype=np.float64, copy=True)
        f = np.array(_faces(faces), dtype=np.int64, copy=True)
        computed = np.empty_like(v)
        _native.mesh_normals_into(v, f, computed)  # also validates the mesh
        if normals is None:
            n = computed
        else:
            n = np.array(_points(normals, "normals", rows=v.shape[0]), copy=True)
            if not np.isfinite(n).all():
                row = int(np.argmax(~np.isfinite(n).all(axis=1)))
                raise DirectionError(f"normals: row {row} is not finite: {n[row].tolist()}")
        c = None
        if colours is not None:
            c = np.array(_points(colours, "colours", rows=v.shape[0]), dtype=np.float64, copy=True)
            bad = ~(np.isfinite(c) & (c >= 0)).all(axis=1)
            if bad.any():
                row = int(np.argmax(bad))
                raise ArgumentError(f"colours: vertex {row} has the colour {c[row].tolist()}; expected finite components >= 0 (linear RGB)")
        uv = None
        if uvs is None and uv_faces is not None:
            raise ArgumentError("uv_faces: given without uvs")
        if uvs is not None:
            t = np.array(uvs, dtype=np.float64, copy=True) if np.asarray(uvs).dtype.kind in "fiu" else None
            if t is None:
                raise DTypeError(f"uvs: expected a float array of shape (U, 2), got dtype {np.asarray(uvs).dtype}")
            if t.ndim != 2 or t.shape[1] != 2:
                raise ShapeError(f"uvs: expected shape (U, 2), got {t.shape}")
            if not np.isfinite(t).all():
                row = int(np.argmax(~np.isfinite(t).all(axis=1)))
                raise ArgumentError(f"uvs: coordinate {row} is {t[row].tolist()}; expected finite values")
            if uv_faces is None:
                if t.shape[0] != v.shape[0]:
                    raise ShapeError(f"uvs: one per vertex without uv_faces: expected shape ({v.shape[0]}, 2), got {t.shape}")
                uf = f.copy()
            else:
                uf = np.array(_faces(uv_faces), dtype=np.int64, copy=True)
                if uf.shape != f.shape:
                    raise ShapeError(f"uv_faces: expected shape {f.shape} (one corner triple per face), got {uf.shape}")
                bad = (uf < 0) | (uf >= t.shape[0])
                if bad.any():
                    face = int(np.argmax(bad.any(axis=1)))
                    raise ArgumentError(f"uv_faces: face {face} has corner indices {uf[face].tolist()}, but there are {t.shape[0]} coordinates")
            uv = (t, uf)
        self._init(v, f, n, c, (), uv)

    def _init(
        self,
        v: np.ndarray,
        f: np.ndarray,
        n: np.ndarray,
        c: Optional[np.ndarray],
        warnings: Tuple[str, ...],
        uv: Optional[Tuple[np.ndarray, np.ndarray]] = None,
    ) -> None:
        self.vertices = _readonly(v)
        self.faces = _readonly(f)
        self.normals = _readonly(n)
        self.colours = None if c is None else _readonly(c)
        self.uvs = None if uv is None else _readonly(uv[0])
        self.uv_faces = None if uv is None else _readonly(uv[1])
        self.warnings = warnings
        self._bvh: Optional[Bvh] = None

    @property
    def n_vertices(self) -> int:
        """Number of vertices V."""
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        """Number of triangles F."""
        return int(self.faces.shape[0])

    @property
    def bvh(self) -> "Bvh":
        """The :class:`Bvh` of this mesh, built on first use and kept (the arrays are read-only)."""
        if self._bvh is None:
            self._bvh = Bvh(self.vertices, self.faces)
        return self._bvh

    def __repr__(self) -> str:
        colours = "" if self.colours is None else ", colours"
        uvs = "" if self.uvs is None else ", uvs"
        return f"ylm.prt.Mesh(V={self.n_vertices}, F={self.n_faces}{colours}{uvs}, warnings={len(self.warnings)})"


def load_mesh(path: Union[str, "os.PathLike[str]"], *, colours: str = "auto") -> Mesh:
    """Read a triangle mesh file: OBJ, PLY (ASCII, binary, ``.ply.gz``), STL, glTF/GLB.

    The format is chosen from the magic bytes, then the extension, then the content
    (``ylm_io::mesh::read_mesh``). Positions are in the file's frame and units (no axis
    conversion, no scaling); polygons are fan-triangulated; degenerate triangles are removed;
    normals come from the file (normalised) or, where it has none, are angle-weighted;
    colours, where the file has them, become :attr:`Mesh.colours` (OBJ material libraries
    are read relative to the file).

    Parameters
    ----------
    path : str or os.PathLike
    colours : {"auto", "srgb", "linear"}, keyword-only
        How the file's colour values are encoded. ``"auto"``: each format's usual
        encoding (OBJ ``Kd`` and glTF linear, OBJ vertex colours and PLY sRGB; see
        docs/CONVENTIONS.md); ``"srgb"`` decodes every colour value from sRGB,
        ``"linear"`` takes them as written (for files that break their format's habit).

    Returns
    -------
    Mesh
        With :attr:`Mesh.warnings` listing what was cleaned; :attr:`Mesh.colours` linear;
        :attr:`Mesh.uvs` / :attr:`Mesh.uv_faces` where every face has texture coordinates.

    Raises
    ------
    FileNotFoundError, PermissionError, IsADirectoryError, OSError
        The file could not be read (the path is named).
    ArgumentError
        The file is not a valid mesh (unknown format, corrupt or truncated data, a face
        index out of range); the message names the file and what is wrong. An unknown
        ``colours``.
    DirectionError
        A non-finite vertex position. :class:`ShapeError`: an empty mesh.
    """
    if colours not in ("auto", "srgb", "linear"):
        raise ArgumentError(f"colours: {colours!r}; expected 'auto', 'srgb' or 'linear'")
    v, f, n, c, uv, warnings = _native.mesh_read(os.fspath(path), colours)
    mesh = Mesh.__new__(Mesh)
    mesh._init(v, f, n, c, tuple(warnings), uv)
    return mesh


class Hits(NamedTuple):
    """Closest hits of a batch of R rays (see :meth:`Bvh.intersect`)."""

    #: (R,) float64: ray parameter of the hit, in units of the direction's length; inf on a miss.
    t: NDArray[np.float64]
    #: (R,) int64: index of the triangle hit (into ``faces``); -1 on a miss.
    triangle: NDArray[np.int64]
    #: (R,) float64: barycentric weight of the triangle's second vertex; nan on a miss.
    u: NDArray[np.float64]
    #: (R,) float64: barycentric weight of the third vertex (the first has 1 - u - v); nan on a miss.
    v: NDArray[np.float64]


class Bvh:
    """A bounding volume hierarchy over a triangle mesh, built once and queried many times.

    Binned surface-area-heuristic BVH in float64 (``ylm_render::bvh``, after pbrt-v4 §7.3);
    triangles are intersected two-sided with Möller–Trumbore. Thread-safe: queries release
    the GIL and may run from several Python threads at once.

    Parameters
    ----------
    vertices : array_like, shape (V, 3), float64
        Vertex positions (float32 and integers are converted). Vertices used by a triangle
        must be finite.
    faces : array_like, shape (F, 3), integer
        Zero-based vertex indices. Degenerate triangles are allowed (never hit); F = 0 gives
        a BVH that every ray misses.

    Raises
    ------
    DTypeError, ShapeError, ArgumentError (a face index out of range), DirectionError (a
    non-finite vertex used by a triangle).

    Notes
    -----
    A ray is :math:`\\mathbf o + t\\,\\mathbf d` for :math:`0 < t < t_{max}`; ``t`` is in units
    of :math:`|\\mathbf d|` (directions are not normalised). Möller–Trumbore is not
    watertight: a ray through a shared edge or vertex can, at rounding level, miss both
    triangles. Results do not depend on ``threads``.
    """

    __slots__ = ("_native",)

    def __init__(self, vertices: ArrayLike, faces: ArrayLike) -> None:
        self._native = _native.Bvh(_points(vertices, "vertices"), _faces(faces))

    @classmethod
    def from_mesh(cls, mesh: Union[MeshLike, "Bvh"]) -> "Bvh":
        """The BVH of a :class:`Mesh` (its cached one) or of a ``(vertices, faces)`` pair
        (built now); a :class:`Bvh` is returned as is."""
        if isinstance(mesh, Mesh):
            return mesh.bvh
        if isinstance(mesh, Bvh):
            return mesh
        vertices, faces = _pair(mesh)
        return cls(vertices, faces)

    @property
    def n_triangles(self) -> int:
        """Number of triangles F."""
        return self._native.n_triangles

    @property
    def n_nodes(self) -> int:
        """Number of BVH nodes."""
        return self._native.n_nodes

    def occluded(
        self, origins: ArrayLike, directions: ArrayLike, *, t_max: float = np.inf, threads: Optional[int] = None
    ) -> NDArray[np.bool_]:
        """Whether each ray hits any triangle (any-hit; stops at the first hit found).

        Parameters
        ----------
        origins : array_like, shape (R, 3), float64
            Ray origins. Must be finite.
        directions : array_like, shape (R, 3), float64
            Ray directions, any non-zero length; finite.
        t_max : float, keyword-only
            Only hits with ``0 < t < t_max`` count (``t`` in units of the direction's
            length); default infinity.
        threads : int, optional, keyword-only
            ``None`` or 0: all cores. Results do not depend on it.

        Returns
        -------
        ndarray, shape (R,), bool

        Raises
        ------
        DTypeError, ShapeError, DirectionError (non-finite or zero rows), ArgumentError
        (``t_max`` negative or NaN).
        """
        o, d = _rays(origins, directions)
        out = np.empty(o.shape[0], dtype=np.bool_)
        self._native.occluded_into(o, d, _t_max(t_max), out, _threads(threads))
        return out

    def intersect(
        self, origins: ArrayLike, directions: ArrayLike, *, t_max: float = np.inf, threads: Optional[int] = None
    ) -> Hits:
        """The closest hit of each ray with ``0 < t < t_max``.

        Parameters are those of :meth:`occluded`.

        Returns
        -------
        Hits
            ``(t, triangle, u, v)``, each of shape (R,): ``t`` float64 (inf on a miss),
            ``triangle`` int64 (-1 on a miss), barycentrics ``u``, ``v`` float64 (nan on a
            miss), so the hit point is ``(1-u-v) p0 + u p1 + v p2`` of the triangle's vertices.
        """
        o, d = _rays(origins, directions)
        r = o.shape[0]
        t = np.empty(r)
        tri = np.empty(r, dtype=np.int64)
        u = np.empty(r)
        v = np.empty(r)
        self._native.intersect_into(o, d, _t_max(t_max), t, tri, u, v, _threads(threads))
        return Hits(t, tri, u, v)

    def __repr__(self) -> str:
        return f"ylm.prt.Bvh(triangles={self.n_triangles}, nodes={self.n_nodes})"


def _pair(mesh: object) -> Tuple[ArrayLike, ArrayLike]:
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        return mesh[0], mesh[1]
    raise DTypeError(f"mesh: expected a ylm.prt.Mesh or a (vertices, faces) pair, got {type(mesh).__name__}")


def occluded(
    mesh: Union[MeshLike, Bvh],
    origins: ArrayLike,
    directions: ArrayLike,
    *,
    t_max: float = np.inf,
    threads: Optional[int] = None,
) -> NDArray[np.bool_]:
    """:meth:`Bvh.occluded` on the BVH of ``mesh`` (a :class:`Mesh`, whose BVH is cached, a
    :class:`Bvh`, or a ``(vertices, faces)`` pair, whose BVH is built for this call)."""
    return Bvh.from_mesh(mesh).occluded(origins, directions, t_max=t_max, threads=threads)


def intersect(
    mesh: Union[MeshLike, Bvh],
    origins: ArrayLike,
    directions: ArrayLike,
    *,
    t_max: float = np.inf,
    threads: Optional[int] = None,
) -> Hits:
    """:meth:`Bvh.intersect` on the BVH of ``mesh`` (as :func:`occluded`)."""
    return Bvh.from_mesh(mesh).intersect(origins, directions, t_max=t_max, threads=threads)


def _as_mesh(mesh: object) -> Mesh:
    if isinstance(mesh, Mesh):
        return mesh
    vertices, faces = _pair(mesh)
    return Mesh(vertices, faces)


def transfer(
    mesh: MeshLike,
    l_max: int,
    *,
    mode: str = "unshadowed",
    bounces: int = 1,
    n_samples: int = 256,
    albedo: Union[float, str, ArrayLike] = 1.0,
    cs_phase: bool = True,
    offset: float = 1e-4,
    threads: Optional[int] = None,
) -> NDArray[np.float64]:
    """Per-vertex diffuse transfer vectors (precomputed radiance transfer).

    Exit radiance at vertex ``p`` under distant lighting with SH coefficients ``L`` is
    ``B_p = sum_i T[p, i] L[i]`` (:func:`shade`); with a coloured albedo (V, C) the transfer
    has C channels and ``B_pc = sum_i T[p, i, c] L[i, c]``. With albedo :math:`\\rho_p`, unit normal
    :math:`\\mathbf n_p`, :math:`H_p(\\omega) = \\max(\\mathbf n_p\\cdot\\omega, 0)` and
    visibility :math:`V_p(\\omega)`:

    - ``"unshadowed"``: :math:`T_{p,lm} = \\frac{\\rho_p}{\\pi}\\hat a_l\\,y_l^m(\\mathbf n_p)`,
      closed form (no rays), :math:`\\hat a_l = \\pi, 2\\pi/3, \\pi/4, 0, -\\pi/24, \\dots`
      (Ramamoorthi–Hanrahan 2001, eq. 9);
    - ``"shadowed"``: :math:`\\frac{\\rho_p}{\\pi}\\frac{4\\pi}{N}\\sum_s V_p(\\omega_s)
      H_p(\\omega_s)\\,y_i(\\omega_s)` over N Fibonacci directions;
    - ``"interreflected"``: shadowed plus ``bounces`` passes that gather the previous pass
      from the closest hit (front faces only), after Sloan, Kautz & Snyder 2002 §5.

    Parameters
    ----------
    mesh : Mesh or (vertices, faces)
        The mesh; its :attr:`Mesh.normals` are used.
    l_max : int
        Largest SH degree; ``n = (l_max+1)**2`` values per vertex.
    mode : {"unshadowed", "shadowed", "interreflected"}, keyword-only
    bounces : int, keyword-only
        Interreflection passes for ``mode="interreflected"`` (0 gives the shadowed
        transfer); ignored otherwise.
    n_samples : int, keyword-only
        Sample directions N, ``1 <= N <= MAX_SAMPLES`` (ignored by ``"unshadowed"``). The
        largest coefficient error of an unoccluded vertex at ``l_max=4`` is about 1e-3·ρ at
        N = 256 and 2e-5·ρ at N = 4096.
    albedo : float, "mesh", or array_like of shape (V,), (V, C) or (1, C), keyword-only
        Diffuse albedo ρ >= 0, finite: one value, one per vertex, or one per vertex and
        colour channel (C <= 4, e.g. RGB; (1, C) gives every vertex the same colour);
        ``"mesh"``: the mesh's :attr:`Mesh.colours` (V, 3). A
        coloured albedo bakes a (V, n, C) transfer: the bounces of ``"interreflected"``
        carry colour from surface to surface (colour bleeding), and channel c equals the
        transfer baked with the albedo ``albedo[:, c]``.
    cs_phase : bool, keyword-only
        Condon–Shortley phase in :math:`y_l^m` (docs/CONVENTIONS.md); must match the light's.
    offset : float, keyword-only
        Rays start at :math:`\\mathbf x_p + \\epsilon\\mathbf n_p`, with :math:`\\epsilon`
        = ``offset`` × the bounding-box diagonal (so a ray does not hit its own vertex's
        triangles).
    threads : int, optional, keyword-only
        ``None`` or 0: all cores. Results are bit-identical for any value.

    Returns
    -------
    ndarray, shape (V, (l_max+1)**2) or (V, (l_max+1)**2, C), float64
        ``T[p, l*(l+1)+m]`` (``T[p, l*(l+1)+m, c]`` for a (V, C) albedo); zero rows for
        vertices with a zero normal.

    Raises
    ------
    ArgumentError
        Unknown ``mode``; ``n_samples``, ``bounces``, ``offset`` or ``albedo`` out of range;
        ``albedo="mesh"`` for a mesh without colours.
    LMaxError, ShapeError, DTypeError, DirectionError
        See :mod:`ylm.errors` (and :class:`Mesh` for mesh errors).

    Notes
    -----
    Directions are in the mesh's own frame: project the light in that frame, with the same
    ``cs_phase``. Cost: shadowed is V·N any-hit rays, each bounce V·N closest-hit rays.
    """
    return _bake(mesh, l_max, mode, bounces, n_samples, albedo, cs_phase, offset, threads, glossy=False)


def _bake(
    mesh: MeshLike,
    l_max: int,
    mode: str,
    bounces: int,
    n_samples: int,
    albedo: Union[float, str, ArrayLike],
    cs_phase: bool,
    offset: float,
    threads: Optional[int],
    *,
    glossy: bool,
) -> NDArray[np.float64]:
    """The checks and the native call of :func:`transfer` and :func:`glossy_transfer`."""
    m, l_max, n_samples, bounces, alb, channels = _bake_args(mesh, l_max, mode, bounces, n_samples, albedo)
    nv = m.n_vertices
    n = (l_max + 1) ** 2
    out = np.empty((nv, n, n) + channels if glossy else (nv, n) + channels)
    _native.transfer_into(
        m.vertices, m.faces, m.normals, l_max, mode, bounces if mode == "interreflected" else 0,
        n_samples, alb, bool(cs_phase), float(offset), out, _threads(threads), glossy=glossy,
    )
    return out


def _bake_args(
    mesh: MeshLike, l_max: int, mode: str, bounces: int, n_samples: int, albedo: Union[float, str, ArrayLike]
) -> Tuple[Mesh, int, int, int, Union[float, np.ndarray], Tuple[int, ...]]:
    """The checks of a bake's arguments: (mesh, l_max, n_samples, bounces, albedo, channel shape)."""
    if mode not in MODES:
        raise ArgumentError(f"mode: {mode!r}; expected one of {', '.join(map(repr, MODES))}")
    m = _as_mesh(mesh)
    l_max = _l_max(l_max)
    n_samples = operator.index(n_samples)
    if not 1 <= n_samples <= MAX_SAMPLES:
        raise ArgumentError(f"n_samples: {n_samples}; expected 1 <= n_samples <= {MAX_SAMPLES} (ylm.prt.MAX_SAMPLES)")
    bounces = operator.index(bounces)
    if mode == "interreflected" and bounces < 0:
        raise ArgumentError(f"bounces: {bounces}; expected an integer >= 0")
    if isinstance(albedo, str):
        if albedo != "mesh":
            raise ArgumentError(f"albedo: {albedo!r}; expected a number, an array or 'mesh'")
        if m.colours is None:
            raise ArgumentError("albedo='mesh': the mesh has no colours (Mesh.colours is None); expected a mesh read from a file with colours, or Mesh(..., colours=)")
        albedo = m.colours
    a = np.asarray(albedo)
    nv = m.n_vertices
    if a.dtype.kind not in "fiu":
        raise DTypeError(f"albedo: expected a float or a float array of shape (V,) or (V, C), got dtype {a.dtype}")
    if a.ndim == 0:
        alb: Union[float, np.ndarray] = float(a)
    elif a.shape == (nv,):
        alb = np.ascontiguousarray(a, dtype=np.float64)
    elif a.ndim == 2 and a.shape[0] in (1, nv) and 1 <= a.shape[1] <= 4:
        alb = np.ascontiguousarray(np.broadcast_to(a, (nv, a.shape[1])), dtype=np.float64)
    else:
        raise ShapeError(f"albedo: expected a float or shape ({nv},), ({nv}, C) or (1, C) with 1 <= C <= 4, got {a.shape}")
    channels = (alb.shape[1],) if isinstance(alb, np.ndarray) and alb.ndim == 2 else ()
    return m, l_max, n_samples, bounces, alb, channels


class TexelTransfer(NamedTuple):
    """The result of :func:`texel_transfer`.

    Attributes
    ----------
    transfer : ndarray, shape (H, W, n) or (H, W, n, C), float64
        Transfer per texel, row 0 at the top (v = 1); zeros at empty texels.
    coverage : ndarray, shape (H, W), uint8
        0 empty, 1 gutter (baked at the closest point of a chart), 2 inside a triangle.
    overlapping : int
        Texel centres strictly inside more than one triangle (overlapping UV charts; the
        first face holds the texel).
    degenerate_uv : int
        Faces with no area in the UV layout (they cover no texel).
    """

    transfer: NDArray[np.float64]
    coverage: NDArray[np.uint8]
    overlapping: int
    degenerate_uv: int


def texel_transfer(
    mesh: MeshLike,
    l_max: int,
    size: Union[int, Tuple[int, int]],
    *,
    padding: int = 2,
    mode: str = "unshadowed",
    bounces: int = 1,
    n_samples: int = 256,
    albedo: Union[float, str, ArrayLike] = 1.0,
    cs_phase: bool = True,
    offset: float = 1e-4,
    threads: Optional[int] = None,
) -> TexelTransfer:
    r"""Diffuse transfer per texel of a UV atlas (a light map of transfer vectors).

    Each texel whose centre lies in a face's UV image is baked at the surface point under
    it: position, normal (interpolated from the vertices, renormalised) and albedo
    interpolated barycentrically, with the rays of :func:`transfer`. A gutter of
    ``padding`` texels around each chart is baked at the chart's closest point, so that
    bilinear lookups at chart borders read surface transfer. Interreflected texels gather
    the per-vertex passes at their rays' hits (shadowed plus one bounce over
    :math:`\sum_{b<N_b} T^b`). Texel (x, y) is centred at :math:`u = (x+rac12)/W`,
    :math:`v = 1 - (y+rac12)/H` (row 0 at the top). See ``ylm_render::texels``.

    Parameters
    ----------
    mesh : Mesh
        With :attr:`Mesh.uvs` (from :func:`load_mesh`, or ``Mesh(..., uvs=, uv_faces=)``).
    l_max : int
    size : int or (int, int)
        ``N`` for an N × N atlas, or ``(W, H)``; at most 2**26 texels.
    padding : int, keyword-only
        Gutter width in texels, 0..=64.
    mode, bounces, n_samples, albedo, cs_phase, offset, threads
        As :func:`transfer`.

    Returns
    -------
    TexelTransfer
        ``transfer`` (H, W, n) or (H, W, n, C) float64 and ``coverage`` (H, W) uint8.

    Raises
    ------
    ArgumentError
        A mesh without texture coordinates; a size or padding out of range; and as
        :func:`transfer`.
    """
    m, l_max, n_samples, bounces, alb, channels = _bake_args(mesh, l_max, mode, bounces, n_samples, albedo)
    if m.uvs is None or m.uv_faces is None:
        raise ArgumentError("mesh: has no texture coordinates (Mesh.uvs is None); texel transfer needs a UV layout (OBJ vt, PLY u v, glTF TEXCOORD_0, or Mesh(..., uvs=))")
    w, h = (size, size) if np.ndim(size) == 0 else tuple(size)  # type: ignore[misc]
    w, h, padding = operator.index(w), operator.index(h), operator.index(padding)
    if not (w >= 1 and h >= 1 and w * h <= 1 << 26):
        raise ArgumentError(f"size: {w} x {h} texels; expected 1 <= W, H and W * H <= 2**26")
    if not 0 <= padding <= 64:
        raise ArgumentError(f"padding: {padding}; expected 0 <= padding <= 64")
    rows, texels, coverage, overlapping, degenerate = _native.texel_transfer(
        m.vertices, m.faces, m.normals, m.uvs, m.uv_faces, w, h, padding, l_max, mode,
        bounces if mode == "interreflected" else 0, n_samples, alb, bool(cs_phase), float(offset), _threads(threads),
    )
    n = (l_max + 1) ** 2
    out = np.zeros((h * w, n) + channels)
    out[texels] = rows
    return TexelTransfer(out.reshape((h, w, n) + channels), coverage, int(overlapping), int(degenerate))


def glossy_transfer(
    mesh: MeshLike,
    l_max: int,
    *,
    mode: str = "unshadowed",
    bounces: int = 1,
    n_samples: int = 256,
    albedo: Union[float, str, ArrayLike] = 1.0,
    cs_phase: bool = True,
    offset: float = 1e-4,
    threads: Optional[int] = None,
) -> NDArray[np.float64]:
    r"""Per-vertex glossy transfer matrices (Sloan, Kautz & Snyder 2002, §6).

    The light reaching vertex ``p`` after shadowing (and interreflection), the
    *transferred incident radiance*, has SH coefficients ``L'_p = M[p] @ L`` for distant
    lighting ``L``. With :math:`H'_p(\omega) = [\mathbf n_p\cdot\omega > 0]`:

    - ``"unshadowed"``: :math:`M_{p,ij} = \int H'_p\,y_i\,y_j\,d\omega`, by a quadrature
      exact for these products (no rays); ``M(n) + M(-n)`` is the identity;
    - ``"shadowed"``: :math:`\frac{4\pi}{N}\sum_s V_p(\omega_s) H'_p(\omega_s)\,
      y_i(\omega_s)\,y_j(\omega_s)` over N Fibonacci directions;
    - ``"interreflected"``: shadowed plus :math:`\frac{4\pi}{N}\sum_s (1 - V_p) H'_p\,
      y_i(\omega_s)\,T_{q_s, j}`: the surfaces hit are diffuse, and leave with their
      interreflected transfer ``T`` (:func:`transfer` with the same settings, ``bounces``
      bounces) at the hit point :math:`q_s`.

    The matrices hold no albedo of their own vertex (a specular reflectance scales them
    when shading); ``albedo`` colours the interreflected light, and with C channels the
    result is (V, n, n, C). Shade with :func:`glossy_view_transfer`.

    Parameters
    ----------
    mesh, l_max, mode, bounces, n_samples, albedo, cs_phase, offset, threads
        As :func:`transfer`. The sampling error is larger than the diffuse transfer's (the
        integrand steps at the horizon): at ``l_max=4`` about 2e-2 at N = 256 and 3e-3 at
        N = 4096 for an unoccluded vertex.

    Returns
    -------
    ndarray, shape (V, n, n) or (V, n, n, C), float64
        ``M[p, i, j]``: row ``i`` is the transferred radiance's coefficient, column ``j``
        the light's, both in the index ``l*(l+1)+m``; zero for vertices with a zero normal.

    Raises
    ------
    As :func:`transfer`.
    """
    return _bake(mesh, l_max, mode, bounces, n_samples, albedo, cs_phase, offset, threads, glossy=True)


def glossy_view_transfer(
    glossy: ArrayLike,
    mesh: MeshLike,
    eye: ArrayLike,
    *,
    shininess: float = 8.0,
    lobe: Optional[ArrayLike] = None,
    cs_phase: bool = True,
    threads: Optional[int] = None,
) -> NDArray[np.float64]:
    r"""The transfer vectors of glossy vertices seen from ``eye``: glossy shading as a dot product.

    For a view fixed by the eye position, the glossy exit radiance is linear in the
    light, ``B_p = g[p] @ L`` (:func:`shade`), with

    .. math:: g_{p,j} = \sum_i \hat g_{l(i)}\,y_i(\mathbf r_p)\,M_{p,i,j},\qquad
              \mathbf r_p = 2(\mathbf n_p\cdot\mathbf e_p)\,\mathbf n_p - \mathbf e_p,

    where :math:`\mathbf e_p` is the unit vector from the vertex to the eye and
    :math:`\hat g_l` the Funk–Hecke factors of a lobe symmetric about the reflected view
    direction: by default the normalised Phong lobe
    :math:`\frac{p+1}{2\pi}\max(\omega\cdot\mathbf r, 0)^p` with ``p = shininess``
    (:func:`ylm.kernels.phong`). So :math:`B_p = \int L'_p(\omega)\,G(\omega\cdot
    \mathbf r_p)\,d\omega` for the band-limited transferred radiance. Multiply by a
    specular reflectance and add the diffuse transfer for a diffuse + glossy surface.
    Only broad lobes are resolved at low ``l_max``.

    Parameters
    ----------
    glossy : array_like, shape (V, n, n) or (V, n, n, C), float64
        From :func:`glossy_transfer`.
    mesh : Mesh or (vertices, faces)
        The mesh baked; its vertices and :attr:`Mesh.normals` are used.
    eye : array_like, shape (3,)
        The eye position, in the mesh's frame.
    shininess : float, keyword-only
        Phong exponent ``p >= 0`` (ignored when ``lobe`` is given).
    lobe : array_like, shape (l_max+1,), optional, keyword-only
        The lobe's factors :math:`\hat g_l` (e.g. ``ylm.kernels.gaussian(...).a_hat``).
    cs_phase : bool, keyword-only
        As the bake.
    threads : int, optional, keyword-only
        ``None`` or 0: all cores. Results are bit-identical for any value.

    Returns
    -------
    ndarray, shape (V, n) or (V, n, C), float64
        Zero rows for vertices with a zero normal or at the eye.

    Raises
    ------
    ShapeError, DTypeError
        ``glossy`` or ``lobe`` of the wrong shape for the mesh.
    ArgumentError
        A non-finite eye, or ``shininess`` < 0.
    """
    m = _as_mesh(mesh)
    g = np.ascontiguousarray(glossy, dtype=np.float64)
    if g.ndim not in (3, 4) or g.shape[1] != g.shape[2]:
        raise ShapeError(f"glossy: expected shape (V, n, n) or (V, n, n, C), got {g.shape}")
    n = g.shape[1]
    l_max = math.isqrt(n) - 1
    if (l_max + 1) ** 2 != n:
        raise ShapeError(f"glossy: n = {n} is not a square (l_max+1)**2")
    if lobe is None:
        shininess = float(shininess)
        if not (math.isfinite(shininess) and shininess >= 0):
            raise ArgumentError(f"shininess: {shininess}; expected a finite Phong exponent >= 0")
        lb = kernels.phong(shininess, l_max).a_hat
    else:
        lb = np.ascontiguousarray(lobe, dtype=np.float64)
        if lb.shape != (l_max + 1,):
            raise ShapeError(f"lobe: expected shape ({l_max + 1},) for l_max = {l_max}, got {lb.shape}")
    e = np.asarray(eye, dtype=np.float64)
    if e.shape != (3,):
        raise ShapeError(f"eye: expected shape (3,), got {e.shape}")
    if not np.all(np.isfinite(e)):
        raise ArgumentError(f"eye: {e.tolist()}; expected a finite point")
    out = np.empty((g.shape[0], n) + g.shape[3:])
    _native.glossy_view_transfer_into(
        g, m.vertices, m.normals, (float(e[0]), float(e[1]), float(e[2])), lb, bool(cs_phase), out, _threads(threads),
    )
    return out


def shade(
    transfer: ArrayLike,
    light: ArrayLike,
    *,
    out: Optional[np.ndarray] = None,
    per_channel: Optional[bool] = None,
) -> np.ndarray:
    """Exit radiance from transfer vectors and SH lighting: ``transfer @ light``.

    A dot product over the coefficient axis, done by numpy (BLAS matmul in blocks of
    2048 rows); this function checks shapes, keeps the dtype and picks the block size.

    Parameters
    ----------
    transfer : array_like, shape (..., n) or (..., n, C), float32 or float64
        Transfer vectors, e.g. (V, n) from :func:`transfer`, or an (H, W, n) image; or a
        coloured transfer (V, n, C) (:func:`transfer` with a (V, C) albedo).
    light : array_like, shape (n,) or (n, C)
        SH coefficients of the distant radiance (C channels, e.g. RGB), in the frame and
        ``cs_phase`` the transfer was computed in. Cast to the dtype of ``transfer``.
    out : ndarray, optional, keyword-only
        C-contiguous output of the shape below and ``transfer``'s dtype; returned.
    per_channel : bool, optional, keyword-only
        Whether ``transfer`` is coloured, (..., n, C), one transfer per light channel.
        ``None`` decides from the shapes: coloured when its last two axes are the light's
        (n, C) and not (..., n); where both readings fit (``C == n`` and the axis before
        last is n) it must be given.

    Returns
    -------
    ndarray, shape (...,) or (..., C), the dtype of ``transfer`` (float64 for integers)
        ``out[..., c] = sum_i transfer[..., i] * light[i, c]``, or for a coloured transfer
        ``sum_i transfer[..., i, c] * light[i, c]``. Under constant unit radiance
        (``light[0] = sqrt(4 pi)``, the rest 0) the unshadowed transfer gives the albedo.

    Raises
    ------
    DTypeError, ShapeError
    ArgumentError
        ``per_channel=None`` where the shapes allow both readings.
    """
    t = np.asarray(transfer)
    if t.dtype.kind not in "fiu":
        raise DTypeError(f"transfer: expected float32 or float64, got {t.dtype}")
    if t.dtype not in (np.float32, np.float64):
        t = t.astype(np.float64)
    L = np.asarray(light)
    if L.dtype.kind not in "fiu":
        raise DTypeError(f"light: expected real numbers, got {L.dtype}")
    if t.ndim < 1:
        raise ShapeError(f"transfer: expected shape (..., n), got {t.shape}")
    coloured = L.ndim == 2 and t.ndim >= 2 and tuple(t.shape[-2:]) == tuple(L.shape)
    plain = L.ndim >= 1 and t.shape[-1] == L.shape[0]
    if per_channel is None:
        if coloured and plain:
            raise ArgumentError(
                f"transfer {t.shape} and light {L.shape} fit both a (..., n) and a (..., n, C) transfer; "
                "pass per_channel=True or per_channel=False"
            )
        per_channel = coloured
    if per_channel:
        if not coloured:
            raise ShapeError(f"light: expected shape (n, C) equal to the last two axes of a coloured transfer (..., n, C), got light {L.shape} and transfer {t.shape}")
        L = np.ascontiguousarray(L, dtype=t.dtype)
        shape = tuple(t.shape[:-2]) + (L.shape[1],)
        if out is None:
            out = np.empty(shape, dtype=t.dtype)
        elif not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != t.dtype or not out.flags.c_contiguous:
            raise ShapeError(f"out: expected a C-contiguous {t.dtype} array of shape {shape}")
        flat = t.reshape((-1,) + tuple(L.shape))
        rows = out.reshape(-1, L.shape[1])
        for i in range(0, flat.shape[0], _SHADE_ROWS):
            np.einsum("pic,ic->pc", flat[i : i + _SHADE_ROWS], L, out=rows[i : i + _SHADE_ROWS])
        return out
    n = t.shape[-1]
    if L.ndim not in (1, 2) or L.shape[0] != n:
        raise ShapeError(f"light: expected shape ({n},) or ({n}, C) to match transfer (..., {n}), got {L.shape}")
    L = np.ascontiguousarray(L, dtype=t.dtype)
    shape = tuple(t.shape[:-1]) + tuple(L.shape[1:])
    flat = t.reshape(-1, n)
    if out is None:
        out = np.empty(shape, dtype=t.dtype)
    elif not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != t.dtype or not out.flags.c_contiguous:
        raise ShapeError(f"out: expected a C-contiguous {t.dtype} array of shape {shape}")
    rows = out.reshape((flat.shape[0],) + tuple(L.shape[1:]))
    # In blocks of rows: one tall (P, n) @ (n, C) BLAS call measured ~10x slower (OpenBLAS,
    # P = 1920*1080, n = 25, C = 3) than blocks that stay in cache; each row's result is
    # the same either way.
    for i in range(0, flat.shape[0], _SHADE_ROWS):
        np.matmul(flat[i : i + _SHADE_ROWS], L, out=rows[i : i + _SHADE_ROWS])
    return out
