//! Named tolerances of the Rust tests (see python/tests/conftest.py for the Python side).

/// Rounding of a handful of f64 operations on O(1) values.
pub const F64_CLOSED_FORM: f64 = 1e-14;
/// Orthonormality under exact quadrature, f64, up to l_max = 512 (issue #2 bound).
pub const F64_GRAM: f64 = 1e-12;
/// f32 against f64: the recurrence loses about sqrt(l) ulps; the bound is 1e-5
/// relative to the orthonormal scale sqrt((2l+1)/4π).
pub const F32_VS_F64: f64 = 1e-5;
/// Central finite differences with step h = 1e-6: truncation O(h² l³), rounding O(eps/h).
pub const FD_STEP: f64 = 1e-6;
pub fn fd_tol(l_max: usize) -> f64 {
    2e-8 * (1.0 + (l_max as f64).powi(3) * 1e-3)
}
