#!/usr/bin/env bash
# The main command (README): build and package every FMU, run the papers' scenarios through
# the built-in master, write CSV and PNG plots to results/ and print a summary; then the
# poles, the force-model fit and the stability chart (under a minute on 2 cores once built).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-system.sh
out="${1:-results}"
cargo run --release --quiet --bin maglev -- simulate all --out "$out"
# Seed 000's remaining figures: poles and Bode, force-model fit, stability chart.
cargo run --release --quiet --bin maglev -- poles --out "$out" --no-build
cargo run --release --quiet --bin maglev -- static-data --out "$out" --no-build
cargo run --release --quiet --bin maglev -- fit-force --data "$out/static-data.csv" --out "$out"
cargo run --release --quiet --bin maglev -- sweep --out "$out" --no-build
