#!/usr/bin/env bash
# Build everything and run the whole test suite (Rust and Python).
# Works on a fresh clone: creates .venv and installs the test dependencies on first use.
#
# Everything is built once, with the `ci` profile of Cargo.toml (release optimisation,
# no cross-crate LTO, parallel codegen): the Rust tests, the `ylm` binary the CLI tests
# and the demo check run, and the Python extension. `--release` builds (the README's
# demo command, benchmarks) keep full LTO.
set -euo pipefail
cd "$(dirname "$0")/.."

stage() { echo "== $1 (${SECONDS} s) =="; }

stage "Rust: build and test (core, I/O, rendering, CLI)"
cargo test --profile ci --workspace --exclude ylm-py

stage "Python: environment"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r python/requirements-test.txt
export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"

stage "Python: build the extension"
maturin develop --profile ci -q

stage "Python: type stubs against the extension"
python -m mypy.stubtest ylm._native --ignore-missing-stub

stage "Python: tests"
python -m pytest -q python/tests "$@"

stage "The demo (README's first command, on the ci build)"
target/ci/ylm demo -o target/ylm-demo-check
stage "all tests passed"
