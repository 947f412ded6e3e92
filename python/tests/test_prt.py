"""ylm.prt: ray casting and precomputed radiance transfer, against independent oracles.

Oracle hierarchy (STYLE.md §11):
(a) closed forms: the unshadowed transfer (rho/pi) a_l y_lm(n); the zonal transfer of a point
    under a spherical cap; the geometric series of an integrating sphere;
(b) independent implementations: Intel Embree (trimesh + embreex) and trimesh's pure-numpy
    ray_triangle for visibility and closest hits; numpy's plane intersection for t;
(c) identities: shadowed -> unshadowed on a convex mesh as N grows; constant light gives
    exit radiance = albedo; threads never change the bits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ylm
from ylm import prt
from ylm.errors import ArgumentError, DirectionError, DTypeError, LMaxError, ShapeError, YlmError

trimesh = pytest.importorskip("trimesh")

# --- Named tolerances --------------------------------------------------------------------

#: Rays whose any-hit answer may differ from Embree's, as a fraction of all rays. Embree runs
#: in float32 (trimesh casts origins, directions and vertices), so a ray passing within
#: ~1e-6 of the scene size from a silhouette edge can go either way; for random rays that is
#: a probability of order 1e-5, and every disagreement is also checked to be such a grazing ray.
FRAC_GRAZING = 1e-4
#: Distance from a disagreeing ray to the nearest mesh edge, relative to the scene size,
#: below which the ray counts as grazing (float32 rounding of coordinates near 100 after
#: trimesh's scale_to_box, ~1e-5 relative, with a safety factor).
GRAZE_REL = 1e-4
#: Closest-hit t against the float64 plane intersection of the same triangle: both are a few
#: roundings of O(1) quantities, and t is well conditioned away from grazing incidence.
TOL_T = 1e-9
#: Closed-form unshadowed transfer: the same y_lm evaluation, scaled by a different
#: product order (a few ulps of O(1) values).
TOL_CLOSED = 1e-14
#: Shadowed vs unshadowed at an unoccluded vertex, l_max = 4, largest coefficient error
#: over albedo: Fibonacci quadrature of a kinked integrand (crates/ylm-render/src/transfer.rs
#: measures 1.0e-3 at N = 256 and 1.8e-5 at N = 4096; on icosphere(1)'s 42 normals 1.3e-3
#: and 3.2e-5), with a margin of about 1.5x. Deterministic points: no flakiness.
TOL_FIB_256 = 2e-3
TOL_FIB_4096 = 5e-5
#: Cap occlusion (plane under a sphere), N = 4096, over albedo: Fibonacci sampling of the
#: cap's discontinuous edge plus the polygonal silhouette of an icosphere(3) (its edge sits
#: up to ~1e-3 inside the true sphere); measured 2.2e-4, margin ~5x.
TOL_CAP = 1e-3
#: Integrating sphere: a polyhedral sphere's form factors are uniform only to ~1%, plus
#: Fibonacci noise at N = 1024 (measured: first pass 0.9%, bounce ratios 0.3%, 1.9% for the
#: first bounce, whose input is the least uniform); the series must hold to a few percent.
TOL_FURNACE = 0.04


def clamped_cosine_a_hat(l: int) -> float:
    """Ramamoorthi–Hanrahan 2001 eq. 9: pi, 2pi/3, then 0 for odd l > 1 and
    2pi (-1)^(l/2-1) / ((l+2)(l-1)) * l! / (2^l ((l/2)!)^2) for even l."""
    if l == 0:
        return math.pi
    if l == 1:
        return 2 * math.pi / 3
    if l % 2:
        return 0.0
    return (2 * math.pi * (-1) ** (l // 2 - 1) / ((l + 2) * (l - 1))
            * math.factorial(l) / (2**l * math.factorial(l // 2) ** 2))


def test_a_hat_closed_form_values():
    want = [math.pi, 2 * math.pi / 3, math.pi / 4, 0.0, -math.pi / 24]
    np.testing.assert_allclose([clamped_cosine_a_hat(l) for l in range(5)], want, rtol=1e-15, atol=0)


# --- Meshes ------------------------------------------------------------------------------

def _soup(rng, n=400):
    """A triangle soup: random small triangles in the unit cube, no shared vertices."""
    c = rng.uniform(-1, 1, size=(n, 1, 3))
    v = (c + 0.15 * rng.normal(size=(n, 3, 3))).reshape(-1, 3)
    return v, np.arange(3 * n).reshape(n, 3)


def _scene():
    """Several trimesh primitives in one index space, touching and overlapping."""
    parts = [trimesh.creation.icosphere(subdivisions=3, radius=1.0),
             trimesh.creation.box(extents=(1.5, 0.7, 2.0)),
             trimesh.creation.torus(major_radius=1.2, minor_radius=0.3)]
    parts[1].apply_translation((1.2, 0.3, -0.4))
    parts[2].apply_translation((-0.5, 0.8, 0.6))
    return trimesh.util.concatenate(parts)


def _meshes(rng):
    v, f = _soup(rng)
    return {
        "icosphere": trimesh.creation.icosphere(subdivisions=2),
        "box": trimesh.creation.box(extents=(2.0, 1.0, 0.5)),
        "torus": trimesh.creation.torus(major_radius=1.0, minor_radius=0.35),
        "scene": _scene(),
        "soup": trimesh.Trimesh(v, f, process=False),
    }


def _random_rays(rng, mesh, n):
    """Origins on a sphere around the mesh, aimed at random points of its bounding box
    (mostly hits), plus a quarter with fully random directions (many misses)."""
    lo, hi = mesh.bounds
    centre, size = (lo + hi) / 2, np.linalg.norm(hi - lo)
    o = rng.normal(size=(n, 3))
    o = centre + 1.5 * size * o / np.linalg.norm(o, axis=1, keepdims=True)
    target = rng.uniform(lo, hi, size=(n, 3))
    d = target - o
    k = n // 4
    d[:k] = rng.normal(size=(k, 3))
    return o, d / np.linalg.norm(d, axis=1, keepdims=True)


def _ray_edge_distance(mesh, o, d):
    """Smallest distance between the ray's line and any edge segment of the mesh."""
    e = mesh.vertices[mesh.edges_unique]  # (E, 2, 3)
    a, b = e[:, 0], e[:, 1] - e[:, 0]
    # Closest points of the lines o + s d and a + u b, u clamped to the segment.
    w = o - a
    bb = np.einsum("ij,ij->i", b, b)
    bd = b @ d
    denom = bb - bd**2
    u = np.where(denom > 1e-300, (np.einsum("ij,ij->i", w, b) - (w @ d) * bd) / np.maximum(denom, 1e-300), 0.0)
    u = np.clip(u, 0.0, 1.0)
    p = a + u[:, None] * b - o
    perp = p - np.outer(p @ d, d)
    return float(np.sqrt(np.einsum("ij,ij->i", perp, perp)).min())


