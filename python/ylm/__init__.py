"""ylm: spherical harmonics for lighting, rendering and function approximation.

Modules
-------
ylm.sh
    Real spherical harmonics of any degree: :func:`ylm.sh.eval`, gradients, the flat index.
ylm.errors
    The exception hierarchy (:class:`ylm.errors.YlmError`).

Conventions are written in docs/CONVENTIONS.md.
"""

from . import errors, sh
from ._native import __version__
from .errors import YlmError

__all__ = ["sh", "errors", "YlmError", "__version__"]
