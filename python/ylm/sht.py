"""Spherical harmonic transforms, projection, fitting and spectra.

Operations (the difference matters; docs/CONVENTIONS.md):

- :func:`synthesis` — coefficients → samples, f = Σ c_lm y_lm, on a ring grid (fast,
  O(L³)), a point set, or any directions (N, 3).
- :func:`analysis` — samples → coefficients by the grid's quadrature,
  c_lm = Σ w f y_lm ≈ ∫ f y_lm dω: **a projection**. Exact for band-limited data on
  Gauss–Legendre, Driscoll–Healy, Clenshaw–Curtis and Fejér grids (analysis∘synthesis = id);
  on pixel grids (equirect, HEALPix) the integral under the pixel rule. It is *not* a
  least-squares inverse (ducc0's ``analysis_2d`` on pixel grids is one, and differs from the
  integral by O(pixel size); use :func:`fit` for least squares).
- :func:`adjoint_synthesis` — the transpose of synthesis (no weights).
- :func:`project` — coefficients of a callable, adaptively on Gauss–Legendre grids.
- :func:`fit` — least squares from scattered samples, with optional weights and Tikhonov
  regularisation (including the l²(l+1)² roughness penalty).
- :func:`power_spectrum`, :func:`truncation_error` — how the energy is spread over degrees
  and how many bands a function needs.

Shapes: coefficients (n,) or (n, C) with n = (l_max+1)² and index l(l+1)+m; samples
``grid.shape`` or ``grid.shape + (C,)``. float32 input gives float32 output (computed in
float64); integers become float64; other dtypes raise :class:`~ylm.errors.DTypeError`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Callable, NamedTuple, Optional, Union

import numpy as np

from . import _native
from .basis import SphericalHarmonics
from .errors import AccuracyWarning, ArgumentError, DTypeError, FunctionError, LMaxError, ShapeError
from .grid import PointSet, RingGrid, gauss_legendre

__all__ = [
    "ShtPlan",
    "analysis",
    "synthesis",
    "adjoint_synthesis",
    "project",
    "fit",
    "power_spectrum",
    "truncation_error",
    "bands_needed",
    "Truncation",
]

Grid = Union[RingGrid, PointSet]


def _float(a: Any, name: str) -> tuple[np.ndarray, Any]:
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.float16:
        raise DTypeError(f"{name}: expected float32 or float64 (or integers), got dtype {arr.dtype}")
    out_dtype = np.float32 if arr.dtype == np.float32 else np.float64
    return np.ascontiguousarray(arr, dtype=np.float64), out_dtype


def _l_max_of(n: int) -> int:
    l = math.isqrt(n) - 1
    if (l + 1) ** 2 != n or n == 0:
        raise ShapeError(f"coeffs: expected (l_max+1)² rows, got {n}")
    return l


def _check_l_max(l_max: Any) -> int:
    if isinstance(l_max, bool) or not isinstance(l_max, (int, np.integer)):
        raise LMaxError(f"l_max: expected an integer, got {l_max!r}")
    return int(_native.check_l_max(int(l_max)))


def _coeffs2(coeffs: Any) -> tuple[np.ndarray, bool, Any]:
    c, dt = _float(coeffs, "coeffs")
    if c.ndim == 1:
        return c.reshape(-1, 1), True, dt
    if c.ndim == 2:
        return c, False, dt
    raise ShapeError(f"coeffs: expected shape (n,) or (n, C), got {c.shape}")


def _samples2(values: Any, shape: tuple[int, ...]) -> tuple[np.ndarray, bool, Any]:
    v, dt = _float(values, "values")
    if v.shape == shape:
        return v.reshape(-1, 1), True, dt
    if v.ndim == len(shape) + 1 and v.shape[:-1] == shape:
        return v.reshape(-1, v.shape[-1]), False, dt
    raise ShapeError(f"values: expected shape {shape} or {shape + ('C',)} for this grid, got {v.shape}")


class ShtPlan:
    """A transform plan for one ring grid and band limit: tables built once, reusable and
    safe to share between threads.

    Parameters
    ----------
    grid : RingGrid
    l_max : int
    cs_phase : bool, default True
        Condon–Shortley phase (docs/CONVENTIONS.md).
    precompute : bool, default True
        At small l_max (the table of P̄_l^m fits 8 MB: l_max ≲ 150 on Gauss–Legendre), hold
        that table: it costs a few transforms to build and makes every transform faster.
        False skips it, for a plan used once (what ``ylm.synthesis`` and ``ylm.analysis``
        do); the results agree to rounding.
    """

    def __init__(self, grid: RingGrid, l_max: int, *, cs_phase: bool = True, precompute: bool = True) -> None:
        if not isinstance(grid, RingGrid):
            raise ArgumentError(f"grid: ShtPlan needs a ring grid (ylm.grid.*), got {type(grid).__name__}")
        self.grid = grid
        self.l_max = _check_l_max(l_max)
        self.cs_phase = bool(cs_phase)
        self._p = _native.ShtPlan(grid._g, self.l_max, self.cs_phase, bool(precompute))

    @property
    def n(self) -> int:
        """Number of coefficients (l_max + 1)²."""
        return (self.l_max + 1) ** 2

    def synthesis(self, coeffs: Any, *, threads: Optional[int] = None) -> np.ndarray:
        """coeffs (n,) or (n, C) → samples ``grid.shape`` (+ (C,))."""
        c, flat, dt = _coeffs2(coeffs)
        if c.shape[0] != self.n:
            raise ShapeError(f"coeffs: expected {self.n} rows for l_max = {self.l_max}, got {c.shape[0]}")
        f = self._p.synthesis(c, threads)
        shape = self.grid.shape if flat else self.grid.shape + (c.shape[1],)
        return f.reshape(shape).astype(dt, copy=False)

    def _transposed(self, values: Any, weighted: bool, threads: Optional[int]) -> np.ndarray:
        v, flat, dt = _samples2(values, self.grid.shape)
        c = self._p.analysis(v, weighted, threads)
        return (c[:, 0] if flat else c).astype(dt, copy=False)

    def analysis(self, values: Any, *, threads: Optional[int] = None) -> np.ndarray:
        """Samples → coefficients by the grid's quadrature (a projection; see the module
        docs). Returns (n,) or (n, C)."""
        if self.l_max > self.grid.analysis_l_max:
            raise ArgumentError(
                f"the {self.grid.kind} grid {self.grid.shape} is too small for l_max = {self.l_max}: "
                f"it resolves l_max <= {self.grid.analysis_l_max}"
                + (f" (exactly: {self.grid.exact_l_max})" if self.grid.exact_l_max is not None else "")
            )
        return self._transposed(values, True, threads)

    def adjoint_synthesis(self, values: Any, *, threads: Optional[int] = None) -> np.ndarray:
        """The transpose of :meth:`synthesis`: c_lm = Σ f y_lm (no weights)."""
        return self._transposed(values, False, threads)


def _directions(grid: Any) -> tuple[np.ndarray, Optional[np.ndarray], tuple[int, ...]]:
    if isinstance(grid, PointSet):
        return grid.dirs, grid.weights, grid.shape
    d, _ = _float(grid, "grid")
    if d.ndim != 2 or d.shape[1] != 3:
        raise ShapeError(f"grid: expected a ylm.grid grid, a PointSet or directions (N, 3), got shape {d.shape}")
    return d, None, (d.shape[0],)


def synthesis(coeffs: Any, grid: Any, *, cs_phase: bool = True, threads: Optional[int] = None) -> np.ndarray:
    """Evaluate an SH expansion on a grid or at directions.

    Parameters
    ----------
    coeffs : (n,) or (n, C), n = (l_max+1)²
    grid : RingGrid (fast transform), PointSet, or directions (N, 3)

    Returns
    -------
    ndarray, ``grid.shape`` (+ (C,)); (N,) (+ (C,)) at directions.
    """
    c, flat, dt = _coeffs2(coeffs)
    l_max = _l_max_of(c.shape[0])
    if isinstance(grid, RingGrid):
        return ShtPlan(grid, l_max, cs_phase=cs_phase, precompute=False).synthesis(coeffs if not flat else c[:, 0], threads=threads)
    d, _, _ = _directions(grid)
    out = SphericalHarmonics(l_max, cs_phase=cs_phase).synthesis(c, d, threads=threads)
    return (out[:, 0] if flat else out).astype(dt, copy=False)


def analysis(values: Any, grid: Grid, l_max: int, *, cs_phase: bool = True, threads: Optional[int] = None) -> np.ndarray:
    """Samples → coefficients c_lm = Σ w f y_lm by the grid's quadrature (a projection: exact
    for band-limited data on exact grids). On a PointSet, the weighted sum over its points.

    Raises
    ------
    ylm.errors.ArgumentError
        The grid is too small for ``l_max`` (its ``analysis_l_max`` is smaller).
    """
    l_max = _check_l_max(l_max)
    if isinstance(grid, RingGrid):
        return ShtPlan(grid, l_max, cs_phase=cs_phase, precompute=False).analysis(values, threads=threads)
    if not isinstance(grid, PointSet):
        raise ArgumentError(f"grid: expected a RingGrid or PointSet, got {type(grid).__name__}")
    v, flat, dt = _samples2(values, grid.shape)
    c = SphericalHarmonics(l_max, cs_phase=cs_phase).inner_products(v, grid=(grid.dirs, grid.weights), threads=threads)
    return (c[:, 0] if flat else c).astype(dt, copy=False)


def adjoint_synthesis(values: Any, grid: Grid, l_max: int, *, cs_phase: bool = True, threads: Optional[int] = None) -> np.ndarray:
    """The transpose of :func:`synthesis`: c_lm = Σ f y_lm over the samples (no weights)."""
    l_max = _check_l_max(l_max)
    if isinstance(grid, RingGrid):
        return ShtPlan(grid, l_max, cs_phase=cs_phase, precompute=False).adjoint_synthesis(values, threads=threads)
    if not isinstance(grid, PointSet):
        raise ArgumentError(f"grid: expected a RingGrid or PointSet, got {type(grid).__name__}")
    v, flat, dt = _samples2(values, grid.shape)
    ones = np.ones(grid.shape[0])
    c = SphericalHarmonics(l_max, cs_phase=cs_phase).inner_products(v, grid=(grid.dirs, ones), threads=threads)
    return (c[:, 0] if flat else c).astype(dt, copy=False)


def project(
    f: Callable[[np.ndarray], Any],
    l_max: int,
    grid: Optional[Grid] = None,
    *,
    rtol: float = 1e-12,
    cs_phase: bool = True,
    full_output: bool = False,
    threads: Optional[int] = None,
) -> Any:
    """Coefficients c_lm = ∫ f y_lm dω of a function of direction.

    ``f`` takes unit directions (N, 3) and returns (N,) or (N, C). With ``grid`` given, the
    grid's quadrature is used once. Without, Gauss–Legendre grids of band limit
    L_q = 2·l_max + 8, doubled until two agree to ``rtol`` (relative, 2-norm) — exact at the
    first step for band-limited f of degree ≤ L_q − l_max; an
    :class:`~ylm.errors.AccuracyWarning` says when the finest (L_q ≤ max(8·l_max, 512)) did not.

    Returns the coefficients, or ``(coeffs, error_estimate, L_q)`` if ``full_output``.
    """
    l_max = _check_l_max(l_max)

    def sample(g: Grid) -> np.ndarray:
        d = g.directions()
        flat = d.reshape(-1, 3)
        try:
            y = f(flat)
        except Exception as e:
            raise FunctionError(f"the function raised {e!r}") from e
        y = np.asarray(y, dtype=np.float64)
        if y.shape[0] != flat.shape[0] or y.ndim > 2:
            raise FunctionError(f"the function returned shape {y.shape}; expected ({flat.shape[0]},) or ({flat.shape[0]}, C)")
        if not np.all(np.isfinite(y)):
            raise FunctionError("the function returned a non-finite value")
        return y.reshape(g.shape + y.shape[1:])

    if grid is not None:
        c = analysis(sample(grid), grid, l_max, cs_phase=cs_phase, threads=threads)
        return (c, float("nan"), None) if full_output else c
    lq = 2 * l_max + 8
    limit = max(8 * l_max, 512)
    prev = None
    while True:
        g = gauss_legendre(lq)
        c = analysis(sample(g), g, l_max, cs_phase=cs_phase, threads=threads)
        if prev is not None:
            err = float(np.linalg.norm(c - prev))
            if err <= rtol * float(np.linalg.norm(c)) or lq >= limit:
                if err > rtol * float(np.linalg.norm(c)):
                    warnings.warn(f"project: not converged to rtol={rtol:g} at L_q = {lq} (change {err:.3g})", AccuracyWarning, stacklevel=2)
                return (c, err, lq) if full_output else c
        prev = c
        lq *= 2


def fit(
    dirs: Any,
    values: Any,
    l_max: int,
    weights: Any = None,
    reg: float = 0.0,
    *,
    penalty: Any = None,
    method: str = "auto",
    cs_phase: bool = True,
    full_output: bool = False,
    threads: Optional[int] = None,
) -> Any:
    """Least-squares SH coefficients from scattered samples:
    min Σ w (f − Σ c y)² + reg·Σ d c², with d = 1, or ``penalty="roughness"`` for
    d = l²(l+1)² (Sloan's windowing), or an array (n,).

    The default ``reg = 0`` recovers exact band-limited data exactly. The normal equations
    (the discrete Gram system) are used when well conditioned, else column-pivoted QR
    (``method``: "auto", "normal" or "qr"). With ``full_output`` the result is a
    :class:`ylm.basis.FitResult` carrying the weighted residual and the condition number.

    Raises
    ------
    ylm.errors.LinAlgError
        Rank deficient with reg = 0 (too few or badly placed samples).
    """
    l_max = _check_l_max(l_max)
    d, _ = _float(dirs, "dirs")
    return SphericalHarmonics(l_max, cs_phase=cs_phase).fit(
        values, x=d, weights=weights, reg=reg, penalty=penalty, method=method, full_output=full_output, threads=threads
    )


def power_spectrum(coeffs: Any, *, kind: str = "total") -> np.ndarray:
    """Power per degree: ``kind="total"`` P_l = Σ_m c_lm² (so Σ_l P_l = ∫ f²), or "mean"
    C_l = P_l / (2l + 1). Returns (l_max+1,) or (l_max+1, C)."""
    c, flat, _ = _coeffs2(coeffs)
    _l_max_of(c.shape[0])
    p = _native.power_per_degree(c)
    if kind == "mean":
        p = p / (2 * np.arange(p.shape[0]) + 1)[:, None]
    elif kind != "total":
        raise ArgumentError(f"kind: expected 'total' or 'mean', got {kind!r}")
    return p[:, 0] if flat else p


class Truncation(NamedTuple):
    """L2 error of truncating at each L' = 0..l_max: ``absolute`` and ``relative`` (to ‖f‖),
    each (l_max+1,) or (l_max+1, C)."""

    absolute: np.ndarray
    relative: np.ndarray


def truncation_error(coeffs: Any, *, total_power: Any = None) -> Truncation:
    """The L2 error ‖f − f_{L'}‖ of keeping degrees ≤ L', for every L' ≤ l_max.

    Without ``total_power`` (= ∫ f², e.g. from quadrature) the error counts only the
    degrees present in ``coeffs`` (so it is 0 at L' = l_max); with it, the error includes what
    lies beyond l_max.
    """
    c, flat, _ = _coeffs2(coeffs)
    _l_max_of(c.shape[0])
    p = _native.power_per_degree(c)
    tot = None
    if total_power is not None:
        tot = np.atleast_1d(np.asarray(total_power, dtype=np.float64))
        if tot.shape != (c.shape[1],):
            raise ShapeError(f"total_power: expected {c.shape[1]} value(s), got shape {tot.shape}")
    e = _native.truncation_error(np.ascontiguousarray(p), tot)
    norm = np.sqrt(tot) if tot is not None else np.sqrt(p.sum(axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(norm > 0, e / norm, 0.0)
    return Truncation(e[:, 0] if flat else e, rel[:, 0] if flat else rel)


def bands_needed(coeffs: Any, rtol: float, *, total_power: Any = None) -> Any:
    """The smallest L' whose truncation error is ≤ rtol·‖f‖ (per channel)."""
    t = truncation_error(coeffs, total_power=total_power)
    rel = t.relative if t.relative.ndim == 2 else t.relative[:, None]
    ok = rel <= rtol
    first = np.where(ok.any(axis=0), ok.argmax(axis=0), -1)
    return int(first[0]) if t.relative.ndim == 1 else first