def _plane_t(mesh, tri, o, d):
    """float64 ray-plane distance of each ray to its triangle (independent of both casters)."""
    p0 = mesh.vertices[mesh.faces[tri, 0]]
    n = np.cross(mesh.vertices[mesh.faces[tri, 1]] - p0, mesh.vertices[mesh.faces[tri, 2]] - p0)
    return np.einsum("ij,ij->i", p0 - o, n) / np.einsum("ij,ij->i", d, n)


# --- Visibility against Embree and trimesh -------------------------------------------------

@pytest.mark.parametrize("name", ["icosphere", "box", "torus", "scene", "soup"])
def test_visibility_against_embree(name, rng):
    ray_pyembree = pytest.importorskip("trimesh.ray.ray_pyembree")
    pytest.importorskip("embreex")
    mesh = _meshes(rng)[name]
    o, d = _random_rays(rng, mesh, 20000)
    bvh = prt.Bvh(mesh.vertices, mesh.faces)
    ours = bvh.occluded(o, d)
    emb = ray_pyembree.RayMeshIntersector(mesh)
    theirs = emb.intersects_any(o, d)
    assert 0.2 < ours.mean() < 0.95, "the ray set should mix hits and misses"
    differ = np.flatnonzero(ours != theirs)
    assert len(differ) <= FRAC_GRAZING * len(o), f"{len(differ)} of {len(o)} rays disagree"
    size = float(np.linalg.norm(mesh.extents))
    for r in differ:
        assert _ray_edge_distance(mesh, o[r], d[r]) < GRAZE_REL * size, f"ray {r} disagrees but is not grazing"

    # Closest hit: the same triangle as Embree's first hit, and t equal to the float64 plane
    # distance of that triangle. Ties (a ray through an edge, or two surfaces within float32
    # resolution of each other) may pick different triangles; those must agree in t.
    hits = bvh.intersect(o, d)
    np.testing.assert_array_equal(hits.triangle >= 0, ours)
    first = emb.intersects_first(o, d)
    both = np.flatnonzero((hits.triangle >= 0) & (first >= 0))
    same = both[hits.triangle[both] == first[both]]
    assert len(same) >= 0.999 * len(both)
    t_plane = _plane_t(mesh, hits.triangle[same], o[same], d[same])
    np.testing.assert_allclose(hits.t[same], t_plane, rtol=TOL_T, atol=0)
    other = both[hits.triangle[both] != first[both]]
    if len(other):
        t_theirs = _plane_t(mesh, first[other], o[other], d[other])
        np.testing.assert_allclose(hits.t[other], t_theirs, rtol=1e-5)
    # The hit point from the barycentrics is the point on the ray.
    tri = mesh.vertices[mesh.faces[hits.triangle[same]]]
    u, v = hits.u[same, None], hits.v[same, None]
    p = (1 - u - v) * tri[:, 0] + u * tri[:, 1] + v * tri[:, 2]
    np.testing.assert_allclose(p, o[same] + hits.t[same, None] * d[same], atol=1e-12 * size)
    miss = hits.triangle < 0
    assert np.isinf(hits.t[miss]).all() and np.isnan(hits.u[miss]).all() and np.isnan(hits.v[miss]).all()


@pytest.mark.parametrize("name", ["torus", "scene"])
def test_closest_hit_against_ray_triangle(name, rng):
    """trimesh's pure-numpy caster (float64 throughout) as a second oracle, smaller set."""
    pytest.importorskip("rtree")
    from trimesh.ray import ray_triangle

    mesh = _meshes(rng)[name]
    o, d = _random_rays(rng, mesh, 1500)
    hits = prt.intersect((mesh.vertices, mesh.faces), o, d)
    tri, ray, loc = ray_triangle.RayMeshIntersector(mesh).intersects_id(
        o, d, multiple_hits=False, return_locations=True)
    theirs = np.zeros(len(o), dtype=bool)
    theirs[ray] = True
    ours = hits.triangle >= 0
    differ = np.flatnonzero(ours != theirs)
    size = float(np.linalg.norm(mesh.extents))
    # ray_triangle accepts barycentrics within its own tolerance of the triangle, so only
    # grazing rays may differ (see FRAC_GRAZING).
    assert len(differ) <= max(1, FRAC_GRAZING * len(o))
    for r in differ:
        assert _ray_edge_distance(mesh, o[r], d[r]) < GRAZE_REL * size
    keep = ours[ray]
    t_theirs = np.einsum("ij,ij->i", loc[keep] - o[ray[keep]], d[ray[keep]])
    np.testing.assert_allclose(hits.t[ray[keep]], t_theirs, rtol=TOL_T, atol=0)


