"""Embree's any-hit and closest-hit throughput on the rays that ``examples/bench_bvh.rs`` wrote.

    cargo run --release -p ylm-render --example bench_bvh -- MESH rays.f64
    python bench/bench_bvh_embree.py MESH rays.f64

Rays are converted to float32 outside the timing, in trimesh's frame (origin shifted and
scaled as ``ray_pyembree`` does), and run through embreex's ``rtcOccluded1`` /
``rtcIntersect1`` loop on one thread; median of 5. The counts of occluded rays are printed
so they can be compared with the Rust example's.
"""
import sys
import time

import numpy as np
import trimesh
from trimesh.ray import ray_pyembree


def main():
    mesh_path, rays_path = sys.argv[1], sys.argv[2]
    tm = trimesh.load(mesh_path, force="mesh", process=False)
    rays = np.fromfile(rays_path, dtype="<f8").reshape(-1, 6)
    emb = ray_pyembree.RayMeshIntersector(tm)
    wrap = emb._scene
    o32 = np.ascontiguousarray(((rays[:, :3] - wrap.origin) * wrap.scale).astype(np.float32))
    d32 = np.ascontiguousarray(rays[:, 3:].astype(np.float32))
    for query in ("OCCLUDED", "INTERSECT"):
        times = []
        for _ in range(5):
            t = time.perf_counter()
            res = wrap.scene.run(o32, d32, query=query)
            times.append(time.perf_counter() - t)
        n = int((np.asarray(res) != -1).sum())  # -1: no hit (both queries)
        print(f"embree {query.lower():9s}: {len(rays) / np.median(times) / 1e6:.3f} Mrays/s ({n} hit)")


if __name__ == "__main__":
    main()
