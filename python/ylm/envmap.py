"""Environment maps: read an image, the layouts' texel directions and exact solid angles,
and the projection of a whole map onto real spherical harmonics.

Conventions (docs/CONVENTIONS.md, "Environment maps"): images are row-major from the
**top** row, channels interleaved (last axis), linear radiance. Directions are in ylm's
frame (+z up). **Lat-long** row r looks at θ = π(r+½)/H from +z, column j at
φ = 2π(j+½)/W from +x towards +y; the angular map (Debevec) and the cube crosses
(``"vcross"`` 3:4, ``"hcross"`` 4:3) are defined in their native y-up frame and mapped by
(x, y, z) ↦ (x, −z, y).

Projection: c_lm = ∫ L y_lm dω. Lat-long maps up to l_max = 64
(``ENVMAP_PIXEL_EXACT_L_MAX``) are projected **pixel-exactly**: the image is the
piecewise-constant function of its cells and each y_lm is integrated over each cell, so a
constant map v gives c_00 = √(4π)·v and zero elsewhere to rounding. Above that, and for the
other layouts, y_lm is sampled at texel centres with exact texel solid angles (midpoint
rule).

Example
-------
>>> import ylm
>>> px = ylm.envmap.read("sky.hdr")                # (H, W, 3) float32
>>> c = ylm.envmap.project(px, 2)                  # (9, 3) float64
"""

from __future__ import annotations

import os
from typing import Any, Optional, Union

import numpy as np

from . import _native
from .errors import ArgumentError, DTypeError, LMaxError, ShapeError

__all__ = ["read", "project", "project_file", "texels", "LAYOUTS", "PIXEL_EXACT_L_MAX"]

#: Layout names accepted by ``layout=`` (besides ``"auto"``).
LAYOUTS: tuple[str, ...] = tuple(_native.envmap_layouts())
#: Largest l_max of the pixel-exact lat-long projection.
PIXEL_EXACT_L_MAX: int = _native.ENVMAP_PIXEL_EXACT_L_MAX


def read(path: Union[str, "os.PathLike[str]"]) -> np.ndarray:
    """Read an image file as linear float32 pixels.

    Parameters
    ----------
    path : str or path-like
        A Radiance ``.hdr`` (RGBE; ``EXPOSURE``/``COLORCORR`` divided out), PFM, PNG (sRGB
        decoded to linear) or OpenEXR file; the format is chosen by its first bytes.

    Returns
    -------
    pixels : ndarray, shape (H, W, C), float32, C-contiguous
        Row 0 is the top of the picture; C = 3 for .hdr, 1/3/4 for the others.

    Raises
    ------
    FileNotFoundError, PermissionError, OSError
        The file could not be read.
    ylm.errors.ArgumentError
        The bytes are not a valid image of a known format (the message names the file).
    """
    return _native.envmap_read(os.fspath(path))


def _check_l_max(l_max: Any) -> int:
    if isinstance(l_max, bool) or not isinstance(l_max, (int, np.integer)):
        raise LMaxError(f"l_max: expected an integer, got {l_max!r}")
    return int(_native.check_l_max(int(l_max)))


def _check_names(layout: Any, nan: Any) -> None:
    if not isinstance(layout, str):
        raise ArgumentError(f"layout: expected a name, got {layout!r}")
    if not isinstance(nan, str):
        raise ArgumentError(f"nan: expected 'error' or 'zero', got {nan!r}")