def test_t_max_and_direction_length(rng):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    o = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 3.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -2.0]])
    bvh = prt.Bvh(mesh.vertices, mesh.faces)
    hits = bvh.intersect(o, d)
    # t is in units of the direction's length: the same point at half the t.
    np.testing.assert_allclose(hits.t[1], hits.t[0] / 2, rtol=1e-15)
    assert 2.0 <= hits.t[0] < 2.01  # the pole is a vertex of the icosphere: exactly 2
    assert not bvh.occluded(o, d, t_max=1.9)[0] and bvh.occluded(o, d, t_max=2.1)[0]
    assert not bvh.occluded(o, -d).any()  # pointing away


def test_threads_and_empty_batches(rng):
    mesh = _meshes(rng)["scene"]
    o, d = _random_rays(rng, mesh, 5000)
    bvh = prt.Mesh(mesh.vertices, mesh.faces).bvh
    assert bvh.n_triangles == len(mesh.faces) and bvh.n_nodes > 1
    a, b = bvh.intersect(o, d, threads=1), bvh.intersect(o, d, threads=3)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(bvh.occluded(o, d, threads=1), bvh.occluded(o, d))
    empty = np.empty((0, 3))
    assert bvh.occluded(empty, empty).shape == (0,)
    assert all(x.shape == (0,) for x in bvh.intersect(empty, empty))
    # A BVH over no triangles: every ray misses.
    assert not prt.Bvh(mesh.vertices, np.empty((0, 3), dtype=int)).occluded(o, d).any()


# --- Transfer ----------------------------------------------------------------------------

@pytest.mark.parametrize("cs_phase", [True, False])
def test_unshadowed_is_the_closed_form(cs_phase, rng):
    v, f = _soup(rng, 60)
    mesh = prt.Mesh(v, f)
    albedo = rng.uniform(0.2, 0.9, size=mesh.n_vertices)
    l_max = 6
    T = prt.transfer(mesh, l_max, albedo=albedo, cs_phase=cs_phase)
    a = np.repeat([clamped_cosine_a_hat(l) for l in range(l_max + 1)], [2 * l + 1 for l in range(l_max + 1)])
    want = (albedo / np.pi)[:, None] * a * ylm.sh.eval(mesh.normals, l_max, cs_phase=cs_phase)
    np.testing.assert_allclose(T, want, rtol=0, atol=TOL_CLOSED)
    # Constant unit radiance (L_00 = sqrt(4 pi)) gives exit radiance = albedo.
    L = np.zeros((l_max + 1) ** 2)
    L[0] = np.sqrt(4 * np.pi)
    np.testing.assert_allclose(prt.shade(T, L), albedo, rtol=1e-14)
    # RGB light: one column per channel.
    rgb = np.zeros((len(L), 3))
    rgb[0] = [np.sqrt(4 * np.pi), 0.5 * np.sqrt(4 * np.pi), 0.0]
    np.testing.assert_allclose(prt.shade(T, rgb), albedo[:, None] * [1.0, 0.5, 0.0], rtol=1e-14, atol=1e-15)


def test_shadowed_converges_to_unshadowed_on_a_convex_mesh():
    mesh = trimesh.creation.icosphere(subdivisions=1)
    m = prt.Mesh(mesh.vertices, mesh.faces)
    U = prt.transfer(m, 4, albedo=0.8)
    err = {n: np.abs(prt.transfer(m, 4, mode="shadowed", n_samples=n, albedo=0.8) - U).max() / 0.8
           for n in (256, 4096)}
    assert err[256] < TOL_FIB_256
    assert err[4096] < TOL_FIB_4096
    assert err[4096] < err[256] / 10
    # interreflected with no bounces is the shadowed transfer, bit for bit.
    np.testing.assert_array_equal(
        prt.transfer(m, 2, mode="interreflected", bounces=0, n_samples=64),
        prt.transfer(m, 2, mode="shadowed", n_samples=64))


def test_plane_under_a_sphere_matches_the_cap():
    """A vertex at the origin of the plane z = 0 (normal +z) under a sphere of radius r at
    height h sees the sky except a cap of half-angle alpha = asin(r/h) around +z, so its
    zonal transfer is T_l0 = 2 rho K_l int_0^cos(alpha) t P_l(t) dt and T_lm = 0 for m != 0."""
    r, h, rho = 1.0, 2.0, 0.7
    g = np.linspace(-20.0, 20.0, 5)  # the origin is a grid vertex
    x, y = np.meshgrid(g, g, indexing="ij")
    pv = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    idx = np.arange(x.size).reshape(x.shape)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    pf = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])  # counter-clockwise from +z
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=r)
    sv = sphere.vertices + [0.0, 0.0, h]
    verts = np.concatenate([pv, sv])
    faces = np.concatenate([pf, sphere.faces + len(pv)])
    mesh = prt.Mesh(verts, faces)
    origin = int(np.flatnonzero(np.all(verts == 0.0, axis=1))[0])
    np.testing.assert_allclose(mesh.normals[origin], [0, 0, 1], atol=1e-15)
    T = prt.transfer(mesh, 2, mode="shadowed", n_samples=4096, albedo=rho)[origin]
    c = math.sqrt(1 - (r / h) ** 2)  # cos(alpha)
    ints = [c**2 / 2, c**3 / 3, (3 * c**4 / 4 - c**2 / 2) / 2]  # int_0^c t P_l(t) dt
    want = np.zeros(9)
    for l in range(3):
        want[l * (l + 1)] = 2 * rho * math.sqrt((2 * l + 1) / (4 * math.pi)) * ints[l]
    np.testing.assert_allclose(T, want, rtol=0, atol=TOL_CAP * rho)


