"""Products (Gaunt), zonal kernels and analytic lights against independent oracles.

Oracles: sympy ``real_gaunt`` (exact rationals × square roots; its real basis is ylm's with
the Condon–Shortley phase, checked below), brute-force quadrature of F·G·y_k with ylm.sh on
an exact Gauss–Legendre grid, numpy's Legendre module and scipy ``quad`` for kernel
integrals, the closed-form integrals of scipy's Legendre polynomials for the zonal
coefficients of caps and hemispheres (in the light's own frame), and
DirectXMath's published normalisation. Tolerances: float64 rounding (1e-13) for exact
paths; 1e-12 against sympy evaluated to 30 digits.
"""

import math

import numpy as np
import pytest
from scipy import integrate, special

import ylm
from ylm.errors import ArgumentError, DirectionError, ShapeError


def rand(l_max, c=None, seed=0):
    rng = np.random.default_rng(seed)
    n = (l_max + 1) ** 2
    return rng.standard_normal(n if c is None else (n, c))


def lm(i):
    l = math.isqrt(i)
    return l, i - l * (l + 1)


class TestGaunt:
    def test_against_sympy_real_gaunt_all_entries_l2(self):
        wigner = pytest.importorskip("sympy.physics.wigner")
        G = ylm.gaunt(2, 2, 2)
        n = 9
        for k in range(n):
            for i in range(n):
                for j in range(i, n):
                    (l1, m1), (l2, m2), (l3, m3) = lm(i), lm(j), lm(k)
                    want = float(wigner.real_gaunt(l1, l2, l3, m1, m2, m3, prec=30))
                    assert abs(G.get(k, i, j) - want) < 1e-14, (k, i, j)

    @pytest.mark.parametrize("seed", range(3))
    def test_against_sympy_random_entries_l12(self, seed):
        wigner = pytest.importorskip("sympy.physics.wigner")
        G = ylm.gaunt(12)
        ks, is_, js, vals = G.entries()
        rng = np.random.default_rng(seed)
        for t in rng.choice(len(vals), size=20, replace=False):
            (l1, m1), (l2, m2), (l3, m3) = lm(int(is_[t])), lm(int(js[t])), lm(int(ks[t]))
            want = float(wigner.real_gaunt(l1, l2, l3, m1, m2, m3, prec=30))
            assert abs(vals[t] - want) < 1e-13

    def test_zero_entries_are_zero_in_sympy(self):
        wigner = pytest.importorskip("sympy.physics.wigner")
        G = ylm.gaunt(3)
        rng = np.random.default_rng(1)
        for _ in range(40):
            i, j, k = (int(x) for x in rng.integers(0, 16, 3))
            (l1, m1), (l2, m2), (l3, m3) = lm(i), lm(j), lm(k)
            want = float(wigner.real_gaunt(l1, l2, l3, m1, m2, m3, prec=30))
            assert abs(G.get(k, i, j) - want) < 1e-14

    def test_phase_convention(self):
        a, b = ylm.gaunt(3, cs_phase=True), ylm.gaunt(3, cs_phase=False)
        for i, j, k in [(3, 1, 5), (8, 3, 7), (15, 2, 13)]:
            s = (-1) ** (abs(lm(i)[1]) + abs(lm(j)[1]) + abs(lm(k)[1]))
            assert b.get(k, i, j) == pytest.approx(s * a.get(k, i, j), abs=1e-16)


