"""ylm.envmap against oracles it does not share code with: closed forms (a constant map,
texel solid angles), scipy's sph_harm_y (band-limited maps, single texels, an independent
numpy pixel-exact quadrature), ducc0's adjoint_synthesis_2d on the same grid, and files
written by numpy (PFM) or OpenCV (.hdr)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ylm
from ylm.errors import ArgumentError, DirectionError, DTypeError, LMaxError, ShapeError

from conftest import gauss_legendre, real_from_complex

SQRT4PI = math.sqrt(4 * math.pi)


def centres(h, w):
    """θ, φ of lat-long texel centres (docs/CONVENTIONS.md, "Environment maps")."""
    return np.pi * (np.arange(h) + 0.5) / h, 2 * np.pi * (np.arange(w) + 0.5) / w


def draw(coeffs, h, w):
    """Σ c_lm y_lm at every lat-long texel centre, with scipy's harmonics: (h, w)."""
    l_max = math.isqrt(len(coeffs)) - 1
    th, ph = centres(h, w)
    t, p = np.meshgrid(th, ph, indexing="ij")
    return (real_from_complex(l_max, t.ravel(), p.ravel()) @ coeffs).reshape(h, w)


def pixel_exact_numpy(px, l_max, k=10):
    """The pixel-exact projection computed independently: per row, θ by a k-node
    Gauss–Legendre rule on sin θ · P̄_l^m (scipy's sph_harm_y at φ = 0), φ in closed form
    (∫ cos mφ, ∫ sin mφ over each cell). px (H, W, C) → (n, C)."""
    h, w, c = px.shape
    x, wx = gauss_legendre(k)
    dth, dph = np.pi / h, 2 * np.pi / w
    th = ((np.arange(h)[:, None] + 0.5 + 0.5 * x[None, :]) * dth).ravel()
    y0 = real_from_complex(l_max, th, np.zeros_like(th)).reshape(h, k, -1)  # (h, k, n) at φ = 0
    lam = np.einsum("q,hq,hqi->hi", 0.5 * dth * wx, np.sin(th).reshape(h, k), y0)  # ∫_row ... sin θ dθ
    edges = dph * np.arange(w + 1)
    out = np.zeros(((l_max + 1) ** 2, c))
    for l in range(l_max + 1):
        for m in range(-l, l + 1):
            am = abs(m)
            if m == 0:
                f = np.full(w, dph)
            elif m > 0:
                f = (np.sin(am * edges[1:]) - np.sin(am * edges[:-1])) / am
            else:
                f = (np.cos(am * edges[:-1]) - np.cos(am * edges[1:])) / am
            # y0 at φ = 0 holds √2 P̄_l^|m| (CS phase included) in column l(l+1)+|m|
            rowsum = np.einsum("hwc,w->hc", px, f)
            out[l * (l + 1) + m] = lam[:, l * (l + 1) + am] @ rowsum
    return out


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --- closed forms -----------------------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("w,h,c", [(64, 32, 3), (64, 32, 1), (48, 24, 4), (40, 20, 2), (62, 31, 3), (30, 17, 3)])
def test_constant_map_gives_c00_exactly(dtype, w, h, c):
    v = np.array([2.5, 0.75, 1.25, 3.0][:c])
    px = np.broadcast_to(v.astype(dtype), (h, w, c))
    got = ylm.envmap.project(px, 6, layout="latlong")
    assert got.shape == (49, c) and got.dtype == np.float64
    np.testing.assert_allclose(got[0], SQRT4PI * v, rtol=1e-14, atol=0)
    assert np.max(np.abs(got[1:])) < 1e-13