def test_integrating_sphere_geometric_series():
    """Inside a sphere every surface element has the same form factor from every point, so
    with an open cap of area fraction f (through which the distant light enters) and
    constant unit light, the first pass gives exit radiance B0 = rho f at every point and
    each bounce multiplies it by a = rho (1 - f): B = rho f (1 + a + a^2 + ...) ->
    rho f / (1 - a)."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    sphere.invert()  # normals inward: the inside faces are the front faces
    centroids = sphere.triangles_center
    z0 = 0.5
    keep = centroids[:, 2] < z0
    area = sphere.area_faces
    f = float(area[~keep].sum() / area.sum())
    mesh = prt.Mesh(sphere.vertices, sphere.faces[keep])
    rho = 0.8
    a = rho * (1 - f)
    probe = (mesh.vertices[:, 2] < -0.3) & (np.linalg.norm(mesh.normals, axis=1) > 0)
    L = np.zeros(1)
    L[0] = np.sqrt(4 * np.pi)
    B = [prt.shade(prt.transfer(mesh, 0, mode="interreflected", bounces=b, n_samples=1024, albedo=rho), L)[probe].mean()
         for b in range(4)]
    assert abs(B[0] / (rho * f) - 1) < TOL_FURNACE
    steps = np.diff(B)
    np.testing.assert_allclose(steps[1:] / steps[:-1], a, rtol=TOL_FURNACE)
    np.testing.assert_allclose(steps[0] / B[0], a, rtol=TOL_FURNACE)
    # Partial sums approach the limit from below, as the series does.
    limit = rho * f / (1 - a)
    assert B[0] < B[1] < B[2] < B[3] < limit * (1 + TOL_FURNACE)
    np.testing.assert_allclose(B[3], limit * (1 - a**4), rtol=TOL_FURNACE)


def test_transfer_threads_bit_identical_and_tuple_input(rng):
    mesh = _meshes(rng)["scene"]
    args = dict(mode="interreflected", bounces=1, n_samples=64)
    a = prt.transfer((mesh.vertices, mesh.faces), 2, threads=1, **args)
    b = prt.transfer((mesh.vertices, mesh.faces), 2, threads=2, **args)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (len(mesh.vertices), 9) and a.dtype == np.float64


def test_load_mesh(tmp_path):
    p = tmp_path / "quad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 5 5\nf 1 2 3 4\nf 1 1 2\n")
    m = prt.load_mesh(p)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3]])
    assert m.faces.dtype == np.int64 and m.vertices.dtype == np.float64
    np.testing.assert_allclose(m.normals, np.tile([0, 0, 1.0], (len(m.vertices), 1)))
    assert any("degenerate" in w for w in m.warnings), m.warnings
    with pytest.raises(ValueError):  # the arrays are read-only: the cached BVH stays valid
        m.vertices[0, 0] = 1.0
    # A PLY written by trimesh reads back to the same arrays.
    box = trimesh.creation.box()
    box.export(tmp_path / "box.ply")
    b = prt.load_mesh(str(tmp_path / "box.ply"))
    np.testing.assert_allclose(b.vertices, box.vertices)
    np.testing.assert_array_equal(b.faces, box.faces)
    with pytest.raises(FileNotFoundError, match="missing.obj"):
        prt.load_mesh(tmp_path / "missing.obj")
    (tmp_path / "junk.stl").write_bytes(b"solid x\n facet nonsense\n")
    with pytest.raises(ArgumentError, match="junk.stl"):
        prt.load_mesh(tmp_path / "junk.stl")


# --- Bad input ---------------------------------------------------------------------------

def test_bad_input_is_typed():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2]])
    mesh = prt.Mesh(v, f)
    o, d = np.zeros((2, 3)), np.tile([0.0, 0, 1], (2, 1))
    cases = [
        (ShapeError, lambda: prt.Mesh(v[:, :2], f)),
        (ShapeError, lambda: prt.Mesh(v, f[:, :2])),
        (DTypeError, lambda: prt.Mesh(v, f.astype(float))),
        (DTypeError, lambda: prt.Mesh(v.astype(complex), f)),
        (DirectionError, lambda: prt.Mesh(np.where(v == 1, np.nan, v), f)),
        (ArgumentError, lambda: prt.Mesh(v, [[0, 1, 3]])),
        (ArgumentError, lambda: prt.Mesh(v, [[0, -1, 2]])),
        (ShapeError, lambda: prt.Mesh(v, np.empty((0, 3), dtype=int))),
        (ShapeError, lambda: prt.Mesh(v, f, normals=np.zeros((2, 3)))),
        (DirectionError, lambda: prt.Bvh(np.where(v == 1, np.inf, v), f)),
        (ArgumentError, lambda: prt.Bvh(v, [[0, 1, 7]])),
        (ShapeError, lambda: mesh.bvh.occluded(o, d[:1])),
        (ShapeError, lambda: mesh.bvh.occluded(o[:, :2], d[:, :2])),
        (DirectionError, lambda: mesh.bvh.occluded(o, np.zeros((2, 3)))),
        (DirectionError, lambda: mesh.bvh.intersect(np.full((2, 3), np.nan), d)),
        (ArgumentError, lambda: mesh.bvh.occluded(o, d, t_max=-1.0)),
        (ArgumentError, lambda: mesh.bvh.occluded(o, d, t_max=np.nan)),
        (ArgumentError, lambda: prt.transfer(mesh, 2, mode="glossy")),
        (ArgumentError, lambda: prt.transfer(mesh, 2, mode="shadowed", n_samples=0)),
        (ArgumentError, lambda: prt.transfer(mesh, 2, mode="shadowed", n_samples=10**15)),
        (ArgumentError, lambda: prt.transfer(mesh, 2, mode="interreflected", bounces=-1)),
        (ArgumentError, lambda: prt.transfer(mesh, 2, albedo=-0.5)),
        (ArgumentError, lambda: prt.transfer(mesh, 2, albedo=[0.5, np.nan, 0.5])),
        (ShapeError, lambda: prt.transfer(mesh, 2, albedo=[0.5, 0.5])),
        (ArgumentError, lambda: prt.transfer(mesh, 2, offset=-1.0)),
        (LMaxError, lambda: prt.transfer(mesh, -1)),
        (DTypeError, lambda: prt.transfer("mesh.obj", 2)),
        (ShapeError, lambda: prt.shade(np.zeros((4, 9)), np.zeros(4))),
        (ShapeError, lambda: prt.shade(np.zeros((4, 9)), np.zeros((9, 3, 1)))),
        (DTypeError, lambda: prt.shade(np.zeros((4, 9), dtype=complex), np.zeros(9))),
    ]
    for cls, call in cases:
        with pytest.raises(cls) as info:
            call()
        assert isinstance(info.value, YlmError) and isinstance(info.value, (ValueError, TypeError))
        assert str(info.value), cls
    # The messages name what is wrong.
    with pytest.raises(ArgumentError, match="face 0 refers to vertex 3"):
        prt.Mesh(v, [[0, 1, 3]])
    with pytest.raises(DirectionError, match="vertex 1"):
        prt.Mesh(np.where(v == 1, np.nan, v), f)
    with pytest.raises(ArgumentError, match="glossy"):
        prt.transfer(mesh, 2, mode="glossy")


def test_shade_keeps_dtype_and_layout(rng):
    T = rng.normal(size=(4, 5, 9)).astype(np.float32)
    L = rng.normal(size=(9, 3))
    out = prt.shade(T, L)
    assert out.shape == (4, 5, 3) and out.dtype == np.float32
    np.testing.assert_allclose(out, np.einsum("hwi,ic->hwc", T, L), rtol=1e-5, atol=1e-5)
    buf = np.empty((4, 5, 3), dtype=np.float32)
    assert prt.shade(T, L, out=buf) is buf
    np.testing.assert_array_equal(buf, out)
    assert prt.shade(T[0, 0].astype(np.float64), L[:, 0]).shape == ()


def test_coloured_albedo_follows_each_channels_series_inside_an_integrating_sphere():
    """With albedo (rho_r, rho_g, rho_b) each channel of the interreflected transfer follows
    its own geometric series, B_c = rho_c f (1 + a_c + ... + a_c^K), a_c = rho_c (1 - f): the
    channels are not multiples of one another (colour deepens with each bounce), and channel
    c is bit for bit the transfer baked with the scalar albedo rho_c."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    sphere.invert()
    keep = sphere.triangles_center[:, 2] < 0.5
    f = float(sphere.area_faces[~keep].sum() / sphere.area_faces.sum())
    mesh = prt.Mesh(sphere.vertices, sphere.faces[keep])
    rgb = np.array([0.9, 0.6, 0.3])
    nv = len(mesh.vertices)
    args = dict(mode="interreflected", bounces=3, n_samples=1024)
    T = prt.transfer(mesh, 1, albedo=rgb[None, :], **args)
    assert T.shape == (nv, 4, 3)
    for c, rho in enumerate(rgb):
        np.testing.assert_array_equal(T[:, :, c], prt.transfer(mesh, 1, albedo=float(rho), **args))
    np.testing.assert_array_equal(T, prt.transfer(mesh, 1, albedo=np.tile(rgb, (nv, 1)), **args))
    L = np.zeros((4, 3))
    L[0] = np.sqrt(4 * np.pi)  # constant unit white radiance
    probe = (mesh.vertices[:, 2] < -0.3) & (np.linalg.norm(mesh.normals, axis=1) > 0)
    B = prt.shade(T, L)[probe].mean(axis=0)
    a = rgb * (1 - f)
    np.testing.assert_allclose(B, rgb * f * (1 - a**4) / (1 - a), rtol=TOL_FURNACE)
    # the colour deepens: blue / red falls below its albedo ratio
    assert B[2] / B[0] < 0.97 * rgb[2] / rgb[0]
    # a grey light on one channel is the same as shading channel by channel
    np.testing.assert_allclose(prt.shade(T, L, per_channel=True), np.einsum("pic,ic->pc", T, L), rtol=1e-13, atol=1e-15)


