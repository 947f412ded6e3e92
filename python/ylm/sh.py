"""Real spherical harmonics: evaluation, gradients, and the flat index.

Conventions (docs/CONVENTIONS.md): orthonormal real harmonics
:math:`y_l^m`, flat index ``i = l(l+1)+m``, θ polar from +z, φ azimuth from +x towards +y,
Condon–Shortley phase on by default (``cs_phase=True``).
"""

from __future__ import annotations

import operator
from typing import Literal, Optional, Tuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _native
from .errors import DTypeError, ShapeError

__all__ = ["eval", "eval_angles", "index", "lm", "count", "MAX_L_MAX"]

#: Largest supported ``l_max`` (one point at this degree is 2 GiB of float64 output).
MAX_L_MAX: int = _native.MAX_L_MAX

_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))


def _as_float_array(a: ArrayLike, name: str) -> NDArray[np.floating]:
    """float32 and float64 are kept; integers and bools become float64; others are a TypeError."""
    arr = np.asarray(a)
    if arr.dtype in _FLOATS:
        return np.ascontiguousarray(arr)
    if arr.dtype.kind in "iub":
        return np.ascontiguousarray(arr, dtype=np.float64)
    raise DTypeError(f"{name}: expected float32 or float64 (or integers, converted to float64), got {arr.dtype}")


def _l_max(l_max: int) -> int:
    try:
        l_max = operator.index(l_max)
    except TypeError:
        raise DTypeError(f"l_max: expected an integer, got {type(l_max).__name__}") from None
    return _native.check_l_max(l_max)


def _outputs(shape_n: int, l_max: int, dtype: np.dtype, grad: bool, out: object):
    n = count(l_max)
    if out is None:
        values = np.empty((shape_n, n), dtype=dtype)
        grads = np.empty((shape_n, 3, n), dtype=dtype) if grad else None
        return values, grads
    if grad:
        if not (isinstance(out, tuple) and len(out) == 2):
            raise ShapeError("out: with grad=True, expected a pair (values, gradients)")
        values, grads = out
    else:
        values, grads = out, None
    for a, what in ((values, "out (values)"), (grads, "out (gradients)")):
        if a is None:
            continue
        if not isinstance(a, np.ndarray):
            raise ShapeError(f"{what}: expected a numpy array, got {type(a).__name__}")
        if a.dtype != dtype:
            raise DTypeError(f"{what}: expected dtype {dtype} (the input's), got {a.dtype}")
    return values, grads


@overload
def eval(dirs: ArrayLike, l_max: int, *, grad: Literal[False] = ..., cs_phase: bool = ...,
         out: Optional[np.ndarray] = ..., threads: Optional[int] = ...) -> np.ndarray: ...
@overload
def eval(dirs: ArrayLike, l_max: int, *, grad: Literal[True], cs_phase: bool = ...,
         out: Optional[Tuple[np.ndarray, np.ndarray]] = ..., threads: Optional[int] = ...) -> Tuple[np.ndarray, np.ndarray]: ...
def eval(dirs, l_max, *, grad=False, cs_phase=True, out=None, threads=None):  # noqa: A001
    """Evaluate all real spherical harmonics of degree ``0 <= l <= l_max``.

    Parameters
    ----------
    dirs : array_like, shape (N, 3), float32 or float64
        Directions (x, y, z). Non-unit vectors are normalised; a zero vector, NaN or
        infinity raises :class:`~ylm.errors.DirectionError` naming the row. Integer input is
        converted to float64. Any memory order is accepted (C order avoids a copy).
    l_max : int
        Largest degree, ``0 <= l_max <= MAX_L_MAX``.
    grad : bool, keyword-only
        Also return the gradient of :math:`y_l^m(\\mathbf r/|\\mathbf r|)` at each input
        point (the surface gradient for unit input).
    cs_phase : bool, keyword-only
        Include the Condon–Shortley phase :math:`(-1)^m` (default, as Green, Sloan and
        DirectXMath). ``False`` gives the convention of Ramamoorthi–Hanrahan, three.js and
        sphericart.
    out : ndarray or (ndarray, ndarray), optional, keyword-only
        Preallocated C-contiguous output(s) of the shapes and dtype below; returned as is.
    threads : int, optional, keyword-only
        Number of threads; ``None`` (or 0) means all cores. Results are bit-identical for
        any value.

    Returns
    -------
    values : ndarray, shape (N, (l_max+1)**2), dtype of ``dirs``
        ``values[k, l*(l+1)+m]`` is :math:`y_l^m` at direction ``k``.
    gradients : ndarray, shape (N, 3, (l_max+1)**2), only if ``grad=True``
        ``gradients[k, c, i]`` is the derivative along axis ``c`` (x, y, z).

    Raises
    ------
    DTypeError, ShapeError, DirectionError, LMaxError
        See :mod:`ylm.errors`.

    Notes
    -----
    float64 is accurate to ``l_max >= 4096`` (absolute error below 1e-10 on the orthonormal
    scale at least 0.01 rad from a pole, exact values at the poles); float32 computes in
    float64 above ``l_max = 16`` so that it stays within 1e-5 of float64 at any degree.
    """
    l_max = _l_max(l_max)
    arr = _as_float_array(dirs, "dirs")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ShapeError(f"dirs: expected shape (N, 3), got {arr.shape}")
    values, grads = _outputs(arr.shape[0], l_max, arr.dtype, grad, out)
    # fresh=True: the arrays were just allocated here, so ordinary stores are faster
    # than streaming ones (see Stores in crates/ylm-core/src/sh/mod.rs).
    _native.sh_eval_into(arr, l_max, bool(cs_phase), values, grads, threads, out is None)
    return (values, grads) if grad else values


