#!/usr/bin/env bash
# System packages the build needs (Debian). Each is detected by the very file that is loaded
# at build or run time, and installed only when that file is missing:
#   libclang.so / libclang-<N>.so   bindgen in `fmi-sys` (the built-in master)  -> libclang-dev
#     (libclang-cpp.so.<N> is the C++ interface, another library: it does not count)
#   DejaVuSans.ttf                  the plots' font                             -> fonts-dejavu-core
# Extra groups, for the test command:  scripts/setup-system.sh test
#   valgrind                        scripts/memcheck.sh                         -> valgrind
#   /usr/sbin/munged                scripts/slurm-test.sh (the single-node Slurm) -> munge
#   /usr/sbin/slurmctld             scripts/slurm-test.sh                         -> slurm-wlm
#   libblas.so.3                    openseespy (the OpenSees girder FMU's tests) -> libblas3
#   liblapack.so.3                  openseespy                                  -> liblapack3
set -euo pipefail

# True when a libclang that clang-sys (bindgen) accepts is on the machine.
have_libclang() {
    local dirs=()
    [ -n "${LIBCLANG_PATH:-}" ] && dirs+=("$LIBCLANG_PATH")
    dirs+=(/usr/lib/llvm-*/lib /usr/lib/x86_64-linux-gnu /usr/lib/aarch64-linux-gnu /usr/lib /usr/local/lib)
    local d f
    for d in "${dirs[@]}"; do
        for f in "$d"/libclang.so "$d"/libclang.so.[0-9]* "$d"/libclang-[0-9]*.so "$d"/libclang-[0-9]*.so.[0-9]*; do
            [ -e "$f" ] && return 0
        done
    done
    return 1
}

# True when the shared library file $1 is in a directory the dynamic loader searches.
have_lib() {
    local d
    for d in /usr/lib/x86_64-linux-gnu /usr/lib/aarch64-linux-gnu /lib/x86_64-linux-gnu /lib/aarch64-linux-gnu /usr/lib /usr/local/lib; do
        [ -e "$d/$1" ] && return 0
    done
    return 1
}

need=()
have_libclang || need+=(libclang-dev)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
if [ "${1:-}" = test ]; then
    command -v valgrind >/dev/null 2>&1 || need+=(valgrind)
    [ -x /usr/sbin/munged ] || need+=(munge)
    [ -x /usr/sbin/slurmctld ] || need+=(slurm-wlm)
    have_lib libblas.so.3 || need+=(libblas3)
    have_lib liblapack.so.3 || need+=(liblapack3)
fi
if [ ${#need[@]} -gt 0 ]; then
    echo "installing: ${need[*]}"
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
if ! have_libclang; then
    echo "error: libclang.so still missing after installing libclang-dev (set LIBCLANG_PATH)" >&2
    exit 1
fi
