"""SH coefficients in the conventions of peer libraries, both ways.

ylm's coefficients (docs/CONVENTIONS.md) are float64 arrays ``(n,)`` or ``(n, C)``,
``n = (l_max+1)**2``, flat index ``i = l(l+1)+m``, orthonormal real harmonics (``m < 0`` the
sine family), Condon–Shortley phase when ``cs_phase=True`` (the default), +z up. Each
function here is an exact linear map (a scale per degree, a sign, or an exact rotation), so
``from_x(to_x(c))`` gives ``c`` back to rounding (a few ulps). The maths is in
``crates/ylm-core/src/convention.rs``; ``ylm convert`` does the same on files.

==============  =========================================  ===================================
peer            layout                                     basis
==============  =========================================  ===================================
pyshtools       ``cilm`` (2, L+1, L+1) or (C, 2, L+1, L+1)  ``'4pi'``, ``'ortho'``, ``'schmidt'``,
                ``[0,l,m]`` cosine, ``[1,l,m]`` sine        ``'unnorm'``; ``csphase=1`` (no CS,
                                                           pyshtools' default) or ``-1``
healpy, ducc0   complex128 (n_alm,) or (C, n_alm),          orthonormal complex Y_lm with the CS
                m >= 0, index ``m(2L+1-m)/2 + l``           phase; real field
e3nn            (n,) or (n, C), ylm's order                 real, no CS, polar axis y:
                                                           ``Y_e3nn(x, y, z) = y(z, x, y)``;
                                                           ``'integral'``, ``'component'``, ``'norm'``
sphericart      (n,) or (n, C), ylm's order                 ylm's basis without the CS phase
==============  =========================================  ===================================

Examples
--------
>>> import numpy as np, ylm
>>> c = np.arange(9.0)
>>> cilm = ylm.conventions.to_pyshtools(c, normalization="ortho")
>>> cilm.shape
(2, 3, 3)
>>> np.allclose(ylm.conventions.from_pyshtools(cilm, normalization="ortho"), c)
True
"""

from __future__ import annotations

from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike

from . import _native
from .errors import ArgumentError, DTypeError, ShapeError

__all__ = [
    "set_cs_phase",
    "to_pyshtools",
    "from_pyshtools",
    "to_healpy",
    "from_healpy",
    "to_e3nn",
    "from_e3nn",
    "to_sphericart",
    "from_sphericart",
    "UNNORM_L_MAX",
]

#: Largest degree of pyshtools' ``'unnorm'`` normalisation: the factors
#: ``sqrt((l+m)!/(l-m)!)`` overflow float64 at l = 151 (see the Rust docs of
#: ``ylm_core::convention::UNNORM_L_MAX``).
UNNORM_L_MAX: int = _native.UNNORM_L_MAX


