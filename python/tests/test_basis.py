"""ylm.basis against oracles it did not write: numpy.polynomial (legfit, chebval, legval),
scipy.interpolate.BSpline, scipy.special.lpmv, scipy.integrate.quad; and identities (Gram
closed forms, span reproduced, fit = project on orthonormal bases)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.interpolate
import scipy.special
from numpy.polynomial import chebyshev as npcheb
from numpy.polynomial import legendre as npleg

import ylm
from ylm import basis as yb
from ylm.errors import ArgumentError, DTypeError, FunctionError, LinAlgError, ShapeError, YlmError

# Tolerances (float64): sums of O(n) products of O(1) terms round to ~n·eps; 1e-13 leaves
# room for n ≤ 200. Quadrature comparisons use quad's own error estimate (~1e-12).
GRAM_TOL = 1e-13
EVAL_TOL = 1e-12
QUAD_TOL = 1e-9

G = lambda x: np.sin(3 * x) * np.exp(-x)  # noqa: E731  the issue's example function


def quad(f, a, b, points=None):
    # Integrals that are exactly zero (orthogonal pairs) cannot meet a relative tolerance;
    # quad then warns. The comparisons below are absolute, so the warning is noise.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.integrate.IntegrationWarning)
        v, err = scipy.integrate.quad(f, a, b, points=points, limit=2000, epsabs=1e-15, epsrel=1e-12)
    return v


ALL_1D = [
    lambda: yb.Tent(9, domain=(0, 2)),
    lambda: yb.Tent(knots=[0.0, 0.1, 0.15, 0.9, 1.4, 2.0]),
    lambda: yb.Box(7, domain=(0, 2)),
    lambda: yb.BSpline(10, domain=(0, 2)),
    lambda: yb.BSpline(knots=[0.0, 0.3, 0.35, 1.2, 2.0]),
    lambda: yb.Legendre(9, domain=(0, 2)),
    lambda: yb.Chebyshev(9, domain=(0, 2)),
]


def breaks(b):
    """The points where a basis changes formula (for quad's `points`)."""
    if isinstance(b, yb.Tent):
        return b.knots
    if isinstance(b, yb.Box):
        return b.edges
    if isinstance(b, yb.BSpline):
        return b.knots
    return np.array(b.domain)


class TestGram:
    @pytest.mark.parametrize("n,domain", [(1, (-1, 1)), (7, (0, 2)), (60, (-3, 5)), (200, (0, 1))])
    def test_legendre_is_identity(self, n, domain):
        g = yb.Legendre(n, domain=domain).gram()
        assert np.max(np.abs(g - np.eye(n))) < GRAM_TOL

    @pytest.mark.parametrize("n,m", [(5, 0), (12, 3), (20, 25)])
    def test_assoc_legendre_is_identity(self, n, m):
        assert np.max(np.abs(yb.AssocLegendre(n, m).gram() - np.eye(n))) < GRAM_TOL

    def test_tent_is_h_tridiag_with_halved_corners(self):
        n, (a, b) = 7, (0.0, 3.0)
        h = (b - a) / (n - 1)
        want = h * (np.diag(np.full(n, 2 / 3)) + np.diag(np.full(n - 1, 1 / 6), 1) + np.diag(np.full(n - 1, 1 / 6), -1))
        want[0, 0] = want[-1, -1] = h / 3
        assert np.max(np.abs(yb.Tent(n, domain=(a, b)).gram() - want)) < 1e-15

    @pytest.mark.parametrize("make", ALL_1D)
    def test_against_quad(self, make):
        b = make()
        a, z = b.domain
        g = b.gram()
        pts = breaks(b)[1:-1]
        for i in range(b.n):
            for j in range(i, min(b.n, i + 4)):
                q = quad(lambda x: b.eval(np.array([x]))[0, i] * b.eval(np.array([x]))[0, j], a, z, points=pts if len(pts) else None)
                assert abs(q - g[i, j]) < QUAD_TOL, (i, j)

    def test_inverse_and_condition(self):
        b = yb.Chebyshev(12, domain=(0, 1))
        g = b.gram()
        assert np.allclose(b.gram_inverse() @ g, np.eye(12), atol=1e-12)
        assert b.condition_number == pytest.approx(np.linalg.cond(g), rel=1e-9)

    def test_dual_basis_is_biorthogonal(self):
        b = yb.Tent(6, domain=(0, 1))
        gr = b.grid()
        d, v = b.dual(gr.points), b.eval(gr.points)
        assert np.allclose((d * gr.weights[:, None]).T @ v, np.eye(6), atol=1e-12)


class TestEvaluation:
    def test_legendre_vs_numpy(self):
        x = np.linspace(0, 2, 101)
        t = x - 1.0
        v = yb.Legendre(8, domain=(0, 2)).eval(x)
        for k in range(8):
            ck = np.zeros(k + 1)
            ck[k] = 1
            assert np.allclose(v[:, k], npleg.legval(t, ck) * math.sqrt((2 * k + 1) / 2.0), atol=EVAL_TOL)

    def test_chebyshev_vs_numpy(self):
        x = np.linspace(-3, 1, 77)
        v = yb.Chebyshev(10, domain=(-3, 1)).eval(x)
        t = (2 * x + 2) / 4
        for k in range(10):
            assert np.allclose(v[:, k], npcheb.chebval(t, np.eye(10)[k]), atol=EVAL_TOL)

    def test_bspline_vs_scipy(self):
        brk = np.array([0.0, 0.3, 0.35, 1.2, 2.0])
        b = yb.BSpline(knots=brk)
        t = np.concatenate([[0.0] * 3, brk, [2.0] * 3])
        x = np.linspace(0, 2, 301)
        ref = scipy.interpolate.BSpline.design_matrix(x, t, 3).toarray()
        assert np.max(np.abs(b.eval(x) - ref)) < 1e-14

    def test_assoc_legendre_vs_scipy(self):
        m, n = 3, 6
        x = np.linspace(-0.99, 0.99, 51)
        v = yb.AssocLegendre(n, m).eval(x)
        for j in range(n):
            ell = m + j
            norm = math.sqrt((2 * ell + 1) / 2 * math.factorial(ell - m) / math.factorial(ell + m))
            # scipy's lpmv includes the Condon–Shortley phase (-1)^m; ylm's P̄ does not
            ref = (-1) ** m * scipy.special.lpmv(m, ell, x) * norm
            assert np.allclose(v[:, j], ref, atol=1e-12)

    def test_outside_domain_is_an_error(self):
        with pytest.raises(ArgumentError, match="outside the domain"):
            yb.Legendre(3, domain=(0, 1)).eval([0.5, 1.5])


class TestFit:
    @pytest.mark.parametrize("make", ALL_1D)
    def test_error_matches_brute_force(self, make):
        b = make()
        a, z = b.domain
        c = b.fit(G)
        e = b.l2_error(G, c)
        pts = breaks(b)[1:-1]
        bf = math.sqrt(quad(lambda x: (G(x) - b.synthesis(c, np.array([x]))[0]) ** 2, a, z, points=pts if len(pts) else None))
        assert e.absolute == pytest.approx(bf, rel=1e-6, abs=1e-13)
        norm = math.sqrt(quad(lambda x: G(x) ** 2, a, z))
        assert e.relative == pytest.approx(bf / norm, rel=1e-6, abs=1e-13)

    # The best error can only fall when the spaces are nested: polynomials of growing
    # degree, and piecewise bases whose cells are halved (uniform knots are not nested
    # otherwise: 3 and 4 breakpoints share only the ends).
    @pytest.mark.parametrize(
        "cls,ns",
        [
            (yb.Tent, (3, 5, 9, 17, 33)),
            (yb.Box, (2, 4, 8, 16, 32)),
            (yb.BSpline, (4, 5, 7, 11, 19)),
            (yb.Legendre, (2, 3, 4, 6, 9, 14)),
            (yb.Chebyshev, (2, 3, 4, 6, 9, 14)),
        ],
    )
    def test_error_falls_monotonically(self, cls, ns):
        errs = [cls(n, domain=(0, 2)).l2_error(G, cls(n, domain=(0, 2)).fit(G)).absolute for n in ns]
        assert all(x > y for x, y in zip(errs, errs[1:])), errs

    def test_span_is_reproduced(self):
        cases = [
            (yb.Legendre(6, domain=(-1, 3)), lambda x: x**5 - 2 * x**2 + 1),
            (yb.Chebyshev(6, domain=(-1, 3)), lambda x: x**5 - 2 * x**2 + 1),
            (yb.BSpline(knots=[0, 0.4, 1.0, 2.0]), lambda x: 1 - x + 0.25 * x**3),
            (yb.Tent(knots=[0, 0.5, 0.6, 2.0]), lambda x: np.interp(x, [0, 0.5, 0.6, 2.0], [1, -1, 2, 0])),
            (yb.AssocLegendre(5, 2), lambda x: (1 - x * x) * (x**3 + 0.5)),
        ]
        for b, f in cases:
            assert b.l2_error(f, b.fit(f)).relative < 1e-13, type(b).__name__

    @pytest.mark.parametrize("b", [yb.Legendre(10, domain=(0, 2)), yb.AssocLegendre(7, 2), yb.SphericalHarmonics(4)])
    def test_fit_equals_project_on_orthonormal_bases(self, b):
        f = (lambda x: G(x)) if b.domain else (lambda d: np.exp(d[:, 0]) * d[:, 2])
        if isinstance(b, yb.AssocLegendre):
            f = lambda x: np.cos(2 * x) * (1 - x * x)  # noqa: E731
        assert np.array_equal(b.fit(f), b.project(f))

    def test_project_refuses_non_orthonormal(self):
        with pytest.raises(ArgumentError, match="not orthonormal"):
            yb.Tent(5).project(G)
        # inner_products gives b for any basis, and B⁻¹b is the fit
        b = yb.Tent(5, domain=(0, 2))
        assert np.allclose(np.linalg.solve(b.gram(), b.inner_products(G)), b.fit(G), atol=1e-13)

    def test_grid_samples_equal_callable(self):
        for b in (yb.Tent(7, domain=(0, 2)), yb.Legendre(7, domain=(0, 2)), yb.BSpline(8, domain=(0, 2))):
            g = b.grid(2)
            assert np.allclose(b.fit(G(g.points), grid=g), b.fit(G), atol=1e-11)

    def test_channels(self):
        b = yb.Legendre(6, domain=(0, 2))
        f2 = lambda x: np.stack([G(x), np.cos(x)], axis=1)  # noqa: E731
        c = b.fit(f2)
        assert c.shape == (6, 2)
        assert np.allclose(c[:, 0], b.fit(G), atol=1e-14)
        e = b.l2_error(f2, c)
        assert e.absolute.shape == (2,)

    def test_product_integral_matches_quad(self):
        f = lambda x: np.cos(2 * x) + x  # noqa: E731
        g = lambda x: (x - 0.3) ** 2  # noqa: E731
        for make in ALL_1D:
            b = make()
            a, z = b.domain
            cf, cg = b.fit(f), b.fit(g)
            pts = breaks(b)[1:-1]
            q = quad(lambda x: b.synthesis(cf, np.array([x]))[0] * b.synthesis(cg, np.array([x]))[0], a, z, points=pts if len(pts) else None)
            assert b.product_integral(cf, cg) == pytest.approx(q, rel=1e-10, abs=1e-12)
        # on an orthonormal basis it is the dot product
        b = yb.Legendre(8, domain=(0, 2))
        assert b.product_integral(b.fit(f), b.fit(g)) == pytest.approx(float(b.fit(f) @ b.fit(g)), rel=1e-15)

    def test_full_output(self):
        r = yb.Tent(8, domain=(0, 2)).fit(G, full_output=True)
        assert r.method == "gram" and r.converged and r.condition_number > 1 and r.evaluations > 0


class TestLeastSquares:
    def test_legfit_oracle(self):
        rng = np.random.default_rng(1)
        x = np.sort(rng.uniform(0, 2, 200))
        y = G(x) + 0.01 * rng.standard_normal(200)
        b = yb.Legendre(8, domain=(0, 2))
        c = b.fit(y, x=x)
        ref = npleg.legfit(x - 1.0, y, 7)
        xt = np.linspace(0, 2, 50)
        assert np.allclose(b.synthesis(c, xt), npleg.legval(xt - 1.0, ref), atol=1e-11)

    def test_weighted_matches_numpy_lstsq(self):
        rng = np.random.default_rng(2)
        x = rng.uniform(0, 2, 300)
        y = G(x) + 0.05 * rng.standard_normal(300)
        w = rng.uniform(0.2, 2.0, 300)
        for b in (yb.Tent(10, domain=(0, 2)), yb.BSpline(9, domain=(0, 2)), yb.Chebyshev(7, domain=(0, 2))):
            a = b.eval(x)
            ref = np.linalg.lstsq(a * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
            for method in ("auto", "normal", "qr"):
                r = b.fit(y, x=x, weights=w, method=method, full_output=True)
                assert np.allclose(r.coeffs, ref, atol=1e-10), method
                assert r.residual == pytest.approx(np.linalg.norm((a @ ref - y) * np.sqrt(w)), rel=1e-9)

    def test_exact_data_recovered_and_tikhonov(self):
        b = yb.Legendre(6, domain=(0, 2))
        c0 = np.arange(1.0, 7.0)
        x = np.linspace(0, 2, 40)
        assert np.allclose(b.fit(b.synthesis(c0, x), x=x), c0, atol=1e-12)
        # Tikhonov: (AᵀA + λD) c = Aᵀy, against numpy
        a = b.eval(x)
        y = G(x)
        lam = 1e-3
        for pen in (None, "roughness"):
            d = np.ones(6) if pen is None else b.roughness
            ref = np.linalg.solve(a.T @ a + lam * np.diag(d), a.T @ y)
            assert np.allclose(b.fit(y, x=x, reg=lam, penalty=pen), ref, atol=1e-10)

    def test_rank_deficient_is_an_error(self):
        b = yb.Tent(6, domain=(0, 1))
        x = np.linspace(0, 0.4, 30)
        with pytest.raises(LinAlgError, match="rank 3 < 6"):
            b.fit(x**2, x=x)
        c = b.fit(x**2, x=x, reg=1e-6)
        assert np.all(np.isfinite(c))

    def test_ill_conditioned_warns_and_rank_deficient_raises(self):
        b = yb.Legendre(14, domain=(0, 1))
        x = np.linspace(0, 0.3, 300)  # samples on a third of the domain: κ ≈ 1e13
        with pytest.warns(ylm.errors.ConditioningWarning, match="condition number"):
            r = b.fit(np.sin(x), x=x, full_output=True)
        assert r.method == "qr" and r.condition_number > 1e12
        # still an accurate fit where the data is (the residual is tiny), not garbage
        assert np.max(np.abs(b.synthesis(r.coeffs, x) - np.sin(x))) < 1e-10
        with pytest.raises(LinAlgError, match="rank 14 < 30"):
            yb.Legendre(30, domain=(0, 1)).fit(np.sin(x / 6), x=x / 6)

    def test_many_knots_use_the_banded_gram(self):
        # 20001 tents: a dense Gram solve would need 3 GB; the banded Cholesky is O(n).
        b = yb.Tent(20001, domain=(0, 1))
        c = b.fit(np.sin)
        # uniform tents: κ → 4 (the h/3 corners; numpy gives 3.91 at n = 8); estimated here
        assert 3.9 < b.condition_number <= 4.0
        assert b.l2_error(np.sin, c).relative < 1e-9  # h²-accurate: h = 5e-5

    def test_sphere_scattered_fit(self):
        b = yb.SphericalHarmonics(5)
        rng = np.random.default_rng(3)
        d = rng.standard_normal((500, 3))
        c0 = rng.standard_normal(b.n)
        v = b.synthesis(c0, d)
        assert np.allclose(b.fit(v, x=d), c0, atol=1e-11)
        # the SH basis agrees with ylm.sh.eval
        assert np.allclose(b.eval(d), ylm.sh.eval(d, 5), atol=1e-15)


class TestBadInput:
    def test_constructors(self):
        with pytest.raises(ArgumentError, match="empty or reversed"):
            yb.Tent(5, domain=(1, 1))
        with pytest.raises(ArgumentError, match="empty or reversed"):
            yb.Legendre(5, domain=(2, 1))
        with pytest.raises(ArgumentError, match="n >= 1"):
            yb.Legendre(0)
        with pytest.raises(ArgumentError, match="n >= 2"):
            yb.Tent(1)
        with pytest.raises(ArgumentError, match="strictly increasing"):
            yb.Tent(knots=[0, 0.5, 0.4, 1])
        with pytest.raises(ArgumentError, match="integer"):
            yb.Box(2.5)  # type: ignore[arg-type]
        with pytest.raises(YlmError):
            yb.BSpline(knots=[0.0, float("nan")])

    def test_samples(self):
        b = yb.Legendre(4, domain=(0, 1))
        x = np.linspace(0, 1, 10)
        y = x.copy()
        y[3] = np.nan
        with pytest.raises(ValueError, match="row 3"):
            b.fit(y, x=x)
        with pytest.raises(ShapeError):
            b.fit(x[:5], x=x)
        with pytest.raises(ShapeError, match="weights"):
            b.fit(x, x=x, weights=np.ones(3))
        with pytest.raises(DTypeError):
            b.fit(x.astype(complex), x=x)
        with pytest.raises(ArgumentError, match="needs x="):
            b.fit(x)

    def test_callable_that_raises(self):
        def bad(x):
            raise RuntimeError("boom")

        with pytest.raises(FunctionError, match="boom") as ei:
            yb.Legendre(4).fit(bad)
        assert isinstance(ei.value.__cause__, RuntimeError)
        with pytest.raises(FunctionError, match="non-finite"), np.errstate(invalid="ignore"):
            yb.Legendre(4, domain=(0, 1)).fit(lambda x: np.log(x - 0.5))
        with pytest.raises(FunctionError, match="shape"):
            yb.Legendre(4).fit(lambda x: x[:3])

    def test_threads_do_not_change_bits(self):
        b = yb.Chebyshev(20, domain=(0, 2))
        x = np.random.default_rng(4).uniform(0, 2, 5000)
        assert np.array_equal(b.fit(G(x), x=x, threads=1), b.fit(G(x), x=x, threads=3))
        assert np.array_equal(b.fit(G, threads=1), b.fit(G, threads=2))


def test_plot_approximation():
    import matplotlib

    matplotlib.use("Agg")
    from ylm import plot

    b = yb.Tent(8, domain=(0, 2))
    fig, axes = plot.approximation(b, G)
    assert len(axes) == 2
    assert len(axes[0].lines) == b.n + 2 + 1  # c_i B_i, G, the sum, and the y = 0 line
    fig2, ax, errs = plot.convergence({"tent": lambda n: yb.Tent(n, domain=(0, 2))}, G, [4, 8, 16])
    assert np.all(np.diff(errs["tent"]) < 0)
    plot.gram(b)
    plot.basis_functions(b)
    import matplotlib.pyplot as plt

    plt.close("all")


def test_no_warnings_for_well_conditioned_fits():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yb.BSpline(40, domain=(0, 2)).fit(G)
