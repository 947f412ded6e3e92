"""Shadowed-visibility throughput: ylm's BVH (``ylm.prt.Bvh.occluded``) against Intel Embree
(embreex, through trimesh's ``ray_pyembree``), the same rays, plus per-pixel SH shading.

    .venv/bin/python bench/bench_prt.py [--mesh PATH] [--rays 64] [--repeats 3]

The rays are those of a shadowed PRT bake: from every vertex, ``--rays`` Fibonacci
directions on the hemisphere around its normal, starting 1e-4 × the bounding-box diagonal
above the vertex. The default mesh is procedural (about 35k vertices: spheres, tori, a
ground grid and a triangle soup, so that many rays are occluded); ``--mesh`` reads any file
``ylm.prt.load_mesh`` reads (e.g. a bunny from the shared data).

Timed (median of ``--repeats`` runs, after one warm-up):

- ``ylm occluded``: ``Bvh.occluded`` through the Python API (validation included), float64,
  1 thread and all threads;
- ``embree intersects_any``: trimesh's public call (casts to float32, unitizes, and runs
  Embree's closest-hit query ``rtcIntersect1`` ray by ray, one thread);
- ``embree OCCLUDED``: embreex's any-hit query (``rtcOccluded1``) on float32 rays
  prepared outside the timing, one thread (embreex has no multithreaded entry point).

Bake (``--bake-rays N``, default 1024; 0 skips it): the issue's benchmark, a shadowed bake
at l_max 4 with N Fibonacci directions per vertex (``ylm.prt.transfer(mode="shadowed")``, one
thread, wall time of the whole call: the packets of shadow rays and the sums), against
Embree's ``rtcOccluded1`` on exactly the rays the bake casts (the directions above each
vertex's tangent plane, from the same offset origins), float32 prepared outside the
timing; the two are timed in turn (:func:`_common.interleaved_ms`), and the ratio is ylm's
rays per second over Embree's. The occluded counts are printed to show that they agree.

Shading: exit radiance of a 1920×1080 image of n = 25 float32 transfer vectors under a
(25, 3) RGB light: ``ylm.prt.shade`` (a reshape to one (P, 25) @ (25, 3) BLAS call) against
numpy's stacked ``T @ L`` and ``np.einsum``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import ylm
from _common import interleaved_ms, median_seconds as median_s
from ylm import prt

try:
    import trimesh
    from trimesh.ray import ray_pyembree
except ImportError:  # pragma: no cover
    trimesh = None
    ray_pyembree = None


def procedural_mesh():
    """About 35k vertices with plenty of mutual occlusion (needs trimesh)."""
    parts = []
    for k, (x, y) in enumerate([(-2.5, -2.5), (2.5, -2.5), (-2.5, 2.5), (2.5, 2.5)]):
        s = trimesh.creation.icosphere(subdivisions=4, radius=1.0 + 0.2 * k)
        s.apply_translation((x, y, 1.2))
        parts.append(s)
    for k in range(2):
        t = trimesh.creation.torus(major_radius=1.6, minor_radius=0.45, major_sections=128, minor_sections=48)
        t.apply_translation((0.0, 0.0, 0.6 + 1.4 * k))
        parts.append(t)
    g = np.linspace(-6.0, 6.0, 60)
    x, y = np.meshgrid(g, g, indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    i = np.arange(x.size).reshape(x.shape)
    q = np.stack([i[:-1, :-1], i[1:, :-1], i[1:, 1:], i[:-1, 1:]], axis=-1).reshape(-1, 4)
    parts.append(trimesh.Trimesh(v, np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]), process=False))
    rng = np.random.default_rng(7)
    n = 2000
    c = rng.uniform((-5, -5, 0.2), (5, 5, 3.5), size=(n, 1, 3))
    soup = (c + 0.12 * rng.normal(size=(n, 3, 3))).reshape(-1, 3)
    parts.append(trimesh.Trimesh(soup, np.arange(3 * n).reshape(n, 3), process=False))
    m = trimesh.util.concatenate(parts)
    return prt.Mesh(m.vertices, m.faces)


def hemisphere_rays(mesh, per_vertex):
    """Origins (V*K, 3) and directions (V*K, 3): K Fibonacci directions about each normal."""
    dirs = ylm.grid.fibonacci(2 * per_vertex).dirs
    up = dirs[dirs[:, 2] > 0][:per_vertex]  # the upper half: a hemisphere about +z
    n = mesh.normals
    keep = np.linalg.norm(n, axis=1) > 0
    n, p = n[keep], mesh.vertices[keep]
    # An orthonormal frame (t, b, n) per vertex (Duff et al. 2017, branchless).
    s = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (s + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.column_stack([1 + s * n[:, 0] ** 2 * a, s * b, -s * n[:, 0]])
    bb = np.column_stack([b, s + n[:, 1] ** 2 * a, -n[:, 1]])
    d = up[None, :, 0, None] * t[:, None] + up[None, :, 1, None] * bb[:, None] + up[None, :, 2, None] * n[:, None]
    eps = 1e-4 * np.linalg.norm(np.ptp(mesh.vertices, axis=0))
    o = np.repeat(p + eps * n, len(up), axis=0)
    return np.ascontiguousarray(o), np.ascontiguousarray(d.reshape(-1, 3))


def visibility(mesh, per_vertex, repeats):
    o, d = hemisphere_rays(mesh, per_vertex)
    r = len(o)
    rows = []
    t0 = time.perf_counter()
    bvh = prt.Bvh(mesh.vertices, mesh.faces)
    build = time.perf_counter() - t0
    ref = bvh.occluded(o, d)
    for label, threads in (("ylm Bvh.occluded, 1 thread", 1), (f"ylm Bvh.occluded, {os.cpu_count()} threads", None)):
        rows.append((label, r / median_s(lambda: bvh.occluded(o, d, threads=threads), repeats)))
    agree = None
    if ray_pyembree is not None:
        tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        t0 = time.perf_counter()
        emb = ray_pyembree.RayMeshIntersector(tm)
        emb._scene  # build (cached property)
        build_emb = time.perf_counter() - t0
        theirs = emb.intersects_any(o, d)
        agree = float((theirs == ref).mean())
        rows.append(("embree intersects_any (trimesh, closest hit), 1 thread",
                     r / median_s(lambda: emb.intersects_any(o, d), repeats)))
        wrap = emb._scene
        o32 = ((o - wrap.origin) * wrap.scale).astype(np.float32)
        d32 = d.astype(np.float32)
        rows.append(("embree OCCLUDED (embreex, float32 prepared), 1 thread",
                     r / median_s(lambda: wrap.scene.run(o32, d32, query="OCCLUDED"), repeats)))
    else:
        build_emb = float("nan")
    return r, float(ref.mean()), agree, build, build_emb, rows


def bake_rays(mesh, n_samples):
    """The shadow rays of a shadowed bake with ``n_samples`` directions per vertex, as
    ``TransferPlan`` casts them: origins (R, 3) and directions (R, 3), vertex by vertex, the
    Fibonacci directions above the tangent plane (n · ω > 0) in sample order, from
    x + ε n with ε = 1e-4 × the bounding-box diagonal; vertices with a zero normal cast
    none."""
    w = ylm.grid.fibonacci(n_samples).dirs
    n = mesh.normals
    keep = np.einsum("ij,ij->i", n, n) > 0
    n, p = n[keep], mesh.vertices[keep]
    eps = 1e-4 * np.linalg.norm(np.ptp(mesh.vertices, axis=0))
    above = n @ w.T > 0  # (V, N)
    vi, si = np.nonzero(above)  # row-major: vertex by vertex, samples in order
    o = p[vi] + eps * n[vi]
    return np.ascontiguousarray(o), np.ascontiguousarray(w[si])


def bake(mesh, n_samples, repeats):
    """The bake's wall time and rays/s against Embree's on the same rays (see the module
    docs); returns printable rows."""
    o, d = bake_rays(mesh, n_samples)
    r = len(o)
    bvh = prt.Bvh(mesh.vertices, mesh.faces)
    ours = int(bvh.occluded(o, d).sum())
    fns = {"ylm": lambda: prt.transfer(mesh, 4, mode="shadowed", n_samples=n_samples, threads=1)}
    theirs = None
    if ray_pyembree is not None:
        tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        wrap = ray_pyembree.RayMeshIntersector(tm)._scene
        o32 = ((o - wrap.origin) * wrap.scale).astype(np.float32)
        d32 = d.astype(np.float32)
        theirs = int((np.asarray(wrap.scene.run(o32, d32, query="OCCLUDED")) != -1).sum())
        fns["embree"] = lambda: wrap.scene.run(o32, d32, query="OCCLUDED")
    ms = interleaved_ms(fns, repeats)
    lines = [f"Bake: shadowed, l_max 4, {n_samples} directions per vertex: {r} shadow rays; "
             f"occluded: ylm {ours}, Embree {theirs}", "",
             "| 1 thread | wall time (s) | Mrays/s | ylm / Embree (rays/s) |", "|---|---:|---:|---:|"]
    rate = {k: r / (v / 1e3) for k, v in ms.items()}
    ratio = {"ylm": f"{rate['ylm'] / rate['embree']:.2f}" if "embree" in ms else "—", "embree": ""}
    for k, label in (("ylm", "ylm.prt.transfer(mode='shadowed'), the whole bake"),
                     ("embree", "embree OCCLUDED (rtcOccluded1, float32 prepared), the rays alone")):
        if k in ms:
            lines.append(f"| {label} | {ms[k] / 1e3:.2f} | {rate[k] / 1e6:.2f} | {ratio[k]} |")
    return lines


def shading(repeats):
    rng = np.random.default_rng(3)
    T = rng.standard_normal((1080, 1920, 25), dtype=np.float32)
    L = rng.standard_normal((25, 3))
    L32 = L.astype(np.float32)
    out = np.empty((1080, 1920, 3), dtype=np.float32)
    px = 1080 * 1920
    return [
        ("ylm.prt.shade(T, L)", px / median_s(lambda: prt.shade(T, L), repeats)),
        ("ylm.prt.shade(T, L, out=)", px / median_s(lambda: prt.shade(T, L, out=out), repeats)),
        ("numpy T @ L (stacked matmul)", px / median_s(lambda: T @ L32, repeats)),
        ("numpy einsum('hwi,ic->hwc')", px / median_s(lambda: np.einsum("hwi,ic->hwc", T, L32), repeats)),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", help="mesh file (OBJ/PLY/STL/glTF); default: procedural, ~35k vertices")
    ap.add_argument("--rays", type=int, default=64, help="hemisphere rays per vertex (default 64)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per row (median; default 3)")
    ap.add_argument("--no-shading", action="store_true", help="skip the shading table")
    ap.add_argument("--bake-rays", type=int, default=1024,
                    help="directions per vertex of the timed shadowed bake (default 1024; 0 skips it)")
    a = ap.parse_args()
    if a.mesh:
        mesh, name = prt.load_mesh(a.mesh), os.path.basename(a.mesh)
    else:
        if trimesh is None:
            raise SystemExit("the procedural mesh needs trimesh (pip install -r bench/requirements.txt)")
        mesh, name = procedural_mesh(), "procedural"
    r, frac, agree, build, build_emb, rows = visibility(mesh, a.rays, a.repeats)
    print(f"Mesh {name}: V = {mesh.n_vertices}, F = {mesh.n_faces}; {r} rays ({a.rays} per vertex), "
          f"{100 * frac:.1f}% occluded; BVH build ylm {1e3 * build:.0f} ms, embree {1e3 * build_emb:.0f} ms")
    if agree is not None:
        print(f"ylm and Embree agree on {100 * agree:.4f}% of the rays")
    print()
    base = rows[0][1]
    print("| visibility (any hit) | Mrays/s | vs ylm 1 thread |")
    print("|---|---:|---:|")
    for label, rate in rows:
        print(f"| {label} | {rate / 1e6:.2f} | {rate / base:.2f}× |")
    if a.bake_rays > 0:
        print()
        print("\n".join(bake(mesh, a.bake_rays, a.repeats)))
    if not a.no_shading:
        print()
        srows = shading(a.repeats)
        print("| shading 1920×1080, n = 25 float32, RGB | Mpixel/s | ms / frame |")
        print("|---|---:|---:|")
        for label, rate in srows:
            print(f"| {label} | {rate / 1e6:.1f} | {1e3 * 1080 * 1920 / rate:.1f} |")


if __name__ == "__main__":
    main()
