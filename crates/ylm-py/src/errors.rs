//! `CoreError` → the Python exceptions of `ylm.errors` (defined in Python so that each can
//! also inherit `ValueError` or `TypeError`).

use pyo3::prelude::*;
use ylm_core::CoreError;

/// Build an exception of class `ylm.errors.<name>` with `msg`.
pub(crate) fn raise(py: Python<'_>, name: &str, msg: String) -> PyErr {
    match py.import("ylm.errors").and_then(|m| m.getattr(name)) {
        Ok(cls) => match cls.call1((msg.clone(),)) {
            Ok(inst) => PyErr::from_value(inst),
            Err(e) => e,
        },
        // The Python package is missing (extension imported on its own): still a clear error.
        Err(_) => pyo3::exceptions::PyValueError::new_err(msg),
    }
}

pub(crate) fn to_py(py: Python<'_>, e: CoreError) -> PyErr {
    let class = match &e {
        CoreError::ShapeMismatch { .. } => "ShapeError",
        CoreError::LMaxOutOfRange { .. } => "LMaxError",
        CoreError::OutputTooLarge { .. } => "LMaxError",
        CoreError::ZeroDirection { .. } | CoreError::NonFinite { .. } => "DirectionError",
        CoreError::InvalidIndex(_) => "IndexError_",
        CoreError::InvalidArgument { .. } => "ArgumentError",
        CoreError::NotPositiveDefinite { .. } | CoreError::RankDeficient { .. } => "LinAlgError",
        CoreError::FunctionFailed(_) => "FunctionError",
    };
    raise(py, class, e.to_string())
}
