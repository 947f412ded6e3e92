"""Sphere grids and transforms against ducc0.sht and pyshtools (independent libraries),
direct sums with ylm.sh.eval, and identities (round trip, adjointness)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ylm
from ylm import grid as yg
from ylm.errors import ArgumentError, DirectionError, DTypeError, LinAlgError, ShapeError

# Round trips on exact grids: rounding grows like sqrt(L)·eps per coefficient; the issue's
# bound 1e-12 holds to l_max = 2048 (measured ~1e-13).
RT_TOL = 1e-12

ducc0 = pytest.importorskip("ducc0")


def rand_coeffs(l_max, c=None, seed=0):
    rng = np.random.default_rng(seed)
    n = (l_max + 1) ** 2
    return rng.standard_normal(n if c is None else (n, c))


def real_to_complex(c, l_max):
    """ylm real coefficients (CS phase on) → ducc0/healpy complex a_lm (m ≥ 0, healpy order)."""
    alm = np.zeros(((l_max + 1) * (l_max + 2)) // 2, dtype=np.complex128)
    for m in range(l_max + 1):
        for l in range(m, l_max + 1):
            i = m * (2 * l_max + 1 - m) // 2 + l
            if m == 0:
                alm[i] = c[l * (l + 1)]
            else:
                alm[i] = (c[l * (l + 1) + m] - 1j * c[l * (l + 1) - m]) / math.sqrt(2)
    return alm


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


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


class TestGrids:
    def test_weights_total_4pi(self):
        for g in (yg.gauss_legendre(10), yg.equiangular(12, 20, "dh"), yg.equiangular(11, 20, "cc"), yg.equiangular(9, 16, "fejer"), yg.equirect(32, 64), yg.healpix(8)):
            assert float(np.sum(g.weights * g.n_phi)) == pytest.approx(4 * np.pi, rel=1e-14)

    def test_equirect_rows_are_exact_band_solid_angles(self):
        h, w = 7, 12
        g = yg.equirect(h, w)
        edges = np.linspace(0, np.pi, h + 1)
        band = (np.cos(edges[:-1]) - np.cos(edges[1:])) * 2 * np.pi / w
        assert np.allclose(g.weights, band, rtol=1e-14, atol=0)
        assert np.allclose(g.phi, 2 * np.pi * (np.arange(w) + 0.5) / w)

    def test_shapes_and_exact_limits(self):
        g = yg.gauss_legendre(16)
        assert g.shape == (17, 34) and g.exact_l_max == 16
        assert yg.equiangular(34, 34, "dh").exact_l_max == 16
        assert yg.healpix(4).shape == (192,) and yg.healpix(4).exact_l_max is None

    def test_healpix_matches_healpy_if_present(self):
        hp = pytest.importorskip("healpy")
        nside = 8
        g = yg.healpix(nside)
        th, ph = hp.pix2ang(nside, np.arange(12 * nside**2))
        d = g.directions()
        want = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=1)
        assert np.allclose(d, want, atol=1e-13)

    def test_point_sets(self):
        f = yg.fibonacci(1000)
        assert f.dirs.shape == (1000, 3) and np.allclose(np.linalg.norm(f.dirs, axis=1), 1)
        a, b = yg.monte_carlo(800, seed=3), yg.monte_carlo(800, seed=3)
        assert np.array_equal(a.dirs, b.dirs)
        assert not np.array_equal(a.dirs, yg.monte_carlo(800, seed=4).dirs)


class TestAgainstDucc:
    @pytest.mark.parametrize("geometry,make", [("GL", lambda L: yg.gauss_legendre(L)), ("CC", lambda L: yg.equiangular(2 * L + 2, 2 * L + 2, "cc")), ("F1", lambda L: yg.equiangular(2 * L + 2, 2 * L + 2, "fejer")), ("DH", lambda L: yg.equiangular(2 * L + 2, 2 * L + 2, "dh"))])
    def test_synthesis(self, geometry, make):
        L = 24
        c = rand_coeffs(L, seed=1)
        g = make(L)
        mine = ylm.synthesis(c, g)
        ref = ducc0.sht.synthesis_2d(alm=real_to_complex(c, L)[None, :], lmax=L, spin=0, geometry=geometry, ntheta=g.shape[0], nphi=g.shape[1])[0]
        assert rel(mine, ref) < 1e-13

    def test_analysis_gl(self):
        L = 30
        g = yg.gauss_legendre(L)
        f = np.random.default_rng(2).standard_normal(g.shape)
        mine = ylm.analysis(f, g, L)
        ref = ducc0.sht.analysis_2d(map=f[None], lmax=L, spin=0, geometry="GL")[0]
        assert rel(mine, complex_to_real(ref, L)) < 1e-13

    def test_adjoint_matches_ducc_adjoint(self):
        L = 20
        g = yg.equiangular(30, 44, "cc")
        f = np.random.default_rng(3).standard_normal(g.shape)
        mine = ylm.adjoint_synthesis(f, g, L)
        ref = ducc0.sht.adjoint_synthesis_2d(map=f[None], lmax=L, spin=0, geometry="CC")[0]
        # ducc's complex adjoint counts each m > 0 once for the pair (±m): c = sqrt2·Re, ...
        assert rel(mine, complex_to_real(ref, L)) < 1e-13

    def test_pixel_grid_analysis_is_the_integral_not_a_least_squares_inverse(self):
        # A smooth function on an equirect image: ylm's analysis is the pixel-rule integral,
        # converging to ∫ f y dω at O(h²); the integral of f = 1 + z is exact in closed form.
        g = yg.equirect(64, 128)
        d = g.directions()
        f = 1.0 + d[..., 2]
        c = ylm.analysis(f, g, 2)
        y00 = 0.5 / math.sqrt(math.pi)
        assert c[0] == pytest.approx(4 * math.pi * y00, rel=1e-3)  # ∫ 1·y00 + ∫ z·y00 = 4π y00
        assert abs(c[0] - 4 * math.pi * y00) < 2e-4


class TestAgainstPyshtools:
    def test_glq_synthesis(self):
        pysh = pytest.importorskip("pyshtools")
        L = 20
        c = rand_coeffs(L, seed=5)
        cilm = np.zeros((2, L + 1, L + 1))
        for l in range(L + 1):
            for m in range(l + 1):
                cilm[0, l, m] = c[l * (l + 1) + m]
                if m:
                    cilm[1, l, m] = c[l * (l + 1) - m]
        grid = pysh.SHCoeffs.from_array(cilm, normalization="ortho", csphase=-1).expand(grid="GLQ", extend=False)
        ref = grid.to_array()
        mine = ylm.synthesis(c, yg.gauss_legendre(L, n_phi=ref.shape[1]))
        assert rel(mine, ref) < 1e-12


class TestIdentities:
    @pytest.mark.parametrize("L", [64, 512])
    def test_round_trip(self, L):
        g = yg.gauss_legendre(L)
        c = rand_coeffs(L, seed=L)
        back = ylm.analysis(ylm.synthesis(c, g), g, L)
        assert rel(back, c) < RT_TOL

    @pytest.mark.slow
    def test_round_trip_2048(self):
        L = 2048
        g = yg.gauss_legendre(L)
        c = rand_coeffs(L, seed=9)
        plan = ylm.ShtPlan(g, L)
        assert rel(plan.analysis(plan.synthesis(c)), c) < RT_TOL

    def test_adjointness(self):
        for g in (yg.gauss_legendre(13, n_phi=31), yg.healpix(4), yg.equirect(10, 25)):
            L = 15
            x = rand_coeffs(L, seed=1)
            y = np.random.default_rng(7).standard_normal(g.shape)
            lhs = float(np.sum(ylm.synthesis(x, g) * y))
            rhs = float(np.dot(x, ylm.adjoint_synthesis(y, g, L)))
            assert lhs == pytest.approx(rhs, rel=1e-12)

    def test_channels_float32_threads(self):
        L = 31
        g = yg.gauss_legendre(L)
        c = rand_coeffs(L, 3, seed=2)
        f = ylm.synthesis(c, g)
        assert f.shape == g.shape + (3,)
        for k in range(3):
            # one channel runs the fused multiply-add kernel, several the generic one
            assert rel(f[..., k], ylm.synthesis(c[:, k], g)) < 1e-14
        f32 = ylm.synthesis(c.astype(np.float32), g)
        assert f32.dtype == np.float32 and np.allclose(f32, f, atol=1e-4)
        plan = ylm.ShtPlan(g, L)
        assert np.array_equal(plan.analysis(f, threads=1), plan.analysis(f, threads=3))
        assert np.array_equal(plan.synthesis(c, threads=1), plan.synthesis(c, threads=2))

    @pytest.mark.parametrize("make", [lambda L: yg.gauss_legendre(L), lambda L: yg.equiangular(2 * L + 2, 2 * L + 2, "dh")])
    def test_precomputed_table_matches_the_recurrence(self, make):
        # a reused plan reads a table of P̄_l^m at small l_max, a one-shot plan runs the
        # recurrence: the same transforms to rounding (1e-13: ~L terms of size ≤ 1 per sum),
        # both exact round trips, and the table's plan the same bits for any thread count
        L = 40
        g = make(L)
        c = rand_coeffs(L, 2, seed=5)
        held, once = ylm.ShtPlan(g, L), ylm.ShtPlan(g, L, precompute=False)
        f = held.synthesis(c)
        assert rel(f, once.synthesis(c)) < 1e-13
        assert rel(held.analysis(f), once.analysis(f)) < 1e-13
        assert rel(held.analysis(f), c) < RT_TOL
        assert np.array_equal(held.synthesis(c, threads=1), held.synthesis(c, threads=2))
        assert np.array_equal(held.analysis(f, threads=1), held.analysis(f, threads=2))

    def test_point_synthesis_matches_sh_eval(self):
        L = 10
        c = rand_coeffs(L, seed=4)
        d = np.random.default_rng(1).standard_normal((50, 3))
        assert np.allclose(ylm.synthesis(c, d), ylm.sh.eval(d, L) @ c, atol=1e-13)

    def test_project_band_limited_is_exact(self):
        L = 6
        c = rand_coeffs(L, seed=8)
        f = lambda d: ylm.sh.eval(d, L) @ c  # noqa: E731
        assert rel(ylm.project(f, L), c) < 1e-13
        assert rel(ylm.project(f, L, grid=yg.gauss_legendre(L)), c) < 1e-13

    def test_monte_carlo_converges_at_the_expected_rate(self):
        # Stratified sampling of a smooth function: error ~ N^(-1/2 - 1/2) = N^-1 (jittered
        # grid in 2D); plain Monte Carlo would be N^-1/2. Check the slope is steeper than -0.75.
        f = lambda d: np.exp(d[:, 0]) * (1 + d[:, 2])  # noqa: E731
        exact = ylm.project(f, 2)
        ns = [500, 2000, 8000, 32000]
        errs = []
        for n in ns:
            errs.append(np.mean([np.linalg.norm(ylm.analysis(f(p.dirs), p, 2) - exact) for p in (yg.monte_carlo(n, seed=s) for s in range(6))]))
        slope = np.polyfit(np.log(ns), np.log(errs), 1)[0]
        assert slope < -0.75, (slope, errs)

    def test_spectra(self):
        L = 8
        c = np.zeros((L + 1) ** 2)
        c[ylm.sh.index(3, 1)] = 2.0
        c[ylm.sh.index(5, -4)] = 1.0
        p = ylm.power_spectrum(c)
        assert p[3] == 4.0 and p[5] == 1.0 and p.sum() == 5.0
        assert ylm.power_spectrum(c, kind="mean")[3] == pytest.approx(4.0 / 7)
        t = ylm.truncation_error(c)
        assert t.absolute[2] == pytest.approx(math.sqrt(5)) and t.absolute[4] == pytest.approx(1.0) and t.absolute[5] == 0
        assert ylm.bands_needed(c, 0.5) == 3
        t2 = ylm.truncation_error(c, total_power=6.0)
        assert t2.absolute[L] == pytest.approx(1.0)


class TestFit:
    def test_exact_data_recovered(self):
        L = 6
        c = rand_coeffs(L, seed=3)
        d = yg.fibonacci(300).dirs
        assert rel(ylm.fit(d, ylm.synthesis(c, d), L), c) < 1e-12

    def test_noisy_data_matches_numpy_lstsq(self):
        L = 5
        rng = np.random.default_rng(4)
        d = rng.standard_normal((400, 3))
        v = np.exp(d[:, 0] / np.linalg.norm(d, axis=1)) + 0.05 * rng.standard_normal(400)
        w = rng.uniform(0.5, 2, 400)
        a = ylm.sh.eval(d, L)
        ref = np.linalg.lstsq(a * np.sqrt(w)[:, None], v * np.sqrt(w), rcond=None)[0]
        r = ylm.fit(d, v, L, weights=w, full_output=True)
        assert np.allclose(r.coeffs, ref, atol=1e-11)
        assert r.residual > 0 and r.condition_number >= 1

    def test_roughness_regularisation(self):
        L = 4
        d = yg.fibonacci(200).dirs
        v = d[:, 2] ** 3
        a = ylm.sh.eval(d, L)
        lam = 1e-4
        ll = np.array([l * (l + 1) for l in range(L + 1) for _ in range(2 * l + 1)], float) ** 2
        ref = np.linalg.solve(a.T @ a + lam * np.diag(ll), a.T @ v)
        assert np.allclose(ylm.fit(d, v, L, reg=lam, penalty="roughness"), ref, atol=1e-10)

    def test_rank_deficient(self):
        d = yg.fibonacci(10).dirs
        with pytest.raises(LinAlgError, match="rank"):
            ylm.fit(d, np.ones(10), 4)


class TestBadInput:
    def test_grid_too_small(self):
        with pytest.raises(ArgumentError, match="too small for l_max"):
            ylm.analysis(np.zeros((5, 10)), yg.gauss_legendre(4, n_phi=10), 8)

    def test_shapes_nan_dtypes(self):
        g = yg.gauss_legendre(4)
        with pytest.raises(ShapeError):
            ylm.analysis(np.zeros((4, 10)), g, 4)
        f = np.zeros(g.shape)
        f[2, 3] = np.nan
        with pytest.raises(DirectionError, match="not finite"):
            ylm.analysis(f, g, 4)
        with pytest.raises(DTypeError):
            ylm.analysis(np.zeros(g.shape, complex), g, 4)
        with pytest.raises(ShapeError):
            ylm.synthesis(np.zeros(24), g)
        with pytest.raises(ShapeError, match="weights"):
            ylm.fit(yg.fibonacci(30).dirs, np.ones(30), 2, weights=np.ones(4))
        with pytest.raises(ArgumentError):
            yg.equiangular(5, 10, "dh")
        with pytest.raises(ArgumentError):
            yg.equiangular(5, 10, "nope")
