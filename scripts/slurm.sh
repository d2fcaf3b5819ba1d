#!/usr/bin/env bash
# A real single-node Slurm cluster for stopgo's Slurm test, started and stopped here.
#
# Installs Debian's slurm-wlm and munge if missing, writes a minimal slurm.conf for
# this host (its CPU count, one partition, state under a temporary folder), starts
# munged, slurmctld and slurmd, waits until the node is idle, runs the Slurm test
# (host/tests/slurm.rs, with STOPGO_SLURM=1), and stops all three daemons at the
# end, also when the test fails or the script is interrupted.
#
# Usage: scripts/slurm.sh [extra cargo test arguments, e.g. --release]
# A daemon that will not start is a failure (exit 1), never a skip.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "$(id -u)" -ne 0 ]; then
  echo "scripts/slurm.sh: slurmd must run as root here (it starts the test's jobs); run as root" >&2
  exit 1
fi

need=()
command -v slurmctld >/dev/null 2>&1 || need+=(slurmctld)
command -v slurmd >/dev/null 2>&1 || need+=(slurmd)
command -v sbatch >/dev/null 2>&1 || need+=(slurm-client)
command -v munged >/dev/null 2>&1 || need+=(munge)
if [ ${#need[@]} -gt 0 ]; then
  echo "installing: slurm-wlm munge (${need[*]} missing)"
  apt-get -o DPkg::Lock::Timeout=600 update -qq
  DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq \
    slurm-wlm munge >/dev/null
fi

work=$(mktemp -d /tmp/stopgo-slurm.XXXXXX)
node=$(hostname -s)
cpus=$(nproc)
mkdir -p "$work"/{state,spool,log,munge}
chmod 711 "$work/munge"

# munge: its own key, socket and state here, so a system munged is untouched.
key=$work/munge/munge.key
if command -v mungekey >/dev/null 2>&1; then
  mungekey --create --keyfile="$key" --force >/dev/null
else
  dd if=/dev/urandom of="$key" bs=1 count=1024 status=none
fi
chmod 400 "$key"
socket=$work/munge/munge.socket

conf=$work/slurm.conf
cat >"$conf" <<EOF
ClusterName=stopgo-test
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=5
Waittime=0
NodeName=$node CPUs=$cpus State=UNKNOWN
PartitionName=stopgo Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$conf

pids=()
stop_all() {
  local status=$?
  set +e
  for pid in "${pids[@]}"; do
    kill "$pid" 2>/dev/null
  done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    kill -9 "$pid" 2>/dev/null
  done
  if [ "$status" -ne 0 ]; then
    echo "---- slurm logs ($work/log)" >&2
    tail -n 30 "$work"/log/*.log >&2 2>/dev/null
  fi
  rm -rf "$work"
  exit "$status"
}
trap stop_all EXIT
trap 'exit 130' INT TERM

fail() {
  echo "scripts/slurm.sh: $*" >&2
  exit 1
}

munged --force --foreground --socket="$socket" --key-file="$key" \
  --pid-file="$work/munge/munged.pid" --seed-file="$work/munge/munge.seed" \
  --log-file="$work/log/munged.log" >>"$work/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
[ -S "$socket" ] || fail "munged did not start"

slurmctld -D -f "$conf" >>"$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$conf" >>"$work/log/slurmd.out" 2>&1 &
pids+=($!)

echo "waiting for node $node ($cpus CPUs) to be idle"
state=
for _ in $(seq 120); do
  for pid in "${pids[@]}"; do
    kill -0 "$pid" 2>/dev/null || fail "a Slurm daemon exited at start (pid $pid)"
  done
  state=$(sinfo -h -n "$node" -o %T 2>/dev/null | head -n1 || true)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || fail "node $node is '${state:-unknown}', not idle, after 60 s"
echo "Slurm is up: node $node idle"

STOPGO_SLURM=1 cargo test -p stopgo-host --test slurm "$@" -- --ignored --nocapture
