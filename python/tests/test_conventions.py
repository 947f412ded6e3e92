"""ylm.conventions against the peer libraries themselves (oracles not written here).

Each test takes random ylm coefficients, converts them, evaluates the result with the PEER
library at random directions (or its own grid) and compares with ylm's evaluation
(``ylm.sh.eval(dirs) @ c``); the inverse direction is checked on coefficients the peer made
itself (pyshtools' own normalisation conversions, healpy's ``synalm``).

Tolerances, relative to ``sum |c|`` (a bound on |f|):
- peers' evaluation: ``TOL_PEER = 1e-13`` — pyshtools, healpy, sphericart and e3nn each
  round to a few ulps times l (conftest's ``rtol`` is 20 ε l ≈ 5e-14 at l = 12); measured
  below 1e-15 for pyshtools, healpy and sphericart;
- ducc0 ``synthesis_general``: ``TOL_DUCC_NUFFT = 1e-10`` (a NUFFT run at epsilon 1e-12);
- round trips ``from_x(to_x(c))``: ``TOL_ROUND_TRIP = 1e-14`` relative to max |c| — the
  diagonal maps (phase, pyshtools, healpy) are one product and one quotient per
  coefficient (≤ 2 ulps, 4.4e-16); e3nn's is two exact rotations (ylm's J-matrix route, a
  few ulps times √(2l+1) per band relative to max |c|): 3e-15 measured at l = 12, where
  the 1e-14 applies; at l = 32 (8e-15 measured) ``TOL_ROTATION_L32 = 3e-14``.
"""

from __future__ import annotations

import numpy as np
import pytest

import ylm
from ylm import conventions as cv
from ylm.errors import ArgumentError, DTypeError, LMaxError, ShapeError

from conftest import random_dirs

TOL_PEER = 1e-13
#: ducc0's synthesis_general is a non-uniform FFT with a requested accuracy (epsilon = 1e-12,
#: the smallest it takes is 2e-13) relative to the L2 norm of the result.
TOL_DUCC_NUFFT = 1e-10
TOL_ROUND_TRIP = 1e-14
TOL_ROTATION_L32 = 3e-14

L = 12


def coeffs(rng, l_max=L, c=None):
    n = (l_max + 1) ** 2
    return rng.normal(size=(n,) if c is None else (n, c))


def ylm_values(c, dirs, l_max, cs_phase=True):
    return ylm.sh.eval(dirs, l_max, cs_phase=cs_phase) @ c


def assert_close(got, want, scale, tol=TOL_PEER):
    err = np.max(np.abs(np.asarray(got) - np.asarray(want)))
    assert err <= tol * scale, f"max error {err:.3e} > {tol:.0e} × {scale:.3g}"


def angles(dirs):
    theta = np.arccos(np.clip(dirs[:, 2], -1, 1))
    phi = np.arctan2(dirs[:, 1], dirs[:, 0]) % (2 * np.pi)
    return theta, phi


# ------------------------------------------------------------------------------------------
# pyshtools
# ------------------------------------------------------------------------------------------

