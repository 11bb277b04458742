#!/usr/bin/env bash
# The test command (README): set up everything on a fresh machine, build and package every
# FMU, run the Rust tests and the Python interop tests (fmpy, libcosimpy, pythonfmu).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-system.sh
scripts/setup-venv.sh
cargo build --release --workspace --quiet
cargo run --release --quiet --bin maglev -- fmu
cargo test --release --workspace
# Lints (warnings are errors), where the toolchain has clippy.
if cargo clippy --version >/dev/null 2>&1; then
    cargo clippy --release --workspace --all-targets --quiet -- -D warnings
else
    echo "clippy not installed: lints skipped"
fi
.venv/bin/python -m pytest -q tests/python
# valgrind memcheck of every FMU's instantiate/step/state/free cycle (a few seconds)
bash scripts/memcheck.sh
