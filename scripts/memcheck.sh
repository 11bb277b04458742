#!/usr/bin/env bash
# Memory check of every packaged FMU (docs/robustness.md): `fmu_driver cycle` loads each
# target/fmu/*.fmu through dlopen and runs instantiate / setup / init / set / step / get /
# FMU state get-set-serialize-deserialize-free / refused calls / reset / terminate / free in
# a loop (and loads each FMU twice more), under valgrind memcheck. Fails on any invalid
# access, use of uninitialised memory, or leak (definite, indirect or possible; the one
# suppression, scripts/valgrind.supp, is the Rust runtime's main-thread handle).
# Then the fuzz test (tests/fuzz_fmi.rs, hostile call sequences) runs under memcheck too, for
# invalid accesses and uninitialised reads (its leak check is the driver's: the test's own
# bookkeeping holds memory until exit).
#   bash scripts/memcheck.sh [ROUNDS]      (default 30 rounds per FMU; ~30 s in all)
#   MAGLEV_MEMCHECK_FUZZ_CALLS=N           calls per FMU of the fuzz run (default 20000)
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v valgrind >/dev/null 2>&1; then
  echo "installing valgrind"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq valgrind >/dev/null
fi
cargo build --release --quiet --bin fmu_driver
cargo run --release --quiet --bin maglev -- fmu >/dev/null
valgrind --tool=memcheck --leak-check=full --show-leak-kinds=definite,indirect,possible \
  --errors-for-leak-kinds=definite,indirect,possible --track-origins=yes \
  --suppressions=scripts/valgrind.supp --error-exitcode=1 \
  target/release/fmu_driver cycle "${1:-30}"
fuzz=$(cargo test --release --test fuzz_fmi --no-run 2>&1 | sed -n 's/.*Executable .*(\(.*\)).*/\1/p' | tail -1)
MAGLEV_FUZZ_CALLS="${MAGLEV_MEMCHECK_FUZZ_CALLS:-20000}" valgrind --tool=memcheck --leak-check=no \
  --track-origins=yes --error-exitcode=1 "$fuzz" --test-threads=1 --quiet
echo "memcheck: no invalid access, no uninitialised read, no leak"
