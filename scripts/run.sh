#!/usr/bin/env bash
# The main command (README): build and package every FMU, run the papers' scenarios through
# the built-in master, write CSV and PNG plots to results/ and print a summary; then the
# poles, the force-model fit and the stability chart, the bridge loop's poles and the bridge
# stability chart (docs/bridges.md) (under a minute on 2 cores once built).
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
# Bridges (issue 14): the coupled loop's eigenvalues, the stability chart over girder frequency and magnet position.
cargo run --release --quiet --bin maglev -- bridge-poles --out "$out" --no-build
cargo run --release --quiet --bin maglev -- bridge-sweep --out "$out" --no-build
