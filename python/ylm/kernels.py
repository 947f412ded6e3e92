"""Zonal (axially symmetric) kernels and convolution with them.

A kernel k(ω·ω') that depends only on the angle between directions acts on SH
coefficients degree by degree (the Funk–Hecke theorem):

    (k ⋆ f)_lm = â_l · f_lm,    â_l = 2π ∫₋₁¹ k(t) P_l(t) dt = √(4π/(2l+1)) · k_l0,

with k_l0 the kernel's zonal coefficients about +z (Ramamoorthi & Hanrahan 2001, eq. 7–9).
:class:`ZonalKernel` holds â (l_max+1,). Built in, in closed form for any l:

- :func:`clamped_cosine` — max(cos θ, 0): â = π, 2π/3, π/4, 0, −π/24, 0, π/64, …
  Convolving radiance with it gives **irradiance**; divide by π for Lambertian exit radiance.
- :func:`phong` — max(cos θ, 0)^p, optionally normalised to unit integral.
- :func:`gaussian` — the spherical heat kernel â_l = exp(−l(l+1)σ²/2) (healpy's
  ``gauss_beam`` convention), a_0 = 1 so the mean is kept.
- :func:`from_function` — any k(t), by Gauss–Legendre quadrature; :func:`from_zonal` —
  from coefficients k_l0.

:func:`convolve` (also ``ylm.convolve``) applies a kernel to coefficients (n,) or (n, C).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional

import numpy as np

from . import _native
from .errors import ShapeError
from .products import _coeffs, _l_max, _restore

__all__ = ["ZonalKernel", "clamped_cosine", "phong", "gaussian", "from_function", "from_zonal",
           "funk_hecke", "convolve"]


class ZonalKernel:
    """A zonal kernel by its Funk–Hecke factors ``a_hat`` (l_max+1,)."""

    __slots__ = ("a_hat",)

    def __init__(self, a_hat: Any):
        a = np.ascontiguousarray(a_hat, dtype=np.float64)
        if a.ndim != 1 or a.size == 0:
            raise ShapeError(f"a_hat: expected shape (l_max+1,), got {a.shape}")
        self.a_hat = a
        self.a_hat.setflags(write=False)

    @property
    def l_max(self) -> int:
        return self.a_hat.size - 1

    @property
    def zonal_coefficients(self) -> np.ndarray:
        """k_l0 = â_l · √((2l+1)/4π), the kernel's SH coefficients about +z, (l_max+1,)."""
        l = np.arange(self.a_hat.size)
        return self.a_hat * np.sqrt((2 * l + 1) / (4 * math.pi))

    def apply(self, coeffs: Any) -> np.ndarray:
        """Convolve coefficients (n,) or (n, C) (their l_max ≤ the kernel's)."""
        return convolve(coeffs, self)

    def __call__(self, coeffs: Any) -> np.ndarray:
        return self.apply(coeffs)

    def __repr__(self) -> str:
        return f"ZonalKernel(l_max={self.l_max}, a_hat[:4]={self.a_hat[:4].tolist()})"


def funk_hecke(l: Any) -> Any:
    """√(4π/(2l+1)): â_l = funk_hecke(l) · k_l0."""
    return np.sqrt(4 * math.pi / (2 * np.asarray(l) + 1))


def clamped_cosine(l_max: int) -> ZonalKernel:
    """max(cos θ, 0): the irradiance kernel (exact closed form, any l)."""
    return ZonalKernel(_native.kernel_clamped_cosine(int(l_max)))


def phong(p: float, l_max: int, *, normalized: bool = True) -> ZonalKernel:
    """max(cos θ, 0)^p for real p > −1; ``normalized`` scales by (p+1)/(2π) (unit integral)."""
    return ZonalKernel(_native.kernel_phong(float(p), int(l_max), normalized))


def gaussian(sigma: float, l_max: int) -> ZonalKernel:
    """The spherical Gaussian (heat kernel) of angular width ``sigma`` radians:
    â_l = exp(−l(l+1)σ²/2)."""
    return ZonalKernel(_native.kernel_gaussian(float(sigma), int(l_max)))


def from_function(k: Callable[[np.ndarray], Any], l_max: int, *, n_nodes: Optional[int] = None) -> ZonalKernel:
    """A kernel k(t), t = cos θ ∈ [−1, 1], by Gauss–Legendre quadrature (default
    4(l_max+1)+64 nodes). ``k`` is called once with the array of nodes. Kinks converge
    slowly: prefer a built-in for max(t, 0)-like kernels."""
    return ZonalKernel(_native.kernel_from_function(k, int(l_max), n_nodes))


def from_zonal(k_l0: Any) -> ZonalKernel:
    """From the kernel's zonal coefficients k_l0 (l_max+1,) about +z."""
    return ZonalKernel(_native.kernel_from_zonal(np.ascontiguousarray(k_l0, dtype=np.float64)))


def convolve(coeffs: Any, kernel: Any) -> np.ndarray:
    """(k ⋆ f)_lm = â_l f_lm for coefficients (n,) or (n, C); ``kernel`` is a
    :class:`ZonalKernel` or its â array."""
    a_hat = kernel.a_hat if isinstance(kernel, ZonalKernel) else np.ascontiguousarray(kernel, dtype=np.float64)
    c, flat, dt = _coeffs(coeffs, "coeffs")
    _l_max(c.shape[0], "coeffs")
    return _restore(_native.convolve(c, a_hat), flat, dt)
