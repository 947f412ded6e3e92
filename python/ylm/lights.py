"""Analytic lights projected exactly onto SH, and lighting analysis.

Every light returns radiance coefficients (n,) for unit radiance (or intensity), or
(n, C) when a ``colour`` (C,) is given. Directions point **towards** the light, in ylm's
frame (docs/CONVENTIONS.md); they need not be unit length.

- :func:`directional` — a delta light, c_lm = y_lm(d). ``normalization="directxmath"``
  scales it as DirectXMath's ``XMSHEvalDirectionalLight``, so that a white Lambertian surface
  facing the light exits radiance 1 through the degree-l_max irradiance.
- :func:`cone` — radiance 1 inside a spherical cap of angular radius ``half_angle``.
- :func:`sphere` — a sphere light of radius r at ``center`` seen from the origin (a cap of
  half-angle asin(r/|c|)).
- :func:`hemisphere` — ``top`` where ω·up > 0, ``bottom`` below (sky / ground).
- :func:`ambient` — constant radiance, c_00 = √(4π).
- :func:`optimal_linear_direction`, :func:`dominant_light` — after Sloan, "Stupid Spherical
  Harmonics (SH) Tricks" (GDC 2008): the direction of the l = 1 band and the directional
  light + ambient that best explain the coefficients.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Optional

import numpy as np

from . import _native
from .errors import ArgumentError
from .products import _coeffs

__all__ = ["directional", "cone", "sphere", "hemisphere", "ambient", "directxmath_scale",
           "optimal_linear_direction", "dominant_light", "DominantLight", "LUMINANCE"]

#: Rec. 709 luminance weights, for RGB channels.
LUMINANCE = (0.2126, 0.7152, 0.0722)


def _vec3(v: Any) -> list:
    return [float(x) for x in np.asarray(v, dtype=np.float64).ravel()]


def _colour(c: np.ndarray, colour: Any) -> np.ndarray:
    if colour is None:
        return c
    col = np.asarray(colour, dtype=np.float64).ravel()
    return c[:, None] * col[None, :]


def directional(direction: Any, l_max: int, *, colour: Any = None, normalization: str = "unit",
                cs_phase: bool = True) -> np.ndarray:
    """A directional (delta) light towards ``direction``; ``normalization`` "unit" (intensity
    1) or "directxmath"."""
    if normalization not in ("unit", "directxmath"):
        raise ArgumentError(f"normalization: expected 'unit' or 'directxmath', got {normalization!r}")
    c = _native.light_directional(_vec3(direction), int(l_max), cs_phase, normalization == "directxmath")
    return _colour(c, colour)


def cone(direction: Any, half_angle: float, l_max: int, *, colour: Any = None, cs_phase: bool = True) -> np.ndarray:
    """Radiance 1 inside the cap of angular radius ``half_angle`` (radians, in (0, π])."""
    return _colour(_native.light_cone(_vec3(direction), float(half_angle), int(l_max), cs_phase), colour)


def sphere(center: Any, radius: float, l_max: int, *, colour: Any = None, cs_phase: bool = True) -> np.ndarray:
    """A sphere light of unit radiance, radius ``radius`` at ``center`` (the origin outside)."""
    return _colour(_native.light_sphere(_vec3(center), float(radius), int(l_max), cs_phase), colour)


def hemisphere(up: Any, l_max: int, *, top: float = 1.0, bottom: float = 0.0, cs_phase: bool = True) -> np.ndarray:
    """Radiance ``top`` where ω·up > 0 and ``bottom`` where ω·up < 0."""
    return _native.light_hemisphere(_vec3(up), float(top), float(bottom), int(l_max), cs_phase)


def ambient(l_max: int, *, colour: Any = None) -> np.ndarray:
    """Constant radiance 1 (or ``colour``): c_00 = √(4π)."""
    return _colour(_native.light_ambient(int(l_max)), colour)


def directxmath_scale(l_max: int) -> float:
    """DirectXMath's directional-light scale π / Σ_l â_l (2l+1)/(4π) (16π/17 at l_max 2)."""
    return _native.directxmath_scale(int(l_max))


class DominantLight(NamedTuple):
    """A directional light plus ambient extracted from SH lighting."""

    direction: np.ndarray  #: (3,) unit vector towards the light
    colour: np.ndarray  #: (C,) intensity of the delta light (unit normalisation)
    ambient: np.ndarray  #: (C,) constant radiance


def optimal_linear_direction(coeffs: Any, *, weights: Any = None, cs_phase: bool = True) -> np.ndarray:
    """Unit direction of the l = 1 band (channels combined with ``weights``, e.g.
    :data:`LUMINANCE`)."""
    c, _, _ = _coeffs(coeffs, "coeffs")
    w = None if weights is None else [float(x) for x in np.ravel(weights)]
    return np.array(_native.optimal_linear_direction(c, cs_phase, w))


def dominant_light(coeffs: Any, *, weights: Any = None, cs_phase: bool = True) -> DominantLight:
    """The directional light (along :func:`optimal_linear_direction`) and ambient radiance
    that best reproduce ``coeffs`` (least squares over the bands l ≥ 1)."""
    c, _, _ = _coeffs(coeffs, "coeffs")
    w = None if weights is None else [float(x) for x in np.ravel(weights)]
    d, col, amb = _native.dominant_light(c, cs_phase, w)
    return DominantLight(np.array(d), np.array(col), np.array(amb))
