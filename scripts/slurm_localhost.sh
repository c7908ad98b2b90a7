#!/usr/bin/env bash
# A one-node SLURM cluster on localhost, for the bench's SLURM executor tests and for trying
# `lerobot-focal-bench --executor slurm` on one machine.
#
#   scripts/slurm_localhost.sh up DIR     start munged, slurmctld and slurmd with their state under DIR;
#                                         prints `export SLURM_CONF=DIR/slurm.conf` (eval it)
#   scripts/slurm_localhost.sh down DIR   stop them
#
# Needs root and Debian's slurm-wlm and munge (`apt-get install -y slurm-wlm munge`). One node with every
# CPU of this machine, no accounting storage (sacct warns; submitit then reads job states from squeue).
set -euo pipefail
cmd=${1:?usage: slurm_localhost.sh up|down DIR}
DIR=$(mkdir -p "${2:?usage: slurm_localhost.sh up|down DIR}" && cd "$2" && pwd)

stop() {
  # Jobs first, while the daemons that end them still run (this cluster's own: SLURM_CONF is its file).
  if [ -f "$DIR/slurm.conf" ] && [ -f "$DIR/slurmctld.pid" ]; then
    SLURM_CONF="$DIR/slurm.conf" scancel --full --user="$(id -un)" 2>/dev/null || true
    for _ in $(seq 50); do
      [ -z "$(SLURM_CONF="$DIR/slurm.conf" squeue --noheader 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  for name in slurmd slurmctld munged; do
    if [ -f "$DIR/$name.pid" ]; then kill "$(cat "$DIR/$name.pid")" 2>/dev/null || true; fi
  done
  for name in slurmd slurmctld munged; do
    for _ in $(seq 50); do
      [ -f "$DIR/$name.pid" ] && kill -0 "$(cat "$DIR/$name.pid")" 2>/dev/null || break
      sleep 0.1
    done
    rm -f "$DIR/$name.pid"
  done
}

if [ "$cmd" = down ]; then stop; exit 0; fi
[ "$cmd" = up ] || { echo "slurm_localhost.sh: expected up or down, got '$cmd'" >&2; exit 2; }
for exe in munged slurmctld slurmd sinfo; do
  command -v "$exe" >/dev/null || { echo "slurm_localhost.sh: no $exe: apt-get install -y slurm-wlm munge" >&2; exit 3; }
done
[ "$(id -u)" = 0 ] || { echo "slurm_localhost.sh: needs root (slurmd runs jobs as their user)" >&2; exit 3; }
stop
mkdir -p "$DIR/spool/ctld" "$DIR/spool/d" "$DIR/munge"
chmod 700 "$DIR/munge"
[ -f "$DIR/munge/munge.key" ] || { head -c 1024 /dev/urandom > "$DIR/munge/munge.key"; chmod 400 "$DIR/munge/munge.key"; }
munged --force --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
  --pid-file="$DIR/munged.pid" --log-file="$DIR/munged.log" --seed-file="$DIR/munge/munge.seed"
HOST=$(hostname -s)
cat > "$DIR/slurm.conf" <<CONF
ClusterName=localhost
SlurmctldHost=$HOST
AuthType=auth/munge
# cred_expire: how long a requeued job waits before it starts again (120 s by default).
AuthInfo=socket=$DIR/munge/munge.socket,cred_expire=10
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$DIR/spool/ctld
SlurmdSpoolDir=$DIR/spool/d
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldPort=$((6817 + RANDOM % 500 * 2))
SlurmdPort=$((6818 + RANDOM % 500 * 2))
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2
MessageTimeout=30
JobRequeue=1
MpiDefault=none
NodeName=$HOST CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF
export SLURM_CONF="$DIR/slurm.conf"
slurmctld
slurmd
for _ in $(seq 100); do
  if sinfo -h -o %t 2>/dev/null | grep -q idle; then echo "export SLURM_CONF=$SLURM_CONF"; exit 0; fi
  sleep 0.2
done
echo "slurm_localhost.sh: the node did not come up idle; logs in $DIR" >&2
sinfo >&2 || true
exit 4
