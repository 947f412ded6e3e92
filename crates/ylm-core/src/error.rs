//! Typed errors of the core. Every fallible public function returns [`Result`].
//!
//! The Python binding maps each variant to a subclass of `ylm.YlmError`
//! (see `python/ylm/errors.py`); the CLI prints the message. Messages state what
//! was expected, what came, and what to do.

use thiserror::Error;

/// Errors raised by `ylm-core`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// An array had the wrong length or shape.
    #[error("shape mismatch for {what}: expected {expected}, got {got}")]
    ShapeMismatch {
        what: &'static str,
        expected: String,
        got: String,
    },
    /// `l_max` was negative or above the supported limit.
    #[error("l_max = {l_max} is out of range: ylm supports 0 <= l_max <= {limit}; {hint}")]
    LMaxOutOfRange {
        l_max: i64,
        limit: usize,
        hint: &'static str,
    },
    /// A requested output would not fit in memory addressable by this process.
    #[error("output of {elements} elements ({what}) is too large to allocate; evaluate fewer points or a smaller l_max")]
    OutputTooLarge { what: &'static str, elements: u128 },
    /// A direction was the zero vector, so it has no direction.
    #[error("direction at row {row} is the zero vector (or shorter than the smallest normal float); every direction needs a non-zero length")]
    ZeroDirection { row: usize },
    /// An input held NaN or infinity.
    #[error("{what} at row {row} is not finite (NaN or infinity)")]
    NonFinite { what: &'static str, row: usize },
    /// An index (l, m) or flat index was out of range.
    #[error("invalid index: {0}")]
    InvalidIndex(String),
    /// A parameter had an invalid value.
    #[error("invalid argument {name}: {message}")]
    InvalidArgument { name: &'static str, message: String },
    /// A Gram or normal matrix was not numerically positive definite: the basis functions
    /// (or the columns of a design matrix) are linearly dependent to working precision.
    #[error("{what} is not positive definite to working precision (pivot {pivot} of {n} is {value:e}); {hint}")]
    NotPositiveDefinite { what: &'static str, pivot: usize, n: usize, value: f64, hint: &'static str },
    /// A least-squares problem had fewer independent equations than unknowns.
    #[error("least-squares problem is rank deficient: numerical rank {rank} < {n} unknowns (relative threshold {threshold:e}); {hint}")]
    RankDeficient { rank: usize, n: usize, threshold: f64, hint: &'static str },
    /// A user-supplied function failed or returned something unusable.
    #[error("the function {0}")]
    FunctionFailed(String),
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, CoreError>;

/// Index of the first NaN or infinity in `values`, if any. Each block of 256 values is
/// first tested without branches (on the exponent bits, so it vectorises): the check of a
/// transform's input then costs it a few percent at l_max 64 rather than ten.
pub(crate) fn first_non_finite(values: &[f64]) -> Option<usize> {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    for (i, block) in values.chunks(256).enumerate() {
        if block.iter().fold(false, |bad, v| bad | (v.to_bits() & EXP == EXP)) {
            return block.iter().position(|v| !v.is_finite()).map(|k| i * 256 + k);
        }
    }
    None
}