class TestPyshtools:
    pysh = pytest.importorskip("pyshtools")

    @pytest.mark.parametrize("normalization", ["4pi", "ortho", "schmidt", "unnorm"])
    @pytest.mark.parametrize("csphase", [1, -1])
    @pytest.mark.parametrize("cs_phase", [True, False])
    def test_expand_matches_ylm(self, rng, normalization, csphase, cs_phase):
        c = coeffs(rng)
        dirs = random_dirs(rng, 64)
        cilm = cv.to_pyshtools(c, normalization=normalization, csphase=csphase, cs_phase=cs_phase)
        assert cilm.shape == (2, L + 1, L + 1) and cilm.dtype == np.float64
        sh = self.pysh.SHCoeffs.from_array(cilm, normalization=normalization, csphase=csphase)
        theta, phi = angles(dirs)
        got = sh.expand(lat=90 - np.degrees(theta), lon=np.degrees(phi))
        assert_close(got, ylm_values(c, dirs, L, cs_phase), np.abs(c).sum())
        back = cv.from_pyshtools(cilm, normalization=normalization, csphase=csphase, cs_phase=cs_phase)
        assert_close(back, c, np.abs(c).max(), TOL_ROUND_TRIP)

    def test_make_grid_point(self, rng):
        # the low-level routine, norm codes 1 = 4pi, 2 = schmidt, 3 = unnorm, 4 = ortho
        c = coeffs(rng)
        dirs = random_dirs(rng, 8)
        theta, phi = angles(dirs)
        for name, code in [("4pi", 1), ("schmidt", 2), ("unnorm", 3), ("ortho", 4)]:
            cilm = cv.to_pyshtools(c, normalization=name, csphase=-1)
            got = [self.pysh.expand.MakeGridPoint(cilm, 90 - np.degrees(t), np.degrees(p), norm=code, csphase=-1) for t, p in zip(theta, phi)]
            assert_close(got, ylm_values(c, dirs, L), np.abs(c).sum())

    @pytest.mark.parametrize("normalization", ["4pi", "ortho", "schmidt", "unnorm"])
    @pytest.mark.parametrize("csphase", [1, -1])
    def test_from_pyshtools_own_conversion(self, rng, normalization, csphase):
        # pyshtools converts the 4pi/no-CS array itself; from_pyshtools must give c back
        c = coeffs(rng)
        base = self.pysh.SHCoeffs.from_array(cv.to_pyshtools(c), normalization="4pi", csphase=1)
        theirs = base.convert(normalization=normalization, csphase=csphase)
        back = cv.from_pyshtools(theirs.coeffs, normalization=normalization, csphase=csphase)
        assert_close(back, c, np.abs(c).max(), 1e-13)

    def test_channels_and_errors(self, rng):
        c = coeffs(rng, 3, 2)
        cilm = cv.to_pyshtools(c, normalization="ortho")
        assert cilm.shape == (2, 2, 4, 4)
        for k in range(2):
            np.testing.assert_array_equal(cilm[k], cv.to_pyshtools(c[:, k], normalization="ortho"))
        np.testing.assert_allclose(cv.from_pyshtools(cilm, normalization="ortho"), c, rtol=0, atol=0)
        with pytest.raises(ShapeError, match=r"\(2, L\+1, L\+1\)"):
            cv.from_pyshtools(np.zeros((3, 4, 4)))
        bad = np.zeros((2, 4, 4))
        bad[1, 2, 0] = 1.0
        with pytest.raises(ArgumentError, match="no sine term"):
            cv.from_pyshtools(bad)
        with pytest.raises(ArgumentError, match="normalization"):
            cv.to_pyshtools(c, normalization="4PI")
        with pytest.raises(ArgumentError, match="csphase"):
            cv.to_pyshtools(c, csphase=0)
        with pytest.raises(LMaxError, match="150"):
            cv.to_pyshtools(np.zeros(152 ** 2), normalization="unnorm")
        cv.to_pyshtools(np.ones(151 ** 2), normalization="unnorm")  # l = 150 is representable
        with pytest.raises(ArgumentError, match="finite"):
            cv.to_pyshtools(np.full(4, np.nan))
        with pytest.raises(DTypeError):
            cv.to_pyshtools(np.zeros(4, complex))


# ------------------------------------------------------------------------------------------
# healpy and ducc0
# ------------------------------------------------------------------------------------------

