//! The `ylm` binary end to end, one module per group of commands. They form a single test
//! binary so that a release build links once, not once per file.

mod common;
mod convert;
mod cubemaps;
mod end_to_end;
mod prt;
