"""ylm: spherical harmonics for lighting, rendering and function approximation.

Modules
-------
ylm.sh
    Real spherical harmonics of any degree: :func:`ylm.sh.eval`, gradients, the flat index.
ylm.basis
    Function approximation in a basis (tent, box, B-spline, Legendre, Chebyshev,
    associated Legendre, spherical harmonics): Gram matrices, fit, project, errors.
ylm.grid
    Sphere grids with exact quadrature weights (Gauss–Legendre, equiangular, equirect,
    HEALPix) and point sets (Fibonacci, stratified Monte Carlo).
ylm.sht
    Fast transforms (analysis, synthesis, adjoint), projection, fitting, spectra; the main
    functions are re-exported here: ``ylm.analysis``, ``ylm.synthesis``, ``ylm.fit``, ...
ylm.conventions
    Coefficients in the conventions of pyshtools, healpy / ducc0, e3nn and sphericart, both
    ways (``to_pyshtools``, ``from_healpy``, ...), and ``set_cs_phase``.
ylm.rotation
    :class:`ylm.Rotation`: rotate SH coefficients of any degree (matrix, quaternion, ZYZ Euler).
ylm.products
    Products of SH functions: ``ylm.product``, ``ylm.dot``, ``ylm.square``, the Gaunt tensor.
ylm.kernels
    Zonal kernels (clamped cosine, Phong, Gaussian, any k(cos θ)) and ``ylm.convolve``.
ylm.lights
    Analytic lights projected exactly (directional, cone, sphere, hemisphere, ambient) and
    lighting analysis (optimal linear direction, dominant light).
ylm.prt
    Ray casting and precomputed radiance transfer on triangle meshes: :class:`ylm.prt.Mesh`,
    :func:`ylm.prt.load_mesh`, :class:`ylm.prt.Bvh` (occlusion and closest-hit queries),
    :func:`ylm.prt.transfer` (unshadowed, shadowed, interreflected) and :func:`ylm.prt.shade`.
ylm.envmap
    Environment maps: :func:`ylm.envmap.read` (.hdr, .exr, .pfm, .png), texel directions
    and exact solid angles (:func:`ylm.envmap.texels`) and the pixel-exact projection
    :func:`ylm.envmap.project`; :func:`ylm.envmap.project_file` projects a file, a
    lat-long .hdr while it decodes.
ylm.plot
    The lecture's pictures (matplotlib, imported on use).
ylm.errors
    The exception hierarchy (:class:`ylm.errors.YlmError`) and warnings.

Conventions are written in docs/CONVENTIONS.md.
"""

from . import basis, conventions, envmap, errors, grid, kernels, lights, products, prt, rotation, sh, sht
from .kernels import convolve
from .products import dot, gaunt, product, product_matrix, square
from .rotation import Rotation
from .sht import (
    ShtPlan,
    adjoint_synthesis,
    analysis,
    bands_needed,
    fit,
    power_spectrum,
    project,
    synthesis,
    truncation_error,
)
from ._native import __version__
from .errors import YlmError

__all__ = [
    "sh",
    "basis",
    "grid",
    "sht",
    "rotation",
    "Rotation",
    "conventions",
    "kernels",
    "lights",
    "products",
    "product",
    "square",
    "dot",
    "gaunt",
    "product_matrix",
    "convolve",
    "ShtPlan",
    "analysis",
    "synthesis",
    "adjoint_synthesis",
    "project",
    "fit",
    "power_spectrum",
    "truncation_error",
    "bands_needed",
    "prt",
    "envmap",
    "errors", "YlmError", "__version__"]
