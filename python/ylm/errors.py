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
    "LinAlgError",
    "FunctionError",
    "YlmWarning",
    "AccuracyWarning",
    "ConditioningWarning",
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


class LinAlgError(YlmError, ValueError):
    """A linear system could not be solved reliably: a Gram or normal matrix that is not
    positive definite to working precision, or a rank-deficient least-squares problem."""


class FunctionError(YlmError, ValueError):
    """A user-supplied function raised, or returned the wrong shape or a non-finite value.
    The original exception, if any, is the ``__cause__``."""


class YlmWarning(UserWarning):
    """Base class of ylm's warnings."""


class AccuracyWarning(YlmWarning):
    """An adaptive quadrature stopped at its finest level before meeting the tolerance."""


class ConditioningWarning(YlmWarning):
    """A matrix was so ill-conditioned that the result may have lost many digits."""