def brute_product(f, g, l_out):
    """Project F·G on an exact GL grid with values from ylm.sh (no Gaunt, no SHT plan)."""
    lf, lg = math.isqrt(len(f)) - 1, math.isqrt(len(g)) - 1
    deg = lf + lg + l_out
    x, w = np.polynomial.legendre.leggauss(deg // 2 + 1)
    n_phi = deg + 1
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    st = np.sqrt(1 - x**2)
    dirs = np.stack([np.outer(st, np.cos(phi)), np.outer(st, np.sin(phi)), np.outer(x, np.ones(n_phi))], -1).reshape(-1, 3)
    wt = np.repeat(w * 2 * np.pi / n_phi, n_phi)
    top = max(lf, lg, l_out)
    Y = ylm.sh.eval(dirs, top)
    F = Y[:, : len(f)] @ f
    Gv = Y[:, : len(g)] @ g
    return (Y[:, : (l_out + 1) ** 2] * (wt * F * Gv)[:, None]).sum(0)


class TestProduct:
    @pytest.mark.parametrize("lf,lg,lo", [(2, 2, 2), (3, 5, 8), (8, 8, 8), (4, 2, 6)])
    def test_matches_brute_force(self, lf, lg, lo):
        f, g = rand(lf, seed=1), rand(lg, seed=2)
        want = brute_product(f, g, lo)
        for method in ("gaunt", "grid", "auto"):
            np.testing.assert_allclose(ylm.product(f, g, l_max=lo, method=method), want, atol=1e-13, rtol=0)

    def test_high_degree_grid_route(self):
        f, g = rand(24, seed=3), rand(20, seed=4)
        np.testing.assert_allclose(ylm.product(f, g), brute_product(f, g, 24), atol=1e-12, rtol=0)

    def test_channels_square_and_matrix(self):
        f, g = rand(4, 3, seed=5), rand(4, 3, seed=6)
        out = ylm.product(f, g)
        assert out.shape == (25, 3)
        for ch in range(3):
            np.testing.assert_allclose(out[:, ch], ylm.product(f[:, ch], g[:, ch]), atol=1e-15)
        np.testing.assert_allclose(ylm.square(f[:, 0]), ylm.product(f[:, 0], f[:, 0]), atol=0)
        M = ylm.product_matrix(f[:, 0], 4, l_out=6)
        assert M.shape == (49, 25)
        np.testing.assert_allclose(M @ g[:, 0], ylm.product(f[:, 0], g[:, 0], l_max=6), atol=1e-14)

    def test_dot_is_the_integral(self):
        f, g = rand(6, seed=7), rand(6, seed=8)
        # ∫FG = c_00 of the product times √(4π)
        integral = ylm.product(f, g, l_max=0)[0] * math.sqrt(4 * math.pi)
        assert ylm.dot(f, g) == pytest.approx(integral, abs=1e-13)
        assert ylm.dot(np.stack([f, g], 1), np.stack([g, f], 1)).shape == (2,)

    def test_bad_input(self):
        with pytest.raises(ShapeError):
            ylm.product(rand(2, 2), rand(2, 3))
        with pytest.raises(ShapeError):
            ylm.product(np.zeros(5), np.zeros(9))
        with pytest.raises(ShapeError, match="l_max"):
            ylm.dot(rand(2), rand(3))
        with pytest.raises(ArgumentError):
            ylm.product(rand(2), rand(2), method="fft")
        with pytest.raises(ArgumentError):
            ylm.gaunt(80)


class TestKernels:
    def test_clamped_cosine_closed_form(self):
        a = ylm.kernels.clamped_cosine(6).a_hat
        np.testing.assert_allclose(a, [np.pi, 2 * np.pi / 3, np.pi / 4, 0, -np.pi / 24, 0, np.pi / 64], atol=1e-15)

    @pytest.mark.parametrize("p", [1.0, 2.0, 2.5, 30.0])
    def test_phong_against_quadrature(self, p):
        L = 12
        a = ylm.kernels.phong(p, L, normalized=False).a_hat
        want = [2 * np.pi * integrate.quad(lambda t: t**p * special.eval_legendre(l, t), 0, 1, epsabs=1e-14, limit=200)[0] for l in range(L + 1)]
        np.testing.assert_allclose(a, want, atol=1e-12)
        an = ylm.kernels.phong(p, L).a_hat
        assert an[0] == pytest.approx(1.0, abs=1e-14)

    def test_from_function_polynomial_is_exact(self):
        L = 6
        k = ylm.kernels.from_function(lambda t: 3 * t**4 - t + 0.5, L)
        coef = np.polynomial.polynomial.Polynomial([0.5, -1, 0, 0, 3])
        want = []
        for l in range(L + 1):
            prod = coef * np.polynomial.Polynomial(np.polynomial.legendre.leg2poly([0] * l + [1]))
            integ = prod.integ()
            want.append(2 * np.pi * (integ(1) - integ(-1)))
        np.testing.assert_allclose(k.a_hat, want, atol=1e-13)

    def test_zonal_round_trip_and_funk_hecke(self):
        k = ylm.kernels.gaussian(0.3, 10)
        np.testing.assert_allclose(ylm.kernels.from_zonal(k.zonal_coefficients).a_hat, k.a_hat, atol=1e-15)
        l = np.arange(11)
        np.testing.assert_allclose(k.a_hat, np.exp(-l * (l + 1) * 0.09 / 2), atol=1e-15)
        np.testing.assert_allclose(ylm.kernels.funk_hecke(l), np.sqrt(4 * np.pi / (2 * l + 1)))

    def test_gaussian_matches_healpy(self):
        hp = pytest.importorskip("healpy")
        np.testing.assert_allclose(ylm.kernels.gaussian(0.05, 64).a_hat, hp.gauss_beam(0.05 * math.sqrt(8 * math.log(2)), 64), atol=1e-14)

    def test_convolution_is_the_integral(self):
        """(k ⋆ f)(x) = ∫ k(x·ω) f(ω) dω for a smooth kernel, by brute-force quadrature."""
        L = 5
        f = rand(L, seed=9)
        kfun = lambda t: np.exp(2 * t)
        kern = ylm.kernels.from_function(kfun, L)
        conv = ylm.convolve(f, kern)
        x, w = np.polynomial.legendre.leggauss(60)
        phi = 2 * np.pi * np.arange(120) / 120
        st = np.sqrt(1 - x**2)
        dirs = np.stack([np.outer(st, np.cos(phi)), np.outer(st, np.sin(phi)), np.outer(x, np.ones(120))], -1).reshape(-1, 3)
        wt = np.repeat(w * 2 * np.pi / 120, 120)
        fv = ylm.sh.eval(dirs, L) @ f
        for p in [np.array([0.3, -0.2, 0.93]), np.array([0.0, 1.0, 0.0])]:
            p = p / np.linalg.norm(p)
            want = np.sum(wt * kfun(dirs @ p) * fv)
            got = ylm.sh.eval(p[None], L)[0] @ conv
            # the kernel's degree > L parts do not see f (band-limited), so this is exact
            assert got == pytest.approx(want, abs=1e-12)

    def test_kernel_too_short_is_an_error(self):
        with pytest.raises(ArgumentError):
            ylm.convolve(rand(4), ylm.kernels.clamped_cosine(2))


def zonal_piecewise(pieces, l_max):
    """k_l0 = 2π √((2l+1)/4π) ∫ f(t) P_l(t) dt for f piecewise constant, ``pieces`` a list of
    (a, b, value) on [-1, 1], in closed form by (2l+1) P_l = P'_{l+1} − P'_{l−1} with scipy's
    Legendre polynomials (no quadrature: quad's error estimate fails at rounding level here)."""
    P = special.eval_legendre

    def integral(l, a, b):
        if l == 0:
            return b - a
        return ((P(l + 1, b) - P(l - 1, b)) - (P(l + 1, a) - P(l - 1, a))) / (2 * l + 1)

    return np.array([2 * np.pi * math.sqrt((2 * l + 1) / (4 * np.pi)) * sum(v * integral(l, a, b) for a, b, v in pieces)
                     for l in range(l_max + 1)])


class TestLights:
    def test_cone_matches_the_closed_form_in_its_frame(self):
        L, alpha = 10, 0.4
        d = np.array([0.2, -0.5, 0.8])
        k = zonal_piecewise([(math.cos(alpha), 1.0, 1.0)], L)
        rot = ylm.Rotation.from_matrix(_frame(d), L)
        np.testing.assert_allclose(ylm.lights.cone(d, alpha, L), rot.apply_zonal(k), atol=1e-12)

    def test_cone_matches_fine_grid_projection(self):
        L, alpha = 4, 0.6
        d = np.array([0.5, 0.5, -0.7])
        d = d / np.linalg.norm(d)
        grid = ylm.grid.gauss_legendre(800)
        dirs = grid.directions().reshape(-1, 3)
        vals = (dirs @ d > math.cos(alpha)).astype(float).reshape(grid.shape)
        np.testing.assert_allclose(ylm.lights.cone(d, alpha, L), ylm.analysis(vals, grid, L), atol=3e-3)

    def test_sphere_is_a_cap(self):
        c = np.array([0.0, 3.0, 4.0])
        np.testing.assert_allclose(ylm.lights.sphere(c, 1.5, 6), ylm.lights.cone(c, math.asin(1.5 / 5), 6), atol=1e-15)
        with pytest.raises(ArgumentError):
            ylm.lights.sphere(c, 6.0, 6)

    def test_hemisphere_matches_the_closed_form(self):
        L = 9
        up = np.array([0.0, 0.0, 1.0])
        k = zonal_piecewise([(0.0, 1.0, 2.0), (-1.0, 0.0, 0.5)], L)
        got = ylm.lights.hemisphere(up, L, top=2.0, bottom=0.5)
        want = np.zeros((L + 1) ** 2)
        want[[l * (l + 1) for l in range(L + 1)]] = k
        np.testing.assert_allclose(got, want, atol=1e-12)

    def test_directxmath_normalisation(self):
        assert ylm.lights.directxmath_scale(2) == pytest.approx(16 * np.pi / 17, abs=1e-15)
        d = np.array([0.3, 0.4, -0.6])
        d = d / np.linalg.norm(d)
        for L in (2, 3, 8):
            c = ylm.lights.directional(d, L, normalization="directxmath")
            irradiance = ylm.convolve(c, ylm.kernels.clamped_cosine(L))
            exit_radiance = ylm.sh.eval(d[None], L)[0] @ irradiance / np.pi
            assert exit_radiance == pytest.approx(1.0, abs=1e-14)

    def test_ambient_and_colour(self):
        a = ylm.lights.ambient(3, colour=[1.0, 0.5, 0.25])
        assert a.shape == (16, 3)
        np.testing.assert_allclose(a[0], np.sqrt(4 * np.pi) * np.array([1.0, 0.5, 0.25]))
        assert np.all(a[1:] == 0)

    def test_dominant_light_recovers_synthetic_lighting(self):
        L = 3
        d = np.array([-0.3, 0.7, 0.2])
        d /= np.linalg.norm(d)
        colour, amb = np.array([3.0, 2.0, 1.0]), np.array([0.1, 0.2, 0.3])
        c = ylm.lights.directional(d, L, colour=colour) + ylm.lights.ambient(L, colour=amb)
        np.testing.assert_allclose(ylm.lights.optimal_linear_direction(c, weights=ylm.lights.LUMINANCE), d, atol=1e-14)
        got = ylm.lights.dominant_light(c, weights=ylm.lights.LUMINANCE)
        np.testing.assert_allclose(got.direction, d, atol=1e-14)
        np.testing.assert_allclose(got.colour, colour, atol=1e-13)
        np.testing.assert_allclose(got.ambient, amb, atol=1e-13)

    def test_bad_directions(self):
        with pytest.raises(DirectionError):
            ylm.lights.directional([0, 0, 0], 2)
        with pytest.raises(ShapeError):
            ylm.lights.cone([1, 0], 0.3, 2)
        with pytest.raises(ArgumentError):
            ylm.lights.cone([0, 0, 1], -0.3, 2)


def _frame(d):
    """A rotation matrix taking +z to d/|d|."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    s, c = np.linalg.norm(v), z @ d
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = math.atan2(s, c)
    return np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K
