#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for keepout's tests (docs/CLUSTER.md).
#
#   eval "$(scripts/slurm-local.sh start)"   # prints: export SLURM_CONF=...
#   scripts/slurm-local.sh stop              # leaves no process behind
#
# Needs root (no systemd): installs Debian's slurmd, slurmctld, slurm-client
# and munge when missing, starts munged as the munge user (unless one runs),
# and slurmctld and slurmd with a slurm.conf generated from `hostname -s` and
# `slurmd -C`, in a state directory of its own (KEEPOUT_SLURM_DIR, default
# /tmp/keepout-slurm). Job arrays start at once (batch_sched_delay=0).
set -euo pipefail
state="${KEEPOUT_SLURM_DIR:-/tmp/keepout-slurm}"
conf="$state/slurm.conf"

stop_pid() {  # a daemon by its pid file, waiting for it to go
  local f="$1"
  [ -f "$f" ] || return 0
  local pid
  pid="$(cat "$f")"
  if kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$f"
}

case "${1:-}" in
start)
  [ "$(id -u)" -eq 0 ] || { echo "slurm-local.sh: needs root" >&2; exit 1; }
  missing=()
  for p in slurmd slurmctld slurm-client munge; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "slurm-local.sh: installing ${missing[*]}" >&2
    DEBIAN_FRONTEND=noninteractive apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
  fi
  mkdir -p "$state/ctld" "$state/spool" "$state/log"
  # munge: a key, its run directory, the daemon as its own user
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    chown munge:munge /etc/munge/munge.key
    chmod 400 /etc/munge/munge.key
  fi
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge
  # one runs when its socket answers here (not pgrep: a chroot beside this one
  # shows its processes too, scripts/fresh-debian.sh)
  if ! { [ -S /run/munge/munge.socket.2 ] && munge -n </dev/null >/dev/null 2>&1; }; then
    runuser -u munge -- /usr/sbin/munged
    touch "$state/munged.ours"
  fi
  host="$(hostname -s)"
  node="$(slurmd -C | head -1)"
  cat > "$conf" <<CONF
ClusterName=keepout-local
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
$node State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$conf"
  stop_pid "$state/slurmd.pid"
  stop_pid "$state/slurmctld.pid"
  for daemon in "slurmctld -c" slurmd; do
    # shellcheck disable=SC2086
    $daemon || { echo "slurm-local.sh: ${daemon% *} did not start; its log ($state/log/${daemon% *}.log) ends:" >&2
                 tail -n 5 "$state/log/${daemon% *}.log" >&2 || true; exit 1; }
  done
  for _ in $(seq 100); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
      echo "export SLURM_CONF=$conf"
      exit 0
    fi
    sleep 0.2
  done
  echo "slurm-local.sh: the node did not come up; logs in $state/log/" >&2
  exit 1
  ;;
stop)
  export SLURM_CONF="$conf"
  [ -f "$conf" ] && scancel --quiet --user="$(id -un)" 2>/dev/null || true
  stop_pid "$state/slurmd.pid"
  stop_pid "$state/slurmctld.pid"
  if [ -f "$state/munged.ours" ]; then
    stop_pid /run/munge/munged.pid  # the one it started, by its pid file
    rm -f "$state/munged.ours"
  fi
  ;;
*)
  echo "usage: scripts/slurm-local.sh start|stop" >&2
  exit 2
  ;;
esac
