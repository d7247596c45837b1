#!/usr/bin/env bash
# A real single-node Slurm on this machine, to prove `talus sweep --emit slurm`:
# installs Debian's slurm-wlm and munge if they are missing, starts munged, slurmctld and
# slurmd for localhost with a private configuration (the system's /etc/slurm is not touched),
# submits a two-run study at a tiny budget with sbatch, waits for it, collects the tables
# with `talus sweep --collect`, and stops every daemon it started.
#
#   sudo scripts/slurm-local.sh            # root: apt-get and the daemons need it
#
# Takes a few minutes (the package install, a release build, two tiny runs). Not in CI.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
WORK=${WORK:-/tmp/talus-slurm}
rm -rf "$WORK"
mkdir -p "$WORK"/{spool/ctld,spool/d,log,runs}

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "== installing slurm-wlm and munge"
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurm-wlm munge
fi

echo "== building talus"
cargo build --release --quiet
TALUS="$REPO/target/release/talus"

STARTED=()
cleanup() {
    echo "== stopping the daemons this script started"
    for pidfile in "${STARTED[@]}"; do
        [ -f "$pidfile" ] || continue
        pid=$(cat "$pidfile")
        kill "$pid" 2>/dev/null || continue
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
    done
}
trap cleanup EXIT

if ! pgrep -x munged >/dev/null; then
    echo "== starting munged"
    [ -f /etc/munge/munge.key ] || mungekey --create
    mkdir -p /run/munge && chown munge:munge /run/munge
    runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/talus-munged.pid
    STARTED+=(/run/munge/talus-munged.pid)
fi

# This machine as the one node, as slurmd sees it (cores, memory).
NODE=$(slurmd -C | head -1)
HOST=$(hostname -s)
export SLURM_CONF="$WORK/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=talus-local
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$WORK/spool/ctld
SlurmdSpoolDir=$WORK/spool/d
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/log/slurmctld.log
SlurmdLogFile=$WORK/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
$NODE State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF

echo "== starting slurmctld and slurmd"
slurmctld -f "$SLURM_CONF"
STARTED+=("$WORK/slurmctld.pid")
slurmd -f "$SLURM_CONF"
STARTED+=("$WORK/slurmd.pid")
for _ in $(seq 60); do
    state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
    [ "$state" = "idle" ] && break
    sleep 1
done
sinfo

echo "== a two-run study: the reference spec on a small network, seeds 0 and 1"
cat > "$WORK/slurm-smoke.study" <<STUDY
base = "$REPO/specs/savage_hutter_curved.pinn"
seeds = 2
budget = 0.002
points = 0.02
common {
    network.hidden = [16; 2]
}
variant reference "reference spec, 16×2 network" {}
STUDY
cd "$WORK"
"$TALUS" sweep slurm-smoke.study --runs runs --emit slurm --partition local --time 00:10:00
echo "== sbatch"
job=$(sbatch --parsable runs/slurm-smoke/slurm/sweep.sbatch)
echo "job $job submitted"
squeue -r -j "$job" -o '%.12i %.10P %.20j %.8T %.10M %R' || true
while squeue -h -j "$job" 2>/dev/null | grep -q .; do sleep 1; done
echo "job $job finished: $(scontrol show job "$job" 2>/dev/null | grep -o 'JobState=[A-Z]*' | sort | uniq -c | tr -s ' ' || echo 'record gone')"
for f in runs/slurm-smoke/slurm/task-*.out; do echo "-- $f"; cat "$f"; done
echo "== collect"
"$TALUS" sweep slurm-smoke.study --runs runs --collect
