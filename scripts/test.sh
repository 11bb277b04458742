#!/usr/bin/env bash
# The test command (README): set up everything on a fresh machine, build and package every
# FMU, run the Rust tests and the Python interop tests (fmpy, libcosimpy, pythonfmu), the
# format and lint checks, valgrind memcheck, and the batch tests on a single-node Slurm.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-system.sh test
scripts/setup-venv.sh
# Formatting (rustfmt.toml), where the toolchain has rustfmt.
if cargo fmt --version >/dev/null 2>&1; then
    cargo fmt --all -- --check
else
    echo "rustfmt not installed: format check skipped"
fi
cargo build --release --workspace --quiet
cargo run --release --quiet --bin maglev -- fmu
# --no-fail-fast: one failing test binary does not hide the results of the others.
cargo test --release --workspace --no-fail-fast
# The tests that need a Slurm (tests/slurm.rs, ignored above): on a single-node Slurm started
# here as root and stopped again (scripts/slurm-test.sh).
bash scripts/slurm-test.sh
# Lints (warnings are errors), where the toolchain has clippy.
if cargo clippy --version >/dev/null 2>&1; then
    cargo clippy --release --workspace --all-targets --quiet -- -D warnings
else
    echo "clippy not installed: lints skipped"
fi
.venv/bin/python -m pytest -q tests/python
# valgrind memcheck of every FMU's instantiate/step/state/free cycle (a few seconds)
bash scripts/memcheck.sh
