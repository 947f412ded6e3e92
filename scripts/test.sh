#!/usr/bin/env bash
# Build everything and run the whole test suite (Rust and Python).
# Works on a fresh clone: creates .venv and installs the test dependencies on first use.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Rust: build and test (core, CLI) =="
cargo test --release --workspace --exclude ylm-py

echo "== Python: environment =="
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r python/requirements-test.txt
export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"

echo "== Python: build the extension =="
maturin develop --release -q

echo "== Python: type stubs against the extension =="
python -m mypy.stubtest ylm._native --ignore-missing-stub

echo "== Python: tests =="
python -m pytest -q python/tests "$@"

echo "== README's first command =="
cargo run --release -q -p ylm-cli -- demo -o target/ylm-demo-check
echo "all tests passed"
