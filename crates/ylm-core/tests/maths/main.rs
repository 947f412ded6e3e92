//! Integration tests of ylm-core, one module per mathematical concept. They form a single
//! test binary so that a release build compiles and links the library's generics once,
//! not once per file.

mod basis;
mod common;
mod envmap;
mod product;
mod rotation;
mod sh;
mod sht;
/// Named tolerances shared by the modules (not every module uses every one).
#[allow(dead_code)]
mod tolerance;