def test_coloured_shade_shapes_and_bad_colour_albedos(rng):
    n, c = 4, 4
    T = rng.normal(size=(6, n, c))  # (V, n, C) with C == n: both readings fit
    L = rng.normal(size=(n, c))
    with pytest.raises(ArgumentError, match="per_channel"):
        prt.shade(T, L)
    np.testing.assert_allclose(prt.shade(T, L, per_channel=True), np.einsum("pic,ic->pc", T, L), rtol=1e-13)
    np.testing.assert_allclose(prt.shade(T, L, per_channel=False), np.einsum("pqi,ic->pqc", T, L), rtol=1e-13)
    img = rng.normal(size=(3, 5, 9, 3)).astype(np.float32)  # (H, W, n, C)
    out = prt.shade(img, rng.normal(size=(9, 3)))
    assert out.shape == (3, 5, 3) and out.dtype == np.float32
    with pytest.raises(ShapeError):
        prt.shade(img, rng.normal(size=(9, 2)), per_channel=True)
    mesh = prt.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    for bad in (np.ones((3, 5)), np.ones((2, 3)), np.ones((3, 0)), np.ones((3, 3, 1))):
        with pytest.raises(ShapeError, match="albedo"):
            prt.transfer(mesh, 1, albedo=bad)
    with pytest.raises(ArgumentError, match="albedo"):
        prt.transfer(mesh, 1, albedo=np.array([[0.5, -1.0, 0.5]]))


# --- mesh colours: files written by trimesh, read by ylm -------------------------------------


def _srgb_decode(v):
    """IEC 61966-2-1 sRGB decoding, written out here."""
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _coloured_icosphere():
    s = trimesh.creation.icosphere(subdivisions=1)
    rgba = np.random.default_rng(7).integers(0, 256, size=(len(s.vertices), 4), dtype=np.uint8)
    s.visual.vertex_colors = rgba
    return s, rgba


