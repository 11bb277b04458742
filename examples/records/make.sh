#!/usr/bin/env bash
# The example rig records, made by the project itself (`maglev synth-record`): 4 s of the
# seed-000 rig at 10 kHz in the data logger's format, gzip-compressed, each with the truth
# file of what is hidden in it. tests/diagnose.rs regenerates them and checks that these
# files are what the command makes, then diagnoses them.
#   bash examples/records/make.sh [DIR]     (default: examples/records)
set -euo pipefail
cd "$(dirname "$0")/../.."
dir="${1:-examples/records}"
# MAGLEV: a built maglev binary to use (the tests pass theirs); else cargo builds it.
maglev() { if [ -n "${MAGLEV:-}" ]; then "$MAGLEV" "$@"; else cargo run --release --quiet --bin maglev -- "$@"; fi; }
# Force law eq (21) with the paper's k1, k2 on a rig modelled by eq (2): diagnose against rig-empirical.
maglev synth-record --effect flux_leakage --base rig-empirical --set force_model=3 --set k1=19.955073 --set k2=0.00135773 \
    --seed 1 --duration 4 --out "$dir/rig_flux_leakage.csv.gz"
# A gap sensor that reads 0.2 mm too much: diagnose against rig-fitted.
maglev synth-record --effect sensor_bias --base rig-fitted --set gap_sensor_bias=2e-4 --seed 1 --duration 4 \
    --out "$dir/rig_sensor_bias.csv.gz"
# Nothing hidden, the rig under its PD firmware: diagnose against rig-fitted, expect none.
maglev synth-record --effect none --base rig-fitted --controller pd --seed 1 --duration 4 --out "$dir/rig_pd_none.csv.gz"
