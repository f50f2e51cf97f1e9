#!/usr/bin/env bash
# slurm-local-test.sh: prove `hire sweep --slurm` against a real Slurm, on this machine.
#
# Installs Debian's slurm-wlm and munge (as root), configures a one-node cluster on localhost
# (slurmctld + slurmd + munged), writes a small sweep as a job array with hire-report's sbatch
# generator (the `slurm_sweep` example, which calls `write_slurm` and `submit`), submits it,
# waits for the array to leave the queue and checks that every run of the manifest has a
# summary.json for its own spec, env and seed.
#
# NOT part of CI: it installs system packages and starts daemons, and takes a minute or two.
# The sbatch script generation itself is unit-tested (tests/sweep.rs, `cargo test -p hire-report`).
#
# Usage: hire-report/scripts/slurm-local-test.sh [HIRE_BIN] [OUT_DIR]
#   HIRE_BIN  the `hire` binary the array tasks call; default: a fake written here that parses
#             `hire run SPEC --env E --seed S --out DIR ...` and writes summary.json.
#   OUT_DIR   the sweep's shared output directory; default: a fresh directory under /tmp.
# Environment: SPECS (default "HIRE-C2;N;extrinsic"), ENVS (default "EnvA,EnvB"),
#   SEEDS (default 0..2), KEEP_SLURM=1 to leave the daemons running afterwards.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
OUT="${2:-$(mktemp -d /tmp/hire-slurm-test.XXXXXX)}"
SPECS="${SPECS:-HIRE-C2;N;extrinsic}"
ENVS="${ENVS:-EnvA,EnvB}"
SEEDS="${SEEDS:-0..2}"
log() { echo "slurm-local-test: $*" >&2; }
die() { log "FAILED: $*"; exit 1; }

[ "$(id -u)" = 0 ] || die "run as root (it installs packages and starts slurmctld/slurmd/munged)"

# 1. Packages.
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  log "installing slurm-wlm and munge"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

# 2. The hire binary the tasks run.
if [ -n "${1:-}" ]; then
  HIRE_BIN="$(realpath "$1")"
else
  HIRE_BIN="$OUT/fake-hire"
  mkdir -p "$OUT"
  cat >"$HIRE_BIN" <<'FAKE'
#!/bin/bash
# Fake `hire run`: writes the summary.json a real run would write at the end.
set -eu
[ "$1" = run ] || { echo "fake hire: only 'run'" >&2; exit 2; }
SPEC="$2"; shift 2; ENV=""; SEED=""; OUT=""
while [ $# -gt 0 ]; do
  case "$1" in --env) ENV="$2"; shift 2;; --seed) SEED="$2"; shift 2;; --out) OUT="$2"; shift 2;; *) shift;; esac
done
DIR="$OUT/$ENV/${SPEC//\*/x}/seed$SEED"
mkdir -p "$DIR"
sleep 1
printf '{"spec":"%s","env":"%s","seed":%s,"steps":256,"wall_s":1.0,"sps":256.0,"episodes":3,"return_mean":0.5,"success_rate":0.3,"components":{},"host":"%s"}\n' \
  "$SPEC" "$ENV" "$SEED" "$(hostname)" >"$DIR/summary.json"
FAKE
  chmod +x "$HIRE_BIN"
fi
log "hire binary: $HIRE_BIN; output: $OUT"

# 3. A one-node cluster on localhost.
HOST="$(hostname -s)"
CPUS="$(nproc)"
MEM_MB="$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))"
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
cat >/etc/slurm/slurm.conf <<CONF
# Written by hire-report/scripts/slurm-local-test.sh: one node, localhost, root daemons.
ClusterName=hirelocal
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF

# munge: a key readable only by the munge user, then the daemon as that user.
if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown munge:munge /etc/munge/munge.key /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chmod 0400 /etc/munge/munge.key
chmod 0755 /run/munge
STARTED=()
if ! pgrep -x munged >/dev/null; then
  runuser -u munge -- munged && STARTED+=(munged)
fi
munge -n | unmunge >/dev/null || die "munge does not work"

if ! pgrep -x slurmctld >/dev/null; then
  slurmctld && STARTED+=(slurmctld)
fi
if ! pgrep -x slurmd >/dev/null; then
  slurmd && STARTED+=(slurmd)
fi
stop_daemons() {
  if [ "${KEEP_SLURM:-0}" = 1 ]; then return; fi
  for d in "${STARTED[@]}"; do
    for pidfile in "/run/$d.pid" "/run/munge/$d.pid"; do
      [ -f "$pidfile" ] && kill "$(cat "$pidfile")" 2>/dev/null || true
    done
  done
}
trap stop_daemons EXIT
for _ in $(seq 60); do
  STATE="$(sinfo -h -n "$HOST" -o %T 2>/dev/null || true)"
  case "$STATE" in idle*|mix*|alloc*) break;; esac
  sleep 1
done
log "node $HOST state: ${STATE:-unknown}"
case "${STATE:-}" in idle*|mix*|alloc*) ;; *)
  scontrol update nodename="$HOST" state=resume 2>/dev/null || true
  sleep 2
  STATE="$(sinfo -h -n "$HOST" -o %T)"
  case "$STATE" in idle*|mix*|alloc*) ;; *) tail -20 /var/log/slurm/slurmd.log /var/log/slurm/slurmctld.log >&2; die "node not ready ($STATE)";; esac
esac

# 4. Plan, write and submit the array with hire-report's generator.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
(cd "$ROOT" && cargo build -q -p hire-report --example slurm_sweep)
TOOL="$CARGO_TARGET_DIR/debug/examples/slurm_sweep"
JOB="$("$TOOL" submit "$OUT" "$HIRE_BIN" "$SPECS" "$ENVS" "$SEEDS")"
log "submitted job array $JOB ($(wc -l <"$OUT/sweep-tasks.tsv") tasks)"

# 5. Wait for the array to leave the queue (at most 10 minutes).
for _ in $(seq 600); do
  [ -z "$(squeue -h -j "$JOB" 2>/dev/null)" ] && break
  sleep 1
done
[ -z "$(squeue -h -j "$JOB" 2>/dev/null)" ] || { squeue -j "$JOB" >&2; die "job $JOB still queued after 10 minutes"; }

# 6. Every run has its own summary.json.
if ! "$TOOL" check "$OUT"; then
  for f in "$OUT"/slurm-logs/*.out; do echo "== $f" >&2; tail -5 "$f" >&2; done
  die "some runs lack summary.json"
fi
log "OK: job $JOB, every summary.json present under $OUT"
