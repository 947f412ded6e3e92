//! What every module needs: the `ylm` binary under test.

use std::process::Command;

/// A command running the `ylm` binary that cargo built for these tests.
pub fn ylm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ylm"))
}
