"""Products of SH functions: the real Gaunt tensor, product projection, dot products.

- :func:`product` — project F·G back onto SH up to ``l_max``:
  h_k = Σ_ij G(k; i, j) f_i g_j, with G(k; i, j) = ∫ y_i y_j y_k dω the real Gaunt tensor.
  ``method="gaunt"`` uses the sparse tensor (cached for l ≤ 8, O(L⁵) beyond),
  ``method="grid"`` synthesises both on an exact Gauss–Legendre grid, multiplies and
  analyses (O(L³)); both are exact to rounding for band-limited inputs. ``"auto"`` picks the
  tensor up to l = 8 and the grid above.
- :func:`square` — F².
- :func:`dot` — ∫ F G dω = Σ f_i g_i, the lecture's "integral of a product is the dot
  product of coefficients".
- :func:`product_matrix` — the matrix M_f with M_f g = proj(F·G): multiply lighting by a
  fixed visibility (Sloan et al. 2002; Ng et al. 2004 "triple product wavelet integrals").
- :class:`Gaunt` — the tensor itself (``entries()``, ``get(k, i, j)``, ``nnz``).

Shapes: coefficients (n,) or (n, C), n = (l_max+1)², index l(l+1)+m; f and g may differ in
l_max but must have the same channels. Conventions: docs/CONVENTIONS.md (phase: Gaunt
entries depend on it; pass ``cs_phase`` to match your coefficients).
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from . import _native
from .errors import DTypeError, ShapeError

Gaunt = _native.Gaunt

__all__ = ["product", "square", "dot", "product_matrix", "gaunt", "Gaunt"]


def _coeffs(a: Any, name: str) -> tuple[np.ndarray, bool, Any]:
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.float16:
        raise DTypeError(f"{name}: expected float32 or float64 coefficients, got dtype {arr.dtype}")
    out_dtype = np.float32 if arr.dtype == np.float32 else np.float64
    if arr.ndim == 1:
        return np.ascontiguousarray(arr, dtype=np.float64)[:, None], True, out_dtype
    if arr.ndim == 2:
        return np.ascontiguousarray(arr, dtype=np.float64), False, out_dtype
    raise ShapeError(f"{name}: expected shape (n,) or (n, C), got {arr.shape}")


def _l_max(n: int, name: str) -> int:
    l = math.isqrt(n)
    if l * l != n or n == 0:
        raise ShapeError(f"{name}: expected (l_max+1)² rows, got {n}")
    return l - 1


def _restore(out: np.ndarray, flat: bool, dtype: Any) -> np.ndarray:
    out = out[:, 0] if flat else out
    return out.astype(dtype, copy=False)


def product(f: Any, g: Any, *, l_max: Optional[int] = None, method: str = "auto",
            cs_phase: bool = True, threads: Optional[int] = None) -> np.ndarray:
    """Project the product F·G onto SH up to ``l_max`` (default: the larger input l_max).

    Parameters
    ----------
    f, g : array_like, (n_f,) or (n_f, C) and (n_g,) or (n_g, C)
        Coefficients; both 1-D or both with the same C.
    l_max : int, optional
        Band limit of the result (the exact product has degree l_f + l_g).
    method : {"auto", "gaunt", "grid"}

    Returns
    -------
    ndarray, ((l_max+1)²,) or ((l_max+1)², C)
    """
    if (method == "auto" and threads is None and type(f) is np.ndarray and type(g) is np.ndarray
            and f.ndim == 1 and g.ndim == 1 and f.dtype == np.float64 and g.dtype == np.float64
            and f.flags.c_contiguous and g.flags.c_contiguous):
        # the common case, straight to the native call (no reshaping)
        return _native.product_flat(f, g, None if l_max is None else int(l_max), cs_phase)
    fa, f_flat, dt = _coeffs(f, "f")
    ga, g_flat, _ = _coeffs(g, "g")
    if f_flat != g_flat:
        raise ShapeError(f"f and g must both be (n,) or both (n, C); got {np.shape(f)} and {np.shape(g)}")
    lf, lg = _l_max(fa.shape[0], "f"), _l_max(ga.shape[0], "g")
    lo = max(lf, lg) if l_max is None else int(l_max)
    out = _native.product(fa, ga, lo, cs_phase, method, threads)
    return _restore(out, f_flat, dt)


def square(f: Any, *, l_max: Optional[int] = None, method: str = "auto", cs_phase: bool = True,
           threads: Optional[int] = None) -> np.ndarray:
    """Project F² onto SH up to ``l_max`` (default: the input's l_max)."""
    return product(f, f, l_max=l_max, method=method, cs_phase=cs_phase, threads=threads)


def dot(f: Any, g: Any) -> Any:
    """∫ F G dω = Σ_i f_i g_i: a float for (n,) inputs, (C,) for (n, C)."""
    fa, f_flat, _ = _coeffs(f, "f")
    ga, g_flat, _ = _coeffs(g, "g")
    if f_flat != g_flat:
        raise ShapeError(f"f and g must both be (n,) or both (n, C); got {np.shape(f)} and {np.shape(g)}")
    out = _native.dot(fa, ga)
    return float(out[0]) if f_flat else out


def gaunt(l_a: int, l_b: Optional[int] = None, l_out: Optional[int] = None, *, cs_phase: bool = True) -> Gaunt:
    """The real Gaunt tensor G(k; i, j) = ∫ y_i y_j y_k dω, i < (l_a+1)², j < (l_b+1)²,
    k < (l_out+1)² (defaults l_b = l_out = l_a); up to l = 64."""
    l_b = l_a if l_b is None else l_b
    l_out = max(l_a, l_b) if l_out is None else l_out
    return Gaunt(int(l_a), int(l_b), int(l_out), cs_phase)


def product_matrix(f: Any, l_max: Optional[int] = None, *, l_out: Optional[int] = None,
                   cs_phase: bool = True) -> np.ndarray:
    """The matrix M (n_out, n) of multiplication by the fixed function F:
    ``M @ g == product(f, g, l_max=l_out)`` for any g of band limit ``l_max``
    (defaults: F's l_max for both)."""
    fa, flat, _ = _coeffs(f, "f")
    if not flat:
        raise ShapeError(f"f: expected one channel (n,), got {np.shape(f)}")
    lf = _l_max(fa.shape[0], "f")
    lg = lf if l_max is None else int(l_max)
    lo = lg if l_out is None else int(l_out)
    return gaunt(lf, lg, lo, cs_phase=cs_phase).product_matrix(fa[:, 0])
