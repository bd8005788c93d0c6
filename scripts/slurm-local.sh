#!/usr/bin/env bash
# A single-node SLURM on this machine, for the sharded-reproduction test:
#   scripts/slurm-local.sh start   install (Debian's slurm-wlm and munge) and start
#   scripts/slurm-local.sh stop    stop the daemons
#   scripts/slurm-local.sh status  sinfo
# Needs root. No systemd: munged, slurmctld and slurmd are started directly.
# No accounting; the node is this machine (localhost) with all its CPUs.
set -euo pipefail

conf=/etc/slurm/slurm.conf
state=/var/spool/slurmctld
spool=/var/spool/slurmd
logs=/var/log/slurm

install() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
     && command -v sbatch >/dev/null; then
    return
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm slurmctld slurmd slurm-client munge >/dev/null
}

configure() {
  local cpus mem
  cpus="$(nproc)"
  # Leave 1 GiB to the system; slurmd refuses a node claiming more than it has.
  mem="$(awk '/MemTotal/ { printf "%d", $2 / 1024 - 1024 }' /proc/meminfo)"
  mkdir -p /etc/slurm "$state" "$spool" "$logs"
  cat > "$conf" <<CONF
ClusterName=eerl-local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state
SlurmdSpoolDir=$spool
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=$logs/slurmctld.log
SlurmdLogFile=$logs/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=600
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=10
MpiDefault=none
NodeName=localhost CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  # munge needs a key readable by munge only.
  if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
  fi
  chown munge:munge /etc/munge/munge.key
  chmod 400 /etc/munge/munge.key
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge
}

wait_for() {
  local what="$1" tries=60
  shift
  until "$@" >/dev/null 2>&1; do
    tries=$((tries - 1))
    if [ "$tries" -le 0 ]; then
      echo "slurm-local: $what did not come up" >&2
      tail -20 "$logs"/*.log >&2 || true
      exit 1
    fi
    sleep 0.5
  done
}

start() {
  install
  configure
  pgrep -x munged >/dev/null || runuser -u munge -- /usr/sbin/munged
  wait_for munged munge -n
  pgrep -x slurmctld >/dev/null || slurmctld
  wait_for slurmctld scontrol ping
  pgrep -x slurmd >/dev/null || slurmd
  wait_for "the node" sh -c 'sinfo -h -o %T | grep -Eq "^(idle|mixed|allocated)"'
  sinfo
}

stop() {
  pkill -x slurmd || true
  pkill -x slurmctld || true
  pkill -x munged || true
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) sinfo ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
