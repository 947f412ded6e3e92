"""Rotation of SH coefficients: ylm side by side with SHTns, ducc0 ``rotate_alm``, pyshtools
``SHRotateRealCoef`` and moble/spherical (those installed), in one process, one thread, one
real channel, the same random coefficients. Prints a markdown table of median µs per
rotation and the ratios ylm / SHTns.

    .venv/bin/python bench/bench_rotation.py [--lmax 2,8,32,128,512] [--repeats 21]

Timed, for ylm: ``build`` = ``Rotation.from_euler_zyz`` (the Wigner-d blocks), ``apply`` =
``rot.apply(c)`` on a plan built once, ``total`` = both (a fresh rotation every call), all
through the Python API. Peers: SHTns ``set_angles_ZYZ`` + ``apply_real`` (its Wigner d is
computed inside apply), ducc0 ``rotate_alm`` (no plan), pyshtools ``SHRotateRealCoef`` with
``djpi2`` precomputed outside the timing (as its docs prescribe), spherical
``Wigner.rotate`` with the Wigner object built outside the timing. Peers get their own native
layouts prepared outside the timing.

Also: the product projection (Gaunt) at l_max 2..8 against numpy ``einsum`` on a dense
tensor (``--products``).
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

import ylm
from _common import median_us
from bench_sht import real_to_complex as real_to_ducc  # ylm real → ducc0 / healpy a_lm

try:
    import ducc0
except ImportError:  # pragma: no cover
    ducc0 = None
try:
    import shtns
except ImportError:  # pragma: no cover
    shtns = None
try:
    from pyshtools.backends import shtools
except ImportError:  # pragma: no cover
    shtools = None
try:
    import quaternionic
    import spherical
except ImportError:  # pragma: no cover
    spherical = None


def inner_for(l_max):
    return max(1, int(2000 // (l_max + 1) ** 2))


def rotations(l_maxes, repeats):
    a, b, g = 0.3, 1.1, -0.7
    rows = []
    for L in l_maxes:
        rng = np.random.default_rng(L)
        c = rng.standard_normal((L + 1) ** 2)
        inner = inner_for(L)
        r = {"l_max": L}
        rot = ylm.Rotation.from_euler_zyz(a, b, g, L)
        r["ylm build"] = median_us(lambda: ylm.Rotation.from_euler_zyz(a, b, g, L), repeats, inner)
        r["ylm apply"] = median_us(lambda: rot.apply(c, threads=1), repeats, inner)
        r["ylm total"] = median_us(lambda: ylm.Rotation.from_euler_zyz(a, b, g, L).apply(c, threads=1), repeats, inner)
        if shtns is not None:
            sh = shtns.sht(L, L)
            q = sh.spec_array()
            q[:] = real_to_shtns(sh, c, L)
            rs = shtns.rotation(L, L)

            def shtns_rot():
                rs.set_angles_ZYZ(a, b, g)
                return rs.apply_real(q)

            r["SHTns"] = median_us(shtns_rot, repeats, inner)
        if ducc0 is not None:
            alm = real_to_ducc(c, L)
            r["ducc0"] = median_us(lambda: ducc0.sht.rotate_alm(alm, L, psi=g, theta=b, phi=a, nthreads=1), repeats, inner)
        if shtools is not None and L <= 512:
            cilm = np.zeros((2, L + 1, L + 1))
            dj = shtools.djpi2(L)
            x = np.array([-g, -b, -a])
            r["pyshtools"] = median_us(lambda: shtools.SHRotateRealCoef(cilm, x, dj), repeats, inner)
        if spherical is not None and L <= 128:
            w = spherical.Wigner(L)
            modes = spherical.Modes(np.zeros(w.Ysize, dtype=complex), spin_weight=0, ell_min=0, ell_max=L)
            R = quaternionic.array.from_euler_angles(-g, -b, -a)
            r["spherical"] = median_us(lambda: w.rotate(modes, R), repeats, inner)
        rows.append(r)
    return rows


def real_to_shtns(sh, c, L):
    """ylm real (CS phase) → SHTns real-field complex layout (m ≥ 0), orthonormal."""
    q = np.zeros(sh.nlm, dtype=complex)
    for m in range(L + 1):
        for l in range(m, L + 1):
            k = sh.idx(l, m)
            if m == 0:
                q[k] = c[l * (l + 1)]
            else:
                q[k] = (c[l * (l + 1) + m] - 1j * c[l * (l + 1) - m]) / np.sqrt(2)
    return q


def products(l_maxes, repeats):
    rows = []
    for L in l_maxes:
        n = (L + 1) ** 2
        rng = np.random.default_rng(L)
        f, g = rng.standard_normal(n), rng.standard_normal(n)
        ks, is_, js, vals = ylm.gaunt(L, L, L).entries()
        dense = np.zeros((n, n, n))
        dense[ks, is_, js] = vals
        inner = max(1, 200 // n)
        r = {"l_max": L}
        r["numpy einsum (dense)"] = median_us(lambda: np.einsum("kij,i,j->k", dense, f, g, optimize=False), repeats, inner)
        r["numpy dense (matmul)"] = median_us(lambda: (dense @ g) @ f, repeats, inner)
        want = np.einsum("kij,i,j->k", dense, f, g)
        assert np.allclose(ylm.product(f, g, l_max=L), want, atol=1e-12)
        r["ylm product"] = median_us(lambda: ylm.product(f, g, l_max=L), repeats, inner)
        rows.append(r)
    return rows


def table(rows, ref):
    keys = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    out = ["| " + " | ".join(keys) + (f" | total / {ref} | apply / {ref} |" if ref else " |")]
    out.append("|" + "---|" * (len(keys) + (2 if ref else 0)))
    for r in rows:
        cells = [str(r["l_max"])] + [f"{r[k]:.3g}" if k in r else "—" for k in keys[1:]]
        if ref:
            if ref in r:
                cells += [f"{r['ylm total'] / r[ref]:.2f}", f"{r['ylm apply'] / r[ref]:.2f}"]
            else:
                cells += ["—", "—"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lmax", default="2,8,32,128,512")
    ap.add_argument("--repeats", type=int, default=21)
    ap.add_argument("--products", default="2,4,6,8")
    args = ap.parse_args()
    l_maxes = [int(x) for x in args.lmax.split(",")]
    print("## Rotation, µs per rotation (median), 1 thread\n")
    print(table(rotations(l_maxes, args.repeats), "SHTns" if shtns is not None else None))
    if args.products:
        print("\n## Product projection f·g → l_max, µs (median)\n")
        print(table(products([int(x) for x in args.products.split(",")], args.repeats), None))


if __name__ == "__main__":
    main()
