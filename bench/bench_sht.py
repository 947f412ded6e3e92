"""Spherical harmonic transforms: ylm side by side with ducc0.sht (and SHTns when it is
installed), in one process, on the same grids and data. Prints a markdown table of median
milliseconds and the ratio ylm / fastest peer (lower is better for ylm). SHTns is built with `pip install
shtns` after `apt-get install libfftw3-dev`; its polar optimisation threshold is its
default 1e-10 (it skips terms below that, as ylm skips m > L sin θ + max(100, L/100)).

    .venv/bin/python bench/bench_sht.py [--lmax 64,256,512,1024,2048] [--repeats 5] [--threads 1,all]

Grids: Gauss–Legendre (l_max+1 rings × 2·l_max+2) and Driscoll–Healy equiangular
(2·l_max+2 rings × 2·l_max+2). One real channel. ylm's plan is built once outside the
timing (as SHTns' is); ducc0 has no plan object, so its calls include its own setup.
The libraries are timed in turn, one call (or, below l_max 512, a few) of each per round,
so that a drift in the machine's speed moves them all alike (``_common.interleaved_ms``).
"""

import argparse
import os

import numpy as np
from threadpoolctl import threadpool_limits

import ylm
from _common import interleaved_ms

try:
    import ducc0
except ImportError:  # pragma: no cover
    ducc0 = None
try:
    import shtns
except ImportError:  # pragma: no cover
    shtns = None


def real_to_complex(c, l_max):
    """ylm real coefficients → healpy-ordered complex a_lm (vectorised)."""
    ls, ms = [], []
    for m in range(l_max + 1):
        for l in range(m, l_max + 1):
            ls.append(l)
            ms.append(m)
    ls, ms = np.array(ls), np.array(ms)
    re = c[ls * (ls + 1) + ms]
    im = np.where(ms > 0, c[ls * (ls + 1) - ms], 0.0)
    return np.where(ms == 0, re, (re - 1j * im) / np.sqrt(2)).astype(np.complex128)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lmax", default="64,256,512,1024,2048")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", default="1,all")
    args = ap.parse_args()
    ncpu = os.cpu_count() or 1
    print(f"ylm {ylm.__version__}, ducc0 {getattr(ducc0, '__version__', 'absent')}, shtns {'present' if shtns else 'absent'}; {ncpu} cores\n")
    print("| grid | threads | l_max | ylm analysis | ducc0 analysis | ylm synthesis | ducc0 synthesis | SHTns ana/syn | ratio ana | ratio syn |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for th in args.threads.split(","):
        nt = ncpu if th == "all" else int(th)
        for L in [int(v) for v in args.lmax.split(",")]:
            rng = np.random.default_rng(L)
            c = rng.standard_normal((L + 1) ** 2)
            for gname, grid, dgeom in (
                ("GL", ylm.grid.gauss_legendre(L), "GL"),
                ("DH", ylm.grid.equiangular(2 * L + 2, 2 * L + 2, "dh"), "DH"),
            ):
                reps = args.repeats if L <= 1024 else max(2, args.repeats // 2)
                inner = max(1, 64 // max(1, (L // 64) ** 2)) if L < 512 else 1
                plan = ylm.ShtPlan(grid, L)
                f = plan.synthesis(c, threads=nt)
                fns = {"ys": lambda: plan.synthesis(c, threads=nt), "ya": lambda: plan.analysis(f, threads=nt)}
                if ducc0 is not None:
                    alm = real_to_complex(c, L)[None, :]
                    nth, nph = grid.shape
                    fns["ds"] = lambda: ducc0.sht.synthesis_2d(alm=alm, lmax=L, spin=0, geometry=dgeom, ntheta=nth, nphi=nph, nthreads=nt)
                    fns["da"] = lambda: ducc0.sht.analysis_2d(map=f[None], lmax=L, spin=0, geometry=dgeom, nthreads=nt)
                # SHTns takes its OpenMP thread count when the grid is set
                with threadpool_limits(limits=nt, user_api="openmp"):
                    if shtns is not None and gname == "GL":
                        sht = shtns.sht(L, L, 1, shtns.sht_orthonormal | shtns.SHT_NO_CS_PHASE)
                        sht.set_grid(L + 1, 2 * L + 2, shtns.sht_gauss | shtns.SHT_PHI_CONTIGUOUS, 1e-10)
                        ylm_c = sht.spec_array()
                        ylm_c[:] = rng.standard_normal(ylm_c.shape)
                        m = np.zeros((L + 1, 2 * L + 2))
                        fns["ss"] = lambda: sht.SH_to_spat(ylm_c, m)
                        fns["sa"] = lambda: sht.spat_to_SH(m, ylm_c)
                    t = interleaved_ms(fns, reps, inner)
                ys, ya = t["ys"], t["ya"]
                ds, da = t.get("ds", float("nan")), t.get("da", float("nan"))
                sh = "—"
                best_a, best_s = da, ds
                if "ss" in t:
                    sa, ss = t["sa"], t["ss"]
                    sh = f"{sa:.2f} / {ss:.2f}"
                    best_a, best_s = min(best_a, sa), min(best_s, ss)
                print(f"| {gname} | {th} | {L} | {ya:.2f} | {da:.2f} | {ys:.2f} | {ds:.2f} | {sh} | {ya / best_a:.2f} | {ys / best_s:.2f} |", flush=True)


if __name__ == "__main__":
    main()