def project(
    pixels: Any,
    l_max: int,
    *,
    layout: str = "auto",
    cs_phase: bool = True,
    nan: str = "error",
    threads: Optional[int] = None,
) -> np.ndarray:
    """Project an environment map onto real SH: c_lm,ch = ∫ L_ch y_lm dω.

    Parameters
    ----------
    pixels : array_like, shape (H, W, C) or (H, W), float32 or float64
        Linear radiance, row 0 at the top (for lat-long: the +z pole), channels last.
        Not copied when already C-contiguous float32 / float64. float64 lat-long maps up
        to ``PIXEL_EXACT_L_MAX`` are read as they are; otherwise pixels are computed from
        float32 values.
    l_max : int
        Band limit; n = (l_max + 1)² coefficients, flat index l(l+1)+m.
    layout : str, default "auto"
        A name from :data:`LAYOUTS` (``"latlong"``, ``"angular"``, ``"vcross"``,
        ``"hcross"``, ...), or ``"auto"`` to choose by aspect ratio (2:1 lat-long, 1:1
        angular, 3:4 / 4:3 crosses).
    cs_phase : bool, default True
        Include the Condon–Shortley phase (docs/CONVENTIONS.md).
    nan : {"error", "zero"}, default "error"
        A NaN or infinite pixel raises :class:`~ylm.errors.DirectionError` naming the
        row-major pixel index, or counts as 0.
    threads : int, optional
        Worker threads (default: all cores). Results are bit-identical for any count.

    Returns
    -------
    coeffs : ndarray, shape (n, C) float64 (shape (n,) for (H, W) input)

    Raises
    ------
    ShapeError
        ``pixels`` is not 2-D or 3-D, or is empty.
    DTypeError
        ``pixels`` is not float32 or float64.
    ArgumentError
        Unknown ``layout`` or ``nan``; a size that does not fit the layout.
    DirectionError
        A non-finite pixel with ``nan="error"``.
    LMaxError
        ``l_max`` negative or too large.
    """
    arr = np.asarray(pixels)
    if arr.dtype not in (np.float32, np.float64):
        raise DTypeError(f"pixels: expected dtype float32 or float64, got {arr.dtype}")
    flat = arr.ndim == 2
    if flat:
        arr = arr[:, :, None]
    if arr.ndim != 3:
        raise ShapeError(f"pixels: expected shape (H, W, C) or (H, W), got {np.shape(pixels)}")
    if 0 in arr.shape:
        raise ShapeError(f"pixels: expected a non-empty image, got shape {np.shape(pixels)}")
    _check_names(layout, nan)
    l = _check_l_max(l_max)
    arr = np.ascontiguousarray(arr)
    c = _native.envmap_project(arr, l, layout, bool(cs_phase), nan, threads)
    return c[:, 0] if flat else c


def project_file(
    path: Union[str, "os.PathLike[str]"],
    l_max: int,
    *,
    layout: str = "auto",
    cs_phase: bool = True,
    nan: str = "error",
    threads: Optional[int] = None,
) -> np.ndarray:
    """Read an environment map file and project it: ``project(read(path), l_max, ...)``,
    the same coefficients bit for bit, faster where the file allows.

    A Radiance ``.hdr`` lat-long map (2:1) stored top-first (``-Y H +X W``, how every
    common tool writes it) with ``l_max <= PIXEL_EXACT_L_MAX`` is projected while it
    decodes: each chunk of 16 rows as soon as it is decoded, while it is still in cache,
    and with more than one thread by the other threads while the next chunk decodes. Any
    other file, layout or ``l_max`` is read whole and projected.

    Parameters
    ----------
    path : str or path-like
        Any file :func:`read` reads.
    l_max, layout, cs_phase, nan, threads
        As for :func:`project`.

    Returns
    -------
    coeffs : ndarray, shape (n, C) float64

    Raises
    ------
    The errors of :func:`read` (the message names the file) and of :func:`project`.
    """
    _check_names(layout, nan)
    l = _check_l_max(l_max)
    if layout in ("auto", "latlong"):
        c = _native.envmap_project_file(os.fspath(path), l, bool(cs_phase), nan, threads)
        if c is not None:
            return c
    return project(read(path), l, layout=layout, cs_phase=cs_phase, nan=nan, threads=threads)


def texels(layout: str, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each texel of a layout looks and the exact solid angle it covers.

    Parameters
    ----------
    layout : str
        A name from :data:`LAYOUTS`, or ``"auto"`` (by aspect ratio).
    width, height : int
        Image size in pixels.

    Returns
    -------
    dirs : ndarray, shape (height, width, 3), float64
        Unit directions of the texel centres in ylm's frame (texels that belong to no
        direction, outside the angular disc or in empty cross cells, still get a unit
        vector; their solid angle is 0).
    solid_angle : ndarray, shape (height, width), float64
        Exact solid angle of each texel (0 for those texels); the total is 4π. Lat-long:
        (cos θ_r − cos θ_{r+1})·2π/W; crosses: the cube corner formula; angular: the
        Jacobian π sin(πr)/r integrated over the texel (docs/CONVENTIONS.md).
    """
    if not isinstance(layout, str):
        raise ArgumentError(f"layout: expected a name, got {layout!r}")
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ArgumentError(f"{name}: expected a non-negative integer, got {v!r}")
    return _native.envmap_texels(layout, int(width), int(height))