def test_hemisphere_step_is_the_cap_integral():
    # sky a, ground b (rows meet the equator when H is even): c_l0 = 2π ∫ f(z) P̄_l(z) dz,
    # each half by a Gauss rule with scipy's Legendre polynomials; every m ≠ 0 vanishes
    from scipy.special import eval_legendre

    h, w, l_max, a, b = 20, 40, 9, 3.0, 0.5
    px = np.where(np.arange(h)[:, None, None] < h // 2, a, b) * np.ones((h, w, 1))
    got = ylm.envmap.project(px.astype(np.float32), l_max)[:, 0]
    x, wx = gauss_legendre(32)
    z = 0.5 * (x + 1)  # [0, 1]
    for l in range(l_max + 1):
        norm = math.sqrt((2 * l + 1) / (4 * math.pi))
        want = 2 * math.pi * norm * 0.5 * np.sum(wx * (a * eval_legendre(l, z) + b * eval_legendre(l, -z)))
        assert abs(got[l * (l + 1)] - want) < 1e-13, l
    mask = np.ones(len(got), bool)
    mask[[l * (l + 1) for l in range(l_max + 1)]] = False
    assert np.max(np.abs(got[mask])) < 1e-13


# --- independent quadratures --------------------------------------------------------------


@pytest.mark.parametrize("w,h,c", [(64, 32, 3), (36, 18, 1), (44, 22, 4), (30, 15, 3), (26, 13, 2)])
def test_matches_an_independent_pixel_exact_quadrature(w, h, c, rng):
    px = rng.uniform(-1, 3, size=(h, w, c)).astype(np.float32)
    l_max = 7
    got = ylm.envmap.project(px, l_max, layout="latlong")
    want = pixel_exact_numpy(px.astype(np.float64), l_max)
    assert rel(got, want) < 1e-13
    # without the Condon–Shortley phase only odd m change sign
    nocs = ylm.envmap.project(px, l_max, layout="latlong", cs_phase=False)
    sign = np.array([(-1.0) ** abs(m) for l in range(l_max + 1) for m in range(-l, l + 1)])
    np.testing.assert_allclose(nocs, sign[:, None] * got, rtol=0, atol=1e-15 * np.max(np.abs(got)))


def test_agrees_with_ducc0_to_the_midpoint_rule():
    ducc0 = pytest.importorskip("ducc0")
    l_max = 8
    rng = np.random.default_rng(5)
    c_true = rng.standard_normal((l_max + 1) ** 2)
    diffs = []
    for h in (32, 64, 128):
        w = 2 * h
        px = draw(c_true, h, w)
        edges = np.cos(np.pi * np.arange(h + 1) / h)
        omega = (edges[:-1] - edges[1:]) * 2 * np.pi / w  # exact row solid angles
        alm = ducc0.sht.adjoint_synthesis_2d(map=px[None], spin=0, lmax=l_max, geometry="F1", phi0=math.pi / w, ringfactor=omega)[0]
        theirs = np.zeros_like(c_true)
        for m in range(l_max + 1):
            for l in range(m, l_max + 1):
                a = alm[m * (2 * l_max + 1 - m) // 2 + l]
                if m == 0:
                    theirs[l * (l + 1)] = a.real
                else:
                    theirs[l * (l + 1) + m] = math.sqrt(2) * a.real
                    theirs[l * (l + 1) - m] = -math.sqrt(2) * a.imag
        ours = ylm.envmap.project(px, l_max)
        # ducc0 samples y_lm at the centres, ylm integrates it over each cell: they differ
        # by the midpoint rule's O(h²) term, 4× smaller at each doubling
        diffs.append(rel(ours, theirs))
    assert diffs[0] < 0.02
    for a, b in zip(diffs, diffs[1:]):
        assert 3.0 < a / b < 5.0, diffs


def test_band_limited_map_projects_back_at_second_order():
    l_max = 6
    c_true = np.random.default_rng(11).standard_normal((l_max + 1) ** 2)
    errs = []
    for h in (24, 48, 96):
        px = draw(c_true, h, 2 * h)  # float64: no float32 floor
        errs.append(float(np.max(np.abs(ylm.envmap.project(px, l_max) - c_true))))
    # point samples taken as cell values: O(h²)
    assert errs[-1] < 5e-3
    for a, b in zip(errs, errs[1:]):
        assert 3.0 < a / b < 5.0, errs


@pytest.mark.parametrize("layout,w,h", [("latlong", 128, 64), ("angular", 48, 48), ("vcross", 48, 64), ("hcross", 64, 48)])
def test_a_single_bright_texel_gives_y_times_solid_angle(layout, w, h):
    dirs, omega = ylm.envmap.texels(layout, w, h)
    r, j = np.argwhere(omega > 0)[len(np.argwhere(omega > 0)) // 3]
    px = np.zeros((h, w, 1), np.float32)
    px[r, j] = 1000.0
    got = ylm.envmap.project(px, 3, layout=layout)[:, 0]
    d = dirs[r, j]
    th, ph = math.acos(max(-1.0, min(1.0, d[2]))), math.atan2(d[1], d[0])
    want = 1000.0 * omega[r, j] * real_from_complex(3, np.array([th]), np.array([ph]))[0]
    if layout == "latlong":
        # the integral of y over the cell, which is y(d)·Ω up to the cell's O(h²) variation
        assert np.max(np.abs(got - want)) < 1e-3 * 1000.0 * omega[r, j]
    else:
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * 1000.0)


@pytest.mark.parametrize("layout,w,h", [("angular", 40, 40), ("vcross", 24, 32), ("hcross", 32, 24), ("hstrip", 48, 8), ("mirrorball", 40, 40)])
def test_float64_pixels_are_not_rounded(layout, w, h, rng):
    # oracle: the direct sum Σ v·Ω·y(d) in numpy over ylm.envmap.texels, with scipy-based
    # y (real_from_complex); float64 values that float32 cannot hold must give that sum to
    # f64 rounding, and rounding them to float32 first must move it by ~1e-8
    dirs, omega = ylm.envmap.texels(layout, w, h)
    px = rng.uniform(0.1, 1.0, (h, w, 2)) * (omega > 0)[..., None]
    got = ylm.envmap.project(px, 3, layout=layout)
    d = dirs.reshape(-1, 3)
    th, ph = np.arccos(np.clip(d[:, 2], -1, 1)), np.arctan2(d[:, 1], d[:, 0])
    y = real_from_complex(3, th, ph)  # (N, 16)
    want = y.T @ (px.reshape(-1, 2) * omega.reshape(-1, 1))
    assert rel(got, want) < 1e-13
    rounded = ylm.envmap.project(px.astype(np.float32), 3, layout=layout)
    assert rel(rounded, want) > 1e-10


def test_layouts_agree_on_a_smooth_sky():
    def sky(d):
        return 1.0 + 3.0 * np.exp(2.0 * (d @ np.array([0.3, 0.5, 0.81])) - 2.0)

    results = {}
    for layout, w, h in (("latlong", 256, 128), ("angular", 192, 192), ("vcross", 192, 256), ("hcross", 256, 192)):
        dirs, omega = ylm.envmap.texels(layout, w, h)
        px = np.where(omega > 0, sky(dirs), 0.0)[..., None]
        results[layout] = ylm.envmap.project(px, 4, layout=layout)[:, 0]
    for layout in ("angular", "vcross", "hcross"):
        assert np.max(np.abs(results[layout] - results["latlong"])) < 2e-3, layout


# --- texels --------------------------------------------------------------------------------


@pytest.mark.parametrize("layout,w,h,tol", [("latlong", 64, 32, 1e-12), ("latlong", 33, 7, 1e-12), ("angular", 64, 64, 1e-7), ("vcross", 48, 64, 1e-12), ("hcross", 64, 48, 1e-12)])
def test_texel_solid_angles_total_four_pi(layout, w, h, tol):
    dirs, omega = ylm.envmap.texels(layout, w, h)
    assert dirs.shape == (h, w, 3) and omega.shape == (h, w)
    assert abs(omega.sum() - 4 * math.pi) < tol
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, atol=1e-15)


def test_latlong_texels_closed_form():
    h, w = 16, 32
    dirs, omega = ylm.envmap.texels("latlong", w, h)
    th, ph = centres(h, w)
    want = np.stack(np.broadcast_arrays(np.sin(th)[:, None] * np.cos(ph), np.sin(th)[:, None] * np.sin(ph), np.cos(th)[:, None]), axis=-1)
    np.testing.assert_allclose(dirs, want, atol=1e-15)
    # ∫ sin θ dθ dφ over the cell
    band = np.cos(np.pi * np.arange(h) / h) - np.cos(np.pi * np.arange(1, h + 1) / h)
    np.testing.assert_allclose(omega, np.repeat((band * 2 * np.pi / w)[:, None], w, axis=1), rtol=1e-14)
    # "auto" detects a 2:1 map
    d2, o2 = ylm.envmap.texels("auto", w, h)
    np.testing.assert_array_equal(o2, omega)


def test_cross_texels_closed_form():
    f = 16
    dirs, omega = ylm.envmap.texels("vcross", 3 * f, 4 * f)
    # each of the six faces covers 4π/6; the six empty cells weigh nothing
    cells = omega.reshape(4, f, 3, f).sum(axis=(1, 3))
    filled = cells > 0
    assert filled.sum() == 6
    np.testing.assert_allclose(cells[filled], 4 * math.pi / 6, rtol=1e-13)
    # a texel of the front face: the solid angle of [s0, s1] × [t0, t1] at unit distance by
    # a fine 2-D Gauss rule on (1 + s² + t²)^(-3/2)
    x, wx = gauss_legendre(20)
    s0, t0, hs = -1 + 2 * 3 / f, -1 + 2 * 5 / f, 2 / f
    s = s0 + 0.5 * hs * (x + 1)
    t = t0 + 0.5 * hs * (x + 1)
    integrand = (1 + s[:, None] ** 2 + t[None, :] ** 2) ** -1.5
    want = 0.25 * hs * hs * wx @ integrand @ wx
    assert abs(omega[f + 5, f + 3] - want) < 1e-15
    # the centre of the front face looks forward: −z in the native y-up frame → +y in ylm's
    assert dirs[f + f // 2, f + f // 2] @ np.array([0.0, 1.0, 0.0]) > 0.99


def test_angular_texels_outside_the_disc_weigh_nothing():
    n = 32
    dirs, omega = ylm.envmap.texels("angular", n, n)
    assert omega[0, 0] == 0 and omega[-1, -1] == 0
    assert abs(np.linalg.norm(dirs[0, 0]) - 1) < 1e-15
    # symmetric under u → −u and v → −v
    np.testing.assert_allclose(omega, omega[::-1, :], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(omega, omega[:, ::-1], rtol=1e-13, atol=1e-18)


# --- kernels, dtypes and threads -----------------------------------------------------------


def test_channels_are_independent_and_threads_do_not_change_bits(rng):
    h, w = 64, 128
    px = rng.uniform(0, 5, size=(h, w, 3)).astype(np.float32)
    all3 = ylm.envmap.project(px, 8, threads=2)
    assert np.array_equal(all3, ylm.envmap.project(px, 8, threads=1))
    # the three-channel (lane) kernel against one channel at a time (the scalar path)
    for ch in range(3):
        one = ylm.envmap.project(px[:, :, ch], 8)
        np.testing.assert_allclose(all3[:, ch], one, rtol=0, atol=1e-13 * np.max(np.abs(one)))
    # float64 input holding the same values gives the same bits
    assert np.array_equal(ylm.envmap.project(px.astype(np.float64), 8, threads=2), all3)
    # strided input is copied, not misread
    big = np.zeros((h, w, 5), np.float32)
    big[:, :, 1:4] = px
    assert np.array_equal(ylm.envmap.project(big[:, :, 1:4], 8), all3)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_above_the_pixel_exact_degree(dtype):
    # the ring transform at row centres: exact row weights, so c00 stays exact, and a
    # constant has no m ≠ 0 content
    l_max = ylm.envmap.PIXEL_EXACT_L_MAX + 6
    px = np.full((96, 192, 2), 1.5, dtype)
    got = ylm.envmap.project(px, l_max)
    assert got.shape == ((l_max + 1) ** 2, 2)
    np.testing.assert_allclose(got[0], 1.5 * SQRT4PI, rtol=1e-13)
    m = np.array([m for l in range(l_max + 1) for m in range(-l, l + 1)])
    assert np.max(np.abs(got[m != 0])) < 1e-12


def test_grey_input_returns_flat_coefficients():
    got = ylm.envmap.project(np.ones((8, 16), np.float32), 2)
    assert got.shape == (9,)
    assert abs(got[0] - SQRT4PI) < 1e-14


# --- errors --------------------------------------------------------------------------------


def test_bad_input_is_a_clear_error():
    px = np.ones((8, 16, 3), np.float32)
    with pytest.raises(ShapeError, match=r"\(H, W, C\)"):
        ylm.envmap.project(np.ones(16, np.float32), 2)
    with pytest.raises(ShapeError):
        ylm.envmap.project(np.ones((2, 8, 16, 3), np.float32), 2)
    with pytest.raises(ShapeError, match="non-empty"):
        ylm.envmap.project(np.ones((0, 16, 3), np.float32), 2)
    with pytest.raises(DTypeError, match="int64"):
        ylm.envmap.project(np.ones((8, 16, 3), np.int64), 2)
    with pytest.raises(ArgumentError, match="'latlong'"):
        ylm.envmap.project(px, 2, layout="mercator")
    with pytest.raises(ArgumentError, match="nan"):
        ylm.envmap.project(px, 2, nan="ignore")
    with pytest.raises(ArgumentError, match="square"):
        ylm.envmap.project(px, 2, layout="angular")
    with pytest.raises(ArgumentError, match="7 × 5"):
        ylm.envmap.project(np.ones((5, 7, 3), np.float32), 2)  # "auto" cannot tell
    with pytest.raises(LMaxError):
        ylm.envmap.project(px, -1)
    with pytest.raises(ArgumentError):
        ylm.envmap.texels("mercator", 16, 8)
    with pytest.raises(ArgumentError):
        ylm.envmap.texels("vcross", 16, 8)


@pytest.mark.parametrize("shape", [(8, 16, 3), (8, 16, 1), (8, 18, 3), (8, 16, 5)])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_pixels(shape, bad):
    h, w, c = shape
    px = np.ones(shape, np.float32)
    r, j, ch = 5, w - 3, c - 1
    px[r, j, ch] = bad
    with pytest.raises(DirectionError, match=rf"row {r * w + j}\b"):
        ylm.envmap.project(px, 3, layout="latlong")
    zero = px.copy()
    zero[r, j, ch] = 0.0
    got = ylm.envmap.project(px, 3, layout="latlong", nan="zero")
    np.testing.assert_allclose(got, ylm.envmap.project(zero, 3, layout="latlong"), rtol=0, atol=1e-15)


# --- files --------------------------------------------------------------------------------


def write_pfm(path, rgb):
    """PFM by hand: 'PF', size, negative scale = little endian, rows bottom to top."""
    h, w, _ = rgb.shape
    with open(path, "wb") as f:
        f.write(f"PF\n{w} {h}\n-1.0\n".encode())
        f.write(np.ascontiguousarray(rgb[::-1], dtype="<f4").tobytes())


def test_read_pfm_written_by_numpy(tmp_path, rng):
    px = rng.uniform(0, 10, size=(6, 12, 3)).astype(np.float32)
    path = tmp_path / "map.pfm"
    write_pfm(path, px)
    got = ylm.envmap.read(path)
    assert got.dtype == np.float32 and got.shape == (6, 12, 3) and got.flags.c_contiguous
    np.testing.assert_array_equal(got, px)


def test_read_hdr_written_by_opencv(tmp_path):
    cv2 = pytest.importorskip("cv2")
    # values exact in RGBE: a mantissa of 8 bits times a power of two
    rng = np.random.default_rng(4)
    r = rng.integers(32, 64, size=(16, 32, 1)) * 4.0 * 2.0 ** rng.integers(-10, 4, size=(16, 32, 1)) / 256
    px = (r * np.array([1.0, 0.5, 0.25])).astype(np.float32)
    path = str(tmp_path / "map.hdr")
    assert cv2.imwrite(path, px[..., ::-1].copy())
    got = ylm.envmap.read(path)
    np.testing.assert_array_equal(got, cv2.imread(path, cv2.IMREAD_UNCHANGED)[..., ::-1])
    np.testing.assert_allclose(got, px, rtol=2**-7)


def test_read_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        ylm.envmap.read(tmp_path / "missing.hdr")
    bad = tmp_path / "bad.hdr"
    bad.write_bytes(b"not an image at all")
    with pytest.raises(ArgumentError, match="bad.hdr"):
        ylm.envmap.read(bad)


def write_rgbe(path, h, w, rng, res=None):
    """A flat (uncompressed) Radiance file of random RGBE pixels, written by hand; returns
    the pixels in file order as float32 (v = m · 2^(e − 136), exact)."""
    mant = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
    mant[..., 0] |= 0x80  # a normalised largest channel
    exp = rng.integers(120, 140, size=(h, w, 1), dtype=np.uint8)
    with open(path, "wb") as f:
        f.write(f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n{res or f'-Y {h} +X {w}'}\n".encode())
        f.write(np.concatenate([mant, exp], axis=2).tobytes())
    return (mant * np.exp2(exp.astype(np.float64) - 136)).astype(np.float32)


@pytest.mark.parametrize("threads", [1, 2])
def test_project_file_streams_an_hdr_with_the_bits_of_read_then_project(tmp_path, rng, threads):
    path = tmp_path / "sky.hdr"
    px = write_rgbe(path, 40, 80, rng)  # 40 rows: chunks of 16, 16 and 8
    np.testing.assert_array_equal(ylm.envmap.read(path), px)
    for l_max in (0, 2, 8):
        want = ylm.envmap.project(px, l_max, threads=threads)
        streamed = ylm._native.envmap_project_file(str(path), l_max, True, "error", threads)
        assert streamed is not None, "a top-first 2:1 .hdr is streamed"
        np.testing.assert_array_equal(streamed, want)
        np.testing.assert_array_equal(ylm.envmap.project_file(path, l_max, threads=threads), want)
    np.testing.assert_array_equal(
        ylm.envmap.project_file(path, 3, cs_phase=False, layout="latlong"), ylm.envmap.project(px, 3, cs_phase=False)
    )


def test_project_file_reads_whole_what_it_cannot_stream(tmp_path, rng):
    # bottom-up scanlines, a square (angular) map, a PFM, a named non-lat-long layout
    cases = []
    up = tmp_path / "up.hdr"
    rows = write_rgbe(up, 8, 16, rng, res="+Y 8 +X 16")
    cases.append((up, rows[::-1], "auto"))
    square = tmp_path / "probe.hdr"
    cases.append((square, write_rgbe(square, 16, 16, rng), "auto"))
    pfm = tmp_path / "map.pfm"
    px = rng.uniform(0, 4, size=(8, 16, 3)).astype(np.float32)
    write_pfm(pfm, px)
    cases.append((pfm, px, "auto"))
    hcross = tmp_path / "cross.hdr"
    cases.append((hcross, write_rgbe(hcross, 12, 16, rng), "hcross"))
    for path, pixels, layout in cases:
        if layout == "auto":
            assert ylm._native.envmap_project_file(str(path), 2, True, "error", None) is None, str(path)
        np.testing.assert_array_equal(
            ylm.envmap.project_file(path, 2, layout=layout), ylm.envmap.project(pixels, 2, layout=layout), err_msg=str(path)
        )


def test_project_file_errors(tmp_path, rng):
    with pytest.raises(FileNotFoundError):
        ylm.envmap.project_file(tmp_path / "missing.hdr", 2)
    path = tmp_path / "cut.hdr"
    write_rgbe(path, 32, 64, rng)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 100])  # the last scanline ends early
    with pytest.raises(ArgumentError, match=r"cut\.hdr.*scanline 31 of 32"):
        ylm.envmap.project_file(path, 2, threads=2)
    with pytest.raises(ArgumentError, match="nan"):
        ylm.envmap.project_file(path, 2, nan="drop")
    with pytest.raises(LMaxError):
        ylm.envmap.project_file(path, -1)