@pytest.mark.parametrize("ext", ["ply", "glb", "obj"])
def test_vertex_colours_written_by_trimesh_are_read_in_each_formats_encoding(tmp_path, ext):
    s, rgba = _coloured_icosphere()
    path = tmp_path / f"sphere.{ext}"
    s.export(path)
    mesh = prt.load_mesh(path)
    # Match vertices by position (readers may order or split them differently).
    got = {tuple(np.round(v, 5)): c for v, c in zip(mesh.vertices, mesh.colours)}
    assert len(got) == len(s.vertices)
    for v, k in zip(s.vertices, rgba[:, :3]):
        c = got[tuple(np.round(v, 5))]
        if ext == "glb":
            want = k / 255.0  # glTF COLOR_0 is linear
        else:
            want = _srgb_decode(k / 255.0)  # PLY and OBJ vertex colours are display (sRGB) colours
        # OBJ writes the colour as a decimal fraction of 255 (trimesh: 8 digits): ~1e-8.
        np.testing.assert_allclose(c, want, rtol=0, atol=1e-7 if ext == "obj" else 1e-15)
    # The encoding overridden: "linear" takes the values as written, "srgb" decodes them.
    lin = prt.load_mesh(path, colours="linear")
    srgb = prt.load_mesh(path, colours="srgb")
    raw = {tuple(np.round(v, 5)): (a, b) for v, a, b in zip(lin.vertices, lin.colours, srgb.colours)}
    for v, k in zip(s.vertices, rgba[:, :3]):
        a, b = raw[tuple(np.round(v, 5))]
        np.testing.assert_allclose(a, k / 255.0, rtol=0, atol=1e-7 if ext == "obj" else 1e-15)
        np.testing.assert_allclose(b, _srgb_decode(k / 255.0), rtol=0, atol=1e-7 if ext == "obj" else 1e-15)
    with pytest.raises(ArgumentError, match="colours"):
        prt.load_mesh(path, colours="gamma")


def test_albedo_mesh_bakes_the_colours_and_refuses_a_mesh_without(tmp_path):
    s, rgba = _coloured_icosphere()
    path = tmp_path / "sphere.ply"
    s.export(path)
    mesh = prt.load_mesh(path)
    assert "colours" in repr(mesh)
    a = prt.transfer(mesh, 2, albedo="mesh", mode="shadowed", n_samples=64)
    b = prt.transfer(mesh, 2, albedo=mesh.colours, mode="shadowed", n_samples=64)
    assert a.shape == (mesh.n_vertices, 9, 3)
    np.testing.assert_array_equal(a, b)
    plain = prt.Mesh(mesh.vertices, mesh.faces)
    assert plain.colours is None
    with pytest.raises(ArgumentError, match="no colours"):
        prt.transfer(plain, 2, albedo="mesh")
    with pytest.raises(ArgumentError, match="'mesh'"):
        prt.transfer(plain, 2, albedo="grey")
    own = prt.Mesh(mesh.vertices, mesh.faces, colours=mesh.colours)
    np.testing.assert_array_equal(prt.transfer(own, 2, albedo="mesh", mode="shadowed", n_samples=64), a)
    bad = mesh.colours.copy()
    bad[5, 1] = -0.5
    with pytest.raises(ArgumentError, match="vertex 5"):
        prt.Mesh(mesh.vertices, mesh.faces, colours=bad)
    with pytest.raises(ShapeError):
        prt.Mesh(mesh.vertices, mesh.faces, colours=bad[:-1])


# --- Glossy transfer ---------------------------------------------------------------------

#: Glossy matrices rebuilt in numpy from the same visibility and ylm's SH values: the same
#: sums in another order (n² entries of ~N/2 products of O(1) values).
TOL_GLOSSY_SUM = 1e-12
#: The glossy view integral by brute force on a fine Gauss–Legendre grid: the Phong lobe
#: max(cos, 0)^3 has a kink (third-derivative jump) at its horizon, so a 200-ring rule
#: leaves ~1e-7 of an O(1) radiance; margin 100x.
TOL_LOBE_QUADRATURE = 1e-5


def test_glossy_shadowed_is_the_visible_outer_product_and_its_visibility_is_embrees():
    """M^S = (4π/N) Σ_s V H' y(ω_s) y(ω_s)ᵀ, rebuilt from ylm's single-ray Bvh on the bake's
    own Fibonacci rays; that visibility against Embree's on the same rays."""
    ray_pyembree = pytest.importorskip("trimesh.ray.ray_pyembree")
    pytest.importorskip("embreex")
    tm = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=24, minor_sections=12)
    mesh = prt.Mesh(tm.vertices, tm.faces)
    l_max, n_samples = 3, 256
    M = prt.glossy_transfer(mesh, l_max, mode="shadowed", n_samples=n_samples)
    nv, n = mesh.n_vertices, (l_max + 1) ** 2
    assert M.shape == (nv, n, n)
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    dirs = ylm.grid.fibonacci(n_samples).dirs
    Y = ylm.sh.eval(dirs, l_max)
    eps = 1e-4 * np.linalg.norm(mesh.vertices.max(0) - mesh.vertices.min(0))
    normals = mesh.normals / np.linalg.norm(mesh.normals, axis=1, keepdims=True)
    bvh = prt.Bvh(mesh.vertices, mesh.faces)
    emb = ray_pyembree.RayMeshIntersector(tm)
    disagree = total = 0
    for v in range(0, nv, 7):
        up = dirs @ normals[v] > 0
        o = np.broadcast_to(mesh.vertices[v] + eps * normals[v], (int(up.sum()), 3))
        ours = ~bvh.occluded(o, dirs[up])
        theirs = ~emb.intersects_any(o, dirs[up])
        disagree += int((ours != theirs).sum())
        total += len(ours)
        Yv = Y[up][ours]
        np.testing.assert_allclose(M[v], 4 * np.pi / n_samples * Yv.T @ Yv, rtol=0, atol=TOL_GLOSSY_SUM)
    assert disagree <= max(1, FRAC_GRAZING * total), f"{disagree} of {total} rays disagree with Embree"
    # M_00 = (4π/N) · (visible rays) · y_00² is the fraction of the N rays that see the sky:
    # about 1/2 (the Fibonacci points above a tangent plane, ±3 %) where the torus does not
    # shadow itself, much less on its inner ring
    m00 = M[:, 0, 0]
    assert 0.47 < m00.max() < 0.53 and m00.min() < 0.7 * m00.max(), (m00.min(), m00.max())


