#!/usr/bin/env bash
# Runs scripts/slurm-batch.sbatch as a real Slurm job array on this machine and checks that the
# merged shards equal an unsharded run byte for byte (summary.md, episodes.csv, episodes.json).
#
# Needs root (it installs Debian's slurm-wlm and munge and starts munged, slurmctld and slurmd on
# a single-node cluster: localhost, 2 CPUs, proctrack/linuxproc, task/none, no cgroups). All Slurm
# state, logs and the config live in $WORK (default: a new temp directory); the daemons it started
# are stopped at the end. Usage: scripts/slurm-test.sh [--no-install]
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)

install=1
[[ "${1:-}" == "--no-install" ]] && install=0
if [[ $install == 1 ]]; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y slurm-wlm munge
fi

export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$repo/target}"
cargo build --release --locked
bin="$CARGO_TARGET_DIR/release/skycover"

WORK="${WORK:-$(mktemp -d /tmp/skycover-slurm.XXXXXX)}"
mkdir -p "$WORK"/{ctld,d,logs,run}
conf="$WORK/slurm.conf"
echo "slurm-test: work directory $WORK"

pids=()
munged_pid=""
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  # Stop munged only if this script started it.
  if [[ -n "$munged_pid" ]]; then kill "$munged_pid" 2>/dev/null || true; fi
}
trap cleanup EXIT

# munge: a key (Debian's package usually made one) and the daemon.
if [[ ! -s /etc/munge/munge.key ]]; then
  mungekey --create --keyfile=/etc/munge/munge.key 2>/dev/null ||
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
fi
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
mkdir -p /run/munge /var/log/munge /var/lib/munge && chown munge:munge /run/munge /var/log/munge /var/lib/munge
if ! munge -n </dev/null >/dev/null 2>&1; then
  runuser -u munge -- /usr/sbin/munged
  munged_pid=$(cat /run/munge/munged.pid)
fi
munge -n | unmunge >/dev/null && echo "slurm-test: munge works"

cat >"$conf" <<CONF
ClusterName=skycover-test
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$WORK/ctld
SlurmdSpoolDir=$WORK/d
SlurmctldPidFile=$WORK/run/slurmctld.pid
SlurmdPidFile=$WORK/run/slurmd.pid
SlurmctldLogFile=$WORK/logs/slurmctld.log
SlurmdLogFile=$WORK/logs/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=512 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$conf"

/usr/sbin/slurmctld -D -f "$conf" >"$WORK/logs/slurmctld.stdout" 2>&1 &
pids+=($!)
/usr/sbin/slurmd -D -N localhost -f "$conf" >"$WORK/logs/slurmd.stdout" 2>&1 &
pids+=($!)
for _ in $(seq 60); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then break; fi
  sleep 1
done
sinfo
sinfo -h -o '%T' | grep -qE '^(idle|mixed|allocated)' || {
  echo "slurm-test: the node never became idle; logs in $WORK/logs" >&2
  tail -n 30 "$WORK"/logs/*.log >&2 || true
  exit 1
}

# A small batch: an inline scenario (N = 4, 10 periods) and a bundled one, hover (and ddpg when
# policies/ has fitting files), 4 episodes: 8+ runs over 4 array tasks.
cat >"$WORK/tiny.json" <<'JSON'
{"name": "tiny", "uav_count": 4, "episode_length": 10, "area": {"width": 400, "height": 300},
 "r_s": 40, "r_c": 60, "field": [{"x": 300, "y": 200, "sigma": 60, "beta": 1}],
 "no_fly_zones": [{"x": 120, "y": 220, "radius": 30}]}
JSON
# A planner that moves: a DDPG policy for the tiny scenario (3 episodes: barely trained, but it
# flies), beside any bundled policies.
mkdir -p "$WORK/policies"
cp "$repo"/policies/*.safetensors "$WORK/policies/" 2>/dev/null || true
"$bin" train "$WORK/tiny.json" --episodes 3 --seed 1 --out "$WORK/policies/tiny.safetensors" \
  --run-dir "$WORK/train" >/dev/null
export SKYCOVER="$bin" SKYCOVER_SCENARIOS="$WORK/tiny.json paper-n15" SKYCOVER_PLANNERS="ddpg,hover" \
  SKYCOVER_EPISODES=4 SKYCOVER_SEED=1 SKYCOVER_POLICIES="$WORK/policies" SKYCOVER_OUT="$WORK/out"

cd "$WORK"
sbatch --wait "$repo/scripts/slurm-batch.sbatch"
echo "slurm-test: array finished"
cat "$WORK"/skycover-batch-*.out
"$bin" merge "$WORK"/out/shard-* --out "$WORK/out/merged"
"$bin" run $SKYCOVER_SCENARIOS --planners "$SKYCOVER_PLANNERS" --episodes 4 --seed 1 \
  --policies "$SKYCOVER_POLICIES" --out "$WORK/out/unsharded"
status=0
for f in summary.md episodes.csv episodes.json; do
  if cmp "$WORK/out/merged/$f" "$WORK/out/unsharded/$f"; then
    echo "slurm-test: $f: merged shards == unsharded run"
  else
    echo "slurm-test: $f differs" >&2
    status=1
  fi
done
ls "$WORK"/out
exit $status
