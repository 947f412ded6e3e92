"""Shared test helpers and named tolerances (see crates/ylm-core/tests/maths/tolerance.rs)."""

import numpy as np
import pytest

#: scipy's sph_harm_y is accurate to a few ulps times l; ylm to a few ulps times l.
TOL_SCIPY_F64 = 1e-12
#: Orthonormality under exact quadrature (issue #2): 1e-12 up to l_max = 512.
TOL_GRAM_512 = 1e-12
#: ... and 1e-11 at l_max = 4096.
TOL_GRAM_4096 = 1e-11
#: Against mpmath at l <= 4096, 0.01 rad or more from a pole (issue #2).
TOL_MPMATH = 1e-10
#: float32 against float64 relative to the orthonormal scale sqrt((2l+1)/4pi) (issue #2).
TOL_F32 = 1e-5


def rtol(dtype, l_max: int) -> float:
    """Error bound for a full evaluation: eps times the growth of the recurrence (~ l)."""
    eps = np.finfo(dtype).eps
    return 20 * eps * max(1, l_max)


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_dirs(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def real_from_complex(l_max, theta, phi, cs_phase=True):
    """Real SH from scipy's complex sph_harm_y (which carries the Condon-Shortley phase):
    y_l^m = sqrt2 Re Y_l^|m| (m > 0), sqrt2 Im Y_l^|m| (m < 0), Y_l^0 (m = 0);
    without the phase, multiply by (-1)^m."""
    from scipy.special import sph_harm_y

    out = np.empty((len(theta), (l_max + 1) ** 2))
    for l in range(l_max + 1):
        for m in range(0, l + 1):
            Y = sph_harm_y(l, m, theta, phi)
            s = 1.0 if cs_phase or m % 2 == 0 else -1.0
            if m == 0:
                out[:, l * (l + 1)] = Y.real
            else:
                out[:, l * (l + 1) + m] = s * np.sqrt(2) * Y.real
                out[:, l * (l + 1) - m] = s * np.sqrt(2) * Y.imag
    return out


def gauss_legendre(n):
    """Gauss-Legendre nodes and weights accurate to a few ulps at any n.

    scipy's roots_legendre (and numpy's leggauss) give weights only to ~1e-14 absolute
    at n ~ 500, which alone moves a Gram matrix by ~5e-12. So take scipy's nodes, polish
    them with two Newton steps on P_n (numpy three-term recurrence, independent of ylm),
    and use the classical weight formula w = 2 / ((1 - x^2) P_n'(x)^2).
    """
    from scipy.special import roots_legendre

    x, _ = roots_legendre(n)
    for _ in range(2):
        p0, p1 = np.ones_like(x), x.copy()
        for k in range(2, n + 1):
            p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
        dp = n * (x * p1 - p0) / (x * x - 1)
        x = x - p1 / dp
    p0, p1 = np.ones_like(x), x.copy()
    for k in range(2, n + 1):
        p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
    dp = n * (x * p1 - p0) / (x * x - 1)
    w = 2 / ((1 - x * x) * dp * dp)
    return x, w
