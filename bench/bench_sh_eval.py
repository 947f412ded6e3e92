"""Real SH evaluation: ylm side by side with sphericart, scipy and numpy, in one process,
on the same random directions. Prints a markdown table of median ns per point and the
ratio ylm / sphericart (lower is better for ylm).

    .venv/bin/python bench/bench_sh_eval.py [--n 1000000] [--repeats 5] [--lmax 2,4,8,16,32,64]

Threads: "1" runs ylm with threads=1 and sphericart under threadpoolctl's OpenMP limit 1;
"all" uses every core for both. The output of l_max = 64 at N = 1e6 would be 34 GB, so N is
capped per l_max to keep each output array under ~1.5 GB (the column "N" says which).
ylm writes into a preallocated array (out=), as the other libraries cannot; the column
"ylm alloc" is the same call allocating its result, for a like-for-like comparison.
"""

import argparse

import numpy as np
import sphericart
from threadpoolctl import threadpool_limits

import ylm
from _common import median_seconds as median_time


def numpy_baseline(xyz, l_max):
    """l_max <= 2 only: the closed-form polynomials in numpy, a memory-bound floor."""
    x, y, z = xyz.T
    out = np.empty((len(xyz), 9), xyz.dtype)
    c0, c1, c2 = 0.28209479177387814, 0.4886025119029199, 1.0925484305920792
    out[:, 0] = c0
    out[:, 1] = -c1 * y
    out[:, 2] = c1 * z
    out[:, 3] = -c1 * x
    out[:, 4] = c2 * x * y
    out[:, 5] = -c2 * y * z
    out[:, 6] = 0.31539156525252005 * (3 * z * z - 1)
    out[:, 7] = -c2 * x * z
    out[:, 8] = 0.5462742152960396 * (x * x - y * y)
    return out


def scipy_baseline(theta, phi, l_max):
    from scipy.special import sph_harm_y_all

    return sph_harm_y_all(l_max, l_max, theta, phi)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--lmax", default="2,4,8,16,32,64")
    ap.add_argument("--threads", default="1,all")
    ap.add_argument("--dtypes", default="float64,float32")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    base = rng.normal(size=(args.n, 3))
    rows = []
    print("| dtype | threads | l_max | N | grad | ylm ns/pt | ylm alloc ns/pt | sphericart ns/pt | ratio ylm/sphericart | scipy ns/pt | numpy ns/pt |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for dname in args.dtypes.split(","):
        dt = np.dtype(dname)
        for th in args.threads.split(","):
            nthreads = 1 if th == "1" else None
            omp = 1 if th == "1" else None
            for l_max in [int(v) for v in args.lmax.split(",")]:
                n_coef = (l_max + 1) ** 2
                for grad in (False, True):
                    per_pt = n_coef * dt.itemsize * (4 if grad else 1)
                    N = int(min(args.n, 1.5e9 // per_pt))
                    xyz = np.ascontiguousarray(base[:N].astype(dt))
                    sh = sphericart.SphericalHarmonics(l_max)
                    out = np.empty((N, n_coef), dt)
                    gout = np.empty((N, 3, n_coef), dt) if grad else None
                    o = (out, gout) if grad else out
                    t_y = median_time(lambda: ylm.sh.eval(xyz, l_max, grad=grad, out=o, threads=nthreads), args.repeats)
                    t_ya = median_time(lambda: ylm.sh.eval(xyz, l_max, grad=grad, threads=nthreads), args.repeats)
                    with threadpool_limits(limits=omp, user_api="openmp"):
                        f = (lambda: sh.compute_with_gradients(xyz)) if grad else (lambda: sh.compute(xyz))
                        t_s = median_time(f, args.repeats)
                    t_sc = t_np = None
                    if not grad and th == "1" and dt == np.float64 and l_max <= 16:
                        M = min(N, 20_000)
                        tt = np.arccos(xyz[:M, 2] / np.linalg.norm(xyz[:M], axis=1))
                        pp = np.arctan2(xyz[:M, 1], xyz[:M, 0])
                        t_sc = median_time(lambda: scipy_baseline(tt, pp, l_max), 3) * N / M
                    if not grad and l_max == 2 and th == "1":
                        unit = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
                        t_np = median_time(lambda: numpy_baseline(unit, 2), args.repeats)
                    ns = lambda t: "—" if t is None else f"{t / N * 1e9:.1f}"
                    print(f"| {dname} | {th} | {l_max} | {N} | {'yes' if grad else 'no'} | {ns(t_y)} | {ns(t_ya)} | {ns(t_s)} | {t_y / t_s:.2f} | {ns(t_sc)} | {ns(t_np)} |", flush=True)
                    del out, gout


if __name__ == "__main__":
    main()
