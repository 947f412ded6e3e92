"""ylm: spherical harmonics for lighting, rendering and function approximation.

Modules
-------
ylm.sh
    Real spherical harmonics of any degree: :func:`ylm.sh.eval`, gradients, the flat index.
ylm.basis
    Function approximation in a basis (tent, box, B-spline, Legendre, Chebyshev,
    associated Legendre, spherical harmonics): Gram matrices, fit, project, errors.
ylm.plot
    The lecture's pictures (matplotlib, imported on use).
ylm.errors
    The exception hierarchy (:class:`ylm.errors.YlmError`) and warnings.

Conventions are written in docs/CONVENTIONS.md.
"""

from . import basis, errors, sh
from ._native import __version__
from .errors import YlmError

__all__ = ["sh", "basis", "errors", "YlmError", "__version__"]