def _real(a: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu" or arr.dtype.itemsize < 4 and arr.dtype.kind == "f":
        raise DTypeError(f"{name}: expected real float32 or float64 (or integers), got {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ArgumentError(f"{name}: expected finite values, got {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    return arr


def _rows(c: ArrayLike, name: str = "coeffs") -> Tuple[np.ndarray, int, int]:
    """(n,) or (n, C) → (flat float64, l_max, C)."""
    arr = _real(c, name)
    if arr.ndim not in (1, 2) or (arr.ndim == 2 and arr.shape[1] == 0):
        raise ShapeError(f"{name}: expected shape (n,) or (n, C) with n = (l_max+1)**2, got {arr.shape}")
    n = arr.shape[0]
    l = int(round(np.sqrt(n)))
    if n == 0 or l * l != n:
        raise ShapeError(f"{name}: expected n = (l_max+1)**2 rows (1, 4, 9, 16, ...), got shape {arr.shape}")
    return arr.ravel(), l - 1, 1 if arr.ndim == 1 else arr.shape[1]


def _shape_rows(flat: np.ndarray, like_ndim: int, n: int, c: int) -> np.ndarray:
    return flat if like_ndim == 1 else flat.reshape(n, c)


def _csphase(csphase: int) -> bool:
    if csphase not in (1, -1):
        raise ArgumentError(f"csphase: expected 1 (no Condon-Shortley phase, pyshtools' default) or -1, got {csphase!r}")
    return csphase == -1


def set_cs_phase(c: ArrayLike, cs_phase: bool, *, from_cs_phase: bool = True) -> np.ndarray:
    """Coefficients ``c`` (phase ``from_cs_phase``) in phase ``cs_phase``.

    The two bases differ by :math:`(-1)^m` on every :math:`m \\ne 0` (docs/CONVENTIONS.md,
    "Condon–Shortley phase"), so this flips the sign of every odd-m coefficient when the two
    flags differ, and copies otherwise. ``c``: (n,) or (n, C); returns float64, same shape.
    """
    flat, l, k = _rows(c)
    out = _native.conv_set_cs_phase(flat, l, k, bool(from_cs_phase), bool(cs_phase))
    return _shape_rows(out, np.ndim(c), (l + 1) ** 2, k)


def to_pyshtools(c: ArrayLike, *, normalization: str = "4pi", csphase: int = 1, cs_phase: bool = True) -> np.ndarray:
    """pyshtools ``cilm`` of ylm's coefficients ``c`` (phase ``cs_phase``).

    Parameters
    ----------
    c : array_like, shape (n,) or (n, C)
        ylm's coefficients.
    normalization : {'4pi', 'ortho', 'schmidt', 'unnorm'}, keyword-only
        pyshtools' ``normalization`` (default '4pi', as pyshtools). ``'unnorm'`` is limited
        to ``l_max <= UNNORM_L_MAX``.
    csphase : {1, -1}, keyword-only
        pyshtools' ``csphase``: 1 (default) excludes the Condon–Shortley phase, -1 includes it.
    cs_phase : bool, keyword-only
        The phase of ``c``.

    Returns
    -------
    cilm : ndarray, float64, shape (2, L+1, L+1) for (n,) input, (C, 2, L+1, L+1) for (n, C)
        ``cilm[0, l, m]`` multiplies :math:`\\bar P_l^m(\\cos\\theta)\\cos m\\phi`,
        ``cilm[1, l, m]`` :math:`\\bar P_l^m(\\cos\\theta)\\sin m\\phi`, as
        ``pyshtools.SHCoeffs.from_array(cilm, normalization=..., csphase=...)`` reads it.
        With ylm's orthonormal :math:`y_{lm}`, pyshtools' :math:`Y_{lm} = y_{lm}/s_{lm}`,
        :math:`s = 1, 1/\\sqrt{4\\pi}, \\sqrt{(2l+1)/4\\pi}`, or
        :math:`\\sqrt{(2-\\delta_{m0})(2l+1)/4\\pi\\,(l-m)!/(l+m)!}`, and ``cilm = s c``.
    """
    flat, l, k = _rows(c)
    out = _native.conv_to_pyshtools(flat, l, k, bool(cs_phase), str(normalization), _csphase(csphase))
    return out.reshape((2, l + 1, l + 1) if np.ndim(c) == 1 else (k, 2, l + 1, l + 1))


def from_pyshtools(cilm: ArrayLike, *, normalization: str = "4pi", csphase: int = 1, cs_phase: bool = True) -> np.ndarray:
    """ylm's coefficients (phase ``cs_phase``) of a pyshtools ``cilm`` array.

    The inverse of :func:`to_pyshtools`: ``cilm`` (2, L+1, L+1) gives (n,), (C, 2, L+1, L+1)
    gives (n, C). Entries without a harmonic (``cilm[1, l, 0]``, ``m > l``) must be 0
    (:class:`~ylm.errors.ArgumentError` otherwise). ``pyshtools.SHCoeffs`` objects: pass
    ``coeffs.coeffs`` with ``coeffs.normalization`` and ``coeffs.csphase``.
    """
    arr = _real(cilm, "cilm")
    if arr.ndim == 3:
        k = 1
    elif arr.ndim == 4 and arr.shape[0] > 0:
        k = arr.shape[0]
    else:
        raise ShapeError(f"cilm: expected shape (2, L+1, L+1) or (C, 2, L+1, L+1), got {arr.shape}")
    w = arr.shape[-1]
    if arr.shape[-3:] != (2, w, w) or w == 0:
        raise ShapeError(f"cilm: expected shape (2, L+1, L+1) or (C, 2, L+1, L+1), got {arr.shape}")
    out = _native.conv_from_pyshtools(arr.ravel(), w - 1, k, str(normalization), _csphase(csphase), bool(cs_phase))
    return out if arr.ndim == 3 else out.reshape(w * w, k)


def to_healpy(c: ArrayLike, *, cs_phase: bool = True) -> np.ndarray:
    """healpy / ducc0 complex :math:`a_{lm}` of the real function ylm's ``c`` describes.

    Returns complex128 (n_alm,) for (n,) input, (C, n_alm) for (n, C) (healpy's and ducc0's
    layout for several maps), ``n_alm = (L+1)(L+2)/2``, index ``m(2L+1-m)/2 + l``
    (``healpy.Alm.getidx``): :math:`a_{l0} = c_{l0}`,
    :math:`a_{lm} = (c_{l,m} - i\\,c_{l,-m})/\\sqrt2` in the CS basis (docs/CONVENTIONS.md,
    "Transforms").
    """
    flat, l, k = _rows(c)
    out = _native.conv_to_healpy(flat, l, k, bool(cs_phase)).view(np.complex128)
    return out if np.ndim(c) == 1 else out.reshape(k, -1)


def from_healpy(alm: ArrayLike, *, cs_phase: bool = True, m0_imag_tol: float = 1e-10) -> np.ndarray:
    """ylm's coefficients (phase ``cs_phase``) of healpy / ducc0 :math:`a_{lm}` of a real field.

    ``alm``: complex (n_alm,) → (n,), or (C, n_alm) → (n, C). A real field has real
    :math:`a_{l0}`; an imaginary part above ``m0_imag_tol`` × max |a_lm| (per channel) is an
    :class:`~ylm.errors.ArgumentError` (it would be an imaginary function), smaller ones are
    dropped; ``m0_imag_tol=np.inf`` always drops them.
    """
    arr = np.asarray(alm)
    if arr.dtype.kind != "c":
        raise DTypeError(f"alm: expected complex a_lm (complex128, as healpy and ducc0), got {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.complex128)
    if arr.ndim not in (1, 2) or arr.shape[-1] == 0 or (arr.ndim == 2 and arr.shape[0] == 0):
        raise ShapeError(f"alm: expected shape (n_alm,) or (C, n_alm), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ArgumentError("alm: expected finite values, got NaN or infinity")
    na = arr.shape[-1]
    l = int(round((np.sqrt(8 * na + 1) - 3) / 2))
    if (l + 1) * (l + 2) // 2 != na:
        raise ShapeError(f"alm: expected n_alm = (l_max+1)(l_max+2)/2 (1, 3, 6, 10, ...), got shape {arr.shape}")
    k = 1 if arr.ndim == 1 else arr.shape[0]
    out = _native.conv_from_healpy(arr.view(np.float64).ravel(), l, k, bool(cs_phase), float(m0_imag_tol))
    return out if arr.ndim == 1 else out.reshape((l + 1) ** 2, k)


def to_e3nn(c: ArrayLike, *, normalization: str = "integral", cs_phase: bool = True) -> np.ndarray:
    """e3nn coefficients of ylm's ``c``: same shape, ylm's flat order (e3nn's irreps
    ``0e + 1o + 2e + ...`` concatenated), such that ``Y @ e`` with e3nn's
    ``spherical_harmonics(..., normalize=True, normalization=normalization)`` output ``Y``
    (N, n) is the function ``c`` describes.

    e3nn's real harmonics have no CS phase and y as the polar axis:
    :math:`Y^{e3nn}(x, y, z) = s_l\\,y(z, x, y)` with :math:`s_l = 1` ('integral', e3nn's
    default), :math:`\\sqrt{4\\pi}` ('component', e3nn-jax's default) or
    :math:`\\sqrt{4\\pi/(2l+1)}` ('norm'); the axis permutation is the proper rotation
    (x, y, z) → (z, x, y), applied band by band (:class:`ylm.Rotation`).
    """
    flat, l, k = _rows(c)
    out = _native.conv_to_e3nn(flat, l, k, bool(cs_phase), str(normalization))
    return _shape_rows(out, np.ndim(c), (l + 1) ** 2, k)


def from_e3nn(e: ArrayLike, *, normalization: str = "integral", cs_phase: bool = True) -> np.ndarray:
    """ylm's coefficients (phase ``cs_phase``) of e3nn coefficients ``e``; the inverse of
    :func:`to_e3nn`."""
    flat, l, k = _rows(e, "e")
    out = _native.conv_from_e3nn(flat, l, k, str(normalization), bool(cs_phase))
    return _shape_rows(out, np.ndim(e), (l + 1) ** 2, k)


def to_sphericart(c: ArrayLike, *, cs_phase: bool = True) -> np.ndarray:
    """sphericart coefficients of ylm's ``c``: ylm's order and normalisation without the CS
    phase, so that ``sphericart.SphericalHarmonics(l_max).compute(xyz) @ s`` is the function
    ``c`` describes. Same shape as ``c``."""
    return set_cs_phase(c, False, from_cs_phase=cs_phase)


def from_sphericart(s: ArrayLike, *, cs_phase: bool = True) -> np.ndarray:
    """ylm's coefficients (phase ``cs_phase``) of sphericart coefficients ``s``."""
    return set_cs_phase(s, cs_phase, from_cs_phase=False)
