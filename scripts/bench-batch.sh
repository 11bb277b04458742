#!/usr/bin/env bash
# Benchmark (not a test): what a task costs, and the overhead of the plan/run/gather route
# against the local pool on the same grid (docs/batch.md).
#
#   bash scripts/bench-batch.sh                          costs, and the route through processes
#   bash scripts/slurm-test.sh bash scripts/bench-batch.sh   the same, and through a single-node Slurm
#
# 1. Cost of one task on one core (RAYON_NUM_THREADS=1): a cell of the default `maglev sweep`
#    grid (540 cells), a crossing point (the 8 of `maglev crossing`), a Monte Carlo sample
#    (100), a diagnosis of a 12 s record at 10 kHz (synth-record, flux leakage).
# 2. The default sweep grid on every core: the local pool (`maglev sweep`) against the plan
#    route (`--engine plan`, its chunks as `maglev task` processes, nproc at a time, then
#    `maglev gather`) and, where a Slurm answers, `--engine slurm`; the ratio of the wall
#    times, and the check that every route wrote the same sweep.csv.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin maglev
cargo run --release --quiet --bin maglev -- fmu >/dev/null
m="$(pwd)/target/release/maglev"
# Under target/ (a Slurm node must see it), removed at the end.
out="$(pwd)/target/bench-batch.$$"
rm -rf "$out"; mkdir -p "$out"
trap 'rm -rf "$out"' EXIT
cores="$(nproc)"
now() { date +%s.%N; }
calc() { awk "BEGIN { printf \"%.6f\", $1 }"; }
secs() { calc "$2 - $1"; }

echo "== cost of one task on one core =="
printf '%-44s %12s %16s\n' "task" "s per task" "tasks/core-hour"
row() { printf '%-44s %12.4f %16.0f\n' "$1" "$2" "$(calc "3600 / $2")"; }
t0=$(now); RAYON_NUM_THREADS=1 "$m" sweep --no-build --out "$out/cost-sweep" >/dev/null 2>&1; t1=$(now)
row "sweep cell (3 s simulated)" "$(calc "$(secs "$t0" "$t1") / 540")"
t0=$(now); RAYON_NUM_THREADS=1 "$m" crossing --no-build --out "$out/cost-crossing" >/dev/null 2>&1; t1=$(now)
row "crossing point (2 m girder, 10-40 m/s)" "$(calc "$(secs "$t0" "$t1") / 8")"
t0=$(now); RAYON_NUM_THREADS=1 "$m" montecarlo --no-build --samples 100 --out "$out/cost-mc" >/dev/null 2>&1; t1=$(now)
row "Monte Carlo sample (3 s simulated)" "$(calc "$(secs "$t0" "$t1") / 100")"
"$m" synth-record --effect flux_leakage --seed 2 --duration 12 --out "$out/rec12.csv.gz" >/dev/null 2>&1
t0=$(now); RAYON_NUM_THREADS=1 "$m" diagnose --no-build --quiet --data "$out/rec12.csv.gz" --base rig-empirical --out "$out/cost-diag" >/dev/null 2>&1; t1=$(now)
row "diagnosis of a 12 s record (10 kHz)" "$(secs "$t0" "$t1")"

echo
echo "== the default sweep grid (540 cells) on $cores cores =="
chunk=$(( (540 + 4 * cores - 1) / (4 * cores) ))
t0=$(now); "$m" sweep --no-build --out "$out/local" >/dev/null 2>&1; t1=$(now)
local_s=$(secs "$t0" "$t1")
t0=$(now)
"$m" sweep --no-build --out "$out/plan" --engine plan --chunk "$chunk" >/dev/null
plan="$out/plan/sweep.batch/plan.jsonl"
n=$(( (540 + chunk - 1) / chunk ))
seq 0 $((n - 1)) | xargs -P "$cores" -I{} "$m" task "$plan" --chunk {} --threads 1 2>/dev/null
"$m" gather "$plan" --quiet >/dev/null
t1=$(now)
plan_s=$(secs "$t0" "$t1")
cmp -s "$out/local/sweep.csv" "$out/plan/sweep.csv" && same="identical" || same="DIFFERENT"
printf '%-58s %8.2f s\n' "local pool (maglev sweep)" "$local_s"
printf '%-58s %8.2f s   ratio %.3f, sweep.csv %s\n' "plan + $n chunks as maglev task ($cores at a time) + gather" "$plan_s" "$(calc "$plan_s / $local_s")" "$same"
if sinfo -h >/dev/null 2>&1; then
    t0=$(now)
    "$m" sweep --no-build --out "$out/slurm" --engine slurm --chunk "$chunk" --poll 1 >/dev/null 2>&1
    t1=$(now)
    slurm_s=$(secs "$t0" "$t1")
    cmp -s "$out/local/sweep.csv" "$out/slurm/sweep.csv" && same="identical" || same="DIFFERENT"
    printf '%-58s %8.2f s   ratio %.3f, sweep.csv %s\n' "--engine slurm ($n array elements, poll 1 s)" "$slurm_s" "$(calc "$slurm_s / $local_s")" "$same"
else
    echo "(no Slurm answers here: the Slurm route not measured; run under scripts/slurm-test.sh)"
fi
