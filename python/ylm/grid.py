"""Sphere grids with quadrature weights.

Ring grids (inputs of the fast transforms :func:`ylm.analysis` / :func:`ylm.synthesis`):

=====================================  =========================================  ======================
constructor                            rings                                      analysis exact for
=====================================  =========================================  ======================
``gauss_legendre(l_max, n_phi=None)``  l_max + 1 Gauss–Legendre rings              l_max (n_phi ≥ 2l_max+1)
``equiangular(n_theta, n_phi, "dh")``  Driscoll–Healy θ = πj/n (north pole)        n_theta/2 − 1
``equiangular(..., kind="cc")``        Clenshaw–Curtis θ = πj/(n−1) (both poles)   (n_theta − 1)/2
``equiangular(..., kind="fejer")``     Fejér θ = π(j+½)/n (no poles)               (n_theta − 1)/2
``equirect(height, width)``            pixel centres of a lat-long image           not exact (pixel rule)
``healpix(nside)``                     HEALPix ring scheme                         not exact (equal area)
=====================================  =========================================  ======================

Each ring grid exposes ``theta`` (n_rings,), ``phi`` (n_phi,) for uniform grids, ``weights``
(n_rings,) — the weight of each sample of the ring, including Δφ = 2π/n_phi, so that
``sum(weights * n_phi) == 4π`` — and ``shape``: (n_rings, n_phi), or (n_pixels,) for HEALPix
(ring order). Samples have that shape, plus a trailing channel axis if any.

Point sets for scattered work (:class:`PointSet`, equal weights 4π/N): :func:`fibonacci`
and :func:`monte_carlo` (stratified, fixed seed, so results are deterministic).

Angles and axes: θ colatitude from +z, φ azimuth from +x towards +y (docs/CONVENTIONS.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import _native
from .errors import ArgumentError

__all__ = ["RingGrid", "PointSet", "gauss_legendre", "equiangular", "equirect", "healpix", "fibonacci", "monte_carlo"]


def _count(v: Any, name: str, minimum: int = 1) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum:
        raise ArgumentError(f"{name}: expected an integer >= {minimum}, got {v!r}")
    return int(v)


class RingGrid:
    """An iso-latitude ring grid (see the module docs). Immutable."""

    def __init__(self, native: Any) -> None:
        self._g = native
        self._shape: Optional[tuple[int, ...]] = None

    @property
    def kind(self) -> str:
        """"gauss_legendre", "dh", "cc", "fejer", "equirect" or "healpix"."""
        return str(self._g.kind)

    @property
    def theta(self) -> np.ndarray:
        """Ring colatitudes (n_rings,), radians."""
        return self._g.theta  # type: ignore[no-any-return]

    @property
    def n_phi(self) -> np.ndarray:
        """Samples per ring (n_rings,)."""
        return np.asarray(self._g.n_phi, dtype=np.int64)

    @property
    def phi0(self) -> np.ndarray:
        """Azimuth of the first sample of each ring (n_rings,)."""
        return self._g.phi0  # type: ignore[no-any-return]

    @property
    def phi(self) -> np.ndarray:
        """Sample azimuths (n_phi,) of a grid whose rings all share them."""
        n = self.n_phi
        p0 = self.phi0
        if not (np.all(n == n[0]) and np.all(p0 == p0[0])):
            raise ArgumentError(f"the {self.kind} grid has rings with different azimuths; use ring_phi(r)")
        return p0[0] + 2 * np.pi * np.arange(n[0]) / n[0]

    def ring_phi(self, r: int) -> np.ndarray:
        """Azimuths of ring r."""
        n = int(self.n_phi[r])
        return self.phi0[r] + 2 * np.pi * np.arange(n) / n

    @property
    def weights(self) -> np.ndarray:
        """Quadrature weight of each sample of a ring, including Δφ (n_rings,)."""
        return self._g.weights  # type: ignore[no-any-return]

    @property
    def n_rings(self) -> int:
        return int(self.theta.shape[0])

    @property
    def size(self) -> int:
        """Total number of samples."""
        return int(self._g.n_samples)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the samples: (n_rings, n_phi), or (n_samples,) for HEALPix."""
        # computed once (the grid is immutable): transforms read it on every call
        if self._shape is None:
            n = self.n_phi
            self._shape = (self.n_rings, int(n[0])) if np.all(n == n[0]) else (self.size,)
        return self._shape

    @property
    def exact_l_max(self) -> Optional[int]:
        """Largest band limit that analysis integrates exactly, or None (pixel grids)."""
        return self._g.exact_l_max  # type: ignore[no-any-return]

    @property
    def analysis_l_max(self) -> int:
        """Largest l_max :func:`ylm.analysis` accepts on this grid."""
        return int(self._g.analysis_l_max)

    def directions(self) -> np.ndarray:
        """Unit directions of the samples, ``shape + (3,)``."""
        return self._g.directions().reshape(self.shape + (3,))  # type: ignore[no-any-return]

    def sample_weights(self) -> np.ndarray:
        """The weight of every sample, ``shape``."""
        return np.repeat(self.weights, self.n_phi).reshape(self.shape)

    def __repr__(self) -> str:
        return f"RingGrid({self.kind}, shape={self.shape})"