def test_glossy_view_transfer_is_the_phong_lobe_over_the_transferred_radiance(rng):
    """An unoccluded vertex under a random band-limited light, seen from a few eyes:
    g · L against the lobe integrated by brute force, ∫ L'(ω) (p+1)/(2π) max(ω·r, 0)^p dω
    with L' = M L on a fine Gauss–Legendre grid, and M L against the hemisphere-masked
    light projected on the same grid."""
    normal = np.array([0.3, -0.2, 0.93])
    normal /= np.linalg.norm(normal)
    t1 = np.cross(normal, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    mesh = prt.Mesh(np.array([[0.0, 0.0, 0.0], t1, t2]), np.array([[0, 1, 2]]))
    l_max, p = 4, 3.0
    n = (l_max + 1) ** 2
    M = prt.glossy_transfer(mesh, l_max)
    L = rng.normal(size=n)
    grid = ylm.grid.gauss_legendre(199)
    th, ph = np.meshgrid(grid.theta, grid.phi, indexing="ij")
    w = np.repeat(grid.weights, grid.phi.size)
    xyz = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1).reshape(-1, 3)
    Y = ylm.sh.eval(xyz, 2 * l_max + 2)[:, :n]
    # M L: the light masked to the upper hemisphere, projected (exact to quadrature: a step
    # at the horizon, so only to ~1e-4 on this grid; checked loosely, the shading tightly)
    masked = (Y @ L) * (xyz @ normal > 0)
    np.testing.assert_allclose(M[0] @ L, Y.T @ (w * masked), atol=2e-3)
    Lp = Y @ (M[0] @ L)  # L'(ω), band-limited
    for eye in ([0.0, 0.0, 4.0], [3.0, -1.0, 0.7], [-1.0, 2.0, 2.0]):
        g = prt.glossy_view_transfer(M, mesh, eye, shininess=p)
        assert g.shape == (3, n)
        e = np.asarray(eye) / np.linalg.norm(eye)
        r = 2 * (normal @ e) * normal - e
        lobe = (p + 1) / (2 * np.pi) * np.maximum(xyz @ r, 0.0) ** p
        want = np.sum(w * Lp * lobe)
        assert abs(g[0] @ L - want) < TOL_LOBE_QUADRATURE, (eye, g[0] @ L, want)
    # an explicit lobe is the same as the Phong one
    from ylm import kernels
    np.testing.assert_array_equal(prt.glossy_view_transfer(M, mesh, [0, 0, 4], lobe=kernels.phong(p, l_max).a_hat),
                                  prt.glossy_view_transfer(M, mesh, [0, 0, 4], shininess=p))


def test_glossy_interreflected_and_bad_input(rng):
    tm = trimesh.creation.box(extents=(2.0, 2.0, 0.2))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    ball.apply_translation((0.0, 0.0, 0.8))
    both = trimesh.util.concatenate([tm, ball])
    mesh = prt.Mesh(both.vertices, both.faces)
    rgb = np.tile([0.9, 0.3, 0.1], (mesh.n_vertices, 1))
    Ms = prt.glossy_transfer(mesh, 2, mode="shadowed", n_samples=128, albedo=rgb)
    Mi = prt.glossy_transfer(mesh, 2, mode="interreflected", bounces=2, n_samples=128, albedo=rgb, threads=1)
    assert Mi.shape == (mesh.n_vertices, 9, 9, 3)
    np.testing.assert_array_equal(Mi, prt.glossy_transfer(mesh, 2, mode="interreflected", bounces=2, n_samples=128, albedo=rgb, threads=2))
    # the shadowed part repeats in every channel; the gathered light is ordered like the albedo
    np.testing.assert_array_equal(Ms[..., 0], Ms[..., 2])
    gathered = (Mi - Ms)[:, 0, 0, :]
    assert (gathered[:, 0] >= gathered[:, 1]).all() and (gathered[:, 1] >= gathered[:, 2]).all()
    assert gathered[:, 0].max() > 0.01
    with pytest.raises(ShapeError, match="glossy"):
        prt.glossy_view_transfer(Mi[:, :4], mesh, [0, 0, 3])
    with pytest.raises(ShapeError, match="glossy"):
        prt.glossy_view_transfer(Mi[:5], mesh, [0, 0, 3])
    with pytest.raises(ArgumentError, match="eye"):
        prt.glossy_view_transfer(Mi, mesh, [0, np.nan, 3])
    with pytest.raises(ArgumentError, match="shininess"):
        prt.glossy_view_transfer(Mi, mesh, [0, 0, 3], shininess=-2)
    with pytest.raises(ShapeError, match="lobe"):
        prt.glossy_view_transfer(Mi, mesh, [0, 0, 3], lobe=[1.0, 0.5])
    with pytest.raises(ArgumentError, match="mode"):
        prt.glossy_transfer(mesh, 2, mode="glossy")


# --- Texture coordinates and per-texel transfer --------------------------------------------


