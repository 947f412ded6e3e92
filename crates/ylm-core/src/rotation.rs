//! Rotation of real SH coefficients (work in progress).