@dataclass(frozen=True)
class PointSet:
    """Scattered directions (N, 3) with quadrature weights (N,)."""

    dirs: np.ndarray
    weights: np.ndarray

    @property
    def shape(self) -> tuple[int]:
        return (int(self.dirs.shape[0]),)

    def directions(self) -> np.ndarray:
        return self.dirs


def gauss_legendre(l_max: int, n_phi: Optional[int] = None) -> RingGrid:
    """The Gauss–Legendre grid for band limit ``l_max``: l_max + 1 rings at the roots of
    P_{l_max+1}(cos θ), ``n_phi`` (default 2·l_max + 2) samples per ring from φ = 0.
    Analysis on it is exact for l ≤ l_max."""
    l_max = _count(l_max, "l_max", 0)
    n = 2 * l_max + 2 if n_phi is None else _count(n_phi, "n_phi")
    return RingGrid(_native.Grid.gauss_legendre(l_max + 1, n))


def equiangular(n_theta: int, n_phi: int, kind: str = "dh") -> RingGrid:
    """Equiangular grid: ``kind`` "dh" (Driscoll–Healy, n_theta even, rings θ = πj/n_theta),
    "cc" (Clenshaw–Curtis, θ = πj/(n_theta − 1), both poles) or "fejer" (θ = π(j+½)/n_theta),
    with exact quadrature weights."""
    return RingGrid(_native.Grid.equiangular(_count(n_theta, "n_theta"), _count(n_phi, "n_phi"), str(kind)))


def equirect(height: int, width: int) -> RingGrid:
    """The pixel-centre grid of a (height, width) lat-long image, row 0 at the north pole,
    column 0 starting at φ = 0 (centre φ = π/width). Weights are the exact solid angles of the
    pixels (row bands), so they total 4π; analysis is the integral of the image under that
    pixel rule (not exact for band-limited data)."""
    return RingGrid(_native.Grid.equirect(_count(height, "height"), _count(width, "width")))


def healpix(nside: int) -> RingGrid:
    """HEALPix in the ring scheme: 12·nside² equal-area pixels, weight 4π/N_pix; samples are
    (12·nside²,) in ring order (as healpy's RING ordering)."""
    return RingGrid(_native.Grid.healpix(_count(nside, "nside")))


def fibonacci(n: int) -> PointSet:
    """n Fibonacci-spiral directions, weights 4π/n."""
    n = _count(n, "n")
    return PointSet(_native.fibonacci(n), np.full(n, 4 * np.pi / n))


def monte_carlo(n: int, seed: int = 0) -> PointSet:
    """About n stratified random directions (n_z × n_phi equal-area cells with n_z ≈ √(n/2),
    one uniform sample each) from a fixed-seed generator: deterministic; weights 4π/N."""
    n = _count(n, "n")
    nz = max(1, int(round(math.sqrt(n / 2))))
    nphi = max(1, int(round(n / nz)))
    d = _native.stratified(nz, nphi, int(seed) & (2**64 - 1))
    return PointSet(d, np.full(d.shape[0], 4 * np.pi / d.shape[0]))