@pytest.mark.parametrize("ext", ["obj", "glb"])
def test_texture_coordinates_written_by_trimesh_are_read_per_corner(tmp_path, ext):
    """trimesh (an independent writer) exports a UV sphere with its own (u, v), v up; OBJ
    writes ``vt`` as decimals, glTF ``TEXCOORD_0`` as float32 with v flipped, which
    load_mesh flips back. Each face corner's (u, v) must be the one trimesh gave that
    vertex (matched by position: readers may renumber vertices)."""
    s = trimesh.creation.uv_sphere(radius=1.0, count=[8, 12])
    rng = np.random.default_rng(5)
    uv = rng.uniform(0.0, 1.0, (len(s.vertices), 2))
    s.visual = trimesh.visual.TextureVisuals(uv=uv)
    path = tmp_path / f"sphere.{ext}"
    s.export(path)
    mesh = prt.load_mesh(path)
    assert mesh.uvs is not None and mesh.uv_faces.shape == mesh.faces.shape
    want = {tuple(np.round(v, 5)): t for v, t in zip(s.vertices, uv)}
    tol = 1e-7 if ext == "glb" else 1e-6  # float32 storage; OBJ decimals (trimesh: 6+ digits)
    for f, uf in zip(mesh.faces, mesh.uv_faces):
        for v, t in zip(f, uf):
            np.testing.assert_allclose(mesh.uvs[t], want[tuple(np.round(mesh.vertices[v], 5))], rtol=0, atol=tol)


def _uv_plane(k: int, half: float):
    """The square [-half, half]^2 in z = 0 as k x k quads facing +z, with (u, v) = the
    position mapped onto [0, 1]^2 (one coordinate per vertex)."""
    g = np.linspace(-half, half, k + 1)
    x, y = np.meshgrid(g, g, indexing="xy")
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    idx = np.arange(x.size).reshape(x.shape)
    q = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
    f = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    return v, f, (v[:, :2] + half) / (2 * half)


def test_texel_transfer_of_a_plane_under_a_sphere_matches_the_cap_and_the_closed_form():
    """Texels of a plane under a sphere (the scene of test_plane_under_a_sphere_matches_the_cap):
    the texel over the origin of a 65 x 65 atlas sees the sky but the cap, T_l0 =
    2 rho K_l int_0^cos(alpha) t P_l(t) dt; unshadowed, every texel is the closed form
    rho/pi a_l y_lm(+z); the coverage of a square chart is all inside."""
    r, h, rho = 1.0, 2.0, 0.7
    pv, pf, puv = _uv_plane(4, 20.0)
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=r)
    verts = np.concatenate([pv, sphere.vertices + [0.0, 0.0, h]])
    faces = np.concatenate([pf, sphere.faces + len(pv)])
    uvs = np.concatenate([puv, np.full((len(sphere.vertices), 2), 2.0)])  # the sphere: no UV area
    mesh = prt.Mesh(verts, faces, uvs=uvs)
    tt = prt.texel_transfer(mesh, 2, 65, mode="shadowed", n_samples=4096, albedo=rho)
    assert tt.transfer.shape == (65, 65, 9) and tt.coverage.shape == (65, 65)
    assert (tt.coverage == 2).all() and tt.overlapping == 0 and tt.degenerate_uv == len(sphere.faces)
    c = math.sqrt(1 - (r / h) ** 2)
    ints = [c**2 / 2, c**3 / 3, (3 * c**4 / 4 - c**2 / 2) / 2]
    want = np.zeros(9)
    for l in range(3):
        want[l * (l + 1)] = 2 * rho * math.sqrt((2 * l + 1) / (4 * math.pi)) * ints[l]
    np.testing.assert_allclose(tt.transfer[32, 32], want, rtol=0, atol=TOL_CAP * rho)
    # far from the sphere the texels see (almost) the whole sky: T_00 -> rho / sqrt(4 pi)
    assert tt.transfer[0, 0, 0] > 0.99 * rho / math.sqrt(4 * math.pi)
    un = prt.texel_transfer(mesh, 2, (16, 8), mode="unshadowed", albedo=rho)
    closed = np.array([rho / math.pi * clamped_cosine_a_hat(l) * math.sqrt((2 * l + 1) / (4 * math.pi)) if m == 0 else 0.0
                       for l in range(3) for m in range(-l, l + 1)])
    assert un.transfer.shape == (8, 16, 9)
    np.testing.assert_allclose(un.transfer.reshape(-1, 9), np.broadcast_to(closed, (128, 9)), rtol=0, atol=TOL_CLOSED)


def test_texel_transfer_colour_channels_gutter_and_bad_input():
    """A coloured albedo gives (H, W, n, C), each channel the scalar bake of its albedo; a
    chart on the left half of the atlas leaves a gutter column (coverage 1) and empty
    texels (coverage 0, zeros); bad input raises typed errors."""
    pv, pf, puv = _uv_plane(2, 1.0)
    mesh = prt.Mesh(pv, pf, uvs=puv * [0.5, 1.0])
    rgb = np.array([[0.9, 0.5, 0.2]])
    col = prt.texel_transfer(mesh, 1, (8, 4), padding=1, mode="shadowed", n_samples=64, albedo=rgb)
    assert col.transfer.shape == (4, 8, 4, 3)
    for ch in range(3):
        one = prt.texel_transfer(mesh, 1, (8, 4), padding=1, mode="shadowed", n_samples=64, albedo=float(rgb[0, ch]))
        np.testing.assert_array_equal(col.transfer[..., ch], one.transfer)
    np.testing.assert_array_equal(col.coverage, np.tile([2, 2, 2, 2, 1, 0, 0, 0], (4, 1)))
    assert (col.transfer[:, 5:] == 0).all() and (col.transfer[:, :5, 0] > 0).all()
    with pytest.raises(ArgumentError, match="texture coordinates"):
        prt.texel_transfer(prt.Mesh(pv, pf), 1, 8)
    with pytest.raises(ArgumentError, match="size"):
        prt.texel_transfer(mesh, 1, (0, 8))
    with pytest.raises(ArgumentError, match="padding"):
        prt.texel_transfer(mesh, 1, 8, padding=65)
    with pytest.raises(ShapeError, match="uvs"):
        prt.Mesh(pv, pf, uvs=puv[:-1])
    with pytest.raises(ArgumentError, match="uv_faces"):
        prt.Mesh(pv, pf, uvs=puv, uv_faces=pf + 100)
    with pytest.raises(ArgumentError, match="finite"):
        prt.Mesh(pv, pf, uvs=np.full_like(puv, np.nan))
