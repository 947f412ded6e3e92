"""Function approximation in a basis: G(x) ≈ Σ cᵢ Bᵢ(x).

The coefficients that minimise the L2 error ∫ (G − Σ cᵢBᵢ)² solve the Gram system
``B c = b`` with ``B[i, j] = ⟨Bᵢ|Bⱼ⟩`` and ``b[i] = ⟨G|Bᵢ⟩``. ``B`` depends only on the
basis; each basis object computes it exactly and factors it (Cholesky) once, on first use.
For an orthonormal basis ``B = I`` and ``c = b`` (:meth:`Basis.project`). The integral of a
product of two approximations is ``c_Fᵀ B c_G`` (:meth:`Basis.product_integral`), a plain
dot product when the basis is orthonormal.

Bases (``n`` is always the number of basis functions):

========================  ==========================================  ============  =========
class                     functions                                   orthonormal   Gram
========================  ==========================================  ============  =========
:class:`Tent`             hat functions (piecewise-linear)            no            tridiagonal
:class:`Box`              indicators of cells (piecewise-constant)    no            diagonal
:class:`BSpline`          cubic B-splines, clamped knots              no            7 diagonals
:class:`Legendre`         Legendre polynomials, orthonormal on [a,b]  yes           identity
:class:`Chebyshev`        Chebyshev polynomials T_k                   no            dense
:class:`AssocLegendre`    normalised P_l^m, fixed m, on [-1, 1]       yes           identity
:class:`SphericalHarmonics`  real y_l^m on the sphere                 yes           identity
========================  ==========================================  ============  =========

Shapes
------
Points ``x`` are ``(N,)`` on an interval and ``(N, 3)`` directions on the sphere. Basis
values are ``(N, n)``. A function may have channels: samples ``(N,)`` or ``(N, C)``,
coefficients ``(n,)`` or ``(n, C)``, matching. Everything is computed in float64.

Conventions (real SH, Condon–Shortley phase, index ``l(l+1)+m``): docs/CONVENTIONS.md.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _native
from .errors import AccuracyWarning, ArgumentError, ConditioningWarning, DTypeError, ShapeError

__all__ = [
    "Basis",
    "Tent",
    "Box",
    "BSpline",
    "Legendre",
    "Chebyshev",
    "AssocLegendre",
    "SphericalHarmonics",
    "Grid",
    "FitResult",
    "L2Error",
    "CONDITION_WARN",
]

#: Condition numbers above this trigger a :class:`~ylm.errors.ConditioningWarning`: about
#: 1/(eps·1e4), i.e. a solve may keep fewer than ~4 significant digits.
CONDITION_WARN = 1.0 / (np.finfo(np.float64).eps * 1e4)

ArrayLike = Any


@dataclass(frozen=True)
class Grid:
    """A quadrature rule ∫ f ≈ Σ w_q f(x_q).

    Attributes
    ----------
    points : ndarray, (N,) on an interval or (N, 3) on the sphere, float64
    weights : ndarray, (N,), float64
    """

    points: np.ndarray
    weights: np.ndarray

    @staticmethod
    def trapezoid(x: ArrayLike) -> "Grid":
        """The trapezoid rule on sorted sample positions ``x`` (N,): exact for
        piecewise-linear data between the samples."""
        x = _float_array(x, "x")
        if x.ndim != 1:
            raise ShapeError(f"x: expected shape (N,), got {x.shape}")
        if x.size and not np.all(np.isfinite(x)):
            raise ArgumentError("x: must be finite")
        if np.any(np.diff(x) <= 0):
            raise ArgumentError("x: must be strictly increasing")
        w = np.zeros_like(x)
        h = 0.5 * np.diff(x)
        w[:-1] += h
        w[1:] += h
        return Grid(x, w)

    def __len__(self) -> int:
        return int(self.weights.shape[0])


class FitResult(NamedTuple):
    """Coefficients with the diagnostics of how they were obtained.

    Attributes
    ----------
    coeffs : ndarray, (n,) or (n, C)
    residual : float or ndarray (C,)
        Weighted residual norm (Σ w r²)^½ for least squares; the estimated error of the
        quadrature for a callable; 0 for samples on a grid.
    condition_number : float
        Of the Gram matrix (callable, grid) or of the weighted design matrix (least squares).
    method : str
        ``"gram"`` (Gram solve), ``"project"`` (orthonormal), ``"normal"`` or ``"qr"``.
    rank : int
    converged : bool
        Whether an adaptive quadrature met its tolerance.
    evaluations : int
        Function evaluations (callables only).
    """

    coeffs: np.ndarray
    residual: Any
    condition_number: float
    method: str
    rank: int
    converged: bool
    evaluations: int


class L2Error(NamedTuple):
    """The L2 error ‖G − Σ cᵢBᵢ‖ (``absolute``) and that divided by ‖G‖ (``relative``);
    floats for a scalar function, arrays (C,) with channels."""

    absolute: Any
    relative: Any


class _Recorder:
    """Calls a user function and remembers whether it returned one channel as (N,)."""

    def __init__(self, f: Callable[..., Any]) -> None:
        self.f = f
        self.flat: Optional[bool] = None

    def __call__(self, x: np.ndarray) -> Any:
        y = self.f(x)
        if self.flat is None:
            self.flat = np.ndim(y) == 1
        return y


def _float_array(a: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu":
        raise DTypeError(f"{name}: expected real numbers (float32/float64 or integers), got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _channels(a: np.ndarray, rows: int, name: str, what: str) -> tuple[np.ndarray, bool]:
    """Return a (rows, C) view and whether the input was 1-D."""
    if a.ndim == 1:
        if a.shape[0] != rows:
            raise ShapeError(f"{name}: expected shape ({rows},) or ({rows}, C) {what}, got {a.shape}")
        return a.reshape(rows, 1), True
    if a.ndim == 2 and a.shape[0] == rows:
        return a, False
    raise ShapeError(f"{name}: expected shape ({rows},) or ({rows}, C) {what}, got {a.shape}")


def _squeeze(a: np.ndarray, flat: bool) -> np.ndarray:
    return a[..., 0] if flat else a


def _scalar(v: np.ndarray, flat: bool) -> Any:
    return float(v[0]) if flat else v


class Basis:
    """A basis {Bᵢ}, i < n, on an interval or the sphere.

    Do not instantiate directly; use :class:`Tent`, :class:`Legendre`, ... The Gram matrix
    is computed exactly and factored once, on first use; objects are immutable and safe to
    share between threads.
    """

    _space: Any

    def __init__(self, space: Any) -> None:
        self._space = space

    # -- description -------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of basis functions."""
        return int(self._space.n)

    @property
    def domain(self) -> Optional[tuple[float, float]]:
        """(a, b) for an interval basis; None on the sphere."""
        return self._space.domain  # type: ignore[no-any-return]

    @property
    def orthonormal(self) -> bool:
        """Whether ⟨Bᵢ|Bⱼ⟩ = δᵢⱼ."""
        return bool(self._space.orthonormal)

    @property
    def name(self) -> str:
        return str(self._space.name)

    def __repr__(self) -> str:
        dom = "S²" if self.domain is None else f"[{self.domain[0]:g}, {self.domain[1]:g}]"
        return f"{type(self).__name__}(n={self.n}, domain={dom})"

    def __len__(self) -> int:
        return self.n

    # -- points ------------------------------------------------------------------------
    def _points(self, x: ArrayLike, name: str = "x") -> np.ndarray:
        arr = _float_array(x, name)
        if self._space.dim == 1:
            if arr.ndim == 0:
                arr = arr.reshape(1)
            if arr.ndim != 1:
                raise ShapeError(f"{name}: expected shape (N,) points on {self.domain}, got {arr.shape}")
            return arr.reshape(-1, 1)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ShapeError(f"{name}: expected shape (N, 3) directions, got {arr.shape}")
        return arr

    def _grid(self, grid: Any) -> tuple[np.ndarray, np.ndarray]:
        if isinstance(grid, Grid):
            pts, w = grid.points, grid.weights
        elif isinstance(grid, tuple) and len(grid) == 2:
            pts, w = grid
        else:
            raise ArgumentError(f"grid: expected a ylm.basis.Grid or a (points, weights) pair, got {type(grid).__name__}")
        p = self._points(pts, "grid.points")
        w = _float_array(w, "grid.weights")
        if w.ndim != 1 or w.shape[0] != p.shape[0]:
            raise ShapeError(f"grid.weights: expected shape ({p.shape[0]},), got {w.shape}")
        return p, w

    # -- evaluation --------------------------------------------------------------------
    def eval(self, x: ArrayLike, *, threads: Optional[int] = None) -> np.ndarray:
        """Values of all basis functions.

        Parameters
        ----------
        x : array_like, (N,) in the domain, or (N, 3) directions on the sphere

        Returns
        -------
        ndarray, (N, n), float64
        """
        return self._space.eval(self._points(x), threads)  # type: ignore[no-any-return]

    def dual(self, x: ArrayLike, *, threads: Optional[int] = None) -> np.ndarray:
        """Values of the dual basis B̃ᵢ = Σⱼ (B⁻¹)ᵢⱼ Bⱼ, for which ⟨B̃ᵢ|Bⱼ⟩ = δᵢⱼ and
        cᵢ = ⟨G|B̃ᵢ⟩: (N, n)."""
        return self._space.eval_dual(self._points(x), threads)  # type: ignore[no-any-return]

    def synthesis(self, coeffs: ArrayLike, x: ArrayLike, *, threads: Optional[int] = None) -> np.ndarray:
        """Evaluate the approximation Σ cᵢ Bᵢ(x).

        Parameters
        ----------
        coeffs : array_like, (n,) or (n, C)
        x : array_like, (N,) or (N, 3)

        Returns
        -------
        ndarray, (N,) or (N, C), float64
        """
        c, flat = _channels(_float_array(coeffs, "coeffs"), self.n, "coeffs", f"for n = {self.n} basis functions")
        return _squeeze(self._space.synthesis(c, self._points(x), threads), flat)

    __call__ = synthesis

    # -- the Gram matrix ---------------------------------------------------------------
    def gram(self) -> np.ndarray:
        """The Gram matrix ⟨Bᵢ|Bⱼ⟩, exact (closed form or exact Gauss quadrature): (n, n)."""
        return self._space.gram()  # type: ignore[no-any-return]

    def gram_inverse(self) -> np.ndarray:
        """B⁻¹, (n, n), from the Cholesky factor (dense even when B is banded)."""
        return self._space.gram_inverse()  # type: ignore[no-any-return]

    @property
    def condition_number(self) -> float:
        """2-norm condition number of the Gram matrix (exact for n ≤ 1500, else a
        power-iteration estimate, which never overstates it)."""
        return float(self._space.condition_number()[0])

    def grid(self, level: int = 0) -> Grid:
        """The basis's own quadrature rule: level 0 integrates Bᵢ times any polynomial of
        degree ≤ 7 on each piece exactly; each further level doubles the resolution."""
        p, w = self._space.quadrature(int(level))
        return Grid(p[:, 0] if self._space.dim == 1 else p, w)

    @property
    def roughness(self) -> Optional[np.ndarray]:
        """The basis's natural diagonal roughness penalty (e.g. l²(l+1)²), or None."""
        return self._space.roughness()  # type: ignore[no-any-return]

    def _warn_condition(self, cond: float, what: str) -> None:
        if cond > CONDITION_WARN:
            warnings.warn(f"{what} has condition number {cond:.3g}; the coefficients may have lost many digits", ConditioningWarning, stacklevel=4)

    # -- coefficients --------------------------------------------------------------------
    def _callable(self, f: Callable[..., Any], kind: str, rtol: float, atol: float, threads: Optional[int]) -> FitResult:
        rec = _Recorder(f)
        c, err, converged, _level, evals = self._space.integrate_fn(rec, kind, rtol, atol, threads)
        if not converged:
            warnings.warn(
                f"adaptive quadrature did not reach rtol={rtol:g} (estimated error {err:.3g}); "
                "the function may be discontinuous or singular inside a cell",
                AccuracyWarning,
                stacklevel=3,
            )
        cond = 1.0 if self.orthonormal else self.condition_number
        if kind == "fit":
            self._warn_condition(cond, "the Gram matrix")
        flat = bool(rec.flat)
        method = {"fit": "project" if self.orthonormal else "gram", "project": "project", "inner": "inner"}[kind]
        return FitResult(_squeeze(c, flat), err, cond, method, self.n, bool(converged), int(evals))

    def _samples(self, values: ArrayLike, grid: Any, kind: str, threads: Optional[int]) -> FitResult:
        p, w = self._grid(grid)
        v, flat = _channels(_float_array(values, "values"), p.shape[0], "values", "(one per grid point)")
        c = self._space.integrate_samples(p, w, v, kind, threads)
        cond = 1.0 if self.orthonormal else self.condition_number
        if kind == "fit":
            self._warn_condition(cond, "the Gram matrix")
        method = {"fit": "project" if self.orthonormal else "gram", "project": "project", "inner": "inner"}[kind]
        return FitResult(_squeeze(c, flat), 0.0, cond, method, self.n, True, 0)

    def fit(
        self,
        data: Union[Callable[..., Any], ArrayLike],
        /,
        *,
        x: Optional[ArrayLike] = None,
        grid: Optional[Any] = None,
        weights: Optional[ArrayLike] = None,
        reg: float = 0.0,
        penalty: Union[None, str, ArrayLike] = None,
        method: str = "auto",
        rtol: float = 1e-10,
        atol: float = 0.0,
        full_output: bool = False,
        threads: Optional[int] = None,
    ) -> Any:
        """Best L2 coefficients: the Gram solve B c = b.

        Three sources of data:

        - ``fit(f)``: a callable ``f(x)`` taking points (N,) — or (N, 3) on the sphere — and
          returning (N,) or (N, C). ``b = ⟨G|Bᵢ⟩`` is integrated by the basis's Gauss rule,
          refined until two levels agree to ``rtol`` (relative, 2-norm) — the stated accuracy;
          an :class:`~ylm.errors.AccuracyWarning` says when the finest level did not.
        - ``fit(values, grid=g)``: samples on a quadrature rule (a :class:`Grid` such as
          ``basis.grid()`` or ``Grid.trapezoid(x)``, or ``(points, weights)``).
        - ``fit(values, x=points, weights=None, reg=0.0, penalty=None)``: scattered samples,
          by weighted least squares min Σ w (g − Σ cᵢBᵢ)² + reg·Σ dᵢ cᵢ², where ``penalty``
          ``d`` is None (ones), ``"roughness"`` (the basis's own, e.g. l²(l+1)²) or an array
          (n,). ``method``: ``"normal"`` (the normal equations, the discrete Gram system),
          ``"qr"`` (column-pivoted QR, for ill-conditioned problems), or ``"auto"``.

        On an orthonormal basis ``fit`` equals :meth:`project`.

        Returns
        -------
        ndarray (n,) or (n, C); or a :class:`FitResult` if ``full_output``.

        Raises
        ------
        ylm.errors.FunctionError
            The callable raised (its exception is the ``__cause__``), or returned a wrong
            shape or a non-finite value.
        ylm.errors.LinAlgError
            Rank-deficient least squares with ``reg = 0`` (the numerical rank is named).
        ylm.errors.ShapeError, ylm.errors.DirectionError, ylm.errors.ArgumentError
            Mismatched shapes, NaN samples, points outside the domain, bad weights.
        """
        if callable(data):
            if x is not None or grid is not None:
                raise ArgumentError("fit(f): give a callable alone, or samples with x= or grid=")
            r = self._callable(data, "fit", rtol, atol, threads)
        elif grid is not None:
            if x is not None:
                raise ArgumentError("give either grid= (quadrature samples) or x= (scattered samples), not both")
            r = self._samples(data, grid, "fit", threads)
        elif x is not None:
            r = self._lstsq(data, x, weights, reg, penalty, method, threads)
        else:
            raise ArgumentError("fit(values) needs x= (scattered samples) or grid= (samples on a quadrature rule)")
        return r if full_output else r.coeffs

    def _lstsq(self, values: ArrayLike, x: ArrayLike, weights: Optional[ArrayLike], reg: float, penalty: Any, method: str, threads: Optional[int]) -> FitResult:
        p = self._points(x)
        v, flat = _channels(_float_array(values, "values"), p.shape[0], "values", "(one per point)")
        w = None
        if weights is not None:
            w = _float_array(weights, "weights")
            if w.ndim != 1 or w.shape[0] != p.shape[0]:
                raise ShapeError(f"weights: expected shape ({p.shape[0]},), got {w.shape}")
        pen = None
        if isinstance(penalty, str):
            if penalty != "roughness":
                raise ArgumentError(f"penalty: expected None, 'roughness' or an array, got {penalty!r}")
            pen = self.roughness
            if pen is None:
                raise ArgumentError(f"the {self.name} basis has no natural roughness penalty; pass an array (n,)")
        elif penalty is not None:
            pen = _float_array(penalty, "penalty")
            if pen.shape != (self.n,):
                raise ShapeError(f"penalty: expected shape ({self.n},), got {pen.shape}")
        c, res, cond, rank, used = self._space.fit_scattered(p, v, w, float(reg), pen, method, threads)
        self._warn_condition(cond * cond if used == "normal" else cond, "the least-squares system")
        return FitResult(_squeeze(c, flat), _scalar(res, flat), cond, used, int(rank), True, 0)

    def project(
        self,
        data: Union[Callable[..., Any], ArrayLike],
        /,
        *,
        grid: Optional[Any] = None,
        rtol: float = 1e-10,
        atol: float = 0.0,
        full_output: bool = False,
        threads: Optional[int] = None,
    ) -> Any:
        """Coefficients cᵢ = ⟨G|Bᵢ⟩ of an orthonormal basis (no Gram solve).

        ``data`` is a callable (integrated adaptively, as in :meth:`fit`) or samples on
        ``grid``. On a basis that is not orthonormal this raises
        :class:`~ylm.errors.ArgumentError`: use :meth:`fit`, or :meth:`inner_products` for b.
        """
        if callable(data):
            r = self._callable(data, "project", rtol, atol, threads)
        elif grid is not None:
            r = self._samples(data, grid, "project", threads)
        else:
            raise ArgumentError("project(values) needs grid= (samples on a quadrature rule)")
        return r if full_output else r.coeffs

    def inner_products(self, data: Union[Callable[..., Any], ArrayLike], /, *, grid: Optional[Any] = None, rtol: float = 1e-10, atol: float = 0.0, threads: Optional[int] = None) -> np.ndarray:
        """The right-hand side bᵢ = ⟨G|Bᵢ⟩ of the Gram system, for any basis: (n,) or (n, C)."""
        if callable(data):
            return self._callable(data, "inner", rtol, atol, threads).coeffs  # type: ignore[no-any-return]
        if grid is None:
            raise ArgumentError("inner_products(values) needs grid=")
        return self._samples(data, grid, "inner", threads).coeffs  # type: ignore[no-any-return]

    # -- results -------------------------------------------------------------------------
    def l2_error(self, data: Union[Callable[..., Any], ArrayLike], coeffs: ArrayLike, /, *, grid: Optional[Any] = None, rtol: float = 1e-10, atol: float = 0.0, threads: Optional[int] = None) -> L2Error:
        """The L2 error ‖G − Σ cᵢBᵢ‖ over the domain, absolute and relative to ‖G‖.

        For a callable the integral ∫ (G − Σ cᵢBᵢ)² is evaluated directly (not as
        ‖G‖² − 2cᵀb + cᵀBc, which cancels) by Gauss quadrature refined until two levels
        agree to ``rtol``; for samples, by the rule ``grid``.
        """
        c, flat = _channels(_float_array(coeffs, "coeffs"), self.n, "coeffs", f"for n = {self.n} basis functions")
        if callable(data):
            a, r, _norm, converged = self._space.l2_error_fn(data, c, rtol, atol, threads)
            if not converged:
                warnings.warn("the L2-error quadrature did not converge to rtol", AccuracyWarning, stacklevel=2)
        else:
            if grid is None:
                raise ArgumentError("l2_error(values, coeffs) needs grid=")
            p, w = self._grid(grid)
            v, _ = _channels(_float_array(data, "values"), p.shape[0], "values", "(one per grid point)")
            if v.shape[1] != c.shape[1]:
                raise ShapeError(f"values have {v.shape[1]} channels but coeffs have {c.shape[1]}")
            a, r, _norm = self._space.l2_error_samples(p, w, v, c, threads)
        return L2Error(_scalar(a, flat), _scalar(r, flat))

    def product_integral(self, cf: ArrayLike, cg: ArrayLike) -> Any:
        """∫ F G = c_Fᵀ B c_G from coefficients (n,) or (n, C): a float, or (C,)."""
        a, flat = _channels(_float_array(cf, "cf"), self.n, "cf", f"for n = {self.n}")
        b, _ = _channels(_float_array(cg, "cg"), self.n, "cg", f"for n = {self.n}")
        return _scalar(self._space.product_integral(a, b), flat)


