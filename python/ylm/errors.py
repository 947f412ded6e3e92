"""The exceptions ylm raises.

Every error from the Rust core arrives as a subclass of :class:`YlmError`; each also
inherits the built-in exception a Python user would expect (``ValueError`` or
``TypeError``), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = [
    "YlmError",
    "ShapeError",
    "DTypeError",
    "LMaxError",
    "DirectionError",
    "IndexError_",
    "ArgumentError",
]


class YlmError(Exception):
    """Base class of all ylm errors."""


class ShapeError(YlmError, ValueError):
    """An array had the wrong shape, length or memory layout."""


class DTypeError(YlmError, TypeError):
    """An array had a dtype ylm does not compute in (it supports float32 and float64)."""


class LMaxError(YlmError, ValueError):
    """``l_max`` was negative, or so large that the output could not be allocated."""


class DirectionError(YlmError, ValueError):
    """A direction was the zero vector, or an input held NaN or infinity (the row is named)."""


class IndexError_(YlmError, IndexError):
    """An (l, m) pair or flat index was out of range."""


class ArgumentError(YlmError, ValueError):
    """Another argument had an invalid value."""