class TestHealpyDucc:
    def test_healpy_alm2map(self, rng):
        hp = pytest.importorskip("healpy")
        c = coeffs(rng)
        alm = cv.to_healpy(c)
        assert alm.dtype == np.complex128 and alm.shape == (hp.Alm.getsize(L),)
        for l, m in [(3, 0), (5, 2), (L, L)]:
            i = hp.Alm.getidx(L, l, m)
            want = c[l * (l + 1)] if m == 0 else (c[l * (l + 1) + m] - 1j * c[l * (l + 1) - m]) / np.sqrt(2)
            assert alm[i] == pytest.approx(want, rel=1e-15)
        nside = 16
        f = hp.alm2map(alm, nside, lmax=L)
        theta, phi = hp.pix2ang(nside, np.arange(hp.nside2npix(nside)))
        dirs = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
        assert_close(f, ylm_values(c, dirs, L), np.abs(c).sum())
        assert_close(cv.from_healpy(alm), c, np.abs(c).max(), TOL_ROUND_TRIP)

    def test_healpy_synalm_back_to_ylm(self, rng):
        hp = pytest.importorskip("healpy")
        np.random.seed(7)
        alm = hp.synalm(np.ones(L + 1), lmax=L)
        c = cv.from_healpy(alm)
        nside = 16
        f = hp.alm2map(alm, nside, lmax=L)
        theta, phi = hp.pix2ang(nside, np.arange(hp.nside2npix(nside)))
        dirs = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
        assert_close(ylm_values(c, dirs, L), f, np.abs(c).sum())
        # and without the CS phase
        c_nocs = cv.from_healpy(alm, cs_phase=False)
        assert_close(ylm_values(c_nocs, dirs, L, cs_phase=False), f, np.abs(c).sum())

    @pytest.mark.parametrize("cs_phase", [True, False])
    def test_ducc0_synthesis_general(self, rng, cs_phase):
        ducc0 = pytest.importorskip("ducc0")
        c = coeffs(rng, c=3)
        alm = cv.to_healpy(c, cs_phase=cs_phase)
        assert alm.shape == (3, (L + 1) * (L + 2) // 2)
        dirs = random_dirs(rng, 64)
        theta, phi = angles(dirs)
        loc = np.stack([theta, phi], axis=1)
        # spin 0 takes one component at a time: (1, n_alm) → (1, N)
        f = np.stack([ducc0.sht.synthesis_general(alm=a[None], spin=0, lmax=L, loc=loc, epsilon=1e-12)[0] for a in alm])
        assert_close(f.T, ylm_values(c, dirs, L, cs_phase), np.abs(c).sum(), TOL_DUCC_NUFFT)
        assert_close(cv.from_healpy(alm, cs_phase=cs_phase), c, np.abs(c).max(), TOL_ROUND_TRIP)

    def test_errors(self, rng):
        alm = cv.to_healpy(coeffs(rng, 2))
        alm[0] += 1e-3j
        with pytest.raises(ArgumentError, match=r"Im a_\(0,0\)"):
            cv.from_healpy(alm)
        cv.from_healpy(alm, m0_imag_tol=np.inf)
        with pytest.raises(ShapeError, match="n_alm"):
            cv.from_healpy(alm[:5])
        with pytest.raises(DTypeError, match="complex"):
            cv.from_healpy(alm.real)


# ------------------------------------------------------------------------------------------
# sphericart
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cs_phase", [True, False])
def test_sphericart(rng, cs_phase):
    sphericart = pytest.importorskip("sphericart")
    c = coeffs(rng, c=2)
    s = cv.to_sphericart(c, cs_phase=cs_phase)
    dirs = random_dirs(rng, 64)
    got = sphericart.SphericalHarmonics(L).compute(dirs) @ s
    assert_close(got, ylm_values(c, dirs, L, cs_phase), np.abs(c).sum())
    np.testing.assert_array_equal(cv.from_sphericart(s, cs_phase=cs_phase), c)


def test_set_cs_phase(rng):
    c = coeffs(rng, 4)
    d = cv.set_cs_phase(c, False)
    dirs = random_dirs(rng, 16)
    assert_close(ylm_values(d, dirs, 4, False), ylm_values(c, dirs, 4, True), np.abs(c).sum(), 1e-14)
    np.testing.assert_array_equal(cv.set_cs_phase(d, True, from_cs_phase=False), c)
    np.testing.assert_array_equal(cv.set_cs_phase(c, True), c)
    with pytest.raises(ShapeError, match=r"\(l_max\+1\)\*\*2"):
        cv.set_cs_phase(np.zeros(5), True)


# ------------------------------------------------------------------------------------------
# e3nn
# ------------------------------------------------------------------------------------------

def _e3nn_jax():
    e3nn = pytest.importorskip("e3nn_jax")
    import jax

    jax.config.update("jax_enable_x64", True)
    return e3nn


@pytest.mark.filterwarnings("ignore:jax.scipy.special.lpmn_values is deprecated:DeprecationWarning")
@pytest.mark.parametrize("normalization", ["integral", "component", "norm"])
@pytest.mark.parametrize("cs_phase", [True, False])
def test_e3nn_jax_spherical_harmonics(rng, normalization, cs_phase):
    e3nn = _e3nn_jax()
    c = coeffs(rng, c=2)
    e = cv.to_e3nn(c, normalization=normalization, cs_phase=cs_phase)
    dirs = random_dirs(rng, 64)
    irreps = "+".join(f"{l}{'e' if l % 2 == 0 else 'o'}" for l in range(L + 1))
    y = np.asarray(e3nn.spherical_harmonics(irreps, dirs, normalize=True, normalization=normalization).array)
    assert y.dtype == np.float64
    assert_close(y @ e, ylm_values(c, dirs, L, cs_phase), np.abs(c).sum())
    assert_close(cv.from_e3nn(e, normalization=normalization, cs_phase=cs_phase), c, np.abs(c).max(), TOL_ROUND_TRIP)


def test_e3nn_axis_order_is_a_rotation(rng):
    # e3nn's basis at r is ylm's no-CS basis at (z, x, y): the conversion is the rotation of
    # that permutation, so it commutes with any other rotation conjugated by it
    l_max = 6
    c = coeffs(rng, l_max)
    p = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)
    r = ylm.Rotation.from_euler_zyz(0.3, 1.1, -0.7, l_max)
    lhs = cv.to_e3nn(r.apply(c))
    rhs = ylm.Rotation.from_matrix(p @ r.matrix @ p.T, l_max, cs_phase=False).apply(cv.to_e3nn(c))
    assert_close(lhs, rhs, np.abs(c).max(), 1e-13)


def test_round_trips_at_higher_degree(rng):
    l_max = 32
    c = coeffs(rng, l_max, 3)
    scale = np.abs(c).max()
    for norm in ["integral", "component", "norm"]:
        assert_close(cv.from_e3nn(cv.to_e3nn(c, normalization=norm), normalization=norm), c, scale, TOL_ROTATION_L32)
    for norm in ["4pi", "ortho", "schmidt", "unnorm"]:
        for csphase in [1, -1]:
            cilm = cv.to_pyshtools(c, normalization=norm, csphase=csphase)
            assert_close(cv.from_pyshtools(cilm, normalization=norm, csphase=csphase), c, scale, TOL_ROUND_TRIP)
    assert_close(cv.from_healpy(cv.to_healpy(c)), c, scale, TOL_ROUND_TRIP)