def _domain(domain: Sequence[float]) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in domain)
    except (TypeError, ValueError):
        raise ArgumentError(f"domain: expected a pair (a, b), got {domain!r}") from None
    return a, b


def _knots(knots: ArrayLike, name: str) -> list[float]:
    k = _float_array(knots, name)
    if k.ndim != 1:
        raise ShapeError(f"{name}: expected shape (K,), got {k.shape}")
    return [float(v) for v in k]


def _n(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ArgumentError(f"n: expected an integer number of basis functions, got {n!r}")
    return int(n)


class Tent(Basis):
    """Tent (hat) functions: piecewise-linear interpolation on knots.

    ``Tent(n, domain=(a, b))`` puts n uniform knots on [a, b]; ``Tent(knots=t)`` takes them
    (strictly increasing). Bᵢ(tⱼ) = δᵢⱼ. The Gram matrix is exact and tridiagonal:
    h·tridiag(1/6, 2/3, 1/6) on uniform knots, with h/3 at the two ends.
    """

    def __init__(self, n: Optional[int] = None, domain: Sequence[float] = (0.0, 1.0), *, knots: Optional[ArrayLike] = None) -> None:
        if knots is not None:
            if n is not None and n != len(np.asarray(knots)):
                raise ArgumentError(f"n = {n} does not match len(knots) = {len(np.asarray(knots))}")
            k = _knots(knots, "knots")
            super().__init__(_native.Space.tent_knots(k))
            self._knots = np.array(k)
        else:
            if n is None:
                raise ArgumentError("Tent needs n or knots=")
            super().__init__(_native.Space.tent_uniform(_n(n), *_domain(domain)))

    @property
    def knots(self) -> np.ndarray:
        """The knots (n,)."""
        if hasattr(self, "_knots"):
            return self._knots.copy()
        a, b = self.domain  # type: ignore[misc]
        return np.linspace(a, b, self.n)


class Box(Basis):
    """Box functions: indicators of n cells (piecewise-constant approximation).

    ``Box(n, domain=(a, b))`` for equal cells, ``Box(edges=e)`` for n = len(e) − 1 cells.
    The Gram matrix is diag(cell widths).
    """

    def __init__(self, n: Optional[int] = None, domain: Sequence[float] = (0.0, 1.0), *, edges: Optional[ArrayLike] = None) -> None:
        if edges is not None:
            e = _knots(edges, "edges")
            super().__init__(_native.Space.box_edges(e))
            self._edges = np.array(e)
        else:
            if n is None:
                raise ArgumentError("Box needs n or edges=")
            super().__init__(_native.Space.box_uniform(_n(n), *_domain(domain)))
            a, b = self.domain  # type: ignore[misc]
            self._edges = np.linspace(a, b, self.n + 1)

    @property
    def edges(self) -> np.ndarray:
        """The cell edges (n + 1,)."""
        return self._edges.copy()


class BSpline(Basis):
    """Cubic B-splines with clamped (end-repeated) knots.

    ``BSpline(n, domain=(a, b))``: n ≥ 4 functions on n − 2 uniform breakpoints;
    ``BSpline(knots=t)``: breakpoints t, n = len(t) + 2. Same functions as
    ``scipy.interpolate.BSpline`` on the knot vector [a, a, a, t..., b, b, b].
    """

    def __init__(self, n: Optional[int] = None, domain: Sequence[float] = (0.0, 1.0), *, knots: Optional[ArrayLike] = None) -> None:
        if knots is not None:
            k = _knots(knots, "knots")
            super().__init__(_native.Space.bspline_knots(k))
            self._breaks = np.array(k)
        else:
            if n is None:
                raise ArgumentError("BSpline needs n or knots=")
            super().__init__(_native.Space.bspline_uniform(_n(n), *_domain(domain)))
            a, b = self.domain  # type: ignore[misc]
            self._breaks = np.linspace(a, b, self.n - 2)

    @property
    def knots(self) -> np.ndarray:
        """The breakpoints (distinct knots), (n − 2,)."""
        return self._breaks.copy()

    @property
    def knot_vector(self) -> np.ndarray:
        """The full clamped knot vector [a, a, a, knots..., b, b, b], (n + 4,)."""
        k = self._breaks
        return np.concatenate([[k[0]] * 3, k, [k[-1]] * 3])


class Legendre(Basis):
    """Legendre polynomials of degree 0..n−1, orthonormal on [a, b]:
    Bₖ(x) = √((2k+1)/(b−a)) Pₖ(t), t = (2x − a − b)/(b − a)."""

    def __init__(self, n: int, domain: Sequence[float] = (-1.0, 1.0)) -> None:
        super().__init__(_native.Space.legendre(_n(n), *_domain(domain)))


class Chebyshev(Basis):
    """Chebyshev polynomials Tₖ(t), k < n, on [a, b] (t as for :class:`Legendre`). Not
    orthonormal in plain L2; their Gram matrix is dense, in closed form."""

    def __init__(self, n: int, domain: Sequence[float] = (-1.0, 1.0)) -> None:
        super().__init__(_native.Space.chebyshev(_n(n), *_domain(domain)))


class AssocLegendre(Basis):
    """Associated Legendre functions of fixed order m on [-1, 1], degrees l = m … m+n−1,
    normalised so that ∫₋₁¹ Bᵢ Bⱼ dx = δᵢⱼ: Bⱼ = √(2π) P̄ₗᵐ with ylm's orthonormal P̄
    (no Condon–Shortley phase)."""

    def __init__(self, n: int, m: int) -> None:
        super().__init__(_native.Space.assoc_legendre(_n(n), int(m)))
        self.m = int(m)


class SphericalHarmonics(Basis):
    """Real spherical harmonics y_l^m, l ≤ l_max, as a basis on the sphere:
    n = (l_max+1)², index i = l(l+1)+m, orthonormal (Gram = I).

    Points are directions (N, 3) (normalised on evaluation). The quadrature rule is the
    Gauss–Legendre product grid, exact for the Gram matrix.
    """

    def __init__(self, l_max: int, *, cs_phase: bool = True) -> None:
        super().__init__(_native.Space.spherical_harmonics(int(l_max), bool(cs_phase)))
        self.l_max = int(l_max)
        self.cs_phase = bool(cs_phase)

