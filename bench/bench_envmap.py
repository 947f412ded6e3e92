"""Environment-map projection: ylm side by side with the best numpy pipeline and ducc0, in one
process, on the same .hdr files and pixels. Prints markdown tables of median milliseconds
and the ratios the issue asks for (lower is better for ylm).

    .venv/bin/python bench/bench_envmap.py [--sizes 2048x1024,4096x2048] [--lmax 2,8]
                                           [--repeats 7] [--threads 1,all] [--dir DIR]

Input: a lat-long RGB .hdr at each size. If ``../shared/data/envmaps`` holds a 2:1 .hdr
(Poly Haven's ``city.hdr``, 1024×512), it is upsampled bilinearly to the size; otherwise a
procedural sky (gradient, sun, clouds) is drawn. Files are written with OpenCV (new-style
RLE, as real .hdr files are) or, without it, uncompressed RGBE by numpy.

Timed (median of ``--repeats`` runs after one warm-up; BLAS limited by threadpoolctl). The
projections and end-to-end runs of one size, l_max and thread count are timed in turn, one
call of each per round (``_common.interleaved_ms``), so that a drift in the machine's
speed moves them all alike:

- **decode**: ``ylm.envmap.read`` (ylm_io's RGBE decoder, float32 (H, W, 3)), OpenCV
  ``cv2.imread(IMREAD_UNCHANGED)`` (BGR float32), and as floors the file bytes read and
  one pass over the decoded 25 MB (``np.add.reduce``). imageio reads float .hdr only
  through FreeImage (a binary it downloads at run time, not available here) or through its
  OpenCV plugin (the same decoder as the cv2 row); its default Pillow plugin returns uint8,
  so it is no peer.
- **project in memory** from the decoded float32 pixels, l_max 2 and 8:
  ``ylm.envmap.project`` (pixel-exact: y_lm integrated over every cell), the numpy
  separable code below (midpoint rule at texel centres, exact row solid angles), and
  ``ducc0.sht.adjoint_synthesis_2d`` on the F1 grid (rows at θ = π(r+½)/H, the lat-long
  centres) with the row solid angles as ``ringfactor``, one call per channel.
- **end to end**: decode + project: ylm (``read`` + ``project``, and the streamed
  ``project_file``, which projects each chunk of rows as it decodes), numpy (cv2 decode, BGR →
  RGB view, numpy projection), ducc0 (cv2 decode + ducc0).

The numpy projection (the best of the variants tried; an ``einsum`` or a broadcast
``matmul`` per row is 2–3× slower, a numpy fold by symmetry costs more than it saves):
per-row φ sums as one float32 GEMM ``(H·C, W) @ (W, 2L+1)`` against √2 cos mφ / √2 sin mφ
(``tensordot``, which makes the (H, C, W) copy it needs), then the associated-Legendre
weighting ``P̄_l^m(cos θ_r)·Ω_r`` per row and one small contraction over rows. Its tables
(cos/sin matrix, Legendre × Ω) are built once per size outside the timing; ylm builds its
own inside every call.

Agreement: every projection is checked against ylm. ylm integrates each y_lm over each
pixel exactly; numpy and ducc0 sample y_lm at the pixel centres, so they differ from ylm
by the midpoint rule's O(h²) term (≈ (m Δφ)²/24 in φ and ≈ (l Δθ)²/24 in θ relative per
coefficient: ~1e-6 at l = 2, ~1e-5 at l = 8 for 2048×1024), which shrinks 4× per
doubling of the resolution. Multiplying numpy's coefficients by ylm's exact φ factor
sinc(mΔφ/2) leaves the θ part only.
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import tempfile

import numpy as np
from threadpoolctl import threadpool_limits

import ylm
from _common import interleaved_ms, median_ms

try:
    import ducc0
except ImportError:  # pragma: no cover
    ducc0 = None
try:
    import cv2
except ImportError:  # pragma: no cover
    cv2 = None


# --- input files -------------------------------------------------------------------------


def source_map(height, width):
    """(H, W, 3) float32 linear RGB: a real lat-long map upsampled, or a procedural sky."""
    here = os.path.dirname(os.path.abspath(__file__))
    for path in sorted(glob.glob(os.path.join(here, "..", "..", "shared", "data", "envmaps", "*", "*.hdr"))):
        img = ylm.envmap.read(path)
        if img.shape[1] == 2 * img.shape[0] and img.shape[2] == 3:
            return bilinear(img, height, width), os.path.relpath(path, os.path.join(here, ".."))
    return procedural_sky(height, width), "procedural sky"


def bilinear(img, height, width):
    h, w, _ = img.shape
    y = (np.arange(height) + 0.5) * h / height - 0.5
    x = (np.arange(width) + 0.5) * w / width - 0.5
    y0 = np.clip(np.floor(y).astype(int), 0, h - 1)
    y1 = np.clip(y0 + 1, 0, h - 1)
    fy = np.clip(y - y0, 0, 1)[:, None, None]
    x0 = np.floor(x).astype(int) % w
    x1 = (x0 + 1) % w  # φ wraps around
    fx = (x - np.floor(x))[None, :, None]
    top = img[y0][:, x0] * (1 - fx) + img[y0][:, x1] * fx
    bot = img[y1][:, x0] * (1 - fx) + img[y1][:, x1] * fx
    return np.ascontiguousarray((top * (1 - fy) + bot * fy).astype(np.float32))


def procedural_sky(height, width):
    th = (np.arange(height) + 0.5) * np.pi / height
    ph = (np.arange(width) + 0.5) * 2 * np.pi / width
    t, p = np.meshgrid(th, ph, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
    sun = np.array([0.4, 0.3, 0.866])
    cosg = d @ (sun / np.linalg.norm(sun))
    sky = np.where(d[..., 2:] > 0, np.array([0.3, 0.5, 1.0]) * (0.4 + 0.6 * d[..., 2:]), np.array([0.25, 0.2, 0.15]))
    clouds = 0.15 * (1 + np.sin(7 * p + 3 * np.sin(5 * t)) * np.sin(11 * t))[..., None]
    img = sky * (1 + clouds) + 50.0 * np.exp(400 * (cosg - 1))[..., None] * np.array([1.0, 0.9, 0.7])
    return np.ascontiguousarray(img.astype(np.float32))


def write_hdr(path, rgb):
    """RGB float32 → .hdr: OpenCV's RLE writer, or flat RGBE from numpy."""
    if cv2 is not None:
        assert cv2.imwrite(path, np.ascontiguousarray(rgb[..., ::-1]))
        return "OpenCV (RLE)"
    v = np.maximum(rgb.astype(np.float64), 0)
    d = v.max(axis=-1)
    mant, exp = np.frexp(d)
    scale = np.where(d > 1e-38, mant * 256.0 / np.where(d > 0, d, 1), 0.0)
    rgbe = np.zeros(rgb.shape[:2] + (4,), np.uint8)
    rgbe[..., :3] = np.clip(np.floor(v * scale[..., None]), 0, 255)
    rgbe[..., 3] = np.where(d > 1e-38, exp + 128, 0)
    with open(path, "wb") as f:
        f.write(f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {rgb.shape[0]} +X {rgb.shape[1]}\n".encode())
        f.write(rgbe.tobytes())
    return "numpy (flat RGBE)"


def cv2_read_rgb(path):
    bgr = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    return bgr[..., ::-1]  # a view; the numpy projection copies it once anyway


# --- the numpy separable projection --------------------------------------------------------


def legendre_normalised(l_max, x):
    """Fully normalised P̄_l^m(x) with the Condon–Shortley phase, such that
    y_lm = P̄_l^|m|(cos θ) · {√2 cos mφ, 1, √2 sin |m|φ}: dict (l, m) → array."""
    s = np.sqrt(1 - x * x)
    p = {(0, 0): np.full_like(x, 1 / math.sqrt(4 * math.pi))}
    for m in range(1, l_max + 1):
        p[(m, m)] = -math.sqrt((2 * m + 1) / (2 * m)) * s * p[(m - 1, m - 1)]
    for m in range(0, l_max):
        p[(m + 1, m)] = math.sqrt(2 * m + 3) * x * p[(m, m)]
    for m in range(0, l_max + 1):
        for l in range(m + 2, l_max + 1):
            a = math.sqrt((4 * l * l - 1) / (l * l - m * m))
            b = math.sqrt(((l - 1) ** 2 - m * m) / (4 * (l - 1) ** 2 - 1))
            p[(l, m)] = a * (x * p[(l - 1, m)] - b * p[(l - 2, m)])
    return p


class NumpySeparable:
    """Tables for one (H, W, l_max): cos/sin matrix (W, 2L+1) float32 and the Legendre
    weights × exact row solid angle (H, n), n = (L+1)², with a column index into the φ sums."""

    def __init__(self, height, width, l_max):
        self.shape, self.l_max = (height, width), l_max
        phi = 2 * np.pi * (np.arange(width) + 0.5) / width
        m = np.arange(1, l_max + 1)
        M = np.concatenate([np.ones((width, 1)), math.sqrt(2) * np.cos(np.outer(phi, m)), math.sqrt(2) * np.sin(np.outer(phi, m))], axis=1)
        self.M = np.ascontiguousarray(M, dtype=np.float32)
        edges = np.cos(np.pi * np.arange(height + 1) / height)
        omega = (edges[:-1] - edges[1:]) * 2 * np.pi / width
        p = legendre_normalised(l_max, np.cos(np.pi * (np.arange(height) + 0.5) / height))
        n = (l_max + 1) ** 2
        self.lam = np.empty((height, n))
        self.col = np.empty(n, dtype=np.intp)
        for l in range(l_max + 1):
            for mm in range(-l, l + 1):
                i = l * (l + 1) + mm
                self.lam[:, i] = p[(l, abs(mm))] * omega
                self.col[i] = 0 if mm == 0 else (mm if mm > 0 else l_max - mm)

    def __call__(self, px):
        """px (H, W, C) float32 (any strides) → (n, C) float64."""
        a = np.tensordot(px, self.M, axes=([1], [0]))  # (H, C, 2L+1), float32 GEMM
        return np.einsum("hi,hci->ic", self.lam, a[:, :, self.col].astype(np.float64), optimize=True)


# --- ducc0 --------------------------------------------------------------------------------


def ducc0_project(px, l_max, ringfactor, nthreads):
    """ducc0.sht.adjoint_synthesis_2d per channel on the F1 grid, → ylm's real (n, C)."""
    h, w, c = px.shape
    out = np.empty(((l_max + 1) ** 2, c))
    for ch in range(c):
        alm = ducc0.sht.adjoint_synthesis_2d(
            map=px[None, :, :, ch], spin=0, lmax=l_max, geometry="F1", phi0=math.pi / w, ringfactor=ringfactor, nthreads=nthreads
        )[0]
        out[:, ch] = complex_to_real(alm, l_max)
    return out


def complex_to_real(alm, l_max):
    c = np.zeros((l_max + 1) ** 2)
    for m in range(l_max + 1):
        for l in range(m, l_max + 1):
            a = alm[m * (2 * l_max + 1 - m) // 2 + l]
            if m == 0:
                c[l * (l + 1)] = a.real
            else:
                c[l * (l + 1) + m] = math.sqrt(2) * a.real
                c[l * (l + 1) - m] = -math.sqrt(2) * a.imag
    return c


def rel_err(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def fmt(v):
    return "—" if v is None or not np.isfinite(v) else (f"{v:.2f}" if v < 100 else f"{v:.0f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="2048x1024,4096x2048")
    ap.add_argument("--lmax", default="2,8")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--threads", default="1,all")
    ap.add_argument("--dir", help="where to write the .hdr files (default: a temporary folder)")
    args = ap.parse_args()
    ncpu = os.cpu_count() or 1
    print(
        f"ylm {ylm.__version__}, numpy {np.__version__}, ducc0 {getattr(ducc0, '__version__', 'absent')}, "
        f"OpenCV {getattr(cv2, '__version__', 'absent')}; {ncpu} cores; median of {args.repeats}\n"
    )
    tmp = tempfile.TemporaryDirectory() if args.dir is None else None
    folder = args.dir or tmp.name
    decode_rows, proj_rows, e2e_rows, agree_rows = [], [], [], []
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.split("x"))
        img, src = source_map(height, width)
        path = os.path.join(folder, f"env_{width}x{height}.hdr")
        how = write_hdr(path, img)
        mb = os.path.getsize(path) / 1e6
        px = ylm.envmap.read(path)
        print(f"{size}: {src}, written by {how}, {mb:.1f} MB on disk, {px.nbytes / 1e6:.1f} MB decoded")
        if cv2 is not None:
            ref = cv2_read_rgb(path)
            assert np.array_equal(ref, px), "ylm and OpenCV decode the file differently"

        def read_bytes():
            with open(path, "rb") as f:
                f.read()

        with threadpool_limits(1):
            d_ylm = median_ms(lambda: ylm.envmap.read(path), args.repeats)
            d_cv2 = median_ms(lambda: cv2.imread(path, cv2.IMREAD_UNCHANGED), args.repeats) if cv2 else None
            d_bytes = median_ms(read_bytes, args.repeats)
            d_pass = median_ms(lambda: np.add.reduce(px, axis=None), args.repeats)
        decode_rows.append((size, mb, d_ylm, d_cv2, d_bytes, d_pass))
        omega = None
        for L in (int(v) for v in args.lmax.split(",")):
            nps = NumpySeparable(height, width, L)
            omega = np.diff(-np.cos(np.pi * np.arange(height + 1) / height)) * 2 * np.pi / width
            c_ylm = ylm.envmap.project(px, L)
            c_np = nps(px)
            dphi = 2 * np.pi / width
            ms = np.array([abs(m) for l in range(L + 1) for m in range(-l, l + 1)])
            sinc = np.where(ms == 0, 1.0, np.sin(ms * dphi / 2) / np.where(ms == 0, 1, ms * dphi / 2))
            row = [size, L, rel_err(c_np, c_ylm), rel_err(c_np * sinc[:, None], c_ylm)]
            if ducc0 is not None:
                c_du = ducc0_project(px, L, omega, 1)
                row += [rel_err(c_du, c_ylm), rel_err(c_du, c_np)]
            else:
                row += [None, None]
            agree_rows.append(row)
            for th in args.threads.split(","):
                nt = ncpu if th == "all" else int(th)
                assert np.array_equal(ylm.envmap.project_file(path, L, threads=nt), c_ylm), "project_file differs from read + project"
                fns = {
                    "ylm": lambda: ylm.envmap.project(px, L, threads=nt),
                    "np": lambda: nps(px),
                    "read": lambda: ylm.envmap.read(path),
                    "e_ylm": lambda: ylm.envmap.project(ylm.envmap.read(path), L, threads=nt),
                    "e_file": lambda: ylm.envmap.project_file(path, L, threads=nt),
                }
                if ducc0 is not None:
                    fns["du"] = lambda: ducc0_project(px, L, omega, nt)
                if cv2 is not None:
                    fns["e_np"] = lambda: nps(cv2_read_rgb(path))
                    if ducc0 is not None:
                        fns["e_du"] = lambda: ducc0_project(cv2_read_rgb(path), L, omega, nt)
                with threadpool_limits(nt):
                    t = interleaved_ms(fns, args.repeats)
                proj_rows.append((size, th, L, t["ylm"], t["np"], t.get("du")))
                e2e_rows.append((size, th, L, t["read"], t["e_ylm"], t["e_file"], t.get("e_np"), t.get("e_du")))
    if tmp is not None:
        tmp.cleanup()

    print("\n### Decode only (1 thread)\n")
    print("| size | file MB | ylm.envmap.read | cv2.imread | file bytes only | one pass over pixels | ylm / cv2 |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for size, mb, a, b, c, d in decode_rows:
        print(f"| {size} | {mb:.1f} | {fmt(a)} | {fmt(b)} | {fmt(c)} | {fmt(d)} | {fmt(a / b) if b else '—'} |")
    print("\n### Projection in memory (float32 RGB pixels → (n, 3) float64)\n")
    print("| size | threads | l_max | ylm | numpy separable | ducc0 adjoint_synthesis_2d | ylm / numpy | ylm / ducc0 |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for size, th, L, a, b, c in proj_rows:
        print(f"| {size} | {th} | {L} | {fmt(a)} | {fmt(b)} | {fmt(c)} | {fmt(a / b)} | {fmt(a / c) if c else '—'} |")
    print("\n### End to end (decode + project)\n")
    print("ylm read: decode alone (timed in turn with the others); read+project: `project(read(path))`;")
    print("project_file: the streamed `ylm.envmap.project_file(path)`, the same bits. Shares are the time")
    print("added on top of decoding.\n")
    print("| size | threads | l_max | ylm read | ylm read+project | share | project_file | share | numpy (cv2 + numpy) | ducc0 (cv2 + ducc0) | project_file / numpy |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for size, th, L, d, a, f, b, c in e2e_rows:
        print(
            f"| {size} | {th} | {L} | {fmt(d)} | {fmt(a)} | {100 * (a - d) / d:+.0f} % | {fmt(f)} | {100 * (f - d) / d:+.0f} % "
            f"| {fmt(b)} | {fmt(c)} | {fmt(f / b) if b else '—'} |"
        )
    print("\n### Agreement (max |difference| / max |c_ylm|)\n")
    print("| size | l_max | numpy vs ylm | numpy × sinc(mΔφ/2) vs ylm | ducc0 vs ylm | ducc0 vs numpy |")
    print("|---|---:|---:|---:|---:|---:|")
    for size, L, a, b, c, d in agree_rows:
        e = lambda v: "—" if v is None else f"{v:.1e}"
        print(f"| {size} | {L} | {e(a)} | {e(b)} | {e(c)} | {e(d)} |")


if __name__ == "__main__":
    main()
