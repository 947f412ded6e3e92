"""Real SH values against oracles ylm did not write: closed forms, scipy, sphericart,
quadrature orthonormality, and the addition theorem."""

import numpy as np
import pytest
from conftest import TOL_GRAM_512, TOL_SCIPY_F64, gauss_legendre, random_dirs, real_from_complex, rtol


import ylm

S = np.sqrt
PI = np.pi


def closed_l2(d, cs_phase):
    """The l <= 2 polynomials written in docs/CONVENTIONS.md (with the phase)."""
    x, y, z = d.T
    c = -1.0 if cs_phase else 1.0
    return np.stack([
        0.5 * S(1 / PI) + 0 * x,
        c * S(3 / (4 * PI)) * y,
        S(3 / (4 * PI)) * z,
        c * S(3 / (4 * PI)) * x,
        0.5 * S(15 / PI) * x * y,
        c * 0.5 * S(15 / PI) * y * z,
        0.25 * S(5 / PI) * (3 * z * z - 1),
        c * 0.5 * S(15 / PI) * x * z,
        0.25 * S(15 / PI) * (x * x - y * y),
    ], axis=1)


@pytest.mark.parametrize("cs_phase", [True, False])
def test_closed_forms_l2(rng, cs_phase):
    d = random_dirs(rng, 500)
    got = ylm.sh.eval(d, 2, cs_phase=cs_phase)
    np.testing.assert_allclose(got, closed_l2(d, cs_phase), atol=1e-15, rtol=0)


@pytest.mark.parametrize("cs_phase", [True, False])
def test_against_scipy(rng, cs_phase):
    l_max = 60
    n = 400
    theta = np.concatenate([np.arccos(rng.uniform(-1, 1, n)),
                            [0.0, np.pi, 1e-9, np.pi - 1e-9, 1e-4, 0.5, 1.0, 2.0]])
    phi = np.concatenate([rng.uniform(0, 2 * np.pi, n),
                          [0.0, 0.0, 0.3, 5.0, 2 * np.pi, 0.0, 2 * np.pi, np.nextafter(2 * np.pi, 0)]])
    want = real_from_complex(l_max, theta, phi, cs_phase)
    got = ylm.sh.eval_angles(theta, phi, l_max, cs_phase=cs_phase)
    np.testing.assert_allclose(got, want, atol=TOL_SCIPY_F64, rtol=0)
    # the same directions as Cartesian input
    d = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
    np.testing.assert_allclose(ylm.sh.eval(d, l_max, cs_phase=cs_phase), want, atol=TOL_SCIPY_F64, rtol=0)


def test_seam_is_continuous(rng):
    """phi = 0 and phi = 2pi are the same direction: identical values up to rounding."""
    theta = rng.uniform(0.1, 3.0, 50)
    a = ylm.sh.eval_angles(theta, np.zeros(50), 30)
    b = ylm.sh.eval_angles(theta, np.full(50, 2 * np.pi), 30)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_against_sphericart(rng):
    """sphericart's normalised real SH use no Condon-Shortley phase (cs_phase=False)."""
    sphericart = pytest.importorskip("sphericart")
    d = rng.normal(size=(1000, 3))
    for l_max in (1, 4, 12, 40):
        want = sphericart.SphericalHarmonics(l_max).compute(d)
        got = ylm.sh.eval(d, l_max, cs_phase=False)
        np.testing.assert_allclose(got, want, atol=rtol(np.float64, l_max) * 10, rtol=0)
        gw = sphericart.SphericalHarmonics(l_max).compute_with_gradients(d)[1]
        _, gg = ylm.sh.eval(d, l_max, cs_phase=False, grad=True)
        np.testing.assert_allclose(gg, gw, atol=1e-11 * (1 + l_max) ** 2, rtol=0)


def gl_grid(l_max):
    """Gauss-Legendre in cos(theta) x uniform phi: exact for products of degree <= 2 l_max."""
    x, w = gauss_legendre(l_max + 1)
    nphi = 2 * l_max + 1
    phi = 2 * np.pi * np.arange(nphi) / nphi
    th = np.arccos(x)
    T, P = np.meshgrid(th, phi, indexing="ij")
    W = np.repeat(w[:, None] * 2 * np.pi / nphi, nphi, axis=1)
    return T.ravel(), P.ravel(), W.ravel()


def test_full_gram_l64():
    l_max = 64
    t, p, w = gl_grid(l_max)
    Y = ylm.sh.eval_angles(t, p, l_max)
    G = Y.T @ (Y * w[:, None])
    err = np.abs(G - np.eye(G.shape[0])).max()
    assert err < TOL_GRAM_512, err


@pytest.mark.parametrize("m", [0, 1, 256, 511, 512])
def test_legendre_factor_gram_l512(m):
    l_max = 512
    x, w = gauss_legendre(l_max + 1)
    P = ylm.sh.legendre_column(m, l_max, np.arccos(x))
    G = 2 * np.pi * P.T @ (P * w[:, None])
    err = np.abs(G - np.eye(G.shape[0])).max()
    assert err < TOL_GRAM_512, err


def test_addition_theorem_high_degree(rng):
    """sum_m y_lm(r)^2 = (2l+1)/4pi for every direction: probes every entry at l <= 2000."""
    l_max = 2000
    d = random_dirs(rng, 3)
    Y = ylm.sh.eval(d, l_max)
    for l in (0, 1, 10, 500, 1024, 1025, 2000):
        s = (Y[:, l * l:(l + 1) ** 2] ** 2).sum(axis=1)
        np.testing.assert_allclose(s, (2 * l + 1) / (4 * np.pi), rtol=1e-11)
