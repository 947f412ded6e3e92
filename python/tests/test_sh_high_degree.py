"""High degree (l_max = 4096): orthonormality by Gauss-Legendre quadrature and values
against mpmath at 40 digits. Marked slow (about a minute); scripts/test.sh runs them."""

import mpmath as mp
import numpy as np
import pytest
from conftest import TOL_GRAM_4096, TOL_MPMATH, gauss_legendre


import ylm

L = 4096


@pytest.mark.slow
@pytest.mark.parametrize("m", [0, 1, L // 2, L - 1, L])
def test_legendre_factor_gram_l4096(m):
    x, w = gauss_legendre(L + 1)
    P = ylm.sh.legendre_column(m, L, np.arccos(x))
    G = 2 * np.pi * P.T @ (P * w[:, None])
    err = np.abs(G - np.eye(G.shape[0])).max()
    assert err < TOL_GRAM_4096, err


def mp_plm_bar(l, m, theta, dps=60):
    """Orthonormal P̄_l^m(cos θ) (no Condon-Shortley phase) at `dps` digits: the seed
    sqrt((2m+1)!!/(2m)!!/4pi) sin^m θ in closed form, then the standard three-term
    recurrence in l, all in mpmath arithmetic (rounding ~1e-55, far below the tolerance)."""
    with mp.workdps(dps):
        t = mp.mpf(theta)
        x, s = mp.cos(t), mp.sin(t)
        p = mp.sqrt(mp.mpf(1) / (4 * mp.pi))
        for k in range(1, m + 1):
            p *= mp.sqrt(mp.mpf(2 * k + 1) / (2 * k)) * s
        if l == m:
            return p
        p1, p2 = mp.sqrt(2 * m + 3) * x * p, p
        for k in range(m + 2, l + 1):
            a = mp.sqrt(mp.mpf(4 * k * k - 1) / (k * k - m * m))
            b = mp.sqrt(mp.mpf((k - 1) ** 2 - m * m) / (4 * (k - 1) ** 2 - 1))
            p1, p2 = a * (x * p1 - b * p2), p1
        return p1


def mp_ylm(l, m, theta, phi, cs_phase=True, use_legenp=False):
    """Real SH at high precision; with use_legenp, from mpmath's own hypergeometric
    associated Legendre function (which includes the Condon-Shortley phase)."""
    am = abs(m)
    with mp.workdps(40):
        if use_legenp:
            K = mp.sqrt((2 * l + 1) / (4 * mp.pi) * mp.factorial(l - am) / mp.factorial(l + am))
            P = K * mp.legenp(l, am, mp.cos(mp.mpf(theta)))
            if not cs_phase and am % 2 == 1:
                P = -P
        else:
            P = mp_plm_bar(l, am, theta)
            if cs_phase and am % 2 == 1:
                P = -P
        if m == 0:
            return P
        f = mp.cos(am * mp.mpf(phi)) if m > 0 else mp.sin(am * mp.mpf(phi))
        return mp.sqrt(2) * P * f


def test_mp_references_agree():
    """The recurrence reference against mpmath.legenp where the latter converges quickly."""
    for l, m, th in [(60, 7, 0.4), (300, -40, 1.3), (1025, 3, 2.0), (20, 20, 0.05)]:
        a = mp_ylm(l, m, th, 0.3)
        b = mp_ylm(l, m, th, 0.3, use_legenp=True)
        assert abs(a - b) < mp.mpf(10) ** -30, (l, m, a, b)


@pytest.mark.slow
def test_values_against_mpmath_l4096():
    thetas = [0.01, 0.3, 1.1, np.pi / 2, 2.5, np.pi - 0.01]
    phi = 0.7
    Y = ylm.sh.eval_angles(np.array(thetas), np.full(len(thetas), phi), L)
    picks = [(L, 0), (L, 1), (L, -7), (L, 300), (L, -2048), (L, 4000), (L, L), (3000, 1500), (1025, -3), (2500, 40)]
    worst = 0.0
    for k, th in enumerate(thetas):
        for l, m in picks:
            want = float(mp_ylm(l, m, th, phi))
            got = Y[k, ylm.sh.index(l, m)]
            worst = max(worst, abs(got - want))
            assert abs(got - want) <= TOL_MPMATH, (th, l, m, got, want)
    print("worst abs error vs mpmath at l <= 4096:", worst)


@pytest.mark.slow
def test_poles_exact_l4096():
    Y = ylm.sh.eval(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -5.0]]), L)
    l = np.arange(L + 1)
    want = np.sqrt((2 * l + 1) / (4 * np.pi))
    i0 = l * (l + 1)
    assert np.array_equal(Y[0, i0], want)
    assert np.array_equal(Y[1, i0], want * (-1.0) ** l)
    mask = np.ones(Y.shape[1], bool)
    mask[i0] = False
    assert not Y[:, mask].any()