def eval_angles(theta: ArrayLike, phi: ArrayLike, l_max: int, *, grad: bool = False,
                cs_phase: bool = True, out=None, threads: Optional[int] = None):
    """Evaluate all real SH of degree ``0..l_max`` at angles.

    Parameters
    ----------
    theta, phi : array_like, shape (N,), float32 or float64
        Polar angle θ from +z and azimuth φ from +x towards +y, in radians; the direction is
        (sin θ cos φ, sin θ sin φ, cos θ). Both must have the same dtype.
    l_max, grad, cs_phase, out, threads
        As in :func:`eval`; the gradient is the Cartesian surface gradient.

    Returns
    -------
    values : ndarray, shape (N, (l_max+1)**2)
    gradients : ndarray, shape (N, 3, (l_max+1)**2), only if ``grad=True``
    """
    l_max = _l_max(l_max)
    t = _as_float_array(theta, "theta")
    p = _as_float_array(phi, "phi")
    if t.ndim != 1 or p.shape != t.shape:
        raise ShapeError(f"theta, phi: expected two arrays of shape (N,), got {t.shape} and {p.shape}")
    if p.dtype != t.dtype:
        raise DTypeError(f"phi: expected the dtype of theta ({t.dtype}), got {p.dtype}")
    values, grads = _outputs(t.shape[0], l_max, t.dtype, grad, out)
    _native.sh_eval_angles_into(t, p, l_max, bool(cs_phase), values, grads, threads, out is None)
    return (values, grads) if grad else values


def index(l: int, m: int) -> int:
    """Flat index ``i = l(l+1) + m`` of :math:`y_l^m` (``0 <= l``, ``|m| <= l``)."""
    return _native.index(operator.index(l), operator.index(m))


def lm(i: int) -> Tuple[int, int]:
    """Inverse of :func:`index`: ``l = floor(sqrt(i))``, ``m = i - l(l+1)``."""
    i = operator.index(i)
    if i < 0:
        from .errors import IndexError_
        raise IndexError_(f"flat index must be >= 0, got {i}")
    return _native.lm(i)


def count(l_max: int) -> int:
    """Number of real SH of degree ``0..l_max``: ``(l_max+1)**2``."""
    l_max = _l_max(l_max)
    return (l_max + 1) ** 2


def legendre_column(m: int, l_max: int, theta: ArrayLike) -> np.ndarray:
    """Fully normalised :math:`\\bar P_l^m(\\cos\\theta)`, one ``m``, ``l = m..l_max`` (float64).

    Without the Condon–Shortley phase and the :math:`\\sqrt2` of real harmonics, so that
    :math:`2\\pi\\int \\bar P_l^m \\bar P_{l'}^m \\,d\\cos\\theta = \\delta_{ll'}`. Uses the same
    scaled recurrence as :func:`eval` at high degree.

    Returns
    -------
    ndarray, shape (N, l_max - m + 1), column ``j`` is ``l = m + j``.
    """
    t = np.ascontiguousarray(theta, dtype=np.float64)
    return _native.plm_column(operator.index(m), _l_max(l_max), t)
