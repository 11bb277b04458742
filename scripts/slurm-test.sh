#!/usr/bin/env bash
# A single-node Slurm on this machine for the tests that need one (tests/slurm.rs), started as
# root and stopped again at the end by the pid files of the daemons it started (also when a
# test fails: a trap).
#
#   bash scripts/slurm-test.sh              run the Slurm tests (cargo test --release --test slurm -- --ignored)
#   bash scripts/slurm-test.sh CMD ARGS...  run CMD with the Slurm up instead (e.g. scripts/bench-batch.sh)
#
# Everything lives in a temporary folder: a munge key and its own munged (its own socket, so a
# munged of the machine is not touched), slurm.conf (SlurmctldHost and the node are this host,
# CPUs=$(nproc), proctrack/linuxproc, task/none, select/cons_tres with CR_Core, no accounting:
# `sacct` has nothing to say here and the batch engine does without it), the state and spool
# folders, the logs. SLURM_CONF points at that slurm.conf for the commands run. Needs
# slurm-wlm and munge (scripts/setup-system.sh test installs them).
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"

for f in /usr/sbin/munged /usr/sbin/slurmctld /usr/sbin/slurmd /usr/bin/sbatch; do
    if [ ! -x "$f" ]; then
        echo "slurm-test: $f is missing: run scripts/setup-system.sh test (Debian's munge and slurm-wlm)" >&2
        exit 1
    fi
done
if [ "$(id -u)" != 0 ]; then
    echo "slurm-test: the daemons are started as root: run as root" >&2
    exit 1
fi

dir="$(mktemp -d /tmp/maglev-slurm.XXXXXX)"
chmod 755 "$dir"
host="$(hostname)"
cpus="$(nproc)"

stop() {
    local rc=$?
    # The daemons this script started, by their pid files, and nothing else.
    for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
        if [ -s "$pidfile" ]; then
            pid="$(cat "$pidfile")"
            if kill "$pid" 2>/dev/null; then
                for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
                kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
            fi
        fi
    done
    if [ $rc -ne 0 ]; then
        echo "slurm-test: exit code $rc; the daemons' logs:" >&2
        tail -n 20 "$dir"/*.log "$dir"/munge/*.log 2>/dev/null >&2 || true
    fi
    rm -rf "$dir"
    exit $rc
}
trap stop EXIT
trap 'exit 130' INT TERM

# munge: a key of its own and a daemon on a socket of its own.
mkdir -p "$dir/munge"
chmod 700 "$dir/munge"
dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$dir/munge/munge.key"
socket="$dir/munge/munge.socket"
/usr/sbin/munged --force --key-file="$dir/munge/munge.key" --socket="$socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed"

mkdir -p "$dir/state" "$dir/spool"
cat > "$dir/slurm.conf" <<EOF
ClusterName=maglev-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
MinJobAge=30
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$dir/slurm.conf"

/usr/sbin/slurmctld -i
/usr/sbin/slurmd
# Wait until the node takes jobs.
ok=""
for _ in $(seq 60); do
    state="$(sinfo -h -n "$host" -o '%t' 2>/dev/null || true)"
    case "$state" in idle*|mix*|alloc*) ok=1; break ;; esac
    sleep 0.5
done
if [ -z "$ok" ]; then
    echo "slurm-test: the node $host did not come up (state '${state:-?}')" >&2
    exit 1
fi
echo "slurm-test: single-node Slurm up (SLURM_CONF=$SLURM_CONF, node $host, $cpus CPUs)"

if [ $# -gt 0 ]; then
    "$@"
else
    cargo test --release --test slurm -- --ignored --test-threads=1
fi
