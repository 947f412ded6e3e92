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

/// `IoError` (mesh files and mesh validation) → `ylm.errors`, or the built-in `OSError`
/// subclass for a file the operating system refused (missing, no permission, a directory).
pub(crate) fn io_to_py(py: Python<'_>, e: ylm_io::IoError) -> PyErr {
    use pyo3::exceptions::{PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError};
    use ylm_io::IoError as E;
    let msg = e.to_string();
    let class = match e.root() {
        E::File { source, .. } => {
            return match source.kind() {
                std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
                std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
                std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
                _ => PyOSError::new_err(msg),
            }
        }
        E::ShapeMismatch { .. } | E::EmptyMesh { .. } => "ShapeError",
        E::NonFinitePosition { .. } => "DirectionError",
        // Out-of-range face indices, and a file whose bytes are not a valid mesh: bad values
        // of the argument (ValueError), with the file, face and index named in `msg`.
        _ => "ArgumentError",
    };
    raise(py, class, msg)
}

/// `RenderError` → `ylm.errors` (the `IoError` and `CoreError` it wraps keep their classes).
pub(crate) fn render_to_py(py: Python<'_>, e: ylm_render::RenderError) -> PyErr {
    use ylm_render::RenderError as E;
    let class = match e {
        E::Mesh(io) => return io_to_py(py, io),
        E::Core(c) => return to_py(py, c),
        // A NaN or infinite vertex used by a triangle, as `IoError::NonFinitePosition`.
        E::InvalidArgument { name: "positions", .. } => "DirectionError",
        E::InvalidArgument { .. } => "ArgumentError",
        E::ShapeMismatch { .. } => "ShapeError",
        // Cancelled (not reachable from Python yet) and future variants.
        _ => "YlmError",
    };
    raise(py, class, e.to_string())
}
